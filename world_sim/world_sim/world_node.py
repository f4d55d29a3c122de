"""The `world` node: the world simulator's transport, one step at a time.

Parameters become a WorldConfig (the simulated world) and WorldNodeParams (how this node runs the
protocol); messages become protocol dataclasses; every decision is the pure run's
(core.world_run.WorldRun over core.swarm_step.SwarmStep) and its helpers' (joins, answers,
silent_robots). This node owns the clocks and the topics: it publishes a step's observations and
inbox deliveries, closes the step when it is ready or its deadline passed, and publishes what it did.

Topics (see the topic table of docs/INTERFACES.md): /clock, /world/description, /world/status, /world/events,
/robot_<i>/observation; the watch topics of watch_topics.WatchTopics; the radio's (radio_node). It
listens to /robot_<i>/join and /robot_<i>/command.
"""
import time
from dataclasses import replace

from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from caepso_msgs import msg as msgs

from caepso_common import conversions, joinkey
from caepso_common.ros_params import declare_dataclass, read_dataclass, seal
from caepso_common.qos import LATCHED_QOS, LOCKSTEP_QOS, PEER_QOS, STREAM_QOS

from .answers import Answers
from .core import capacity
from .core.config import WorldConfig
from .core.world_run import WorldRun
from .joins import Joins
from .mission_server import MissionServer
from .node_params import WorldNodeParams
from .process_liveness import ProcessLiveness
from .radio_node import RadioNode
from .recorder_wait import RecorderWait
from .silent_robots import SilentRobots
from .status_topic import StatusTopic
from .watch_topics import WatchTopics


class WorldNode(Node):
    """Steps the world in lockstep with the robots (or at a fixed rate in realtime mode)."""

    def __init__(self, **kwargs):
        super().__init__('world', **kwargs)
        # The protocol's timers run on the steady clock: /clock is what this node publishes, so with
        # use_sim_time they would wait for a step that waits for them.
        self.wall = RosClock(clock_type=ClockType.STEADY_TIME)
        self.config = read_dataclass(self, WorldConfig, declare_dataclass(self, WorldConfig))
        self.params = read_dataclass(self, WorldNodeParams, declare_dataclass(self, WorldNodeParams))
        seal(self)   # a typo'd parameter: one line, before anything is published
        # a swarm this machine cannot hold is refused in one line, not after minutes of set-up
        capacity.check(self.config.robots, 'world', who='invalid parameter robots')
        self.step_ns = self.params.step_ns
        self.on_finish = None         # called with the summary when a run ends (mission_server)
        self._realtime_timer = None
        self._pace_timer = None       # lockstep_rate > 0: closes a step answered early (see _maybe_advance)
        self._step_opened = 0.0
        robot_ids = range(self.config.robots)
        self.liveness = ProcessLiveness(self)
        self.recorder_wait = RecorderWait(self, self.params.recorder_node, robot_ids)
        self.pub_clock = self.create_publisher(Clock, '/clock', STREAM_QOS)
        self._clock_msg = Clock()
        self.pub_description = self.create_publisher(msgs.WorldDescription, '/world/description', LATCHED_QOS)
        self.status = StatusTopic(self.create_publisher(msgs.WorldStatus, '/world/status', LATCHED_QOS), self.step_ns)
        self.pub_events = self.create_publisher(msgs.WorldEvents, '/world/events', PEER_QOS)
        self.pub_obs, self.sub_cmd, self.sub_join = {}, {}, {}
        # what a robot joins for is the graph's configuration, whichever mission runs on it
        self.joins = Joins(self.params, joinkey.world_values(self.config), self.get_logger(), self.liveness,
                           self.recorder_wait, publish_status=self._publish_status, advance=self._maybe_advance,
                           writers=lambda i: self.sub_join[i].get_publisher_count(),
                           matched=lambda i: (self.pub_obs[i].get_subscription_count() > 0 and self.sub_cmd[i]
                                              .get_publisher_count() > 0 and self.radio_node.robot_matched(i)))
        for i in robot_ids:
            ns = f'/robot_{i}'
            self.pub_obs[i] = self.create_publisher(msgs.Observation, f'{ns}/observation', LOCKSTEP_QOS)
            self.sub_cmd[i] = self.create_subscription(
                msgs.RobotCommand, f'{ns}/command', lambda data, i=i: self.answers.on_command_raw(i, data),
                LOCKSTEP_QOS, raw=True)
            self.sub_join[i] = self.create_subscription(
                msgs.Join, f'{ns}/join', lambda msg, i=i: self.joins.on_join(i, msg), STREAM_QOS)
        self.answers = Answers(self.params, self.get_logger(), fail=self.fail, advance=self._maybe_advance)
        self.radio_node = RadioNode(self.config, self.step_ns, self.answers.on_outbox, **kwargs)
        self.watch = None
        self._new_run(self.config)
        self.create_timer(0.05, self._tick, clock=self.wall)
        self.missions = MissionServer(self, self.config, self.params) if self.params.missions == 'action' else None
        if self.missions is not None:
            self.run.idle()   # until the first goal
        self.get_logger().info(
            f'world ready: seed {self.config.seed}, {self.config.robots} robots, noise {self.config.noise}, '
            f'{self.params.mode}; waiting for robots to join')

    def _new_run(self, config):
        """Everything one run owns, from new (a WorldRun of config), handed to the helpers, and the
        world it describes published."""
        self.config = config
        self.run, self._step_deadline = WorldRun(config, self.params), None
        self.silent = SilentRobots(self.run.swarm, self.params, self.liveness, self.joins.instances,
                                   self.get_logger(), lambda i, data: self.pub_obs[i].publish(data))
        self.joins.set_run(self.run, self.silent)
        self.answers.set_run(self.run, self.silent)
        self.radio_node.run = self.run
        if self.watch is None:
            self.watch = WatchTopics(self, self.run.world, self.step_ns)
        else:
            self.watch.set_world(self.run.world)
        self.pub_description.publish(conversions.world_description_to_msg(self.run.world, config, self.step_ns))
        self.watch.publish_truth()
        self._publish_status(msgs.WorldStatus.WAITING)

    def new_run(self, config, output_dir):
        """Make the world ready to run config from step 0, output in output_dir (a mission of a world
        that stays up): a run from new, as a restarted world process would have it, joins and topics kept."""
        for timer in (self._realtime_timer, self._pace_timer):
            if timer is not None:
                self.destroy_timer(timer)
        self._realtime_timer = self._pace_timer = None
        self.params = replace(self.params, output_dir=output_dir)
        self._new_run(config)

    def _publish_status(self, state=None):
        """/world/status in state, by default the run's current one."""
        self.status.publish(state, self.run, self.joins, self.params.output_dir)

    def _tick(self):
        run = self.run
        if run.finished:
            return
        if not run.started:
            verdict = self.joins.before_start()
            if verdict == 'start':
                self._start()
            elif verdict == 'timeout':
                self._finish('join timeout')
            return
        if self.watch.stale:
            self.watch.publish_stale()
        if self.params.mode == 'realtime':
            self.silent.tick_realtime()   # who left is lost when the step closes (the realtime timer)
            return
        if self._step_deadline is None:
            return
        if self.silent.tick():
            self._maybe_advance()
        if not run.finished and time.monotonic() > self._step_deadline:
            run.late_now = run.swarm.missing()
            self.get_logger().warning(f'step {run.world.step}: robots {run.late_now} late, held still',
                                      throttle_duration_sec=1.0)
            self._advance()

    def _start(self):
        self.run.started, self.run.t_start = True, time.monotonic()
        self.status.restart_clock()
        self.get_logger().info(f'all {len(self.joins.joined)} robots joined: running')
        self._publish_status(msgs.WorldStatus.RUNNING)
        if self.params.mode == 'realtime':
            self._realtime_timer = self.create_timer(1.0 / self.params.realtime_rate, self._advance, clock=self.wall)
        elif self.params.lockstep_rate > 0:
            # ticks at 4 x the rate: a step answered early closes within a quarter step of its time.
            # A tick only looks; whether the time has come is _step_opened's. Closing on every tick
            # of a timer at the rate closed a step opened just before a tick at once, and a loaded
            # run could go at up to twice the rate (a clean clone's test of 3,000 steps at 200 a
            # second took 11 s in all, start-up included)
            self._pace_timer = self.create_timer(0.25 / self.params.lockstep_rate, self._close_if_due,
                                                 clock=self.wall)
        self._publish_step()

    # ---- stepping ----------------------------------------------------------------------------
    def _maybe_advance(self):
        run = self.run
        if self.params.mode != 'lockstep' or not run.running:
            return      # realtime steps on its timer; before step 0 there is no step to close
        if self._pace_timer is not None:
            self._close_if_due()    # paced (lockstep_rate): now if its time has come, else on a pace tick
        elif run.swarm.ready():
            self._close_ready()

    def _close_if_due(self):
        """Paced: close the step if it is ready and has lasted 1 / lockstep_rate."""
        run = self.run
        if (run.running and time.monotonic() - self._step_opened >= 1.0 / self.params.lockstep_rate
                and run.swarm.ready()):
            self._close_ready()

    def _close_ready(self):
        self.run.late_now = sorted(self.run.swarm.barrier.gone)
        self._advance()

    def _advance(self):
        """Close the step under way (the run decides), publish what it did, start the next."""
        run, world = self.run, self.run.world
        if run.finished:
            return
        result, lines = run.close()
        log = self.get_logger()
        for level, line in lines:
            # one call site per severity: rclpy's logger refuses a second severity from the same line
            if level == 'warning':
                log.warning(line)
            else:
                log.info(line)
        if result.lost or result.rejoined:
            self._publish_status(msgs.WorldStatus.RUNNING)   # robots_lost changed: say it now
        if result.events:
            self.pub_events.publish(conversions.events_to_msg(result.step, result.events, self.step_ns))
        if world.step % self.params.status_period == 0 or world.done:
            self.radio_node.publish_stats(world.step)
        if world.done:
            self._finish('done')
            return
        self._publish_step()

    def _publish_step(self):
        run, step = self.run, self.run.world.step
        if self.pub_clock.get_subscription_count():
            # volatile: a step nobody hears is lost to nobody (a robot with use_sim_time subscribes)
            self._clock_msg.clock = conversions.sim_time(step, self.step_ns)
            self.pub_clock.publish(self._clock_msg)
        self.watch.publish_step(step, self.params.publish_period)
        if step % self.params.status_period == 0:
            self._publish_status(msgs.WorldStatus.RUNNING)
        deliveries = run.swarm.deliveries()
        self.radio_node.publish_inboxes(deliveries)
        for i in run.swarm.active():
            self._publish_observation(i, len(deliveries.get(i, ())))
        self.silent.step_started()
        self._step_opened = time.monotonic()
        self._step_deadline = self._step_opened + run.step_timeout(self.params.lockstep_timeout)

    def _publish_observation(self, i, inbox_count, done=False):
        # the CDR bytes rclpy would serialize (conversions.observation_to_cdr): publishing a
        # message object costs its conversion and serialization, about 50 µs, on every step
        data = conversions.observation_to_cdr(self.run.swarm.observe(i, inbox_count), self.step_ns, done,
                                              self.run.robot_seeds[i], self.config.max_steps)
        self.silent.published(i, data)
        self.pub_obs[i].publish(data)

    # ---- the end -----------------------------------------------------------------------------
    def interrupt(self):
        """End the run under way as interrupted (a signal, a cancelled mission), its output written."""
        if not self.run.finished:
            self.run.interrupted = True
            self._finish('interrupted')

    def fail(self, why):
        """End the run as failed (ended 'failed', `failure` in the summary): no result from it."""
        if not self.run.finished:
            self.run.failure = why
            self.get_logger().error(f'run failed at step {self.run.world.step}: {why}')
            self._finish('failed')

    def _finish(self, why):
        run = self.run
        run.finished, run.ended = True, why
        # the output first: a second signal during the publications below must not lose it
        summary = self.write_output(why)
        for i in run.world.robot_ids:
            self._publish_observation(i, 0, done=True)
        self.watch.publish_all()
        self._publish_status(msgs.WorldStatus.FINISHED)
        self.get_logger().info(
            f'run finished ({why}) at step {run.world.step}: rescued {summary["rescued"]}/'
            f'{summary["survivors"]}, eliminated {summary["eliminated"]}, {run.wall():.1f} s')
        if self.on_finish is not None:
            self.on_finish(summary)

    def write_output(self, why='interrupted'):
        """Write the run's files (summary.json last) however it ended; why is the summary's `ended`."""
        return self.run.write_output(self.params.output_dir, why, self.joins.joined, self.silent.reasks)
