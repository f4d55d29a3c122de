"""protocol dataclasses <-> caepso_msgs, one to one.

No rclpy here (only message classes), so the conversions are tested without a running graph.
Values are float64 on both sides, so a value survives a round trip exactly and the distributed
system computes what the in-process engine computes.
"""
import struct
from array import array

import numpy as np
from builtin_interfaces.msg import Time
from caepso_msgs import msg as msgs
from geometry_msgs.msg import Point, Vector3
from nav_msgs.msg import OccupancyGrid

from . import protocol
from .packed_cells import PackedCells

FRAME = 'map'


def msg_constants(msg_class):
    """The constants a .msg defines, {NAME: value} in the order of their values: read from the
    generated class so that no list beside the .msg can drift from it. (rosidl's metaclass lists
    exactly the constants in __prepare__, the namespace the class is made from; SLOT_TYPES and the
    like are not in it.)"""
    constants = type(msg_class).__prepare__(msg_class.__name__, ())
    return dict(sorted(constants.items(), key=lambda item: item[1]))


def constant_names(msg_class):
    """The names of a .msg's constants indexed by their value, which must be 0, 1, ... (a code's
    name is constant_names(cls)[code])."""
    constants = msg_constants(msg_class)
    if list(constants.values()) != list(range(len(constants))):
        raise ValueError(f'{msg_class.__name__} constants are not 0, 1, ...: {constants}')
    return tuple(constants)


# Event kind names, indexed by their WorldEvent code ('rescued' = WorldEvent.RESCUED = 0, ...).
EVENT_KINDS = tuple(name.lower() for name in constant_names(msgs.WorldEvent))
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
    """An Observation message of obs. Array fields are given as numpy arrays (fixed size) and
    array.array (sequences) of the field's type, which rosidl takes without a conversion element
    by element. (The world node publishes observation_to_cdr's bytes instead.)"""
    msg = msgs.Observation()
    msg.header.frame_id = FRAME
    ns = int(obs.step) * int(step_ns)
    stamp = msg.header.stamp
    stamp.sec, stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    msg.step = obs.step
    msg.robot_id = obs.robot_id
    msg.robot_type = obs.robot_type
    pos, vel = msg.position, msg.velocity
    pos.x, pos.y, pos.z = float(obs.x), float(obs.y), 0.0
    vel.x, vel.y, vel.z = float(obs.vx), float(obs.vy), 0.0
    msg.area_row = obs.area_row
    msg.area_col = obs.area_col
    msg.window_credit = np.array(obs.window_credit, dtype=np.float64)
    msg.window_obstacle_share = np.array(obs.window_obstacle_share, dtype=np.float64)
    msg.detections = [msgs.Detection(kind=d.kind, id=d.id, position=_point(d.x, d.y),
                                     survivor_type=d.survivor_type, elimination_step=d.elimination_step)
                      for d in obs.detections] if obs.detections else []
    msg.collided = obs.collided
    msg.rescued_ids = array('i', obs.rescued_ids)
    msg.inbox_count = obs.inbox_count
    msg.initial_map = array('d', obs.initial_map)
    msg.done = obs.done
    msg.rng_seed = int(obs.rng_seed)
    msg.run_steps = int(obs.run_steps)
    return msg


def observation_from_msg(msg):
    """Observation message -> protocol.Observation: what a robot's controller reads from the
    world's message."""
    return protocol.Observation(
        step=msg.step, robot_id=msg.robot_id, robot_type=msg.robot_type,
        x=msg.position.x, y=msg.position.y, vx=msg.velocity.x, vy=msg.velocity.y,
        area_row=msg.area_row, area_col=msg.area_col,
        window_credit=tuple(msg.window_credit.tolist()),
        window_obstacle_share=tuple(msg.window_obstacle_share.tolist()),
        detections=tuple(protocol.Detection(kind=d.kind, id=d.id, x=d.position.x, y=d.position.y,
                                            survivor_type=d.survivor_type,
                                            elimination_step=d.elimination_step) for d in msg.detections),
        collided=msg.collided, rescued_ids=tuple(msg.rescued_ids), inbox_count=msg.inbox_count,
        initial_map=tuple(msg.initial_map), done=msg.done, rng_seed=msg.rng_seed,
        run_steps=msg.run_steps)


# ---- Command -----------------------------------------------------------------------------------

def command_to_msg(cmd, step_ns, outbox_count):
    """protocol.Command -> RobotCommand stamped with the step's sim time; outbox_count is how many
    peer messages the robot published for the step before it: the radio waits for them before it
    routes, so the step stays deterministic."""
    msg = msgs.RobotCommand()
    _header(msg.header, cmd.step, step_ns)
    msg.step = cmd.step
    msg.robot_id = cmd.robot_id
    msg.velocity = Vector3(x=float(cmd.vx), y=float(cmd.vy), z=0.0)
    msg.behaviour = cmd.behaviour
    msg.target_row = cmd.target_row
    msg.target_col = cmd.target_col
    if cmd.area_choice is not None:
        ac = cmd.area_choice
        msg.area_choices = [msgs.AreaChoice(from_row=ac.from_row, from_col=ac.from_col,
                                            direction=ac.direction, positive=ac.positive)]
    msg.reward = float(cmd.reward)
    msg.total_reward = float(cmd.total_reward)
    msg.total_punishment = float(cmd.total_punishment)
    msg.expertness = float(cmd.expertness)
    msg.outbox_count = outbox_count
    return msg


def command_from_msg(msg):
    """RobotCommand -> protocol.Command, the form the world's validation and World.apply take."""
    choice = None
    if msg.area_choices:
        ac = msg.area_choices[0]
        choice = protocol.AreaChoice(from_row=ac.from_row, from_col=ac.from_col,
                                     direction=ac.direction, positive=ac.positive)
    return protocol.Command(step=msg.step, robot_id=msg.robot_id, vx=msg.velocity.x, vy=msg.velocity.y,
                            behaviour=msg.behaviour, target_row=msg.target_row, target_col=msg.target_col,
                            area_choice=choice, reward=msg.reward, total_reward=msg.total_reward,
                            total_punishment=msg.total_punishment, expertness=msg.expertness)


# ---- Peer messages -----------------------------------------------------------------------------

def knowledge_to_msg(k, step_ns):
    """protocol.KnowledgeShare -> KnowledgeShare message, stamped with the step's sim time."""
    msg = msgs.KnowledgeShare()
    _header(msg.header, k.step, step_ns)
    msg.step = k.step
    msg.delivery_step = k.delivery_step
    msg.sender_id = k.sender_id
    msg.seq = k.seq
    msg.expertness = float(k.expertness)
    msg.personal_best = _point(k.best_x, k.best_y)
    msg.personal_best_fitness = float(k.best_fitness)
    msg.cells = [msgs.MaskCell(index=c.index, value=float(c.value), flag=c.flag) for c in k.cells]
    return msg


def knowledge_from_msg(msg):
    """KnowledgeShare message -> protocol.KnowledgeShare (validation.check_knowledge judges it
    next)."""
    return protocol.KnowledgeShare(
        step=msg.step, sender_id=msg.sender_id, seq=msg.seq, expertness=msg.expertness,
        best_x=msg.personal_best.x, best_y=msg.personal_best.y,
        best_fitness=msg.personal_best_fitness,
        cells=tuple(protocol.MaskCell(index=c.index, value=c.value, flag=c.flag) for c in msg.cells),
        delivery_step=msg.delivery_step)


def help_to_msg(h, step_ns):
    """protocol.Help -> Help message, stamped with the step's sim time."""
    msg = msgs.Help()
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
    """Help message -> protocol.Help (validation.check_help judges it next)."""
    return protocol.Help(step=msg.step, kind=msg.kind, sender_id=msg.sender_id, seq=msg.seq,
                         origin_id=msg.origin_id, request_seq=msg.request_seq, helper_id=msg.helper_id,
                         area_row=msg.area_row, area_col=msg.area_col, target_x=msg.target.x,
                         target_y=msg.target.y, survivor_type=msg.survivor_type,
                         deadline_step=msg.deadline_step, hops=msg.hops, delivery_step=msg.delivery_step)


# ---- Events ------------------------------------------------------------------------------------

def event_to_msg(e):
    """protocol.Event -> WorldEvent; the kind name becomes its code (its index in EVENT_KINDS)."""
    return msgs.WorldEvent(step=e.step, kind=_EVENT_CODE[e.kind], robot_id=e.robot_id,
                           other_id=e.other_id, position=_point(e.x, e.y),
                           best_direction=e.best_direction, positive=e.positive, correct=e.correct)


def event_from_msg(msg):
    """WorldEvent -> protocol.Event, the kind code back to its name: how bag readers and the
    monitor rebuild the event log."""
    return protocol.Event(step=msg.step, kind=EVENT_KINDS[msg.kind], robot_id=msg.robot_id,
                          other_id=msg.other_id, x=msg.position.x, y=msg.position.y,
                          best_direction=msg.best_direction, positive=msg.positive, correct=msg.correct)


def events_to_msg(step, events, step_ns):
    """One step's events as a WorldEvents message (one message per step, stamped with its sim
    time)."""
    msg = msgs.WorldEvents()
    _header(msg.header, step, step_ns)
    msg.step = step
    msg.events = [event_to_msg(e) for e in events]
    return msg


# ---- What the world publishes about itself -----------------------------------------------------
# Built from the model's own state (world_sim.core.world.World) and its config: what people, recorders and
# RViz watch. /world/ground_truth and the elimination field of /world/area_credits are the true state:
# no robot subscribes to them (docs/SPEC.md, the information boundary;
# launch_scripts/test/test_information_boundary.py).

def world_description_to_msg(world, config, step_ns):
    """The latched /world/description of a run: map, grid, noise, robots and their start, obstacles,
    and every world parameter as text."""
    msg = msgs.WorldDescription()
    _header(msg.header, 0, step_ns)
    msg.seed = config.seed
    msg.width = msg.height = config.size
    msg.area_size = config.area_size
    msg.grid_rows = msg.grid_cols = config.grid
    msg.noise_mode = config.noise
    msg.scenario = config.scenario
    msg.max_steps = config.max_steps
    msg.comm_range = float(config.comm_range)
    msg.detection_radius = float(config.detection_radius)
    msg.robot_ids = list(world.robot_ids)
    msg.robot_types = list(world.robot_types)
    positions = world.positions()
    msg.robot_start = [_point(*positions[i]) for i in world.robot_ids]
    msg.obstacles = [_point(x, y) for x, y in world.description()['obstacles']]
    msg.parameters = config.as_params()
    return msg


def ground_truth_to_msg(world, step_ns):
    """/world/ground_truth: every survivor's true state and the true credit of every area."""
    msg = msgs.GroundTruth()
    _header(msg.header, world.step, step_ns)
    msg.step = world.step
    msg.survivors = [msgs.SurvivorState(id=s.id, position=_point(s.x, s.y), survivor_type=s.type,
                                        elimination_step=s.elimination_step, state=s.state,
                                        rescued_by=s.rescued_by, end_step=s.end_step)
                     for s in world.survivors]
    msg.true_credit = array('d', world.true_credit.ravel().astype(np.float64).tobytes())
    return msg


def area_credits_to_msg(world, step_ns):
    """/world/area_credits: the noisy credit of every area and the steps left to its first elimination."""
    msg = msgs.AreaCredits()
    _header(msg.header, world.step, step_ns)
    msg.step = world.step
    msg.rows, msg.cols = world.noisy_credit.shape
    msg.credit = array('d', world.noisy_credit.ravel().astype(np.float64).tobytes())
    msg.elimination = [int(v) for v in world.elimination_left().ravel()]
    return msg


def world_status_to_msg(world, step_ns, state, joined, expected, steps_per_s, late, lost, missing=(),
                        refused=()):
    """/world/status: the run's state (a WorldStatus constant), who joined, is missing, late or
    lost, the joins refused lately ("instance<TAB>reason" lines), counts of survivors and the step
    rate."""
    s = world.summary()
    msg = msgs.WorldStatus(step=world.step, state=state, robots_joined=joined, robots_expected=expected,
                           survivors=s['survivors'], rescued=s['rescued'], eliminated=s['eliminated'],
                           alive=s['alive'], steps_per_s=float(steps_per_s), robots_late=list(late),
                           robots_lost=sorted(lost), robots_missing=list(missing), refused=list(refused))
    _header(msg.header, world.step, step_ns)
    return msg


def radio_stats_to_msg(counters, step, step_ns):
    """/radio/stats: the radio's counters (world_sim.core.radio.Radio.counters) at a step."""
    msg = msgs.RadioStats(step=step, delivered=counters['delivered'], out_of_range=counters['out_of_range'],
                          lost=counters['lost'], rejected_spoofed=counters['rejected_spoofed'],
                          rejected_malformed=counters['rejected_malformed'],
                          rejected_stale=counters['rejected_stale'])
    _header(msg.header, step, step_ns)
    return msg


def area_grid(values, area_size, stamp, top=None):
    """A map of one value per area (credits, a robot's mask) as a nav_msgs/OccupancyGrid in frame
    map, for RViz: 0..100 = round(100 * value / top), top the map's maximum unless given (a fixed
    scale: robot parameter mask_scale), values below 0 shown as 0 and above top as 100; all 0 when
    top <= 0."""
    values = np.asarray(values, dtype=np.float64)
    grid = OccupancyGrid()
    grid.header.stamp, grid.header.frame_id = stamp, FRAME
    rows, cols = values.shape
    grid.info.map_load_time = stamp
    grid.info.resolution = float(area_size)
    grid.info.width, grid.info.height = cols, rows
    grid.info.origin.orientation.w = 1.0
    top = (float(values.max()) if values.size else 0.0) if top is None else float(top)
    if top > 0:
        scaled = np.rint(np.clip(values, 0.0, top) * (100.0 / top)).astype(np.int8)
    else:
        scaled = np.zeros(values.shape, dtype=np.int8)
    grid.data = array('b', scaled.ravel().tobytes())   # int8[]: taken as it is, not value by value
    return grid


def peek_after_header(data, fmt):
    """The fields right after the std_msgs/Header of a serialized message (CDR, little endian), or
    None if the bytes are not laid out as expected (then the message takes rclpy's path): the world
    refuses a flood's spoofed ids and past steps from them without deserializing."""
    try:
        if len(data) < 16 or data[0] != 0 or data[1] != 1:
            return None
        (n,) = struct.unpack_from('<I', data, 12)       # frame_id length, after stamp sec, nanosec
        off = 4 + ((12 + n + 3) & ~3)                    # CDR aligns the next uint32 to 4
        return struct.unpack_from(fmt, data, off)
    except struct.error:
        return None


# ---- KnowledgeShare as CDR bytes ---------------------------------------------------------------
# A share carries up to a few hundred MaskCell sub-messages, and rclpy converts every one of them
# through a Python object on each publish and take (the world took 1.5 ms for a late-mission share,
# a quarter of its time at step 15,000: py-spy). These two functions write and read the same CDR
# bytes (XCDR1, little endian, as Fast DDS serializes caepso_msgs/KnowledgeShare) with numpy in
# one pass; rclpy publishes bytes as they are and a raw subscription hands them over.
# knowledge_from_cdr returns None for anything it does not recognise exactly, and the caller
# then takes rclpy's own path (deserialize_message), so a message that path accepts or refuses is
# accepted or refused the same way. launch_scripts/test/test_conversions.py checks both against rclpy.
_CDR_LE = b'\x00\x01'
_CELL = 16       # from the second cell on, a MaskCell is 16 bytes: index at -6, value, flag at +8


def _al(off, n):
    return (off + n - 1) & ~(n - 1)


def _cells_layout(o, n):
    """(offset of the first cell, of its value, end of the payload) of n MaskCells starting at
    offset o: the one layout both the writer and the reader follow."""
    if not n:
        return o, o, o
    first = _al(o - 4, 2) + 4
    v0 = _al(first + 2 - 4, 8) + 4
    return first, v0, v0 + _CELL * (n - 1) + 9


def knowledge_to_cdr(k, step_ns):
    """The serialized KnowledgeShare of k (what rclpy's serialize_message(knowledge_to_msg(k)) gives)."""
    ns = int(k.step) * int(step_ns)
    frame = FRAME.encode() + b'\x00'
    o = 4 + 8 + 4 + len(frame)                      # CDR offsets count from after the 4-byte header
    head = struct.pack('<iII', ns // 1_000_000_000, ns % 1_000_000_000, len(frame)) + frame
    o = _al(o - 4, 4) + 4
    fixed_at = o
    o += 16                                         # step, delivery_step, sender_id, seq
    real_at = _al(o - 4, 8) + 4
    o = real_at + 40                                # expertness, personal_best x y z, fitness
    n = len(k.cells)
    count_at = o
    o += 4
    first, v0, end = _cells_layout(o, n)
    buf = bytearray(end)                            # padding zeroed (Fast CDR leaves it as it was)
    buf[0:4] = _CDR_LE + b'\x00\x00'
    buf[4:4 + len(head)] = head
    struct.pack_into('<IIiI', buf, fixed_at, k.step, k.delivery_step, k.sender_id, k.seq)
    struct.pack_into('<5d', buf, real_at, float(k.expertness), float(k.best_x), float(k.best_y), 0.0,
                     float(k.best_fitness))
    struct.pack_into('<I', buf, count_at, n)
    if n:
        cells = k.cells
        if type(cells) is PackedCells:      # read from bytes (knowledge_from_cdr): written as they came
            idx, val, flg = cells.index, cells.value, cells.flag
        else:
            idx = np.fromiter((c.index for c in cells), dtype='<u2', count=n)
            val = np.fromiter((c.value for c in cells), dtype='<f8', count=n)
            flg = np.fromiter((c.flag for c in cells), dtype='u1', count=n)
        struct.pack_into('<H', buf, first, int(idx[0]))
        np.ndarray((n,), '<f8', buf, v0, (_CELL,))[:] = val
        np.ndarray((n,), 'u1', buf, v0 + 8, (_CELL,))[:] = flg
        if n > 1:
            np.ndarray((n - 1,), '<u2', buf, v0 + _CELL - 6, (_CELL,))[:] = idx[1:]
    return bytes(buf)


def knowledge_from_cdr(data):
    """The protocol KnowledgeShare in serialized bytes, or None if they are not laid out exactly as
    knowledge_to_cdr lays them out (another encoding, a truncated or padded message: the caller
    then deserializes with rclpy)."""
    try:
        if len(data) < 16 or data[0:2] != _CDR_LE:
            return None
        sec, nanosec, slen = struct.unpack_from('<iII', data, 4)
        o = 16 + slen
        if slen < 1 or o > len(data) or data[o - 1] != 0 or 0 in data[16:o - 1]:
            return None
        bytes(data[16:o - 1]).decode()    # a frame id rclpy could not read: its path decides
        fixed_at = _al(o - 4, 4) + 4
        step, delivery_step, sender_id, seq = struct.unpack_from('<IIiI', data, fixed_at)
        real_at = _al(fixed_at + 16 - 4, 8) + 4
        expertness, bx, by, _, fitness = struct.unpack_from('<5d', data, real_at)
        count_at = real_at + 40
        (n,) = struct.unpack_from('<I', data, count_at)
        o = count_at + 4
        first, v0, end = _cells_layout(o, n)
        if not end <= len(data) <= _al(end - 4, 4) + 4:   # up to 3 bytes of final padding
            return None
        cells = ()
        if n:
            # the cells stay arrays (PackedCells): the radio checks and forwards them, and a robot
            # makes MaskCell objects of them only when its controller reads them
            buf = memoryview(data)
            idx = np.empty(n, dtype=np.uint16)
            idx[0] = struct.unpack_from('<H', data, first)[0]
            if n > 1:
                idx[1:] = np.ndarray((n - 1,), '<u2', buf, v0 + _CELL - 6, (_CELL,))
            cells = PackedCells(idx, np.ndarray((n,), '<f8', buf, v0, (_CELL,)),
                                np.ndarray((n,), 'u1', buf, v0 + 8, (_CELL,)))
        return protocol.KnowledgeShare(step=step, sender_id=sender_id, seq=seq, expertness=expertness,
                                       best_x=bx, best_y=by, best_fitness=fitness, cells=cells,
                                       delivery_step=delivery_step)
    except (struct.error, ValueError, TypeError):   # UnicodeDecodeError is a ValueError
        return None


# ---- Observation as CDR bytes ------------------------------------------------------------------
# rclpy's publish converts a message to C and serializes it: for an Observation that is some 50 µs
# of the world's step per robot, against 10 µs to publish bytes (measured). observation_to_cdr
# writes the bytes rclpy would write for observation_to_msg(obs) (XCDR1 little endian; padding
# zeroed); launch_scripts/test/test_conversions.py checks that rclpy reads them back as the observation.

class _Cdr:
    """A little-endian CDR payload written field by field, aligned as Fast CDR aligns."""
    __slots__ = ('buf',)

    def __init__(self, start=b'\x00\x01\x00\x00'):
        self.buf = bytearray(start)

    def put(self, fmt, align, *values):
        pad = -(len(self.buf) - 4) % align
        if pad:
            self.buf += bytes(pad)
        self.buf += struct.pack(fmt, *values)


# Everything up to the detections in one pack: the 4-byte encapsulation, header (frame "map"),
# step, robot_id, robot_type, 4 bytes of padding, position, velocity, area, the two windows and
# the detection count (the offsets _Cdr.put would compute: test_conversions checks them).
_OBS_HEAD = struct.Struct('<4siII4sIii4x6dii25d25dI')
_FRAME_CDR = FRAME.encode() + b'\x00'
assert len(_FRAME_CDR) == 4


def observation_to_cdr(obs, step_ns, done=None, rng_seed=None, run_steps=None):
    """The serialized Observation of obs (done, rng_seed, run_steps: instead of obs.done,
    obs.rng_seed, obs.run_steps; the world node gives each robot's seed and the run's length here,
    since World.observe knows no robot's seed)."""
    ns = int(obs.step) * int(step_ns)
    w = _Cdr(_OBS_HEAD.pack(b'\x00\x01\x00\x00', ns // 1_000_000_000, ns % 1_000_000_000, 4, _FRAME_CDR,
                            obs.step, obs.robot_id, obs.robot_type,
                            float(obs.x), float(obs.y), 0.0, float(obs.vx), float(obs.vy), 0.0,
                            obs.area_row, obs.area_col, *obs.window_credit, *obs.window_obstacle_share,
                            len(obs.detections)))
    for d in obs.detections:
        w.put('<B', 1, d.kind)
        w.put('<i', 4, d.id)
        w.put('<3d', 8, float(d.x), float(d.y), 0.0)
        w.put('<iI', 4, d.survivor_type, d.elimination_step)
    w.put('<?', 1, bool(obs.collided))
    n = len(obs.rescued_ids)
    w.put(f'<I{n}i', 4, n, *obs.rescued_ids)
    w.put('<I', 4, obs.inbox_count)
    n = len(obs.initial_map)
    w.put('<I', 4, n)
    if n:
        w.put(f'<{n}d', 8, *obs.initial_map)
    # `done` and rng_seed close the payload, as rclpy's publish puts them on the wire. (serialize_message
    # sizes an empty float64[] as if it had aligned to 8 first and returns that many spare bytes
    # more; a bag reader such as rosbags refuses a message with 4 spare bytes, so a bag would not read.)
    w.put('<?', 1, bool(obs.done if done is None else done))
    w.put('<Q', 8, int(obs.rng_seed if rng_seed is None else rng_seed))
    w.put('<I', 4, int(obs.run_steps if run_steps is None else run_steps))
    return bytes(w.buf)


# ---- RobotCommand from CDR bytes ---------------------------------------------------------------
# The world takes five commands a step; rclpy's deserialization costs it about a tenth of its time
# (py-spy). command_from_cdr reads the bytes with struct, and returns None for anything it does
# not recognise exactly (then the world deserializes with rclpy, as before).

class _CdrIn:
    __slots__ = ('data', 'o')

    def __init__(self, data):
        self.data, self.o = data, 4

    def get(self, st, align):
        o = self.o + (-(self.o - 4) % align)
        values = st.unpack_from(self.data, o)
        self.o = o + st.size
        return values

    def string(self):
        (n,) = self.get(_U32, 4)
        o = self.o
        raw = self.data[o:o + n]
        if n < 1 or len(raw) != n or raw[-1] != 0 or 0 in raw[:-1]:
            raise ValueError('not a plain CDR string')
        self.o = o + n
        return bytes(raw[:-1]).decode()


_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_CMD_IDS = struct.Struct('<Ii')
_VEC = struct.Struct('<3d')
_U8 = struct.Struct('<B')
_CMD_TARGET = struct.Struct('<iiI')
_CHOICE_AREA = struct.Struct('<ii')
_CHOICE_DIR = struct.Struct('<B?')
_CMD_REALS = struct.Struct('<4d')


def _after_header(data):
    """A reader of little-endian CDR bytes placed after their std_msgs/Header (stamp, frame id), or
    None when they are not such bytes; a frame id that is not a plain string raises ValueError."""
    if len(data) < 16 or data[0:2] != _CDR_LE:
        return None
    r = _CdrIn(data)
    r.get(_STAMP, 4)
    r.string()
    return r


def command_from_cdr(data):
    """(protocol Command, outbox_count, failure) of a serialized RobotCommand, as
    command_from_msg(deserialize_message(data)) and its fields give them, or None."""
    try:
        r = _after_header(data)
        if r is None:
            return None
        step, robot_id = r.get(_CMD_IDS, 4)
        vx, vy, _ = r.get(_VEC, 8)
        (behaviour,) = r.get(_U8, 1)
        target_row, target_col, n = r.get(_CMD_TARGET, 4)
        if n > len(data) // 10:
            return None
        choice = None
        for k in range(n):
            from_row, from_col = r.get(_CHOICE_AREA, 4)
            direction, positive = r.get(_CHOICE_DIR, 1)
            if k == 0:
                choice = protocol.AreaChoice(from_row=from_row, from_col=from_col, direction=direction,
                                             positive=positive)
        reward, total_reward, total_punishment, expertness = r.get(_CMD_REALS, 8)
        (outbox_count,) = r.get(_U32, 4)
        failure = r.string()
        if not r.o <= len(data) <= r.o + 3:
            return None
        return (protocol.Command(step=step, robot_id=robot_id, vx=vx, vy=vy, behaviour=behaviour,
                                 target_row=target_row, target_col=target_col, area_choice=choice, reward=reward,
                                 total_reward=total_reward, total_punishment=total_punishment,
                                 expertness=expertness), outbox_count, failure)
    except (struct.error, ValueError, TypeError):   # UnicodeDecodeError is a ValueError
        return None


# ---- Observation from CDR bytes, RobotCommand to CDR bytes (the robot's side) ------------------
# A robot takes one observation and publishes one command a step; rclpy's conversion of the
# observation into a Python message (its header, points, detections) and of the command back
# took about a sixth of a robot's main thread (py-spy, 5 robots). As on the world's side, these
# read and write the bytes with struct, and observation_from_cdr returns None for anything it does
# not recognise exactly (the robot then deserializes with rclpy, as before).

_OBS_IDS = struct.Struct('<Iii')
_OBS_MOTION = struct.Struct('<6dii25d25dI')
_I32 = struct.Struct('<i')
_DET_TAIL = struct.Struct('<iI')
_BOOL = struct.Struct('<?')
_U64 = struct.Struct('<Q')
_DETECTION_MIN = 36     # bytes of the smallest Detection after the first: kind, 3 pad, id, point, type, step


def observation_from_cdr(data):
    """The protocol Observation of a serialized caepso_msgs/Observation, as
    observation_from_msg(deserialize_message(data, Observation)) gives it, or None."""
    try:
        r = _after_header(data)
        if r is None:
            return None
        step, robot_id, robot_type = r.get(_OBS_IDS, 4)
        v = r.get(_OBS_MOTION, 8)
        n = v[-1]
        if n * _DETECTION_MIN > len(data):
            return None
        detections = []
        for _ in range(n):
            (kind,) = r.get(_U8, 1)
            (did,) = r.get(_I32, 4)
            x, y, _ = r.get(_VEC, 8)
            survivor_type, elimination_step = r.get(_DET_TAIL, 4)
            detections.append(protocol.Detection(kind=kind, id=did, x=x, y=y, survivor_type=survivor_type,
                                                 elimination_step=elimination_step))
        (collided,) = r.get(_BOOL, 1)
        (n,) = r.get(_U32, 4)
        if 4 * n > len(data):
            return None
        rescued = r.get(struct.Struct(f'<{n}i'), 4) if n else ()
        (inbox_count,) = r.get(_U32, 4)
        (n,) = r.get(_U32, 4)
        if 8 * n > len(data):
            return None
        initial_map = r.get(struct.Struct(f'<{n}d'), 8) if n else ()
        (done,) = r.get(_BOOL, 1)
        (rng_seed,) = r.get(_U64, 8)
        (run_steps,) = r.get(_U32, 4)
        # the payload ends here; serialize_message may leave up to 8 spare bytes (observation_to_cdr)
        if not r.o <= len(data) <= r.o + 8:
            return None
        return protocol.Observation(
            step=step, robot_id=robot_id, robot_type=robot_type, x=v[0], y=v[1], vx=v[3], vy=v[4],
            area_row=v[6], area_col=v[7], window_credit=v[8:33], window_obstacle_share=v[33:58],
            detections=tuple(detections), collided=collided, rescued_ids=rescued, inbox_count=inbox_count,
            initial_map=initial_map, done=done, rng_seed=rng_seed, run_steps=run_steps)
    except (struct.error, ValueError, TypeError):   # UnicodeDecodeError is a ValueError
        return None


def command_to_cdr(cmd, step_ns, outbox_count, failure=''):
    """The serialized RobotCommand of cmd: what serialize_message(command_to_msg(cmd, step_ns,
    outbox_count)) gives with its failure field set to failure, padding zeroed (rclpy leaves
    whatever was in its buffer there)."""
    ns = int(cmd.step) * int(step_ns)
    ac = cmd.area_choice
    w = _Cdr()
    w.put('<iII', 4, ns // 1_000_000_000, ns % 1_000_000_000, len(_FRAME_CDR))
    w.buf += _FRAME_CDR
    w.put('<Ii', 4, cmd.step, cmd.robot_id)
    w.put('<3d', 8, float(cmd.vx), float(cmd.vy), 0.0)
    w.put('<B', 1, cmd.behaviour)
    w.put('<iiI', 4, cmd.target_row, cmd.target_col, 0 if ac is None else 1)
    if ac is not None:
        w.put('<ii', 4, ac.from_row, ac.from_col)
        w.put('<B?', 1, ac.direction, bool(ac.positive))
    w.put('<4d', 8, float(cmd.reward), float(cmd.total_reward), float(cmd.total_punishment), float(cmd.expertness))
    text = failure.encode() + b'\x00'
    w.put('<II', 4, outbox_count, len(text))
    w.buf += text
    return bytes(w.buf)
