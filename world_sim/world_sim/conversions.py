"""protocol dataclasses <-> caepso_msgs, one to one.

No rclpy here (only message classes), so the conversions are tested without a running graph.
Values are float64 on both sides, so a value survives a round trip exactly and the distributed
system computes what the in-process engine computes.
"""
from builtin_interfaces.msg import Time
from caepso_msgs import msg as m
from geometry_msgs.msg import Point, Vector3

from . import protocol as p

FRAME = 'map'
EVENT_KINDS = ('rescued', 'eliminated', 'collision', 'help_request', 'help_ack', 'area_choice',
               'robot_joined', 'robot_lost', 'robot_late', 'knowledge_share')
_EVENT_CODE = {name: code for code, name in enumerate(EVENT_KINDS)}


def sim_time(step, step_ns):
    """Sim time of a step: step * step_ns nanoseconds, as builtin_interfaces/Time."""
    ns = int(step) * int(step_ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(header, step, step_ns):
    header.stamp = sim_time(step, step_ns)
    header.frame_id = FRAME


def _point(x, y):
    return Point(x=float(x), y=float(y), z=0.0)


# ---- Observation -------------------------------------------------------------------------------

def observation_to_msg(obs, step_ns):
    msg = m.Observation()
    _header(msg.header, obs.step, step_ns)
    msg.step = obs.step
    msg.robot_id = obs.robot_id
    msg.robot_type = obs.robot_type
    msg.position = _point(obs.x, obs.y)
    msg.velocity = Vector3(x=float(obs.vx), y=float(obs.vy), z=0.0)
    msg.area_row = obs.area_row
    msg.area_col = obs.area_col
    msg.window_credit = obs.window_credit
    msg.window_obstacle_share = obs.window_obstacle_share
    msg.detections = [m.Detection(kind=d.kind, id=d.id, position=_point(d.x, d.y),
                                  survivor_type=d.survivor_type, elimination_step=d.elimination_step)
                      for d in obs.detections]
    msg.collided = obs.collided
    msg.rescued_ids = list(obs.rescued_ids)
    msg.inbox_count = obs.inbox_count
    msg.initial_map = list(obs.initial_map)
    msg.done = obs.done
    return msg


def observation_from_msg(msg):
    return p.Observation(
        step=msg.step, robot_id=msg.robot_id, robot_type=msg.robot_type,
        x=msg.position.x, y=msg.position.y, vx=msg.velocity.x, vy=msg.velocity.y,
        area_row=msg.area_row, area_col=msg.area_col,
        window_credit=tuple(msg.window_credit.tolist()),
        window_obstacle_share=tuple(msg.window_obstacle_share.tolist()),
        detections=tuple(p.Detection(kind=d.kind, id=d.id, x=d.position.x, y=d.position.y,
                                     survivor_type=d.survivor_type,
                                     elimination_step=d.elimination_step) for d in msg.detections),
        collided=msg.collided, rescued_ids=tuple(msg.rescued_ids), inbox_count=msg.inbox_count,
        initial_map=tuple(msg.initial_map), done=msg.done)


# ---- Command -----------------------------------------------------------------------------------

def command_to_msg(cmd, step_ns, outbox_count):
    msg = m.RobotCommand()
    _header(msg.header, cmd.step, step_ns)
    msg.step = cmd.step
    msg.robot_id = cmd.robot_id
    msg.velocity = Vector3(x=float(cmd.vx), y=float(cmd.vy), z=0.0)
    msg.behaviour = cmd.behaviour
    msg.target_row = cmd.target_row
    msg.target_col = cmd.target_col
    if cmd.area_choice is not None:
        ac = cmd.area_choice
        msg.area_choices = [m.AreaChoice(from_row=ac.from_row, from_col=ac.from_col,
                                         direction=ac.direction, positive=ac.positive)]
    msg.reward = float(cmd.reward)
    msg.total_reward = float(cmd.total_reward)
    msg.total_punishment = float(cmd.total_punishment)
    msg.expertness = float(cmd.expertness)
    msg.outbox_count = outbox_count
    return msg


def command_from_msg(msg):
    choice = None
    if msg.area_choices:
        ac = msg.area_choices[0]
        choice = p.AreaChoice(from_row=ac.from_row, from_col=ac.from_col,
                              direction=ac.direction, positive=ac.positive)
    return p.Command(step=msg.step, robot_id=msg.robot_id, vx=msg.velocity.x, vy=msg.velocity.y,
                     behaviour=msg.behaviour, target_row=msg.target_row, target_col=msg.target_col,
                     area_choice=choice, reward=msg.reward, total_reward=msg.total_reward,
                     total_punishment=msg.total_punishment, expertness=msg.expertness)


# ---- Peer messages -----------------------------------------------------------------------------

def knowledge_to_msg(k, step_ns):
    msg = m.KnowledgeShare()
    _header(msg.header, k.step, step_ns)
    msg.step = k.step
    msg.delivery_step = k.delivery_step
    msg.sender_id = k.sender_id
    msg.seq = k.seq
    msg.expertness = float(k.expertness)
    msg.personal_best = _point(k.best_x, k.best_y)
    msg.personal_best_fitness = float(k.best_fitness)
    msg.cells = [m.MaskCell(index=c.index, value=float(c.value), flag=c.flag) for c in k.cells]
    return msg


def knowledge_from_msg(msg):
    return p.KnowledgeShare(
        step=msg.step, sender_id=msg.sender_id, seq=msg.seq, expertness=msg.expertness,
        best_x=msg.personal_best.x, best_y=msg.personal_best.y,
        best_fitness=msg.personal_best_fitness,
        cells=tuple(p.MaskCell(index=c.index, value=c.value, flag=c.flag) for c in msg.cells),
        delivery_step=msg.delivery_step)


def help_to_msg(h, step_ns):
    msg = m.Help()
    _header(msg.header, h.step, step_ns)
    msg.step = h.step
    msg.delivery_step = h.delivery_step
    msg.kind = h.kind
    msg.sender_id = h.sender_id
    msg.seq = h.seq
    msg.origin_id = h.origin_id
    msg.request_seq = h.request_seq
    msg.helper_id = h.helper_id
    msg.area_row = h.area_row
    msg.area_col = h.area_col
    msg.target = _point(h.target_x, h.target_y)
    msg.survivor_type = h.survivor_type
    msg.deadline_step = h.deadline_step
    msg.hops = h.hops
    return msg


def help_from_msg(msg):
    return p.Help(step=msg.step, kind=msg.kind, sender_id=msg.sender_id, seq=msg.seq,
                  origin_id=msg.origin_id, request_seq=msg.request_seq, helper_id=msg.helper_id,
                  area_row=msg.area_row, area_col=msg.area_col, target_x=msg.target.x,
                  target_y=msg.target.y, survivor_type=msg.survivor_type,
                  deadline_step=msg.deadline_step, hops=msg.hops, delivery_step=msg.delivery_step)


def peer_to_msg(message, step_ns):
    if isinstance(message, p.KnowledgeShare):
        return knowledge_to_msg(message, step_ns)
    return help_to_msg(message, step_ns)


# ---- Events ------------------------------------------------------------------------------------

def event_to_msg(e):
    return m.WorldEvent(step=e.step, kind=_EVENT_CODE[e.kind], robot_id=e.robot_id,
                        other_id=e.other_id, position=_point(e.x, e.y),
                        best_direction=e.best_direction, positive=e.positive, correct=e.correct)


def event_from_msg(msg):
    return p.Event(step=msg.step, kind=EVENT_KINDS[msg.kind], robot_id=msg.robot_id,
                   other_id=msg.other_id, x=msg.position.x, y=msg.position.y,
                   best_direction=msg.best_direction, positive=msg.positive, correct=msg.correct)


def events_to_msg(step, events, step_ns):
    msg = m.WorldEvents()
    _header(msg.header, step, step_ns)
    msg.step = step
    msg.events = [event_to_msg(e) for e in events]
    return msg
