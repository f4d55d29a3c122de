"""The `world` node: the world simulator's transport, one step at a time.

Parameters become a WorldConfig (the simulated world) and WorldNodeParams (how this node runs the
protocol); messages become protocol dataclasses; every decision is the pure swarm step's
(swarm_step.SwarmStep: barrier, late/lost/rejoin, realtime mode, routing, applying, recording) and
the join rules' (admission). This node owns the clocks and the topics: it publishes a step's
observations and inbox deliveries, feeds the answers DDS brings to the swarm step, closes the step
when it is ready or its deadline passed, and asks a silent robot again.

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

from caepso_common import conversions, joinkey, rng
from caepso_common.ros_params import declare_dataclass, read_dataclass
from caepso_common.qos import LATCHED_QOS, LOCKSTEP_QOS, PEER_QOS, STREAM_QOS

from . import capacity
from .admission import join_refusal
from .command_reader import checked_command, read_command_bytes
from .config import WorldConfig
from .log_limit import warn_limited
from .mission_server import MissionServer
from .node_params import WorldNodeParams
from .process_liveness import ProcessLiveness
from .radio import Radio
from .radio_node import RadioNode
from .recorder_wait import RecorderWait
from .silent_robots import SilentRobots
from .status_topic import StatusTopic
from .swarm_step import SwarmStep
from .watch_topics import WatchTopics
from .world import World

# s the world waits for the first step of a robot that just joined again, whatever lockstep_timeout
# is: a restarted robot process sends its join at once, while its readers are still being matched
# (the world's view of its endpoints can be the dead process's, not yet expired), so its first
# answer may take longer than a step's deadline (CI saw that one step late with a 0.5 s timeout)
REJOIN_GRACE = 5.0


class WorldNode(Node):
    """Steps the world in lockstep with the robots (or at a fixed rate in realtime mode)."""

    def __init__(self, **kwargs):
        super().__init__('world', **kwargs)
        # The protocol's timers run on the steady clock: /clock is what this node publishes, so with
        # use_sim_time they would wait for a step that waits for them.
        self.wall = RosClock(clock_type=ClockType.STEADY_TIME)
        world_names = declare_dataclass(self, WorldConfig)
        self.config = read_dataclass(self, WorldConfig, world_names)
        self.params = read_dataclass(self, WorldNodeParams, declare_dataclass(self, WorldNodeParams))
        # a swarm this machine cannot hold is refused in one line, not after minutes of set-up
        capacity.check(self.config.robots, 'world', who='invalid parameter robots')
        self.step_ns = self.params.step_ns
        # what a robot joins for is the graph's configuration, whichever mission runs on it
        self._world_values = joinkey.world_values(self.config)
        self.joined = {}              # robot id -> the controller it joined with
        self.instances = {}           # robot id -> the instance (Join.instance) it runs with
        self.on_finish = None         # called with the summary when a run ends (mission_server)
        self._realtime_timer = None
        self._new_run_state()
        self.liveness = ProcessLiveness(self)
        self.recorder_wait = RecorderWait(self, self.params.recorder_node, self.world.robot_ids)

        self.pub_clock = self.create_publisher(Clock, '/clock', STREAM_QOS)
        self._clock_msg = Clock()
        self.pub_description = self.create_publisher(msgs.WorldDescription, '/world/description', LATCHED_QOS)
        self.status = StatusTopic(self)
        self.pub_events = self.create_publisher(msgs.WorldEvents, '/world/events', PEER_QOS)
        self.watch = WatchTopics(self, self.world, self.step_ns)
        self.pub_obs, self.sub_cmd, self.sub_join = {}, {}, {}
        for i in self.world.robot_ids:
            ns = f'/robot_{i}'
            self.pub_obs[i] = self.create_publisher(msgs.Observation, f'{ns}/observation', LOCKSTEP_QOS)
            self.sub_cmd[i] = self.create_subscription(
                msgs.RobotCommand, f'{ns}/command', lambda data, i=i: self._on_command_raw(i, data),
                LOCKSTEP_QOS, raw=True)
            self.sub_join[i] = self.create_subscription(
                msgs.Join, f'{ns}/join', lambda msg, i=i: self._on_join(i, msg), STREAM_QOS)
        self.radio_node = RadioNode(self, **kwargs)

        self.pub_description.publish(conversions.world_description_to_msg(self.world, self.config, self.step_ns))
        self.watch.publish_truth()
        self.status.publish(msgs.WorldStatus.WAITING)
        self.create_timer(0.05, self._tick, clock=self.wall)
        self.base_output_dir = self.params.output_dir   # missions write in folders under it
        self.missions = None
        if self.params.missions == 'action':
            self.missions = MissionServer(self, self.config)
            self.idle()   # until the first goal
        self.get_logger().info(
            f'world ready: seed {self.config.seed}, {self.config.robots} robots, noise {self.config.noise}, '
            f'{self.params.mode}; waiting for robots to join')

    def _new_run_state(self):
        """Everything one run owns, from new: the world of self.config, its radio and swarm step,
        the end flags and counters, the step's clocks."""
        self.world = World(self.config)
        # each robot's own seed, handed in its observations: the run seed, from which the world's
        # survivors can be rebuilt, never leaves the world (SPEC 2.6)
        self.robot_seeds = {i: rng.robot_seed(self.config.seed, i) for i in self.world.robot_ids}
        self.radio = Radio(self.config)
        self.swarm = SwarmStep(self.world, self.radio, self.params.lost_after, self.params.mode)
        self.recorder = self.swarm.recorder
        self.started = self.finished = False
        self.interrupted = False
        self.ended = None             # why the run ended, once it has
        self.failure = None           # why the run failed (ended 'failed'): one line, in the summary
        self.output_written = False   # summary.json and the rest (or the summary) are written
        self.rejected = {'command': 0, 'join': 0}
        # dropped without being hostile: commands of another step (a late robot, a restarted
        # robot answering replayed observations), duplicate answers, and what arrives before the
        # run starts (the transient-local history of a robot that served a previous world)
        self.ignored = {'command_stale': 0, 'command_duplicate': 0, 'outbox_duplicate': 0, 'before_start': 0}
        self.late_now = []           # late in the last step closed (/world/status)
        self._rejoin_grace = False    # the next step's deadline is REJOIN_GRACE (a robot rejoined)
        self._t_created = time.monotonic()
        self._t_start = self._step_deadline = None
        self.silent = SilentRobots(self)

    def new_run(self, config, output_dir):
        """Make the world ready to run config from step 0 (a mission of a world that stays up): a
        run's state from new, as a restarted world process would have it, with the joins, topics and
        subscriptions kept; it starts when every robot is ready (_tick), output in output_dir."""
        if self._realtime_timer is not None:
            self.destroy_timer(self._realtime_timer)
            self._realtime_timer = None
        self.config = config
        self.params = replace(self.params, output_dir=output_dir)
        self._new_run_state()
        self.radio_node.radio = self.radio
        self.watch.set_world(self.world)
        self.pub_description.publish(conversions.world_description_to_msg(self.world, self.config, self.step_ns))
        self.watch.publish_truth()
        self.status.publish(msgs.WorldStatus.WAITING)

    def idle(self):
        """No run under way, none to start (a world serving missions between two): nothing to
        write, robots' commands and joins taken as between runs."""
        self.started = self.finished = self.output_written = True
        self.ended = 'idle'

    @property
    def running(self):
        """Whether the run is under way (started, not finished)."""
        return self.started and not self.finished

    @property
    def barrier(self):
        """The lockstep barrier of the step under way (the swarm step's)."""
        return self.swarm.barrier

    # ---- joining ---------------------------------------------------------------------------
    def _on_join(self, robot_id, msg):
        refusal = join_refusal(
            robot_id, msg, self.world.robot_types[robot_id], self._world_values, self.params.robot_config_key,
            self.instances.get(robot_id),
            not self.finished and robot_id not in self.swarm.lost
            and (self.started or self.sub_join[robot_id].get_publisher_count() > 1),
            self.config.scenario)
        if refusal is not None:
            self.rejected['join'] += 1
            if refusal.kind == 'claims':
                self.get_logger().warning(refusal.text)
            elif refusal.kind == 'duplicate':
                self.fail(refusal.text)
            else:
                self.get_logger().error(refusal.text, throttle_duration_sec=5.0)
            return
        if msg.instance:
            self.instances[robot_id] = msg.instance
        if robot_id not in self.joined:
            self.joined[robot_id] = msg.controller
            self.get_logger().info(f'robot {robot_id} joined ({msg.controller})')
            if not self.started:
                self.status.publish(msgs.WorldStatus.WAITING)   # robots_joined: whoever debugs a hang reads it
        self.recorder_wait.joined(robot_id)
        if self.running and self.swarm.rejoin(robot_id):
            self.get_logger().info(f'robot {robot_id} joins again during step {self.world.step}: '
                                   f'taking part from step {self.world.step + 1}')

    def _robot_ready(self, i):
        """Joined, and every topic between the robot and the world and radio matched."""
        return (i in self.joined and self.pub_obs[i].get_subscription_count() > 0
                and self.sub_cmd[i].get_publisher_count() > 0 and self.radio_node.robot_matched(i))

    def _tick(self):
        if self.finished:
            return
        if not self.started:
            if all(self._robot_ready(i) for i in self.world.robot_ids) and self.recorder_wait.ready():
                self._start()
            elif self.params.join_timeout and time.monotonic() - self._t_created > self.params.join_timeout:
                missing = [i for i in self.world.robot_ids if not self._robot_ready(i)]
                self.get_logger().error(f'robots {missing} did not join within {self.params.join_timeout} s')
                self._finish('join timeout')
            return
        if self.watch.stale:
            self.watch.publish_stale()
        if self.params.mode == 'realtime' or self._step_deadline is None:
            return
        if self.silent.tick():
            self._maybe_advance()
        if not self.finished and time.monotonic() > self._step_deadline:
            self.late_now = self.swarm.missing()
            self.get_logger().warning(f'step {self.world.step}: robots {self.late_now} late, held still')
            self._advance()

    def _start(self):
        self.started = True
        self._t_start = time.monotonic()
        self.status.restart_clock()
        self.get_logger().info(f'all {len(self.joined)} robots joined: running')
        self.status.publish(msgs.WorldStatus.RUNNING)
        if self.params.mode == 'realtime':
            self._realtime_timer = self.create_timer(1.0 / self.params.realtime_rate, self._advance, clock=self.wall)
        self._publish_step()

    # ---- arrivals ----------------------------------------------------------------------------
    def _on_command_raw(self, robot_id, data):
        """A serialized command (command_reader: a flood's spoofed ids and past steps are refused
        before anything is deserialized)."""
        kind, value = read_command_bytes(data, robot_id, self.config.robots, self.world.step,
                                         self.running and self.params.mode == 'lockstep')
        if kind == 'message':
            self._on_command(robot_id, *value)
        elif kind == 'stale':
            self.ignored['command_stale'] += 1
        else:
            self.rejected['command'] += 1
            why = f'claims robot_id {value}' if kind == 'spoofed' else f'unreadable ({value})'
            warn_limited(self, f'command on /robot_{robot_id}/command dropped: {why}')

    def _on_command(self, robot_id, msg, convert=conversions.command_from_msg):
        if not self.running:
            self.ignored['before_start'] += not self.started
            return
        if msg.failure and msg.robot_id == robot_id:
            # the robot's controller raised: it held still, and a run in which a robot could not
            # decide is no result
            self.fail(' '.join(str(msg.failure).split())[:300])
            return
        cmd, why = checked_command(robot_id, msg, convert, self.config.robots, self.config.grid)
        if why:
            self.rejected['command'] += 1
            warn_limited(self, f'command on /robot_{robot_id}/command dropped: {why}')
            return
        verdict = self.swarm.add_command(robot_id, cmd, msg.outbox_count)
        if verdict == 'taken':
            if self.params.mode == 'lockstep':
                self._maybe_advance()
        else:
            self.ignored['command_' + verdict] += 1

    def on_outbox(self, robot_id, message):
        """A robot's peer message, checked by the radio node: held for its step's barrier."""
        if not self.started:
            # an honest robot sends only in answer to an observation: this is the history of a
            # robot that served a previous world (transient local), replayed on matching
            self.ignored['before_start'] += 1
            return
        verdict = self.swarm.add_outbox(robot_id, message)
        if verdict == 'taken':
            if self.params.mode == 'lockstep':
                self._maybe_advance()
        elif verdict == 'duplicate':
            self.ignored['outbox_duplicate'] += 1   # a seq already in, or a robot not waited for
        elif verdict == 'ahead':
            # no honest robot is ahead of the world (it answers observations): counted, and said
            self.get_logger().warning(f'message on /robot_{robot_id}/outbox dropped: step {message.step} '
                                      f'is ahead of the world (step {self.world.step})', throttle_duration_sec=2.0)

    # ---- stepping ----------------------------------------------------------------------------
    def _maybe_advance(self):
        if self.swarm.ready():
            self.late_now = sorted(self.barrier.gone)
            self._advance()

    def _advance(self):
        """Close the step under way (the swarm step decides), publish what it did, start the next."""
        if self.finished:
            return
        result = self.swarm.close()
        for i in result.lost:
            why = '(its process is gone)' if i in result.gone else f'after {self.params.lost_after} late steps'
            self.get_logger().warning(f'robot {i} lost {why}')
        for i in result.rejoined:
            x, y = self.world.positions()[i]
            self.get_logger().info(f'robot {i} rejoined: waited for from step {result.step + 1}, at ({x:.1f}, {y:.1f})')
            self._rejoin_grace = True
        if result.lost or result.rejoined:
            self.status.publish(msgs.WorldStatus.RUNNING)   # robots_lost changed: say it now
        if result.events:
            self.pub_events.publish(conversions.events_to_msg(result.step, result.events, self.step_ns))
        if self.world.step % self.params.status_period == 0 or self.world.done:
            self.radio_node.publish_stats(self.world.step)
        if self.world.done:
            self._finish('done')
            return
        self._publish_step()

    def _publish_step(self):
        step = self.world.step
        if self.pub_clock.get_subscription_count():
            # volatile: a step nobody hears is lost to nobody (a robot with use_sim_time subscribes)
            self._clock_msg.clock = conversions.sim_time(step, self.step_ns)
            self.pub_clock.publish(self._clock_msg)
        self.watch.publish_step(step, self.params.publish_period)
        if step % self.params.status_period == 0:
            self.status.publish(msgs.WorldStatus.RUNNING)
        deliveries = self.swarm.deliveries()
        self.radio_node.publish_inboxes(deliveries)
        for i in self.swarm.active():
            self._publish_observation(i, len(deliveries.get(i, ())))
        self.silent.step_started()
        timeout = self.params.lockstep_timeout
        if self._rejoin_grace:
            timeout, self._rejoin_grace = max(timeout, REJOIN_GRACE), False
        self._step_deadline = time.monotonic() + timeout

    def _publish_observation(self, i, inbox_count, done=False):
        # the CDR bytes rclpy would serialize (conversions.observation_to_cdr): publishing a
        # message object costs its conversion and serialization, about 50 µs, on every step
        data = conversions.observation_to_cdr(self.swarm.observe(i, inbox_count), self.step_ns, done,
                                              self.robot_seeds[i], self.config.max_steps)
        self.silent.published(i, data)
        self.pub_obs[i].publish(data)

    # ---- the end -----------------------------------------------------------------------------
    def interrupt(self):
        """End the run under way as interrupted (a signal, a cancelled mission), its output written."""
        if self.finished:
            return
        self.interrupted = True
        self._finish('interrupted')

    def fail(self, why):
        """End the run as failed (ended 'failed', `failure` in the summary): no result from it."""
        if self.finished:
            return
        self.failure = why
        self.get_logger().error(f'run failed at step {self.world.step}: {why}')
        self._finish('failed')

    def _finish(self, why):
        self.finished = True
        self.ended = why
        # the output first: a second signal during the publications below must not lose it
        summary = self.write_output(why)
        for i in self.world.robot_ids:
            self._publish_observation(i, 0, done=True)
        self.watch.publish_all()
        self.status.publish(msgs.WorldStatus.FINISHED)
        wall = time.monotonic() - (self._t_start or time.monotonic())
        self.get_logger().info(
            f'run finished ({why}) at step {self.world.step}: rescued {summary["rescued"]}/'
            f'{summary["survivors"]}, eliminated {summary["eliminated"]}, {wall:.1f} s')
        if self.on_finish is not None:
            self.on_finish(summary)

    def write_output(self, why='interrupted'):
        """Write the run's files (summary.json last) however it ended; why is the summary's `ended`."""
        wall = time.monotonic() - (self._t_start or time.monotonic())
        extra = dict(engine='ros', noise=self.config.noise, scenario=self.config.scenario,
                     seed=self.config.seed, robots=self.config.robots, ended=why,
                     wall_s=round(wall, 3),
                     steps_per_s=round(self.world.step / wall, 1) if wall > 0 else 0.0,
                     radio=dict(self.radio.counters), rejected=dict(self.rejected),
                     ignored=dict(self.ignored), reasks=self.silent.reasks, radio_pending=self.radio.pending(),
                     robots_lost=sorted(self.swarm.lost),
                     **({'failure': self.failure} if self.failure else {}),
                     controllers={str(k): v for k, v in sorted(self.joined.items())})
        if self.params.output_dir:
            summary = self.recorder.write(self.params.output_dir, **extra)
        else:
            summary = self.recorder.summary(**extra)
        self.output_written = True
        return summary
