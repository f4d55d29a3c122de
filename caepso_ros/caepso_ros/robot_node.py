"""The `robot` node: one robot of the swarm, in its own process, in namespace /robot_<id>.

Transport only, around the pure RobotSession (session.py), which owns the protocol's state and
decisions and the controller (caepso_ros.core): the node converts each observation and inbox
message, hands it to the session, and publishes the command and the outbox the session decided.
Every topic name is relative, so the namespace places the robot:
  subscribes  observation, inbox/knowledge, inbox/help
  publishes   join, command, outbox/knowledge, outbox/help, state, mask (nav_msgs/OccupancyGrid),
              path (nav_msgs/Path)

  ros2 run caepso_ros robot --ros-args -r __ns:=/robot_3 -p robot_id:=3 -p controller:=caepso \
      -p knowledge_file:=knowledge.yaml
"""
import sys
import time
from collections import deque
from dataclasses import asdict

from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from nav_msgs.msg import OccupancyGrid, Path
from caepso_msgs import msg as caepso_msg

from caepso_common import conversions, joinkey
from caepso_common.entry import build_or_exit, init_or_exit
from caepso_common.ros_params import declare_dataclass, read_dataclass
from caepso_common.protocol import KnowledgeShare
from caepso_common.qos import LATCHED_QOS, LOCKSTEP_QOS, PEER_QOS, STREAM_QOS, peer_writer_qos
from caepso_common.spin import close, ignore_signals, spin_until

from . import watch
from .core.knowledge import load_knowledge
from .core.params import ControllerParams
from .node_params import RobotNodeParams
from .session import RobotSession


class RobotNode(Node):
    """One robot: observation in, command and peer messages out, in lockstep with the world.

    RobotNode() is the `robot` executable's node: its id comes from the robot_id parameter and its
    namespace from the command line (-r __ns:=/robot_<id>). RobotNode(robot_id=3) puts the node in
    /robot_3 with robot_id 3 whatever the command line says, so that one process can host several
    robots (caepso_ros.multi_robot_node); parameter_overrides and context go to rclpy's Node.

    Faults (docs/OPERATIONS.md "Faults and scale"), all decided by self.session: a robot that hears no new
    observation for rejoin_after seconds re-sends its join every 0.5 s; an observation of step 0
    after such a silence is a new run of a restarted world (controller rebuilt); a done observation
    ends the node (exit 0, "run ended"); inbox messages are validated and rate-limited, exactly the
    inbox_count announced are used, and everything dropped is counted in self.session.dropped.
    """

    def __init__(self, robot_id=None, namespace=None, parameter_overrides=None, **kwargs):
        overrides = list(parameter_overrides or [])
        if robot_id is not None:
            overrides = [o for o in overrides if o.name != 'robot_id'] + [Parameter('robot_id', value=int(robot_id))]
            if namespace is None:
                namespace = f'/robot_{int(robot_id)}'
        if namespace is not None:
            kwargs['namespace'] = namespace
        super().__init__('robot', parameter_overrides=overrides, **kwargs)
        # join and inbox timeouts run on the steady clock: before the world starts there is no /clock,
        # and a sim-time timer would never fire.
        self.wall = RosClock(clock_type=ClockType.STEADY_TIME)
        node_names = declare_dataclass(self, RobotNodeParams)
        controller_names = declare_dataclass(self, ControllerParams)
        self.params = read_dataclass(self, ControllerParams, controller_names)
        self.config = read_dataclass(self, RobotNodeParams, node_names).check_robot_id(self.params.swarm_size)
        config = self.config
        self.robot_id, self.controller_name = config.robot_id, config.controller
        # KnowledgeError: one line with the path
        knowledge = load_knowledge(config.knowledge_file) if config.knowledge_file else None
        self.step_ns = config.step_ns
        self.session = RobotSession(self.robot_id, self.controller_name, self.params, knowledge,
                                    inbox_limit=config.inbox_limit, inbox_buffer=config.inbox_buffer,
                                    rejoin_after=config.rejoin_after, inbox_timeout=config.inbox_timeout,
                                    now=time.monotonic())
        self._answer = []       # [(publisher, message)] of the last decision: sent again if asked
        self.path = deque(maxlen=config.path_length)
        self._path_added = 0        # poses added this run (the path is published every 10)

        self.pub_join = self.create_publisher(caepso_msg.Join, 'join', STREAM_QOS)
        self.pub_command = self.create_publisher(caepso_msg.RobotCommand, 'command', LOCKSTEP_QOS)
        self.pub_knowledge = self.create_publisher(caepso_msg.KnowledgeShare, 'outbox/knowledge', peer_writer_qos())
        self.pub_help = self.create_publisher(caepso_msg.Help, 'outbox/help', peer_writer_qos())
        self.pub_state = self.create_publisher(caepso_msg.RobotState, 'state', STREAM_QOS)
        self.pub_mask = self.create_publisher(OccupancyGrid, 'mask', LATCHED_QOS)
        self.pub_path = self.create_publisher(Path, 'path', LATCHED_QOS)
        self.create_subscription(caepso_msg.Observation, 'observation', self._on_observation, LOCKSTEP_QOS)
        self.create_subscription(caepso_msg.KnowledgeShare, 'inbox/knowledge', self._on_knowledge_raw, PEER_QOS,
                                 raw=True)
        self.create_subscription(caepso_msg.Help, 'inbox/help',
                                 lambda msg: self._on_inbox(msg, conversions.help_from_msg), PEER_QOS)
        # the join says what determines this robot's decisions, so that the world can refuse a robot
        # of another map, swarm, parameters or knowledge, and which node it is (a second robot with
        # a live robot's id is refused). No seed: the world hands each robot its own (SPEC 2.6)
        parameters = joinkey.robot_parameters(self.controller_name, asdict(self.params))
        self._join_msg = caepso_msg.Join(
            robot_id=self.robot_id, controller=self.controller_name, robot_type=config.robot_type,
            instance=joinkey.new_instance(), parameters=parameters,
            config_key=joinkey.config_key(parameters, joinkey.file_sha256(config.knowledge_file)))
        self.create_timer(0.5, self._tick, clock=self.wall)
        self._tick()
        self.get_logger().info(f'robot {self.robot_id} ({self.controller_name}) joining'
                               + (f' with knowledge {config.knowledge_file}' if knowledge else ''))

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
                                      f'{self.config.inbox_timeout} s; deciding without the rest')
            self._decide()

    # ---- observations and inbox ---------------------------------------------------------------
    def _on_observation(self, msg):
        try:
            arrival = self.session.observe(conversions.observation_from_msg(msg), time.monotonic())
        except Exception as e:  # never die on a malformed message
            self.session.refuse_unreadable()
            self.get_logger().warning(f'observation dropped: unreadable ({e})', throttle_duration_sec=5.0)
            return
        if arrival.kind == 'invalid':
            self.get_logger().warning(f'observation dropped: {arrival.why}', throttle_duration_sec=5.0)
        elif arrival.kind == 'again':
            for publisher, answer in self._answer:
                publisher.publish(answer)
        elif arrival.kind in ('accepted', 'new_run'):
            if arrival.kind == 'new_run':
                self.get_logger().info(f'observation of step {msg.step} after {arrival.silence:.1f} s of silence '
                                       f'(expected step {arrival.expected}): a new run; controller rebuilt')
                self.path.clear()
                self._path_added = 0
            if self.session.ready():
                self._decide()

    def _on_inbox(self, msg, convert):
        try:
            message = convert(msg)
            refused = self.session.take_inbox(message)
        except Exception as e:  # never die on a malformed message
            self.session.refuse_unreadable()
            self.get_logger().warning(f'inbox message dropped: unreadable ({e})', throttle_duration_sec=5.0)
            return
        if refused is None:
            if self.session.ready():
                self._decide()
        elif refused[0] == 'invalid':
            self.get_logger().warning(f'inbox message dropped: {refused[1]}', throttle_duration_sec=5.0)
        elif refused[0] != 'stale':
            self.get_logger().warning(f'inbox message from {message.sender_id} for step {message.delivery_step} '
                                      f'dropped: {refused[0]}', throttle_duration_sec=5.0)

    def _on_knowledge_raw(self, data):
        """A share read with numpy (conversions.knowledge_from_cdr), or by rclpy when that does not
        recognise the bytes: the same message either way, and an unreadable one is dropped."""
        message = conversions.knowledge_from_cdr(data)
        if message is not None:
            self._on_inbox(message, lambda already_converted: already_converted)
            return
        try:
            msg = deserialize_message(data, caepso_msg.KnowledgeShare)
        except Exception as e:  # never die on a malformed message
            self.session.refuse_unreadable()
            self.get_logger().warning(f'inbox message dropped: unreadable ({type(e).__name__})',
                                      throttle_duration_sec=5.0)
            return
        self._on_inbox(msg, conversions.knowledge_from_msg)

    # ---- deciding -----------------------------------------------------------------------------
    def _decide(self):
        decision = self.session.decide()
        if decision.failure:
            self.get_logger().error(f'{decision.failure}; the run is failed')
        command = decision.command
        answer = []
        for message in command.outbox:
            # a share as its CDR bytes (conversions.knowledge_to_cdr: no Python message per cell)
            if isinstance(message, KnowledgeShare):
                answer.append((self.pub_knowledge, conversions.knowledge_to_cdr(message, self.step_ns)))
            else:
                answer.append((self.pub_help, conversions.help_to_msg(message, self.step_ns)))
        command_msg = conversions.command_to_msg(command, self.step_ns, len(command.outbox))
        command_msg.failure = self.session.failure or ''
        answer.append((self.pub_command, command_msg))
        for publisher, msg in answer:
            publisher.publish(msg)
        self._answer = answer    # sent again if the world asks again for this step
        self._publish_watch(decision.obs, command)

    def _publish_watch(self, obs, command):
        """What a person watches: state, path and mask, each at its own period (off the hot path),
        and each built only when someone subscribes: a path of 2,000 poses costs 24 ms to publish,
        which slowed a 20,000-step mission down by a third towards its end (bench/bench_ros.py's
        segment rates). The path keeps its poses either way, so a subscriber that comes later
        gets the whole of it at the next publication."""
        config, step = self.config, obs.step
        stamp = conversions.sim_time(step, self.step_ns)
        if step % config.state_period == 0 and self.pub_state.get_subscription_count():
            self.pub_state.publish(watch.state_msg(self.session, command, step, stamp))
        if step % config.path_period == 0:
            self.path.append(watch.pose_msg(obs.x, obs.y, stamp))   # a deque of path_length: the oldest goes
            self._path_added += 1
            if self._path_added % 10 == 0 and self.pub_path.get_subscription_count():
                self.pub_path.publish(watch.path_msg(self.path, stamp))
        if step % config.mask_period == 0 and self.pub_mask.get_subscription_count():
            mask = self.session.controller.mask()
            if mask is not None:
                self.pub_mask.publish(conversions.area_grid(mask[0], self.params.area_size, stamp,
                                                            top=config.mask_scale or None))


def spin_robots(nodes, executor_kind='events'):
    """Spin robot nodes in one executor until every one got its done observation, or a signal;
    each node then says how it ended and what it dropped."""
    executor = EventsExecutor() if executor_kind == 'events' else SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    try:
        # a robot that stays up (missions by action) ends only by a signal
        spin_until(executor, lambda: all(node.session.finished and not node.config.stay_up for node in nodes))
    finally:
        # the launcher's SIGINT may come while the robot ends after its done observation
        ignore_signals()
        for node in nodes:
            session, name = node.session, f'[robot {node.robot_id}]'
            if session.finished:
                print(f'{name} run ended: robot {node.robot_id} exits '
                      f'(the world ended the run at step {session.done_step})', flush=True)
            else:
                print(f'{name} interrupted: robot {node.robot_id} exits', flush=True)
            print(f'{name} {session.stats_line()}', flush=True)
            if session.failure:
                print(f'{name} failed: {session.failure}', flush=True)
        close(executor, nodes)


def main(args=None):
    """The `robot` executable: one robot node in its own process until the world ends the run."""
    init_or_exit('robot', args)
    node = build_or_exit('robot', RobotNode)   # a bad parameter or knowledge file: one line, exit 2
    spin_robots([node], node.config.executor)
    if node.session.failure:
        sys.exit(1)   # its controller failed: the run is failed (the world says so in its summary)


if __name__ == '__main__':
    main()
