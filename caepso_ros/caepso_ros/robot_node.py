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
from caepso_common import joinkey
from caepso_common.entry import build_or_exit, init_or_exit
from caepso_common.params import declare_dataclass, read_dataclass
from caepso_common.protocol import KnowledgeShare
from caepso_common.qos import LATCHED_QOS, LOCKSTEP_QOS, PEER_QOS, STREAM_QOS, peer_writer_qos

from .core.knowledge import load_knowledge
from .core.params import ControllerParams
from .core.registry import CONTROLLERS
from .session import DROP_REASONS, RobotSession  # noqa: F401 - DROP_REASONS: the node's counters' names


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
    counted in self.session.dropped and logged when the node ends. The protocol's state and
    decisions are the pure RobotSession's (session.py); this node converts, publishes and logs.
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
        self._names = declare_dataclass(self, ControllerParams)
        gp = lambda n: self.get_parameter(n).value  # noqa: E731

        self.params = read_dataclass(self, ControllerParams, self._names)
        self.robot_id = gp('robot_id')
        self.controller_name = gp('controller')
        if not 0 <= self.robot_id < self.params.swarm_size:
            raise ValueError(f'invalid parameter robot_id={self.robot_id}: must be in 0..{self.params.swarm_size - 1}')
        if self.controller_name not in CONTROLLERS:
            raise ValueError(f'invalid parameter controller={self.controller_name!r}: '
                             f'must be one of {", ".join(CONTROLLERS)}')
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
        self.seed = gp('seed')
        self.step_ns = int(round(step_duration * 1e9))  # for stamps only: the world owns /clock
        # the protocol's state and decisions (session.py); the node converts, publishes and logs
        self.session = RobotSession(self.robot_id, self.controller_name, self.params, self.seed, knowledge,
                                    inbox_limit=self.inbox_limit, inbox_buffer=self.inbox_buffer,
                                    rejoin_after=self.rejoin_after, inbox_timeout=self.inbox_timeout,
                                    now=time.monotonic())
        self._answer = []       # [(publisher, message)] of the last decision: sent again if asked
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
        self.create_timer(0.5, self._tick, clock=self.wall)
        self._tick()
        self.get_logger().info(f'robot {self.robot_id} ({self.controller_name}) joining'
                               + (f' with knowledge {gp("knowledge_file")}' if knowledge else ''))

    # ---- what ends the node (spin_robots) ------------------------------------------------------
    @property
    def finished(self):
        """The world ended the run (a done observation came): spin_robots then stops this node."""
        return self.session.finished

    @property
    def failure(self):
        """Why this robot's controller failed (the run is then failed), else None: exit status 1."""
        return self.session.failure

    @property
    def done_step(self):
        """The step at which the world ended the run, for the node's last line."""
        return self.session.done_step

    def stats_line(self):
        """What the robot did and dropped, printed when the node ends."""
        return self.session.stats_line()

    # ---- joining, silence, timeouts -----------------------------------------------------------
    def _tick(self):
        now = time.monotonic()
        due, silence = self.session.join_due(now)
        if silence is not None:
            self.get_logger().info(f'no observation for {silence:.1f} s (expecting step {self.session.next_step}): '
                                   f'waiting for the world, re-sending join')
        if due:
            self.session.join_sent(self.pub_join.get_subscription_count() > 0)
            self.pub_join.publish(self._join_msg)
        overdue = self.session.overdue(now)
        if overdue is not None:
            step, got, announced = overdue
            self.get_logger().warning(f'step {step}: {got} of {announced} inbox messages after '
                                      f'{self.inbox_timeout} s; deciding without the rest')
            self._decide()

    # ---- observations and inbox ---------------------------------------------------------------
    def _on_observation(self, msg):
        try:
            arrival = self.session.observe(conv.observation_from_msg(msg), time.monotonic())
        except Exception as e:  # never die on a malformed message
            self.session.refuse_unreadable()
            self.get_logger().warning(f'observation dropped: unreadable ({e})', throttle_duration_sec=5.0)
            return
        if arrival.kind == 'invalid':
            self.get_logger().warning(f'observation dropped: {arrival.why}', throttle_duration_sec=5.0)
        elif arrival.kind == 'again':
            for pub, answer in self._answer:
                pub.publish(answer)
        elif arrival.kind in ('accepted', 'new_run'):
            if arrival.kind == 'new_run':
                self.get_logger().info(
                    f'observation of step 0 after {arrival.silence:.1f} s of silence '
                    f'(expected step {arrival.expected}): '
                    f'a new run; controller rebuilt')
                self.path.clear()
                self._path_added = 0
            self._try_decide()

    def _on_inbox(self, msg, convert):
        try:
            message = convert(msg)
            refused = self.session.take_inbox(message)
        except Exception as e:  # never die on a malformed message
            self.session.refuse_unreadable()
            self.get_logger().warning(f'inbox message dropped: unreadable ({e})', throttle_duration_sec=5.0)
            return
        if refused is None:
            self._try_decide()
        elif refused[0] == 'invalid':
            self.get_logger().warning(f'inbox message dropped: {refused[1]}', throttle_duration_sec=5.0)
        elif refused[0] != 'stale':
            self.get_logger().warning(f'inbox message from {message.sender_id} for step {message.delivery_step} '
                                      f'dropped: {refused[0]}', throttle_duration_sec=5.0)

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
            self.session.refuse_unreadable()
            self.get_logger().warning(f'inbox message dropped: unreadable ({type(e).__name__})',
                                      throttle_duration_sec=5.0)
            return
        self._on_inbox(msg, conv.knowledge_from_msg)

    # ---- deciding -----------------------------------------------------------------------------
    def _try_decide(self):
        if self.session.ready():
            self._decide()

    def _decide(self):
        decision = self.session.decide()
        if decision.failure:
            self.get_logger().error(f'{decision.failure}; the run is failed')
        cmd = decision.command
        answer = []
        for message in cmd.outbox:
            # a share as its CDR bytes (conversions.knowledge_to_cdr: no Python message per cell)
            if isinstance(message, KnowledgeShare):
                answer.append((self.pub_out_k, conv.knowledge_to_cdr(message, self.step_ns)))
            else:
                answer.append((self.pub_out_h, conv.help_to_msg(message, self.step_ns)))
        cmd_msg = conv.command_to_msg(cmd, self.step_ns, len(cmd.outbox))
        cmd_msg.failure = self.session.failure or ''
        answer.append((self.pub_cmd, cmd_msg))
        for pub, msg in answer:
            pub.publish(msg)
        self._answer = answer    # sent again if the world asks again for this step
        self._publish_watch(decision.obs, cmd)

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
                              total_punishment=float(cmd.total_punishment), sent=self.session.sent,
                              received=self.session.received,
                              rejected=self.session.rejected + self.session.controller.rejected)
            mask = self.session.controller.mask()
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
            mask = self.session.controller.mask()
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
    """The `robot` executable: one robot node in its own process until the world ends the run."""
    init_or_exit('robot', args)
    node = build_or_exit('robot', RobotNode)   # a bad parameter or knowledge file: one line, exit 2
    spin_robots([node], node.get_parameter('executor').value)
    if node.failure:
        sys.exit(1)   # its controller failed: the run is failed (the world says so in its summary)


if __name__ == '__main__':
    main()
