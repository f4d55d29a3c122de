"""The `robot` node: one robot of the swarm, in its own process, in namespace /robot_<id>.

Transport only, around the pure RobotSession (session.py), which owns the protocol's state and
decisions and the controller (caepso_ros.core): the node converts each observation and inbox
message, hands it to the session, and publishes the command and the outbox the session decided.
Every topic name is relative, so the namespace places the robot:
  subscribes  observation, inbox/knowledge, inbox/help
  publishes   join, command, outbox/knowledge, outbox/help, state, mask (nav_msgs/OccupancyGrid),
              path (nav_msgs/Path)

  ros2 run caepso_ros robot --ros-args -r __ns:=/robot_3 -p controller:=caepso \
      -p knowledge_file:=knowledge.yaml

One rule for the id (node_params.resolve_robot_id): the namespace /robot_3 alone makes robot 3,
`-p robot_id:=3` alone puts it in /robot_3, both must agree (else one line, exit 2).

A robot that ends (SIGINT, SIGTERM, the run's end) tells the world it leaves (Join.leaving): the
world loses it at once instead of waiting out its deadlines, and the same command started again
rejoins. A robot the world refuses (a second live robot with a taken id, another configuration)
reads why on /world/status, says it in one line and exits 2.
"""
import signal
import sys
import time
from collections import deque
from dataclasses import asdict

from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from nav_msgs.msg import OccupancyGrid, Path
from caepso_msgs import msg as caepso_msg

from caepso_common import conversions, joinkey
from caepso_common.entry import build_or_exit, init_or_exit
from caepso_common.latched import FreshLatched
from caepso_common.ros_params import declare_dataclass, read_dataclass, seal
from caepso_common.protocol import KnowledgeShare
from caepso_common.qos import JOIN_WRITER_QOS, LATCHED_QOS, LOCKSTEP_QOS, PEER_QOS, STREAM_QOS, peer_writer_qos
from caepso_common.spin import close, ignore_signals, spin_for, spin_until

from . import watch
from .knowledge_io import load_knowledge
from .core.params import ControllerParams
from .node_params import RobotNodeParams, resolve_robot_id
from .session import RobotSession

LEAVE_ACK_TIMEOUT = 1.0    # s a leaving robot waits for the world to have its leave message


class MovedTo(Exception):
    """The command line's robot id belongs in another namespace: the node is built again there."""

    def __init__(self, node, robot_id):
        super().__init__(f'robot {robot_id}')
        self.node, self.robot_id = node, robot_id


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
        seal(self)   # a typo'd parameter: one line, before the robot joins
        self.params = read_dataclass(self, ControllerParams, controller_names)
        self.config = read_dataclass(self, RobotNodeParams, node_names)
        if robot_id is None:
            rid, ns = resolve_robot_id(self.get_namespace(), self.config.robot_id)   # ValueError: one line
            if rid != self.config.robot_id or ns != self.get_namespace():
                raise MovedTo(self, rid)
        config = self.config.check_robot_id(self.params.swarm_size)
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

        self.pub_join = self.create_publisher(caepso_msg.Join, 'join', JOIN_WRITER_QOS)
        self.pub_command = self.create_publisher(caepso_msg.RobotCommand, 'command', LOCKSTEP_QOS)
        self.pub_knowledge = self.create_publisher(caepso_msg.KnowledgeShare, 'outbox/knowledge', peer_writer_qos())
        self.pub_help = self.create_publisher(caepso_msg.Help, 'outbox/help', peer_writer_qos())
        self.pub_state = self.create_publisher(caepso_msg.RobotState, 'state', STREAM_QOS)
        self.pub_mask = FreshLatched(self, OccupancyGrid, 'mask')   # never an old copy for a late subscriber
        self.pub_path = FreshLatched(self, Path, 'path')
        self.create_subscription(caepso_msg.Observation, 'observation', self._on_observation_raw, LOCKSTEP_QOS,
                                 raw=True)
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
        self.refused = None       # why the world refused this robot (it then exits 2)
        self._left = False        # it told the world it leaves (leave)
        self.create_subscription(caepso_msg.WorldStatus, '/world/status', self._on_status, LATCHED_QOS)
        self.create_timer(0.5, self._tick, clock=self.wall)
        self._tick()
        self.get_logger().info(f'robot {self.robot_id} ({self.controller_name}) joining'
                               + (f' with knowledge {config.knowledge_file}' if knowledge else ''))

    # ---- joining, leaving, silence, timeouts --------------------------------------------------
    def _on_status(self, msg):
        """The world's status: does it name this instance among the joins it refused?"""
        if self.refused is not None:
            return
        mine = self._join_msg.instance
        for line in msg.refused:
            instance, _, why = str(line).partition('\t')
            if instance == mine:
                self.refused = why or 'refused'
                self.get_logger().error(f'the world refused this robot: {self.refused}')
                return

    def leave(self):
        """Tell the world this instance leaves (it then loses it at once, and a restart rejoins),
        and give the message up to LEAVE_ACK_TIMEOUT to reach it."""
        msg = caepso_msg.Join(robot_id=self._join_msg.robot_id, controller=self._join_msg.controller,
                              robot_type=self._join_msg.robot_type, instance=self._join_msg.instance,
                              leaving=True)
        self._left = True       # the timer's joins stop: one after this would take it back
        self.pub_join.publish(msg)
        return self.pub_join

    def _tick(self):
        now = time.monotonic()
        due, silence = self.session.join_due(now)
        if silence is not None:
            self.get_logger().info(f'no observation for {silence:.1f} s (expecting step {self.session.next_step}): '
                                   f'waiting for the world, re-sending join')
        if due and not self._left:
            self.session.join_sent(self.pub_join.get_subscription_count() > 0)
            self.pub_join.publish(self._join_msg)
        overdue = self.session.overdue(now)
        if overdue is not None:
            step, got, announced = overdue
            self.get_logger().warning(f'step {step}: {got} of {announced} inbox messages after '
                                      f'{self.config.inbox_timeout} s; deciding without the rest')
            self._decide()

    # ---- observations and inbox ---------------------------------------------------------------
    def _on_observation_raw(self, data):
        """An observation read with struct (conversions.observation_from_cdr), or by rclpy when that
        does not recognise the bytes: the same observation either way, and an unreadable one is
        dropped."""
        try:
            obs = conversions.observation_from_cdr(data)
            if obs is None:
                obs = conversions.observation_from_msg(deserialize_message(data, caepso_msg.Observation))
            arrival = self.session.observe(obs, time.monotonic())
        except Exception as e:  # never die on a malformed message
            self.session.refuse_unreadable()
            self.get_logger().warning(f'observation dropped: unreadable ({type(e).__name__}: {e})',
                                      throttle_duration_sec=5.0)
            return
        if arrival.kind == 'invalid':
            self.get_logger().warning(f'observation dropped: {arrival.why}', throttle_duration_sec=5.0)
        elif arrival.kind == 'again':
            for publisher, answer in self._answer:
                publisher.publish(answer)
        elif arrival.kind in ('accepted', 'new_run'):
            if arrival.kind == 'new_run':
                self.get_logger().info(f'observation of step {obs.step} after {arrival.silence:.1f} s of silence '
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
        # the CDR bytes rclpy would serialize (conversions.command_to_cdr), as the world's observations
        answer.append((self.pub_command, conversions.command_to_cdr(command, self.step_ns, len(command.outbox),
                                                                    self.session.failure or '')))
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
            if self._path_added % 10 == 0:
                if self.pub_path.watched():
                    self.pub_path.publish(watch.path_msg(self.path, stamp))
                else:
                    self.pub_path.skipped()
        if step % config.mask_period == 0 and not self.pub_mask.watched():
            self.pub_mask.skipped()
        elif step % config.mask_period == 0:
            mask = self.session.controller.mask()
            if mask is not None:
                self.pub_mask.publish(conversions.area_grid(mask[0], self.params.area_size, stamp,
                                                            top=config.mask_scale or None))


def spin_robots(nodes, executor_kind='events'):
    """Spin robot nodes in one executor until every one got its done observation or was refused,
    or a signal (SIGINT, SIGTERM: handled here, so that the robots can still say they leave; a
    second signal leaves at once); each node then tells the world it leaves and says how it ended
    and what it dropped. Returns the process's exit status (exit_status)."""
    executor = EventsExecutor() if executor_kind == 'events' else SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    received = []

    def on_signal(signum, frame):
        received.append(signum)
        if len(received) > 1:
            raise KeyboardInterrupt

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    try:
        # a robot that stays up (missions by action) ends only by a signal or a refusal
        spin_until(executor, lambda: bool(received)
                   or all((node.session.finished and not node.config.stay_up) or node.refused is not None
                          for node in nodes))
    finally:
        # the launcher's SIGINT may come while the robot ends after its done observation
        ignore_signals()
        leaving = []
        for node in nodes:
            if node.refused is None:
                try:
                    leaving.append(node.leave())
                except Exception:   # noqa: BLE001 - the context may be gone: leave without a word
                    pass
        if leaving and len(received) < 2:
            try:
                spin_for(executor, 0.05)
                end = time.monotonic() + LEAVE_ACK_TIMEOUT
                for pub in leaving:
                    pub.wait_for_all_acked(Duration(seconds=max(0.0, end - time.monotonic())))
            except Exception:   # noqa: BLE001 - as above
                pass
        for node in nodes:
            session, log = node.session, node.get_logger()
            if node.refused is not None:
                continue          # its one line was logged when it read the refusal
            if session.finished:
                log.info(f'run ended: robot {node.robot_id} exits '
                         f'(the world ended the run at step {session.done_step})')
            else:
                log.warning(f'interrupted: robot {node.robot_id} told the world it leaves, and exits')
            log.info(session.stats_line())
            if session.failure:
                log.error(f'failed: {session.failure}')
        status = exit_status(nodes)
        close(executor, nodes, exit_status=status)
    return status


def exit_status(nodes):
    """The exit status of a process of robots: 2 when the world refused one (its one line is in the
    log), 1 when a controller failed (the run is failed: the world says so in its summary), else 0."""
    if any(node.refused is not None for node in nodes):
        return 2
    return 1 if any(node.session.failure for node in nodes) else 0


def build_robot():
    """The `robot` executable's node, by the one rule for its id: built again in /robot_<id> when
    the command line gives robot_id alone (or the namespace alone)."""
    try:
        return RobotNode()
    except MovedTo as moved:
        moved.node.destroy_node()
        return RobotNode(robot_id=moved.robot_id)


def main(args=None):
    """The `robot` executable: one robot node in its own process until the world ends the run."""
    # rclpy's own handler would shut the context down on SIGINT/SIGTERM before the robot could
    # say it leaves: spin_robots handles both
    init_or_exit('robot', args, signal_handler_options=SignalHandlerOptions.NO)
    node = build_or_exit('robot', build_robot)   # a bad parameter or knowledge file: one line, exit 2
    sys.exit(spin_robots([node], node.config.executor))


if __name__ == '__main__':
    main()
