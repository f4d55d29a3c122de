"""The `robot` node: one robot of the swarm, in its own process, in namespace /robot_<id>.

Thin glue around a pure controller (caepso_ros.core): it joins the world, turns each observation
and the inbox messages announced for that step into one controller.step() call, and publishes the
command and the outbox. Every topic name is relative, so the namespace places the robot:
  subscribes  observation, inbox/knowledge, inbox/help
  publishes   join, command, outbox/knowledge, outbox/help, state, mask (nav_msgs/OccupancyGrid),
              path (nav_msgs/Path)

  ros2 run caepso_ros robot --ros-args -r __ns:=/robot_3 -p robot_id:=3 -p controller:=caepso \
      -p knowledge_file:=knowledge.yaml
"""
import math
import signal
import sys
import time
from array import array
from collections import deque
from dataclasses import asdict

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rcl_interfaces.msg import ParameterDescriptor
from geometry_msgs.msg import Pose, PoseStamped
from nav_msgs.msg import OccupancyGrid, Path
from caepso_msgs import msg as m

from caepso_common import conversions as conv
from caepso_common import joinkey, validation
from caepso_common.entry import build_or_exit, init_or_exit
from caepso_common.params import declare_dataclass, read_dataclass
from caepso_common.protocol import Command, KnowledgeShare, inbox_key
from caepso_common.qos import LATCHED_QOS, LOCKSTEP_QOS, PEER_QOS, STREAM_QOS, peer_writer_qos

from .core.knowledge import load_knowledge
from .core.params import ControllerParams
from .core.registry import CONTROLLERS, make_controller

# why an inbox message or observation was refused or not used (RobotNode.dropped)
DROP_REASONS = ('invalid', 'stale', 'replay', 'duplicate', 'flood', 'excess', 'error')

ROBOT_PARAM_DOC = {
    'size': 'Map side in px; must equal the world\'s.',
    'area_size': 'Area side in px; must equal the world\'s.',
    'vmax': 'Speed limit, px/step [C 1].',
    'max_steps': 'Steps of a run (Eq. 2 maxiter) [P 20000].',
    'detection_radius': 'Detection radius, px [P 5].',
    'swarm_size': 'Robots in the swarm (ids 0..swarm_size-1): linear strips, id checks.',
    'w1': 'Eq. 2 initial inertia weight [P 0.2].', 'w2': 'Eq. 2 final inertia weight [P 1.0].',
    'c1': 'Cognitive acceleration coefficient [P 0.5].', 'c2': 'Social acceleration coefficient [P 2.5].',
    'reward_rescue': 'Reward per survivor rescued [C 10].',
    'reward_positive': 'Reward per step inside a positive-credit area [C 1].',
    'punish_idle': 'Punishment per step once idle for t_idle steps [C 1].',
    'punish_collision': 'Punishment per collision [C 5].',
    't_idle': 'Steps without finding a survivor before the idle punishment [C 100].',
    't_suspend': 'Steps without finding a survivor before a suspend relocation [C 100].',
    'boundary_margin': 'Distance to the border (px) that triggers the boundary condition [C 10].',
    'boundary_steps': 'Steps a boundary relocation keeps its heading [C 25].',
    'boundary_angle_deg': 'Max angle (deg) between the relocation heading and the centre [C 45].',
    'observe_fraction': 'Share of an area\'s free pixels seen to count it observed [C 0.95].',
    't_leave': 'Steps of exploitation between leave-force cuts [C 100].',
    'leave_cut': 'Leave-force cut of an area\'s mask value [P 0.10].',
    'beta': 'Weight of past knowledge in the direction score [C 1].',
    'share_period': 'Steps between knowledge broadcasts [C 10].',
    'help_max_hops': 'A help request is forwarded while hops < this [C 3].',
    'help_resend': 'Steps between re-sends of an unanswered help request [C 50].',
    'random_heading_period': 'Random baseline: steps between new headings [C 50].',
    'lane_spacing': 'Linear baseline: px between sweep lanes [C 10].',
    'use_knowledge': 'CAEPSO uses the past knowledge file when one is given.',
    'punish_suspend': 'One-off punishment of a suspend relocation [C 1].',
    'suspend_per_area': 'Suspend counter counts only steps exploiting the current area (else: since the last find) [C false].',
    'boundary_free_only': 'Boundary condition only for free-heading motion, not for exploiting or travelling [C true].',
    'coverage_radius': 'Pixels within this radius (px) of the robot count as seen [C 4.25].',
    'suspend_on_observation': 'CAEPSO: an area fully mapped counts as progress for the suspend factor [C true].',
    'help_deadline': 'A help request expires this many steps after it is made [C 1000].',
    'obstacle_clearance': 'A move passing closer than this (px) to an obstacle is blocked; the world\'s value [C 0.5].',
    'stagnation_speed': 'An Eq. 6 velocity below this (px/step) is a stall [C 0.001].',
    'tie_tolerance': 'Credits closer than this are ties [C 1e-9].',
    'leave_force': 'Ablation switch: CAEPSO leave force on (SPEC 4.3 d).',
    'speculation': 'Ablation switch: CAEPSO speculation on (SPEC 4.3 c).',
    'help_enabled': 'Ablation switch: the robot makes help requests (SPEC 4.2 e).',
    'choice_ties_random': 'Area-choice ties left after the known elimination time go to a random direction (else the lowest number) [C false].',
    'random_initial_velocity': 'Basic PSO starts with V(0) ~ U(-vmax, vmax) per axis (false: V(0) = 0, which never moves) [C true].',
    'suspend_relocation_random': 'A suspend relocation takes a uniformly random heading (false: towards the middle, as the boundary condition) [C false].',
    'help_ack_on_evidence': 'Acknowledge help unless rescuing a detected survivor or unable to reach the target by the deadline (false: unless exploiting) [C true].',
}


class RobotNode(Node):
    """One robot: observation in, command and peer messages out, in lockstep with the world.

    RobotNode() is the `robot` executable's node: its id comes from the robot_id parameter and its
    namespace from the command line (-r __ns:=/robot_<id>). RobotNode(robot_id=3) puts the node in
    /robot_3 with robot_id 3 whatever the command line says, so that one process can host several
    robots (caepso_ros.multi_robot_node); parameter_overrides and context go to rclpy's Node.

    Faults (README "Faults and scale"): a robot that hears no new observation for rejoin_after
    seconds re-sends its join every 0.5 s (the world rejoins a lost robot at its next step); an
    observation of step 0 after such a silence, when a later step was expected, is a new run of a restarted
    world, for which the controller is rebuilt; a done observation ends the node (exit 0, "run
    ended"). Inbox messages are validated and rate-limited (inbox_limit, inbox_buffer), and the
    robot uses exactly the inbox_count messages its observation announced; everything dropped is
    counted in self.dropped and logged when the node ends.
    """

    def __init__(self, robot_id=None, namespace=None, parameter_overrides=None, **kwargs):
        overrides = list(parameter_overrides or [])
        if robot_id is not None:
            from rclpy.parameter import Parameter
            overrides = [p for p in overrides if p.name != 'robot_id'] + [Parameter('robot_id', value=int(robot_id))]
            if namespace is None:
                namespace = f'/robot_{int(robot_id)}'
        if namespace is not None:
            kwargs['namespace'] = namespace
        super().__init__('robot', parameter_overrides=overrides, **kwargs)
        # join and inbox timeouts run on the steady clock: before the world starts there is no /clock,
        # and a sim-time timer would never fire.
        self.wall = RosClock(clock_type=ClockType.STEADY_TIME)
        ro = dict(read_only=True)
        self.declare_parameter('robot_id', -1, ParameterDescriptor(
            description='Robot id, 0..swarm_size-1; must match the namespace /robot_<id>.', **ro))
        self.declare_parameter('controller', 'caepso', ParameterDescriptor(
            description='Controller: ' + ', '.join(CONTROLLERS) + '.', **ro))
        self.declare_parameter('robot_type', -1, ParameterDescriptor(
            description='Robot type it declares when joining: -1 takes the type the world gives it '
                        '(its scenario or robot_types); another value must be that type, or the world '
                        'refuses the join.', **ro))
        self.declare_parameter('knowledge_file', '', ParameterDescriptor(
            description='Past-knowledge YAML of an AEPSO training phase (CAEPSO); "" for none.', **ro))
        self.declare_parameter('seed', 0, ParameterDescriptor(
            description='Run seed (the world\'s); the controller draws from (seed, robot id).', **ro))
        self.declare_parameter('inbox_timeout', 5.0, ParameterDescriptor(
            description='Seconds to wait for announced inbox messages before deciding without them.', **ro))
        self.declare_parameter('mask_period', 50, ParameterDescriptor(
            description='Steps between mask (OccupancyGrid) publications (>= 1).', **ro))
        self.declare_parameter('state_period', 10, ParameterDescriptor(
            description='Steps between state messages (>= 1).', **ro))
        self.declare_parameter('path_period', 10, ParameterDescriptor(
            description='Steps between poses added to the path; it is published every 10 additions.', **ro))
        self.declare_parameter('path_length', 2000, ParameterDescriptor(
            description='Poses kept in the published path (>= 1).', **ro))
        self.declare_parameter('executor', 'events', ParameterDescriptor(
            description='Executor: events (fast) or single.', **ro))
        self.declare_parameter('rejoin_after', 2.0, ParameterDescriptor(
            description='Seconds without a new observation after which the robot re-sends its join '
                        '(the world rejoins it, or a restarted world starts a new run with it) (> 0).', **ro))
        self.declare_parameter('inbox_limit', 16, ParameterDescriptor(
            description='Inbox messages kept per sender and delivery step; more are dropped and counted '
                        '(an honest sender sends at most 2 a step) (>= 1).', **ro))
        self.declare_parameter('inbox_buffer', 4096, ParameterDescriptor(
            description='Inbox messages held for steps not yet decided, all senders; more are dropped '
                        'and counted (>= 1).', **ro))
        self.declare_parameter('step_duration', 0.1, ParameterDescriptor(
            description='Sim seconds per step, the world\'s step_duration: stamps of what the robot '
                        'publishes (> 0).', **ro))
        self.declare_parameter('mask_scale', 0.0, ParameterDescriptor(
            description='Mask value shown as 100 on the mask grid: 0 = the current maximum; > 0 a fixed '
                        'scale (values above it are shown as 100).', **ro))
        self._names = declare_dataclass(self, ControllerParams, ROBOT_PARAM_DOC)
        gp = lambda n: self.get_parameter(n).value  # noqa: E731

        self.params = read_dataclass(self, ControllerParams, self._names)
        self.robot_id = gp('robot_id')
        self.controller_name = gp('controller')
        if not 0 <= self.robot_id < self.params.swarm_size:
            raise ValueError(f'invalid parameter robot_id={self.robot_id}: must be in 0..{self.params.swarm_size - 1}')
        if self.controller_name not in CONTROLLERS:
            raise ValueError(f'invalid parameter controller={self.controller_name!r}: must be one of {", ".join(CONTROLLERS)}')
        self.inbox_timeout = float(gp('inbox_timeout'))
        self.mask_period = int(gp('mask_period'))
        self.path_period = int(gp('path_period'))
        self.state_period = int(gp('state_period'))
        self.path_length = int(gp('path_length'))
        self.rejoin_after = float(gp('rejoin_after'))
        self.inbox_limit = int(gp('inbox_limit'))
        self.inbox_buffer = int(gp('inbox_buffer'))
        self.mask_scale = float(gp('mask_scale'))
        step_duration = float(gp('step_duration'))
        for ok, name in ((self.inbox_timeout > 0, 'inbox_timeout'), (self.mask_period >= 1, 'mask_period'),
                         (math.isfinite(self.rejoin_after) and self.rejoin_after > 0, 'rejoin_after'),
                         (self.inbox_limit >= 1, 'inbox_limit'), (self.inbox_buffer >= 1, 'inbox_buffer'),
                         (math.isfinite(self.mask_scale) and self.mask_scale >= 0, 'mask_scale'),
                         (math.isfinite(step_duration) and step_duration > 0, 'step_duration'),
                         (self.state_period >= 1, 'state_period'),
                         (self.path_period >= 1, 'path_period'), (self.path_length >= 1, 'path_length'),
                         (gp('seed') >= 0, 'seed'), (gp('executor') in ('events', 'single'), 'executor')):
            if not ok:
                raise ValueError(f'invalid parameter {name}={gp(name)!r}')
        knowledge = None
        if gp('knowledge_file'):
            knowledge = load_knowledge(gp('knowledge_file'))  # KnowledgeError: one line with the path
        self.knowledge = knowledge
        self.seed = gp('seed')
        self.controller = make_controller(self.controller_name, self.robot_id, self.params, self.seed,
                                          knowledge=knowledge)
        self.step_ns = int(round(step_duration * 1e9))  # for stamps only: the world owns /clock

        self.next_step = 0
        self.pending = None
        self.pending_since = None
        self.buffer = InboxBuffer(self.inbox_limit, self.inbox_buffer)
        self.sent = self.received = 0
        self.done_step = None
        # every message refused or not used, by reason (logged when the node ends); `rejected`
        # (sent on /robot_<i>/state) is their sum
        self.dropped = dict.fromkeys(DROP_REASONS, 0)
        self.runs = 1
        self.decided = 0
        self._answer = None     # (step, [(publisher, message)]) of the last decision
        self.resent = 0         # answers sent again because the world asked again
        self.finished = False
        self.joined = False
        self._last_obs = time.monotonic()   # last new observation (or start): silence measure
        self._waiting_logged = False
        self.path = deque(maxlen=self.path_length)
        self._path_added = 0        # poses added this run (the path is published every 10)

        self.pub_join = self.create_publisher(m.Join, 'join', STREAM_QOS)
        self.pub_cmd = self.create_publisher(m.RobotCommand, 'command', LOCKSTEP_QOS)
        self.pub_out_k = self.create_publisher(m.KnowledgeShare, 'outbox/knowledge', peer_writer_qos())
        self.pub_out_h = self.create_publisher(m.Help, 'outbox/help', peer_writer_qos())
        self.pub_state = self.create_publisher(m.RobotState, 'state', STREAM_QOS)
        self.pub_mask = self.create_publisher(OccupancyGrid, 'mask', LATCHED_QOS)
        self.pub_path = self.create_publisher(Path, 'path', LATCHED_QOS)
        self.create_subscription(m.Observation, 'observation', self._on_observation, LOCKSTEP_QOS)
        self.create_subscription(m.KnowledgeShare, 'inbox/knowledge', self._on_knowledge_raw, PEER_QOS, raw=True)
        self.create_subscription(m.Help, 'inbox/help', lambda msg: self._on_inbox(msg, conv.help_from_msg), PEER_QOS)
        # the join says what determines this robot's decisions, so that the world can refuse a robot
        # of another map, seed, swarm, parameters or knowledge, and which node it is (a second robot
        # with a live robot's id is refused and fails the run)
        parameters = joinkey.robot_parameters(self.seed, self.controller_name, asdict(self.params))
        self._join_msg = m.Join(robot_id=self.robot_id, controller=self.controller_name, robot_type=gp('robot_type'),
                                instance=joinkey.new_instance(), parameters=parameters,
                                config_key=joinkey.config_key(parameters, joinkey.file_sha256(gp('knowledge_file'))))
        self.failure = None          # why the controller failed (the run is then failed), else None
        self._t_created = time.monotonic()
        self._joins_matched = 0      # joins sent while the join topic had a reader
        self.create_timer(0.5, self._tick, clock=self.wall)
        self._tick()
        self.get_logger().info(f'robot {self.robot_id} ({self.controller_name}) joining'
                               + (f' with knowledge {gp("knowledge_file")}' if knowledge else ''))

    # ---- joining, silence, new runs -----------------------------------------------------------
    @property
    def rejected(self):
        """Messages refused or not used (replays of answered steps are normal and not counted)."""
        return sum(n for k, n in self.dropped.items() if k != 'replay')

    def _drop(self, reason, n=1):
        self.dropped[reason] += n

    def _tick(self):
        silent = time.monotonic() - self._last_obs
        went_silent = self.joined and self.pending is None and silent >= self.rejoin_after
        # and until a few joins went out matched (and 3 s at least): a join sent before discovery
        # matched it is lost, and a robot that gets the (transient local) observation at once
        # would never be heard joining (the world could not see a second robot with a live id)
        if (not self.joined or went_silent
                or time.monotonic() - self._t_created < 3.0 or self._joins_matched < 4):
            # before the first observation; or the world went silent: it lost this robot (and
            # rejoins it at its next step on this join), or it is gone (a restarted world with the
            # same parameters starts a new run with this robot). Only the silence is logged: the
            # first seconds' joins of a running robot are not news (they logged "no observation
            # for 0.0 s" every tick)
            if went_silent and not self._waiting_logged:
                self._waiting_logged = True
                self.get_logger().info(f'no observation for {silent:.1f} s (expecting step {self.next_step}): '
                                       f'waiting for the world, re-sending join')
            self._joins_matched += self.pub_join.get_subscription_count() > 0
            self.pub_join.publish(self._join_msg)
        if self.pending is not None and time.monotonic() - self.pending_since > self.inbox_timeout:
            got = self.buffer.count(self.pending.step)
            self.get_logger().warning(f'step {self.pending.step}: {got} of {self.pending.inbox_count} '
                                      f'inbox messages after {self.inbox_timeout} s; deciding without the rest')
            self._decide()

    def _new_run(self, obs, silent):
        """A restarted world: an observation of step 0 after a silence, when a later step was expected."""
        self.get_logger().info(
            f'observation of step {obs.step} after {silent:.1f} s of silence (expected step {self.next_step}): '
            f'a new run; controller rebuilt')
        self.controller = make_controller(self.controller_name, self.robot_id, self.params, self.seed,
                                          knowledge=self.knowledge)
        self._drop('stale', self.buffer.clear())
        self.path.clear()
        self._path_added = 0
        self.runs += 1
        self.next_step = 0
        self._answer = None

    def _on_observation(self, msg):
        try:
            obs = conv.observation_from_msg(msg)
            why = check_observation(obs, self.robot_id, self.params.size, self.params.grid, self.params.max_steps)
        except Exception as e:  # never die on a malformed message
            why = f'unreadable ({e})'
        if why:
            self._drop('invalid')
            self.get_logger().warning(f'observation dropped: {why}', throttle_duration_sec=5.0)
            return
        if obs.done:
            self.finished = True
            self.done_step = obs.step
            return
        now = time.monotonic()
        if self.joined and self.pending is not None and obs.step == self.pending.step:
            self._last_obs = now      # asked again while deciding: the same observation
            self._drop('replay')
            return
        if (self.joined and self.pending is None and self._answer is not None
                and obs.step == self._answer[0] == self.next_step - 1):
            # the world asks again for the step just answered (its copy of the answer was lost,
            # e.g. pushed out of its reader by a flood): the same answer again, never a new decision
            self._last_obs = now
            self._drop('replay')
            self.resent += 1
            for pub, msg in self._answer[1]:
                pub.publish(msg)
            return
        if self.joined and obs.step < self.next_step:
            silent = now - self._last_obs
            # a restarted world starts again at step 0; any other lower step is a replay of a step
            # already answered (transient local, or a slow world re-sending it), however long the
            # silence before it: treating that as a new run would reset the controller mid-run
            if self.pending is not None or silent < self.rejoin_after or obs.step != 0:
                self._drop('replay')
                return
            self._new_run(obs, silent)
        self.joined = True
        self._last_obs = now
        self._waiting_logged = False
        self.next_step = obs.step
        self.pending, self.pending_since = obs, now
        self._drop('stale', self.buffer.purge_before(obs.step))
        self._try_decide()

    def _on_inbox(self, msg, convert):
        try:
            message = convert(msg)
            why = validation.check_peer(message, self.params.swarm_size, self.params.size, self.params.grid)
            if why is None and message.sender_id == self.robot_id:
                why = f'claims to come from robot {self.robot_id} itself'
        except Exception as e:
            why = f'unreadable ({e})'
        if why:
            self._drop('invalid')
            self.get_logger().warning(f'inbox message dropped: {why}', throttle_duration_sec=5.0)
            return
        if message.delivery_step < self.next_step:
            self._drop('stale')  # a replay, or a delivery that arrived after its step
            return
        evicted = self.buffer.evicted
        why = self.buffer.add(message)
        if self.buffer.evicted != evicted:
            self._drop('flood', self.buffer.evicted - evicted)   # pushed out by a nearer step's
        if why:
            self._drop(why)
            self.get_logger().warning(f'inbox message from {message.sender_id} for step {message.delivery_step} '
                                      f'dropped: {why}', throttle_duration_sec=5.0)
            return
        self.received += 1
        self._try_decide()

    def _on_knowledge_raw(self, data):
        """A share read with numpy (conversions.knowledge_from_cdr), or by rclpy when that does not
        recognise the bytes: the same message either way, and an unreadable one is dropped."""
        message = conv.knowledge_from_cdr(data)
        if message is not None:
            self._on_inbox(message, _as_is)
            return
        try:
            msg = deserialize_message(data, m.KnowledgeShare)
        except Exception as e:  # never die on a malformed message
            self._drop('invalid')
            self.get_logger().warning(f'inbox message dropped: unreadable ({type(e).__name__})',
                                      throttle_duration_sec=5.0)
            return
        self._on_inbox(msg, conv.knowledge_from_msg)

    def _try_decide(self):
        if self.pending is not None and self.buffer.count(self.pending.step) >= self.pending.inbox_count:
            self._decide()

    def _decide(self):
        obs, self.pending = self.pending, None
        inbox, extra = self.buffer.take(obs.step, obs.inbox_count)
        self._drop('excess', extra)
        self._drop('stale', self.buffer.purge_before(obs.step))
        inbox.sort(key=inbox_key)
        try:
            cmd = self.controller.step(obs, inbox) if self.failure is None else None
        except Exception as e:
            # a bug in the controller, or an input the checks let through: the node stays up and
            # holds still, but the run is failed, never a result: the command says so and the world
            # ends the run (ended=failed); this process then exits with status 1
            self._drop('error')
            text = ' '.join(str(e).split())[:200]
            self.failure = f'robot {self.robot_id} at step {obs.step}: controller failed ({type(e).__name__}: {text})'
            self.get_logger().error(f'{self.failure}; the run is failed')
            cmd = None
        if cmd is None:
            cmd = Command(step=obs.step, robot_id=self.robot_id, vx=0.0, vy=0.0)
        answer = []
        for message in cmd.outbox:
            # a share as its CDR bytes (conversions.knowledge_to_cdr: no Python message per cell)
            if isinstance(message, KnowledgeShare):
                answer.append((self.pub_out_k, conv.knowledge_to_cdr(message, self.step_ns)))
            else:
                answer.append((self.pub_out_h, conv.help_to_msg(message, self.step_ns)))
        self.sent += len(cmd.outbox)
        cmd_msg = conv.command_to_msg(cmd, self.step_ns, len(cmd.outbox))
        cmd_msg.failure = self.failure or ''
        answer.append((self.pub_cmd, cmd_msg))
        for pub, msg in answer:
            pub.publish(msg)
        self._answer = (obs.step, answer)    # sent again if the world asks again for this step
        self.next_step = obs.step + 1
        self.decided += 1
        self._publish_watch(obs, cmd)

    def stats_line(self):
        dropped = ', '.join(f'{k} {n}' for k, n in self.dropped.items() if n) or 'none'
        return (f'robot {self.robot_id}: {self.decided} steps decided in {self.runs} run(s), sent {self.sent}, '
                f'received {self.received}, ' + (f'answers sent again {self.resent}, ' if self.resent else '')
                + f'dropped: {dropped}')

    # ---- what a person watches ---------------------------------------------------------------
    def _publish_watch(self, obs, cmd):
        """What a person watches: state, path and mask, each at its own period (off the hot path),
        and each built only when someone subscribes: a path of 2,000 poses costs 24 ms to publish,
        which slowed a 20,000-step mission down by a third towards its end (bench/bench_ros.py's
        segment rates). The path keeps its poses either way, so a subscriber that comes later
        gets the whole of it at the next publication."""
        stamp = conv.sim_time(obs.step, self.step_ns)
        if obs.step % self.state_period == 0 and self.pub_state.get_subscription_count():
            st = m.RobotState(step=obs.step, robot_id=self.robot_id, controller=self.controller_name,
                              behaviour=cmd.behaviour, target_row=cmd.target_row, target_col=cmd.target_col,
                              expertness=float(cmd.expertness), total_reward=float(cmd.total_reward),
                              total_punishment=float(cmd.total_punishment), sent=self.sent,
                              received=self.received, rejected=self.rejected + self.controller.rejected)
            mask = self.controller.mask()
            if mask is not None:
                st.observed_cells = int(((mask[1] == 1) | (mask[1] == 3)).sum())
            st.header.stamp, st.header.frame_id = stamp, conv.FRAME
            self.pub_state.publish(st)
        if obs.step % self.path_period == 0:
            pose = PoseStamped()
            pose.header.stamp, pose.header.frame_id = stamp, conv.FRAME
            pose.pose = Pose()
            pose.pose.position.x, pose.pose.position.y = obs.x, obs.y
            pose.pose.orientation.w = 1.0
            self.path.append(pose)      # a deque of path_length: the oldest pose goes
            self._path_added += 1
            if self._path_added % 10 == 0 and self.pub_path.get_subscription_count():
                path = Path(poses=list(self.path))
                path.header.stamp, path.header.frame_id = stamp, conv.FRAME
                self.pub_path.publish(path)
        if obs.step % self.mask_period == 0 and self.pub_mask.get_subscription_count():
            mask = self.controller.mask()
            if mask is not None:
                self.pub_mask.publish(mask_to_grid(mask[0], self.params.area_size, stamp, top=self.mask_scale or None))


def _as_is(message):
    return message


def mask_to_grid(values, area_size, stamp, top=None):
    """A mask as an OccupancyGrid in frame map: one cell per area, 0..100 = value / top, where top
    is the mask's current maximum unless given (robot parameter mask_scale); values above a given
    top are shown as 100."""
    grid = OccupancyGrid()
    grid.header.stamp, grid.header.frame_id = stamp, conv.FRAME
    rows, cols = values.shape
    grid.info.resolution = float(area_size)
    grid.info.width, grid.info.height = cols, rows
    grid.info.origin.orientation.w = 1.0
    top = float(values.max()) if top is None else float(top)
    if top > 0:
        scaled = np.minimum((values * (100.0 / top)).round(), 100.0).astype('int8')
    else:
        scaled = values.astype('int8') * 0
    grid.data = array('b', scaled.ravel().tobytes())   # int8[]: taken as it is, not value by value
    return grid


def check_observation(obs, robot_id, size, grid, max_steps=None):
    """None if an observation for robot_id is one the world could have sent, else a one-line reason.

    Only what would make a controller misbehave or fail: the world is trusted for the rest (see
    docs/SECURITY.md)."""
    if obs.robot_id != robot_id:
        return f'for robot {obs.robot_id} on robot {robot_id}\'s topic'
    if obs.done:
        return None
    if max_steps is not None and obs.step >= max_steps:
        return f'step {obs.step} beyond the run\'s steps 0..{max_steps - 1}'
    if not all(math.isfinite(v) for v in (obs.x, obs.y, obs.vx, obs.vy)):
        return 'non-finite position or velocity'
    if not (0.0 <= obs.x <= size and 0.0 <= obs.y <= size):
        return f'position ({obs.x}, {obs.y}) outside the map'
    if not (0 <= obs.area_row < grid and 0 <= obs.area_col < grid):
        return f'area ({obs.area_row}, {obs.area_col}) outside the grid'
    if obs.robot_type < 0:
        return f'robot type {obs.robot_type}'
    if not all(math.isfinite(v) for v in obs.window_credit + obs.window_obstacle_share):
        return 'non-finite window value'
    for d in obs.detections:
        if d.kind not in (0, 1) or d.id < 0 or not (math.isfinite(d.x) and math.isfinite(d.y)):
            return f'bad detection (kind {d.kind}, id {d.id}, at {d.x}, {d.y})'
        if not (0.0 <= d.x <= size and 0.0 <= d.y <= size):
            return f'detection at ({d.x}, {d.y}) outside the map'
    if obs.initial_map:
        if len(obs.initial_map) != grid * grid:
            return f'initial map of {len(obs.initial_map)} values, not {grid * grid}'
        if not all(math.isfinite(v) and v >= 0.0 for v in obs.initial_map):
            return 'initial map value non-finite or negative'
    if len(obs.rescued_ids) > 10_000:
        return f'{len(obs.rescued_ids)} rescued ids'
    return None


class InboxBuffer:
    """Inbox messages by delivery step, in arrival order, until the robot decides that step.

    Bounded whatever peers send: at most per_sender messages per (delivery step, sender) and total
    messages in all; a message with the inbox key (step, kind, sender, seq) of one already held
    for its delivery step is a duplicate. add() returns None, or the reason it refused. When the
    buffer is full, a message for a nearer step than the farthest one held takes the place of a
    message of that farthest step (counted in `evicted`): junk announced for far-future steps can
    never keep out the messages of the step under way (honest traffic never fills the buffer).
    """

    def __init__(self, per_sender, total):
        self.per_sender, self.total = per_sender, total
        self.steps = {}      # delivery step -> [messages]
        self._keys = {}      # delivery step -> {inbox key}
        self._senders = {}   # delivery step -> {sender id: count}
        self.size = 0
        self.evicted = 0     # messages pushed out by nearer ones (all time)

    def add(self, message):
        d = message.delivery_step
        key = inbox_key(message)
        keys = self._keys.get(d)
        if keys is not None and key in keys:
            return 'duplicate'
        senders = self._senders.get(d)
        if senders is not None and senders.get(message.sender_id, 0) >= self.per_sender:
            return 'flood'
        if self.size >= self.total:
            far = max(self.steps)
            if d >= far:
                return 'flood'
            old = self.steps[far].pop()
            self._keys[far].discard(inbox_key(old))
            self._senders[far][old.sender_id] -= 1
            self.size -= 1
            if not self.steps[far]:
                self._pop(far)
            self.evicted += 1
            keys, senders = self._keys.get(d), self._senders.get(d)
        if keys is None:
            self.steps[d], keys, senders = [], set(), {}
            self._keys[d], self._senders[d] = keys, senders
        self.steps[d].append(message)
        keys.add(key)
        senders[message.sender_id] = senders.get(message.sender_id, 0) + 1
        self.size += 1
        return None

    def count(self, step):
        return len(self.steps.get(step, ()))

    def _pop(self, step):
        self._keys.pop(step, None)
        self._senders.pop(step, None)
        msgs = self.steps.pop(step, [])
        self.size -= len(msgs)
        return msgs

    def take(self, step, n):
        """The first n messages that arrived for step, and how many more were held (dropped)."""
        msgs = self._pop(step)
        return msgs[:n], max(0, len(msgs) - n)

    def purge_before(self, step):
        """Drop everything held for steps before `step`; returns how many messages."""
        old = [d for d in self.steps if d < step]
        return sum(len(self._pop(d)) for d in old)

    def clear(self):
        return sum(len(self._pop(d)) for d in list(self.steps))


def spin_robots(nodes, executor_kind='events'):
    """Spin robot nodes in one executor until every one got its done observation, or a signal.

    spin_once in a loop, not spin(): EventsExecutor.spin() does not return on SIGINT/SIGTERM,
    while rclpy's signal handler makes spin_once raise (ROS2_JAZZY_ON_PIP.md). Each node says how
    it ended and what it dropped."""
    executor = EventsExecutor() if executor_kind == 'events' else SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    try:
        while rclpy.ok() and not all(n.finished for n in nodes):
            try:
                executor.spin_once(timeout_sec=0.1)
            except RuntimeError:
                # a signal can shut the context down while the EventsExecutor is inside a callback
                # of rclpy's C++ layer, which then raises a bare RuntimeError: that is the shutdown,
                # which may complete a moment after the error (rclpy shuts down from its signal
                # handler's thread): give it that moment before taking the error for a real one
                end = time.monotonic() + 1.0
                while rclpy.ok() and time.monotonic() < end:
                    time.sleep(0.01)
                if rclpy.ok():
                    raise
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # the launcher's SIGINT may come while the robot ends after its done observation: the
        # teardown must not be cut short by it (a traceback); a hung teardown still gets SIGKILL
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        for node in nodes:
            if node.finished:
                print(f'[robot {node.robot_id}] run ended: robot {node.robot_id} exits '
                      f'(the world ended the run at step {node.done_step})', flush=True)
            else:
                print(f'[robot {node.robot_id}] interrupted: robot {node.robot_id} exits', flush=True)
            print(f'[robot {node.robot_id}] {node.stats_line()}', flush=True)
            if node.failure:
                print(f'[robot {node.robot_id}] failed: {node.failure}', flush=True)
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def main(args=None):
    init_or_exit('robot', args)
    node = build_or_exit('robot', RobotNode)   # a bad parameter or knowledge file: one line, exit 2
    spin_robots([node], node.get_parameter('executor').value)
    if node.failure:
        sys.exit(1)   # its controller failed: the run is failed (the world says so in its summary)


if __name__ == '__main__':
    main()
