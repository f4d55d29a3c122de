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
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from rcl_interfaces.msg import ParameterDescriptor
from geometry_msgs.msg import Pose, PoseStamped
from nav_msgs.msg import OccupancyGrid, Path
from caepso_msgs import msg as m

from world_sim import conversions as conv
from world_sim import validation
from world_sim.params import declare_dataclass, read_dataclass
from world_sim.protocol import inbox_key
from world_sim.world_node import LATCHED_QOS, LOCKSTEP_QOS, PEER_QOS, STREAM_QOS

from .core.knowledge import KnowledgeError, load_knowledge
from .core.params import ControllerParams
from .core.registry import CONTROLLERS, make_controller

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
    'choice_ties_random': 'Area-choice ties left after the elimination time go to a random direction (else the lowest number) [C false].',
}


class RobotNode(Node):
    """One robot: observation in, command and peer messages out, in lockstep with the world."""

    def __init__(self):
        super().__init__('robot')
        # join and inbox timeouts run on the steady clock: before the world starts there is no /clock,
        # and a sim-time timer would never fire.
        self.wall = RosClock(clock_type=ClockType.STEADY_TIME)
        ro = dict(read_only=True)
        self.declare_parameter('robot_id', -1, ParameterDescriptor(
            description='Robot id, 0..swarm_size-1; must match the namespace /robot_<id>.', **ro))
        self.declare_parameter('controller', 'caepso', ParameterDescriptor(
            description='Controller: ' + ', '.join(CONTROLLERS) + '.', **ro))
        self.declare_parameter('robot_type', -1, ParameterDescriptor(
            description='Robot type it declares when joining (-1: the world assigns it).', **ro))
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
        for ok, name in ((self.inbox_timeout > 0, 'inbox_timeout'), (self.mask_period >= 1, 'mask_period'),
                         (self.state_period >= 1, 'state_period'),
                         (self.path_period >= 1, 'path_period'), (self.path_length >= 1, 'path_length'),
                         (gp('seed') >= 0, 'seed'), (gp('executor') in ('events', 'single'), 'executor')):
            if not ok:
                raise ValueError(f'invalid parameter {name}={gp(name)!r}')
        knowledge = None
        if gp('knowledge_file'):
            knowledge = load_knowledge(gp('knowledge_file'))  # KnowledgeError: one line with the path
        self.controller = make_controller(self.controller_name, self.robot_id, self.params, gp('seed'),
                                          knowledge=knowledge)
        self.step_ns = 100_000_000  # sim time per step; only used for stamps, the world owns /clock

        self.next_step = 0
        self.pending = None
        self.pending_since = None
        self.inbox = {}
        self.sent = self.received = self.rejected = 0
        self.finished = False
        self.joined = False
        self.path = []

        self.pub_join = self.create_publisher(m.Join, 'join', STREAM_QOS)
        self.pub_cmd = self.create_publisher(m.RobotCommand, 'command', LOCKSTEP_QOS)
        self.pub_out_k = self.create_publisher(m.KnowledgeShare, 'outbox/knowledge', PEER_QOS)
        self.pub_out_h = self.create_publisher(m.Help, 'outbox/help', PEER_QOS)
        self.pub_state = self.create_publisher(m.RobotState, 'state', STREAM_QOS)
        self.pub_mask = self.create_publisher(OccupancyGrid, 'mask', LATCHED_QOS)
        self.pub_path = self.create_publisher(Path, 'path', LATCHED_QOS)
        self.create_subscription(m.Observation, 'observation', self._on_observation, LOCKSTEP_QOS)
        self.create_subscription(m.KnowledgeShare, 'inbox/knowledge',
                                 lambda msg: self._on_inbox(msg, conv.knowledge_from_msg), PEER_QOS)
        self.create_subscription(m.Help, 'inbox/help', lambda msg: self._on_inbox(msg, conv.help_from_msg), PEER_QOS)
        self._join_msg = m.Join(robot_id=self.robot_id, controller=self.controller_name, robot_type=gp('robot_type'))
        self.create_timer(0.5, self._tick, clock=self.wall)
        self._tick()
        self.get_logger().info(f'robot {self.robot_id} ({self.controller_name}) joining'
                               + (f' with knowledge {gp("knowledge_file")}' if knowledge else ''))

    def _tick(self):
        if not self.joined:
            self.pub_join.publish(self._join_msg)
        if self.pending is not None and time.monotonic() - self.pending_since > self.inbox_timeout:
            got = len(self.inbox.get(self.pending.step, ()))
            self.get_logger().warning(f'step {self.pending.step}: {got} of {self.pending.inbox_count} '
                                      f'inbox messages after {self.inbox_timeout} s; deciding without the rest')
            self._decide()

    def _on_observation(self, msg):
        try:
            obs = conv.observation_from_msg(msg)
        except Exception as e:  # never die on a malformed message
            self.rejected += 1
            self.get_logger().warning(f'observation dropped: unreadable ({e})')
            return
        if obs.robot_id != self.robot_id:
            self.rejected += 1
            self.get_logger().warning(f'observation for robot {obs.robot_id} on robot {self.robot_id}\'s topic dropped')
            return
        if obs.done:
            self.finished = True
            return
        if obs.step < self.next_step and self.joined:
            return  # a replay of a step already answered (transient local)
        self.joined = True
        self.next_step = obs.step
        self.pending, self.pending_since = obs, time.monotonic()
        self._try_decide()

    def _on_inbox(self, msg, convert):
        try:
            message = convert(msg)
            why = validation.check_peer(message, self.params.swarm_size)
        except Exception as e:
            why = f'unreadable ({e})'
        if why:
            self.rejected += 1
            self.get_logger().warning(f'inbox message dropped: {why}', throttle_duration_sec=5.0)
            return
        if message.delivery_step < self.next_step:
            self.rejected += 1  # stale: a replay, or a delivery that arrived after its step
            return
        self.received += 1
        self.inbox.setdefault(message.delivery_step, []).append(message)
        self._try_decide()

    def _try_decide(self):
        if self.pending is not None and len(self.inbox.get(self.pending.step, ())) >= self.pending.inbox_count:
            self._decide()

    def _decide(self):
        obs, self.pending = self.pending, None
        inbox = sorted(self.inbox.pop(obs.step, ()), key=inbox_key)
        for stale in [s for s in self.inbox if s < obs.step]:
            del self.inbox[stale]
        cmd = self.controller.step(obs, inbox)
        for message in cmd.outbox:
            msg = conv.peer_to_msg(message, self.step_ns)
            (self.pub_out_k if isinstance(msg, m.KnowledgeShare) else self.pub_out_h).publish(msg)
        self.sent += len(cmd.outbox)
        self.pub_cmd.publish(conv.command_to_msg(cmd, self.step_ns, len(cmd.outbox)))
        self.next_step = obs.step + 1
        self._publish_watch(obs, cmd)

    # ---- what a person watches ---------------------------------------------------------------
    def _publish_watch(self, obs, cmd):
        """What a person watches: state, path and mask, each at its own period (off the hot path)."""
        stamp = conv.sim_time(obs.step, self.step_ns)
        if obs.step % self.state_period == 0:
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
            self.path.append(pose)
            del self.path[:-self.path_length]
            if len(self.path) % 10 == 0:
                path = Path(poses=list(self.path))
                path.header.stamp, path.header.frame_id = stamp, conv.FRAME
                self.pub_path.publish(path)
        if obs.step % self.mask_period == 0:
            mask = self.controller.mask()
            if mask is not None:
                self.pub_mask.publish(mask_to_grid(mask[0], self.params.area_size, stamp))


def mask_to_grid(values, area_size, stamp):
    """A mask as an OccupancyGrid in frame map: one cell per area, 0..100 = value / max value."""
    grid = OccupancyGrid()
    grid.header.stamp, grid.header.frame_id = stamp, conv.FRAME
    rows, cols = values.shape
    grid.info.resolution = float(area_size)
    grid.info.width, grid.info.height = cols, rows
    grid.info.origin.orientation.w = 1.0
    top = float(values.max())
    scaled = (values * (100.0 / top)).round().astype('int8') if top > 0 else values.astype('int8') * 0
    grid.data = scaled.ravel().tolist()
    return grid


def main(args=None):
    rclpy.init(args=args)
    try:
        node = RobotNode()
    except (ValueError, KnowledgeError) as e:  # bad parameter or knowledge file: one line, exit 2
        print(f'robot: {e}', file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)
    except Exception as e:
        print(f'robot: {type(e).__name__}: {e}', file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)
    executor = EventsExecutor() if node.get_parameter('executor').value == 'events' else SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not node.finished:
            executor.spin_once(timeout_sec=0.1)
        if node.finished:
            node.get_logger().info(f'run ended: robot {node.robot_id} exits')
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
