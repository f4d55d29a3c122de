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
from collections import deque
from dataclasses import replace

from rclpy.clock import Clock as RosClock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from caepso_msgs import msg as msgs

from caepso_common import conversions, joinkey, rng
from caepso_common.ros_params import declare_dataclass, read_dataclass, seal
from caepso_common.qos import LATCHED_QOS, LOCKSTEP_QOS, PEER_QOS, STREAM_QOS

from .core import capacity
from .core.admission import join_refusal
from .command_reader import checked_command, read_command_bytes
from .core.config import WorldConfig
from .log_limit import warn_limited
from .mission_server import MissionServer
from .node_params import WorldNodeParams
from .process_liveness import ProcessLiveness, instance_gone
from .core.radio import Radio
from .radio_node import RadioNode
from .recorder_wait import RecorderWait
from .silent_robots import SilentRobots
from .status_topic import StatusTopic
from .core.swarm_step import SwarmStep
from .watch_topics import WatchTopics
from .core.world import World

# s the world waits for the first step of a robot that just joined again, whatever lockstep_timeout
# is: a restarted robot process sends its join at once, while its readers are still being matched
# (the world's view of its endpoints can be the dead process's, not yet expired), so its first
# answer may take longer than a step's deadline (CI saw that one step late with a 0.5 s timeout)
REJOIN_GRACE = 5.0
# s between two looks, before step 0, at whether the joined robots' processes still run
JOINED_CHECK_PERIOD = 0.5
# s the world waits before step 0 after refusing a join: the refused process reads its refusal and
# exits, and must not be running when the first observations go out on the id it shares
REFUSED_SETTLE = 3.0
# s between two "waiting for robots [...]" lines before step 0
WAITING_LOG_PERIOD = 5.0
REFUSED_KEPT = 16        # refusals named on /world/status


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
        seal(self)   # a typo'd parameter: one line, before anything is published
        # a swarm this machine cannot hold is refused in one line, not after minutes of set-up
        capacity.check(self.config.robots, 'world', who='invalid parameter robots')
        self.step_ns = self.params.step_ns
        # what a robot joins for is the graph's configuration, whichever mission runs on it
        self._world_values = joinkey.world_values(self.config)
        self.joined = {}              # robot id -> the controller it joined with
        self.instances = {}           # robot id -> the instance (Join.instance) it runs with
        self.left = set()             # instances that said they leave
        self.refused = deque(maxlen=REFUSED_KEPT)   # "instance<TAB>reason" of joins refused (/world/status)
        self._told = set()            # (instance, kind) of refusals already logged: one line each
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
        self.swarm = SwarmStep(self.world, self.radio, self.params.lost_after, self.params.mode,
                               rejoin_limit=self.params.rejoin_limit)
        self.recorder = self.swarm.recorder
        self._refused_at = None       # when a join was last refused (before step 0: REFUSED_SETTLE)
        self._given_up_told = set()   # robots told once that they stay lost (rejoin_limit)
        self._why_lost = {}           # robot id -> why it is lost now (its step's log line)
        self._joined_checked = self._waiting_logged = 0.0
        self.started = self.finished = False
        self.interrupted = False
        self.ended = None             # why the run ended, once it has
        self.failure = None           # why the run failed (ended 'failed'): one line, in the summary
        self.output_written = False   # summary.json and the rest (or the summary) are written
        self.rejected = {'command': 0, 'join': 0}
        # dropped without being hostile: commands of another step (a late robot, a restarted
        # robot answering replayed observations), duplicate answers, and what arrives before the
        # run starts (the transient-local history of a robot that served a previous world)
        self.ignored = {'command_stale': 0, 'command_duplicate': 0, 'outbox_duplicate': 0, 'before_start': 0,
                        'leave_other': 0}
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
        """No run under way, none to start (a world serving missions, before its first and between
        two): nothing to write, no step, and joins and leaves taken as before a run's step 0, so that
        a robot that comes, goes or restarts now is counted for the next mission."""
        self.started = False
        self.finished = self.output_written = True

    @property
    def running(self):
        """Whether the run is under way (started, not finished)."""
        return self.started and not self.finished

    @property
    def barrier(self):
        """The lockstep barrier of the step under way (the swarm step's)."""
        return self.swarm.barrier

    # ---- joining and leaving -----------------------------------------------------------------
    def _on_join(self, robot_id, msg):
        if self.finished and self.missions is None:
            return          # a robot that starts now gets the run's done observation (latched)
        if msg.leaving:
            self._on_leave(robot_id, msg)
            return
        known = self.instances.get(robot_id)
        newcomer = bool(msg.instance and known and msg.instance != known)
        refusal = join_refusal(
            robot_id, msg, self.world.robot_types[robot_id], self._world_values, self.params.robot_config_key,
            newcomer and self._instance_alive(robot_id, known), self.config.scenario)
        if refusal is not None:
            self._refuse(robot_id, msg, refusal)
            return
        if newcomer:
            # the instance it replaces left or is gone: a restart, which takes its place
            self.get_logger().info(f'robot {robot_id} restarted (instance {msg.instance[:80]}): its previous '
                                   f'instance is gone')
            if self.running and self.swarm.leave(robot_id):
                self._why_lost[robot_id] = 'its previous instance is gone: a new one joins'
                self._maybe_advance()
        if msg.instance:
            self.instances[robot_id] = msg.instance
        if robot_id not in self.joined:
            self.joined[robot_id] = msg.controller
            self.get_logger().info(f'robot {robot_id} joined ({msg.controller})')
            if not self.started:
                self.status.publish(msgs.WorldStatus.WAITING)   # robots_joined: whoever debugs a hang reads it
        self.recorder_wait.joined(robot_id)
        if self.running and robot_id in self.swarm.lost:
            if self.swarm.rejoin(robot_id):
                self.get_logger().info(f'robot {robot_id} joins again during step {self.world.step}: '
                                       f'taking part from step {self.world.step + 1}')
            elif robot_id in self.swarm.given_up and robot_id not in self._given_up_told:
                self._given_up_told.add(robot_id)
                self.get_logger().warning(
                    f'robot {robot_id} was lost {self.swarm.late_losses[robot_id]} times after '
                    f'{self.params.lost_after} late steps: it stays lost for the rest of the run '
                    f'(rejoin_limit {self.params.rejoin_limit})')

    def _instance_alive(self, robot_id, instance):
        """Whether the instance robot_id runs with may still be alive (a newcomer is then a second
        robot): not if it said it leaves or names a local process that is gone; else, for an
        instance on another host, alive unless the run lost it or, before step 0, unless it is the
        only writer on the join topic."""
        if instance in self.left or instance_gone(instance):
            return False
        if self.started:
            return robot_id not in self.swarm.lost
        return self.sub_join[robot_id].get_publisher_count() > 1

    def _refuse(self, robot_id, msg, refusal):
        """A refused join: counted, told to the robot (/world/status refused), logged once per
        instance and reason; the run goes on."""
        self.rejected['join'] += 1
        instance = str(msg.instance or '')[:120]
        if refusal.kind == 'claims' or not instance:
            warn_limited(self, refusal.text)
            return
        self._refused_at = time.monotonic()
        if (instance, refusal.kind) in self._told:
            return
        if len(self._told) > 10000:
            self._told.clear()
        self._told.add((instance, refusal.kind))
        self.get_logger().error(refusal.text)
        self.refused.append(f'{instance}\t{refusal.text}')
        self.status.publish(msgs.WorldStatus.WAITING if not self.started else
                            msgs.WorldStatus.FINISHED if self.finished else msgs.WorldStatus.RUNNING)

    def _on_leave(self, robot_id, msg):
        """A robot instance says it leaves (SIGINT, SIGTERM, its normal end): lost at once."""
        if not msg.instance or msg.instance != self.instances.get(robot_id):
            self.ignored['leave_other'] += 1     # an old instance's, or a stranger's
            return
        if msg.instance in self.left:
            return                          # it says so more than once
        self.left.add(msg.instance)
        if not self.started:
            self._drop_joined(robot_id, 'left')
            return
        if self.swarm.leave(robot_id):
            if self.params.mode == 'lockstep':
                waited = time.monotonic() - self.silent.step_published_at()
                self._why_lost[robot_id] = (f'left (it said so) during step {self.world.step}: lost now, after '
                                            f'the step waited {waited:.3f} s for it')
            else:
                since = time.monotonic() - self.silent.heard_at(robot_id)
                self._why_lost[robot_id] = (f'left (it said so) at step {self.world.step}: lost now, {since:.3f} s '
                                            f'after its last command')
            self.get_logger().warning(f'robot {robot_id} {self._why_lost[robot_id]}')
            self._why_lost[robot_id] = None      # said: the step's close says nothing more
            self._maybe_advance()

    def _drop_joined(self, robot_id, why):
        """Before step 0: robot_id's instance left or is gone, so it no longer counts as joined."""
        self.joined.pop(robot_id, None)
        self.instances.pop(robot_id, None)
        self.get_logger().warning(f'robot {robot_id} {why} before step 0: no longer counted as joined; '
                                  f'waiting for robot {robot_id} again')
        self.status.publish(msgs.WorldStatus.WAITING)

    def _check_joined(self):
        """Before step 0: a joined robot whose process is gone drops out of the count."""
        now = time.monotonic()
        if now - self._joined_checked < JOINED_CHECK_PERIOD:
            return
        self._joined_checked = now
        for i in sorted(self.joined):
            if self.liveness.robot_gone(i, self.instances.get(i)):
                self._drop_joined(i, 'is gone (its process ended)')

    def missing(self):
        """Ids the world still waits for before step 0 (not joined, or not matched yet)."""
        return [i for i in self.world.robot_ids if not self._robot_ready(i)]

    def _robot_ready(self, i):
        """Joined, and every topic between the robot and the world and radio matched."""
        return (i in self.joined and self.pub_obs[i].get_subscription_count() > 0
                and self.sub_cmd[i].get_publisher_count() > 0 and self.radio_node.robot_matched(i))

    def _tick(self):
        if self.finished:
            return
        if not self.started:
            self._check_joined()
            now = time.monotonic()
            settled = self._refused_at is None or now - self._refused_at >= REFUSED_SETTLE
            missing = self.missing()
            if not missing and settled and self.recorder_wait.ready():
                self._start()
            elif self.params.join_timeout and now - self._t_created > self.params.join_timeout:
                self.get_logger().error(f'robots {missing} did not join within {self.params.join_timeout} s')
                self._finish('join timeout')
            elif missing and now - self._waiting_logged >= WAITING_LOG_PERIOD:
                self._waiting_logged = now
                self.get_logger().info(f'waiting for robots {missing} to join ({len(self.joined)} of '
                                       f'{self.config.robots} joined)')
                self.status.publish(msgs.WorldStatus.WAITING)
            return
        if self.watch.stale:
            self.watch.publish_stale()
        if self.params.mode == 'realtime':
            if self.silent.tick_realtime():
                pass    # lost when the step closes (the realtime timer)
            return
        if self._step_deadline is None:
            return
        if self.silent.tick():
            self._maybe_advance()
        if not self.finished and time.monotonic() > self._step_deadline:
            self.late_now = self.swarm.missing()
            self.get_logger().warning(f'step {self.world.step}: robots {self.late_now} late, held still',
                                      throttle_duration_sec=1.0)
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
        if self.params.mode == 'realtime':
            self.silent.heard(robot_id)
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
        if self.params.mode != 'lockstep' or not self.running:
            return      # realtime steps on its timer; before step 0 there is no step to close
        if self.swarm.ready():
            self.late_now = sorted(self.barrier.gone)
            self._advance()

    def _advance(self):
        """Close the step under way (the swarm step decides), publish what it did, start the next."""
        if self.finished:
            return
        result = self.swarm.close()
        for i in result.lost:
            if i in self._why_lost:
                why = self._why_lost.pop(i)
                if why:
                    self.get_logger().warning(f'robot {i} lost: {why}')
                continue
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
