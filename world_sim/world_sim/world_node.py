"""The `world` node: runs the world model and hosts the radio, one step at a time.

Thin glue: parameters become a WorldConfig, messages become protocol dataclasses, and every
decision is taken by the pure model (world.World), the radio (radio.Radio) and the lockstep
barrier (lockstep.StepBarrier). The radio is a second node ("/radio") in the same process because
it needs the true positions of the robots at the step a message was sent, which only the world has.

Topics (see the README's topic table): /clock, /world/description and /world/ground_truth
(transient local), /world/area_credits, /world/status, /world/events, /robot_<i>/observation;
for RViz /world/markers, /world/true_credit_map and /world/noisy_credit_map (world_sim.visualization);
the radio's /robot_<i>/inbox/{knowledge,help} and /radio/stats. It listens to /robot_<i>/join,
/robot_<i>/command and /robot_<i>/outbox/{knowledge,help}.
"""
import math
import json
from array import array
import os
import re
import signal
import struct
import time
from dataclasses import replace

import numpy as np
import rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rcl_interfaces.msg import ParameterDescriptor
from rosgraph_msgs.msg import Clock
from nav_msgs.msg import OccupancyGrid
from visualization_msgs.msg import MarkerArray
from caepso_msgs import msg as m

from caepso_common import conversions as conv
from caepso_common import joinkey, validation
from caepso_common.entry import build_or_exit, init_or_exit
from caepso_common.params import declare_dataclass, read_dataclass
from caepso_common.protocol import Event, KnowledgeShare
from caepso_common.qos import LATCHED_QOS, LOCKSTEP_QOS, PEER_QOS, STREAM_QOS, peer_writer_qos

from . import capacity
from . import visualization as viz
from .config import WorldConfig
from .lockstep import StepBarrier
from .radio import Radio
from .recorder import RunRecorder
from .world import World

# The world asks a robot again (its observation of the step under way, re-published unchanged)
# when the step has waited this long for its answer, and again at this period. A reader keeps one
# history for all the writers of its topic, and anyone on the domain can write on
# /robot_<i>/command: a burst of spoofed commands larger than the reader's depth, arriving before
# the world takes the honest one, pushes it out of the history (issue 16: measured, the world's
# reader took 1,000-2,400 spoofed commands on that topic in the 60 s wait and never the robot's,
# which the robot had published). A robot asked again for a step it has answered sends its answer
# again, so the step completes as soon as one copy gets through: a flood costs time, not the run.
# (KEEP_ALL readers were tried and do not do it: the honest sample is then queued behind up to 400
# spoofed ones per topic, and a loaded world slower than the flood stalled for minutes.)
REASK_PERIOD = 0.5
# s the world waits for the first step of a robot that just joined again, whatever lockstep_timeout
# is: a restarted robot process sends its join at once, while its readers are still being matched
# (the world's view of its endpoints can be the dead process's, not yet expired), so its first
# answer may take longer than a step's deadline (CI saw that one step late with a 0.5 s timeout)
REJOIN_GRACE = 5.0


# Every topic of a swarm: what wait_for_recorder waits for (launch_scripts.swarm.swarm_topics, the
# recorders' default; a test keeps the two equal).
SWARM_TOPICS = re.compile(r'^/(clock|world/.*|radio/.*|robot_[0-9]+/.*)$')
# s between the recorder subscribing every topic and the joins it must hear (discovery reaches the
# robots' writers a moment after the world)
RECORDER_MARGIN = 0.5


def warn_limited(node, text, period=2.0):
    """A warning for a refused message, each distinct text at most once per period: under a flood
    a log line per message costs the world more than the check itself (issue 16), and what a
    flood repeats is the same few lines."""
    seen = node.__dict__.setdefault('_warned', {})
    now = time.monotonic()
    if now - seen.get(text, -period) >= period:
        if len(seen) > 10000:
            seen.clear()
        seen[text] = now
        node.get_logger().warning(text)


def peek_after_header(data, fmt):
    """The fields right after the std_msgs/Header of a serialized message (CDR, little endian), or
    None if the bytes are not laid out as expected (then the message takes the full path)."""
    try:
        if len(data) < 16 or data[0] != 0 or data[1] != 1:
            return None
        (n,) = struct.unpack_from('<I', data, 12)       # frame_id length, after stamp sec, nanosec
        off = 4 + ((12 + n + 3) & ~3)                    # CDR aligns the next uint32 to 4
        return struct.unpack_from(fmt, data, off)
    except struct.error:
        return None


def _as_is(message):
    return message


class _ReadCommand:
    """What _on_command reads of a RobotCommand, from conversions.command_from_cdr."""
    __slots__ = ('cmd', 'outbox_count', 'failure', 'robot_id')

    def __init__(self, cmd, outbox_count, failure):
        self.cmd, self.outbox_count, self.failure, self.robot_id = cmd, outbox_count, failure, cmd.robot_id

    def command(self):
        return self.cmd


def write_progress(path, text):
    """progress.json: written to a temporary name and renamed (a reader never sees half a file),
    without write_atomic's fsync: it is rewritten every status_period steps, and a sync costs
    several ms of the step under way (measured 7.8 ms on a loaded machine), while a progress line
    lost to a crash of the machine loses nothing of the run."""
    tmp = f'{path}.tmp-{os.getpid()}'
    try:
        with open(tmp, 'w') as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _pid_bits_alive(low16):
    """Whether a live (not zombie) process exists whose pid has these low 16 bits."""
    try:
        pid_max = int(open('/proc/sys/kernel/pid_max').read())
    except (OSError, ValueError):
        return True
    for pid in range(low16, pid_max + 1, 0x10000):
        try:
            with open(f'/proc/{pid}/stat') as f:
                state = f.read().rsplit(')', 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if state not in ('Z', 'X'):
            return True
    return False


class WorldNode(Node):
    """Steps the world in lockstep with the robots (or at a fixed rate in realtime mode)."""

    def __init__(self, **kwargs):
        super().__init__('world', **kwargs)
        # The protocol's timers run on the steady clock: /clock is what this node publishes, so with
        # use_sim_time they would wait for a step that waits for them.
        self.wall = RosClock(clock_type=ClockType.STEADY_TIME)
        self._names = declare_dataclass(self, WorldConfig)
        ro = dict(read_only=True)
        self.declare_parameter('mode', 'lockstep', ParameterDescriptor(
            description='lockstep: a step advances when every robot answered it; realtime: fixed rate, '
                        'robots act on the latest observation.', **ro))
        self.declare_parameter('lockstep_timeout', 5.0, ParameterDescriptor(
            description='Seconds (wall) a step waits for a robot before holding it still (> 0).', **ro))
        self.declare_parameter('lost_after', 10, ParameterDescriptor(
            description='Late steps in a row after which a robot is declared lost (>= 1).', **ro))
        self.declare_parameter('gone_check_after', 1.0, ParameterDescriptor(
            description='Seconds a robot is waited for before the world checks whether its process is '
                        'gone (a robot on this host whose process died is lost at once; 0: never check).', **ro))
        self.declare_parameter('join_timeout', 0.0, ParameterDescriptor(
            description='Seconds to wait for all robots to join before giving up (0: forever).', **ro))
        self.declare_parameter('step_duration', 0.1, ParameterDescriptor(
            description='Sim time of one step in seconds, published on /clock (> 0).', **ro))
        self.declare_parameter('realtime_rate', 50.0, ParameterDescriptor(
            description='Steps per second in realtime mode (> 0).', **ro))
        self.declare_parameter('publish_period', 10, ParameterDescriptor(
            description='Steps between /world/area_credits and visualization messages (>= 1).', **ro))
        self.declare_parameter('status_period', 100, ParameterDescriptor(
            description='Steps between /world/status messages (>= 1).', **ro))
        self.declare_parameter('executor', 'events', ParameterDescriptor(
            description='Executor: events (rclpy.experimental.EventsExecutor, fast) or single.', **ro))
        self.declare_parameter('output_dir', '', ParameterDescriptor(
            description='Directory for summary.json, events.jsonl, trajectories.npz ("": none).', **ro))
        self.declare_parameter('robot_config_key', '', ParameterDescriptor(
            description='sha256 config key every robot must join with (caepso_common.joinkey: its controller, '
                        'parameters and knowledge content; the launchers set it): a robot with another is '
                        'refused. "": not checked (the seed and map parameters a robot sends still are).', **ro))
        self.declare_parameter('wait_for_recorder', '', ParameterDescriptor(
            description='Node name of a recorder (/caepso_recorder: caepso record; /rosbag2_recorder: ros2 bag '
                        'record) that must subscribe every swarm topic before step 0, so that a bag holds the '
                        'whole run, joins included ("": start without waiting).', **ro))

        self.config = read_dataclass(self, WorldConfig, self._names)
        gp = lambda n: self.get_parameter(n).value  # noqa: E731
        self.mode = gp('mode')
        self.lockstep_timeout = float(gp('lockstep_timeout'))
        self.lost_after = int(gp('lost_after'))
        self.gone_check_after = float(gp('gone_check_after'))
        self.join_timeout = float(gp('join_timeout'))
        step_duration = float(gp('step_duration'))
        # non-finite: 0, so that the check below names the parameter (int(inf) would not)
        self.step_ns = int(round(step_duration * 1e9)) if math.isfinite(step_duration) else 0
        self.realtime_rate = float(gp('realtime_rate'))
        self.publish_period = int(gp('publish_period'))
        self.status_period = int(gp('status_period'))
        self.output_dir = gp('output_dir')
        self.wait_for_recorder = gp('wait_for_recorder')
        if self.wait_for_recorder and not self.wait_for_recorder.startswith('/'):
            self.wait_for_recorder = '/' + self.wait_for_recorder
        self._recorder_seen = None      # when the recorder had subscribed every swarm topic
        self._joined_after_recorder = set()
        self._recorder_logged = 0.0
        for ok, name in ((self.mode in ('lockstep', 'realtime'), 'mode'),
                         (gp('executor') in ('events', 'single'), 'executor'),
                         (self.lockstep_timeout > 0, 'lockstep_timeout'),
                         (self.lost_after >= 1, 'lost_after'), (self.join_timeout >= 0, 'join_timeout'),
                         (math.isfinite(self.gone_check_after) and self.gone_check_after >= 0,
                          'gone_check_after'),
                         (self.step_ns > 0, 'step_duration'),
                         (math.isfinite(self.realtime_rate) and self.realtime_rate > 0, 'realtime_rate'),
                         (self.publish_period >= 1, 'publish_period'),
                         (self.status_period >= 1, 'status_period')):
            if not ok:
                raise ValueError(f'invalid parameter {name}={gp(name)!r}')

        # a swarm this machine cannot hold is refused in one line, not after minutes of set-up
        capacity.check(self.config.robots, 'world', who='invalid parameter robots')
        self.robot_config_key = gp('robot_config_key')
        self._world_values = joinkey.world_values(self.config)
        self.world = World(self.config)
        self.radio = Radio(self.config)
        self.recorder = RunRecorder(self.world)
        self.barrier = StepBarrier(self.world.robot_ids, self.lost_after)
        self.joined = {}
        self.started = False
        self.finished = False
        self.ended = None             # why the run ended, once it has
        self.failure = None           # why the run failed (ended 'failed'): one line, in the summary
        self.instances = {}           # robot id -> the instance (Join.instance) it runs with
        self.output_written = False   # summary.json and the rest (or the summary) are written
        self.rejected = {'command': 0, 'join': 0}
        # dropped without being hostile: commands of another step (a late robot, a restarted
        # robot answering replayed observations), duplicate answers, and what arrives before the
        # run starts (the transient-local history of a robot that served a previous world)
        self.ignored = {'command_stale': 0, 'command_duplicate': 0, 'outbox_duplicate': 0,
                        'before_start': 0}
        self._rejoining = set()     # lost robots that joined again: active from the next step
        self._rejoin_grace = False  # the next step's deadline is REJOIN_GRACE (a robot rejoined)
        self.interrupted = False
        self._late_now = []
        self._truth_version = -1
        self._t_status = time.monotonic()
        self._step_status = 0
        self._t_start = None
        self._step_deadline = None
        self._step_published = None   # when the step under way was published (monotonic)
        self._gone_checked = 0.0      # when the processes of missing robots were last checked
        self._reasked = 0.0           # when missing robots were last asked again
        self.reasks = 0               # observations re-published to robots that had not answered
        self._obs_msgs = {}           # robot id -> the observation (serialized) of the step under way
        self._host_id = None          # this host's id in Fast DDS GUIDs, learnt from an own writer

        self.pub_clock = self.create_publisher(Clock, '/clock', STREAM_QOS)
        self.pub_description = self.create_publisher(m.WorldDescription, '/world/description', LATCHED_QOS)
        self.pub_truth = self.create_publisher(m.GroundTruth, '/world/ground_truth', LATCHED_QOS)
        self.pub_credits = self.create_publisher(m.AreaCredits, '/world/area_credits', LATCHED_QOS)
        self.pub_status = self.create_publisher(m.WorldStatus, '/world/status', LATCHED_QOS)
        self.pub_events = self.create_publisher(m.WorldEvents, '/world/events', PEER_QOS)
        # for RViz (world_sim.visualization): latched, so a late RViz sees the last ones
        self.pub_markers = self.create_publisher(MarkerArray, '/world/markers', LATCHED_QOS)
        self.pub_true_map = self.create_publisher(OccupancyGrid, '/world/true_credit_map', LATCHED_QOS)
        self.pub_noisy_map = self.create_publisher(OccupancyGrid, '/world/noisy_credit_map', LATCHED_QOS)
        self._viz_pubs = (self.pub_markers, self.pub_true_map, self.pub_noisy_map)
        self._stale = set()           # latched watch topics skipped for want of a subscriber
        self._clock_msg = Clock()
        self._markers = viz.WorldMarkers(self.config.size, self.config.area_size,
                                         self.world.description()['obstacles'])
        self.pub_obs = {}
        self.sub_cmd = {}
        self.sub_join = {}
        for i in self.world.robot_ids:
            ns = f'/robot_{i}'
            self.pub_obs[i] = self.create_publisher(m.Observation, f'{ns}/observation', LOCKSTEP_QOS)
            self.sub_cmd[i] = self.create_subscription(
                m.RobotCommand, f'{ns}/command', lambda data, i=i: self._on_command_raw(i, data), LOCKSTEP_QOS,
                raw=True)
            self.sub_join[i] = self.create_subscription(
                m.Join, f'{ns}/join', lambda msg, i=i: self._on_join(i, msg), STREAM_QOS)
        self.radio_node = RadioNode(self, **kwargs)

        self._publish_description()
        self._publish_truth()
        self._publish_status(m.WorldStatus.WAITING)
        self._t_created = time.monotonic()
        self.create_timer(0.05, self._tick, clock=self.wall)
        self.get_logger().info(
            f'world ready: seed {self.config.seed}, {self.config.robots} robots, noise {self.config.noise}, '
            f'{self.mode}; waiting for robots to join')

    # ---- joining ---------------------------------------------------------------------------
    def _on_join(self, robot_id, msg):
        if msg.robot_id != robot_id:
            self.rejected['join'] += 1
            self.get_logger().warning(f'join on /robot_{robot_id}/join claims robot_id {msg.robot_id}: dropped')
            return
        want = self.world.robot_types[robot_id]
        if msg.robot_type >= 0 and msg.robot_type != want:
            # the world's scenario (or robot_types) decides what each robot can rescue: a robot
            # started as another type is a configuration error, not something to run with
            self.rejected['join'] += 1
            self.get_logger().error(f'robot {robot_id} declares robot_type {msg.robot_type}, but the world gives '
                                    f'it type {want} (scenario {self.config.scenario}, robot_types): join refused; '
                                    f'start it with robot_type -1 or {want}', throttle_duration_sec=5.0)
            return
        known = self.instances.get(robot_id)
        if (msg.instance and known and msg.instance != known and not self.finished
                and robot_id not in self.barrier.lost
                and (self.started or self.sub_join[robot_id].get_publisher_count() > 1)):
            # a second robot with the id of a live one: the two answer the same observations on the
            # same topics and cannot be told apart, so no result can come from this run (before
            # the start, a new instance alone on the topic is that robot restarted: nothing ran yet)
            self.rejected['join'] += 1
            self.fail(f'two robots joined as robot {robot_id} (instances {known} and {msg.instance[:80]}): '
                      f'the second is refused, and the run cannot tell their commands apart')
            return
        why = joinkey.mismatch(msg.parameters, self._world_values)
        if why is None and self.robot_config_key and msg.config_key != self.robot_config_key:
            why = (f'config key {msg.config_key[:12] or "(none)"}... is not the run\'s '
                   f'{self.robot_config_key[:12]}... (other controller parameters or knowledge)')
        if why:
            # a robot of another map, seed, swarm or parameters would change the run silently
            self.rejected['join'] += 1
            self.get_logger().error(f'robot {robot_id} join refused: {why}', throttle_duration_sec=5.0)
            return
        if msg.instance:
            self.instances[robot_id] = msg.instance
        if robot_id not in self.joined:
            self.joined[robot_id] = msg.controller
            self.get_logger().info(f'robot {robot_id} joined ({msg.controller})')
            if not self.started:
                self._publish_status(m.WorldStatus.WAITING)   # robots_joined: whoever debugs a hang reads it
        if self._recorder_seen is not None and time.monotonic() - self._recorder_seen > RECORDER_MARGIN:
            self._joined_after_recorder.add(robot_id)   # a join the recorder has subscribed for
        if (self.started and not self.finished and robot_id in self.barrier.lost
                and robot_id not in self._rejoining):
            # waited for from the next step on (the step under way has already been routed), at
            # the pose the world kept for it (_advance)
            self._rejoining.add(robot_id)
            self.get_logger().info(f'robot {robot_id} joins again during step {self.world.step}: '
                                   f'taking part from step {self.world.step + 1}')

    def _robot_ready(self, i):
        r = self.radio_node
        return (i in self.joined and self.pub_obs[i].get_subscription_count() > 0
                and self.sub_cmd[i].get_publisher_count() > 0
                and r.pub_inbox_k[i].get_subscription_count() > 0
                and r.pub_inbox_h[i].get_subscription_count() > 0
                and r.sub_out_k[i].get_publisher_count() > 0
                and r.sub_out_h[i].get_publisher_count() > 0)

    def _recorder_missing(self):
        """Swarm topics (with a publisher) that the wait_for_recorder node has not subscribed yet."""
        missing = []
        for topic, _ in self.get_topic_names_and_types():
            if not SWARM_TOPICS.match(topic) or not self.get_publishers_info_by_topic(topic):
                continue
            subs = self.get_subscriptions_info_by_topic(topic)
            if not any(f'{s.node_namespace.rstrip("/")}/{s.node_name}' == self.wait_for_recorder for s in subs):
                missing.append(topic)
        return missing

    def _recorder_ready(self):
        """True without wait_for_recorder. With it: once the recorder has subscribed every swarm topic
        and every robot has joined again since (RECORDER_MARGIN later, so that the robot's writer has
        matched the recorder too): the bag then holds a join of every robot and the whole run."""
        if not self.wait_for_recorder:
            return True
        now = time.monotonic()
        if self._recorder_seen is None:
            missing = self._recorder_missing()
            if missing:
                if now - self._recorder_logged > 5.0:
                    self._recorder_logged = now
                    self.get_logger().info(f'all robots joined; waiting for the recorder {self.wait_for_recorder} '
                                           f'to subscribe {len(missing)} topics ({missing[0]}, ...)')
                return False
            self._recorder_seen = now
            self.get_logger().info(f'the recorder {self.wait_for_recorder} subscribes every swarm topic')
        return self._joined_after_recorder >= set(self.world.robot_ids)

    def _tick(self):
        if self.finished:
            return
        if not self.started:
            if all(self._robot_ready(i) for i in self.world.robot_ids) and self._recorder_ready():
                self._start()
            elif self.join_timeout and time.monotonic() - self._t_created > self.join_timeout:
                missing = [i for i in self.world.robot_ids if not self._robot_ready(i)]
                self.get_logger().error(f'robots {missing} did not join within {self.join_timeout} s')
                self._finish('join timeout')
            return
        if self._stale:
            self._publish_stale()
        if self.mode == 'realtime':
            return
        if self.gone_check_after and self._step_published is not None:
            self._check_gone()
        if self._step_published is not None and not self.finished:
            self._reask()
        if self._step_deadline is not None and time.monotonic() > self._step_deadline:
            self._late_now = self.barrier.missing()
            self.get_logger().warning(f'step {self.world.step}: robots {self._late_now} late, held still')
            self._advance()

    def _start(self):
        self.started = True
        self._t_start = self._t_status = time.monotonic()
        self.get_logger().info(f'all {len(self.joined)} robots joined: running')
        self._publish_status(m.WorldStatus.RUNNING)
        if self.mode == 'realtime':
            self.create_timer(1.0 / self.realtime_rate, self._advance, clock=self.wall)
        self._publish_step()

    # ---- lockstep arrivals -------------------------------------------------------------------
    def _on_command_raw(self, robot_id, data):
        """Refuses another robot's id and a past step from the first bytes, before deserializing:
        a spoofed message then costs microseconds instead of a millisecond, so a flood is taken as
        fast as it comes and does not push honest messages out of the reader (issue 16)."""
        if self.started and not self.finished and self.mode == 'lockstep':
            head = peek_after_header(data, '<Ii')
            if head is not None:
                step, claimed = head
                if 0 <= claimed < self.config.robots and claimed != robot_id:
                    self.rejected['command'] += 1
                    warn_limited(self, f'command on /robot_{robot_id}/command dropped: claims robot_id {claimed}')
                    return
                if claimed == robot_id and step < self.world.step:
                    self.ignored['command_stale'] += 1
                    return
        # read with struct (conversions.command_from_cdr); what it does not recognise exactly
        # takes rclpy's path, and both give _on_command the same fields
        fast = conv.command_from_cdr(data)
        if fast is not None:
            self._on_command(robot_id, _ReadCommand(*fast), _ReadCommand.command)
            return
        try:
            msg = deserialize_message(data, m.RobotCommand)
        except Exception as e:  # a malformed message must never take the world down
            self.rejected['command'] += 1
            warn_limited(self, f'command on /robot_{robot_id}/command dropped: unreadable ({type(e).__name__})')
            return
        self._on_command(robot_id, msg)

    def _on_command(self, robot_id, msg, convert=conv.command_from_msg):
        if not self.started or self.finished:
            self.ignored['before_start'] += not self.started
            return
        if msg.failure and msg.robot_id == robot_id:
            # the robot's controller raised: it held still, and a run in which a robot could not
            # decide is no result
            self.fail(' '.join(str(msg.failure).split())[:300])
            return
        try:
            cmd = convert(msg)
            why = validation.check_command(cmd, self.config.robots, self.config.grid)
            if why is None and cmd.robot_id != robot_id:
                why = f'claims robot_id {cmd.robot_id}'
        except Exception as e:  # a malformed message must never take the world down
            why = f'unreadable ({e})'
        if why:
            self.rejected['command'] += 1
            warn_limited(self, f'command on /robot_{robot_id}/command dropped: {why}')
            return
        if self.mode == 'realtime':
            self.barrier.commands[robot_id] = cmd
            return
        if self.barrier.add_command(cmd, msg.outbox_count):
            self._maybe_advance()
        elif cmd.step == self.world.step and robot_id in self.barrier.active:
            self.ignored['command_duplicate'] += 1
        else:
            self.ignored['command_stale'] += 1

    def on_outbox(self, robot_id, message):
        """A robot's peer message, from the radio node: held for its step's barrier."""
        if not self.started:
            # an honest robot sends only in answer to an observation: this is the history of a
            # robot that served a previous world (transient local), replayed on matching
            self.ignored['before_start'] += 1
            return
        if self.mode == 'realtime':
            box = self.barrier.outbox.setdefault(robot_id, {})
            box[(message.step, message.seq)] = message
            return
        if self.barrier.add_outbox(robot_id, message):
            self._maybe_advance()
        elif message.step < self.world.step:
            self.radio.reject('stale')
        elif message.step > self.world.step:
            # no honest robot is ahead of the world (it answers observations): count and say so
            self.radio.reject('stale')
            self.get_logger().warning(f'message on /robot_{robot_id}/outbox dropped: step {message.step} '
                                      f'is ahead of the world (step {self.world.step})',
                                      throttle_duration_sec=2.0)
        else:
            self.ignored['outbox_duplicate'] += 1   # a seq already in, or a robot not waited for

    # ---- dead robots (issue 14) --------------------------------------------------------------
    # A SIGKILLed robot and a SIGSTOPped one look the same to DDS: neither sends anything, and both
    # keep their participant, writers and matches until the participant's lease expires (Fast DDS:
    # 20 s, measured; a liveliness lease of 2 s on the command topic goes "not alive" after 2 s for
    # both). What tells them apart is the operating system: a stopped process still exists. Fast DDS
    # writes the creating process's id into every GUID (prefix bytes 2-3: host id, 4-5: the low 16
    # bits of the pid), so the world learns from discovery which local process holds robot i's
    # command writer, and a robot whose every such process is gone (no such pid, or a zombie) is
    # dead: lost at once. Anything uncertain (a robot on another host, another vendor's GUIDs, a
    # live process with those pid bits, a writer already forgotten) counts as alive: the robot is
    # then only late, and lost after lost_after deadlines as before. A spoofing peer can at worst
    # keep a dead robot "alive" (by naming a node 'robot' in its namespace), never make a live one dead.
    def _gid_host_pid(self, gid):
        g = bytes(gid)
        if len(g) < 6 or g[0:2] != b'\x01\x0f':          # eProsima's vendor id: the layout above
            return None
        return g[2:4], int.from_bytes(g[4:6], 'little')

    def _local_host_id(self):
        if self._host_id is None:
            me = os.getpid() & 0xFFFF
            for info in self.get_publishers_info_by_topic('/world/status'):
                hp = self._gid_host_pid(info.endpoint_gid)
                if hp and hp[1] == me and info.node_name == 'world':
                    self._host_id = hp[0]
        return self._host_id

    def robot_process_gone(self, i):
        """True only if robot i's command writers are all held by local processes that are gone."""
        host = self._local_host_id()
        if host is None:
            return False
        infos = [x for x in self.get_publishers_info_by_topic(f'/robot_{i}/command')
                 if x.node_name == 'robot' and x.node_namespace == f'/robot_{i}']
        if not infos:
            return False         # never seen, or forgotten after the lease: no evidence either way
        for info in infos:
            hp = self._gid_host_pid(info.endpoint_gid)
            if hp is None or hp[0] != host or _pid_bits_alive(hp[1]):
                return False
        return True

    def _check_gone(self):
        now = time.monotonic()
        if now - self._gone_checked < 0.25:
            return
        waited = now - self._step_published
        candidates = [i for i in self.barrier.missing() if i not in self.barrier.gone
                      and (waited >= self.gone_check_after or self.barrier.late_streak[i] > 0)]
        if not candidates:
            return
        self._gone_checked = now
        for i in candidates:
            if self.robot_process_gone(i) and self.barrier.give_up(i):
                self.get_logger().warning(f'step {self.world.step}: the process of robot {i} is gone: '
                                          f'lost now, not after {self.lost_after} late steps')
        if self.barrier.gone:
            self._maybe_advance()

    def _reask(self):
        now = time.monotonic()
        if now - self._step_published < REASK_PERIOD or now - self._reasked < REASK_PERIOD:
            return
        self._reasked = now
        for i in self.barrier.missing():
            if i in self.barrier.gone or i not in self._obs_msgs:
                continue
            # the message already sent, not a new observe(): observing again could draw noise
            self.pub_obs[i].publish(self._obs_msgs[i])
            self.reasks += 1

    def _maybe_advance(self):
        if self.barrier.ready():
            self._late_now = sorted(self.barrier.gone)
            self._advance()

    # ---- stepping ----------------------------------------------------------------------------
    def _advance(self):
        if self.finished:
            return
        step = self.world.step
        if self.mode == 'realtime':
            commands = {i: self.barrier.commands.get(i) for i in self.world.robot_ids}
            pairs = sorted(((i, msg) for i, box in self.barrier.outbox.items() for msg in box.values()),
                           key=lambda p: (p[0], p[1].step, p[1].seq))
            pairs = [(i, msg) for i, msg in pairs if msg.step <= step]
            self.barrier.outbox = {}
            late, lost, gone = [], [], set()
        else:
            gone = set(self.barrier.gone)
            commands, pairs, late, lost = self.barrier.close()
        events = []
        for i in late:
            events.append(Event(step=step, kind='robot_late', robot_id=i))
        for i in lost:
            self.world.mark_lost(i)
            events.append(Event(step=step, kind='robot_lost', robot_id=i))
            why = '(its process is gone)' if i in gone else f'after {self.lost_after} late steps'
            self.get_logger().warning(f'robot {i} lost {why}')
        rejoined = sorted(i for i in self._rejoining if i in self.barrier.lost) if self._rejoining else []
        positions = self.world.positions()
        if self.mode == 'realtime':
            # realtime robots answer whichever observation they last had: what they sent since the
            # last step is routed as this step's traffic
            pairs = [(i, replace(msg, step=step)) for i, msg in pairs]
        radio_events = self.radio.route(step, pairs, positions) or []
        world_events = self.world.apply(commands)
        for i in rejoined:
            # active again from the next step, where the world kept it (no longer held still)
            x, y = self.world.positions()[i]
            self.world.set_pose(i, x, y)
            self.barrier.rejoin(i)
            events.append(Event(step=step, kind='robot_joined', robot_id=i, x=float(x), y=float(y)))
            self.get_logger().info(f'robot {i} rejoined: waited for from step {step + 1}, at ({x:.1f}, {y:.1f})')
            self._rejoin_grace = True
        self._rejoining.clear()
        if lost or rejoined:
            self._publish_status(m.WorldStatus.RUNNING)   # robots_lost changed: say it now
        step_events = events + list(world_events) + list(radio_events)
        self.recorder.add_step(step_events)
        if step_events:
            self.pub_events.publish(conv.events_to_msg(step, step_events, self.step_ns))
        if self.world.step % self.status_period == 0 or self.world.done:
            self.radio_node.publish_stats(self.world.step)
        if self.world.done:
            self._finish('done')
            return
        self._publish_step()

    def _publish_step(self):
        step = self.world.step
        if self.pub_clock.get_subscription_count():
            # volatile: a step nobody hears is lost to nobody (a robot with use_sim_time subscribes)
            self._clock_msg.clock = conv.sim_time(step, self.step_ns)
            self.pub_clock.publish(self._clock_msg)
        # What people and recorders watch (truth, credits, markers, credit maps) is built only
        # for a subscriber: nobody's step should wait for it. These topics are latched, so one
        # skipped is marked stale and _tick sends the current one to a subscriber that comes
        # later (_publish_stale).
        if self.world.truth_version != self._truth_version:
            self._publish_truth(only_watched=True)
        if step % self.publish_period == 0:
            self._publish_credits(only_watched=True)
            self._publish_visualization(only_watched=True)
        if step % self.status_period == 0:
            self._publish_status(m.WorldStatus.RUNNING)
        deliveries = self.radio.deliveries(step)
        self.radio_node.publish_inboxes(deliveries)
        for i in sorted(self.barrier.active):
            self._publish_observation(i, len(deliveries.get(i, ())))
        self._step_published = self._reasked = time.monotonic()
        timeout = max(self.lockstep_timeout, REJOIN_GRACE) if self._rejoin_grace else self.lockstep_timeout
        self._rejoin_grace = False
        self._step_deadline = self._step_published + timeout

    def _publish_observation(self, i, inbox_count=None, done=False):
        if inbox_count is None:
            inbox_count = self.radio.inbox_count(i, self.world.step)
        obs = self.world.observe(i, inbox_count)
        # the CDR bytes rclpy would serialize (conversions.observation_to_cdr): publishing a
        # message object costs its conversion and serialization, about 50 µs, on every step
        data = conv.observation_to_cdr(obs, self.step_ns, done)
        self._obs_msgs[i] = data
        self.pub_obs[i].publish(data)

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
        self._publish_truth()
        self._publish_credits()
        self._publish_visualization()
        self._publish_status(m.WorldStatus.FINISHED)
        wall = time.monotonic() - (self._t_start or time.monotonic())
        self.get_logger().info(
            f'run finished ({why}) at step {self.world.step}: rescued {summary["rescued"]}/'
            f'{summary["survivors"]}, eliminated {summary["eliminated"]}, {wall:.1f} s')

    def write_output(self, why='interrupted'):
        """Write the run's files (summary.json last) however it ended; why is the summary's `ended`."""
        wall = time.monotonic() - (self._t_start or time.monotonic())
        extra = dict(engine='ros', noise=self.config.noise, scenario=self.config.scenario,
                     seed=self.config.seed, robots=self.config.robots, ended=why,
                     wall_s=round(wall, 3),
                     steps_per_s=round(self.world.step / wall, 1) if wall > 0 else 0.0,
                     radio=dict(self.radio.counters), rejected=dict(self.rejected),
                     ignored=dict(self.ignored), reasks=self.reasks, radio_pending=self.radio.pending(),
                     robots_lost=sorted(self.barrier.lost),
                     **({'failure': self.failure} if self.failure else {}),
                     controllers={str(k): v for k, v in sorted(self.joined.items())})
        if self.output_dir:
            summary = self.recorder.write(self.output_dir, **extra)
        else:
            summary = self.recorder.summary(**extra)
        self.output_written = True
        return summary

    # ---- latched / periodic publications -----------------------------------------------------
    def _publish_description(self):
        d = self.world.description()
        msg = m.WorldDescription()
        msg.header.stamp = conv.sim_time(0, self.step_ns)
        msg.header.frame_id = conv.FRAME
        msg.seed = self.config.seed
        msg.width = msg.height = self.config.size
        msg.area_size = self.config.area_size
        msg.grid_rows = msg.grid_cols = self.config.grid
        msg.noise_mode = self.config.noise
        msg.scenario = self.config.scenario
        msg.max_steps = self.config.max_steps
        msg.comm_range = float(self.config.comm_range)
        msg.detection_radius = float(self.config.detection_radius)
        msg.robot_ids = list(self.world.robot_ids)
        msg.robot_types = list(self.world.robot_types)
        msg.robot_start = [conv._point(x, y) for x, y in (self.world.positions()[i] for i in self.world.robot_ids)]
        msg.obstacles = [conv._point(x, y) for x, y in d['obstacles']]
        msg.parameters = self.config.as_params()
        self.pub_description.publish(msg)

    def _watched(self, name, pubs, only_watched):
        """False (and `name` marked stale) if only_watched and none of pubs has a subscriber."""
        if only_watched and not any(p.get_subscription_count() for p in pubs):
            self._stale.add(name)
            return False
        self._stale.discard(name)
        return True

    def _publish_stale(self):
        """The current truth, credits and visualization to a subscriber that came after they were
        skipped for want of one (latched topics: a late subscriber gets the current state)."""
        if 'truth' in self._stale and self.pub_truth.get_subscription_count():
            self._publish_truth()
        if 'credits' in self._stale and self.pub_credits.get_subscription_count():
            self._publish_credits()
        if 'viz' in self._stale and any(p.get_subscription_count() for p in self._viz_pubs):
            self._publish_visualization()

    def _publish_truth(self, only_watched=False):
        self._truth_version = self.world.truth_version
        if not self._watched('truth', (self.pub_truth,), only_watched):
            return
        msg = m.GroundTruth()
        msg.header.stamp = conv.sim_time(self.world.step, self.step_ns)
        msg.header.frame_id = conv.FRAME
        msg.step = self.world.step
        msg.survivors = [m.SurvivorState(id=s.id, position=conv._point(s.x, s.y), survivor_type=s.type,
                                         elimination_step=s.elimination_step, state=s.state,
                                         rescued_by=s.rescued_by, end_step=s.end_step)
                         for s in self.world.survivors]
        msg.true_credit = array('d', self.world.true_credit.ravel().astype(np.float64).tobytes())
        self.pub_truth.publish(msg)

    def _publish_credits(self, only_watched=False):
        if not self._watched('credits', (self.pub_credits,), only_watched):
            return
        msg = m.AreaCredits()
        msg.header.stamp = conv.sim_time(self.world.step, self.step_ns)
        msg.header.frame_id = conv.FRAME
        msg.step = self.world.step
        msg.rows, msg.cols = self.world.noisy_credit.shape
        msg.credit = array('d', self.world.noisy_credit.ravel().astype(np.float64).tobytes())
        msg.elimination = [int(v) for v in self.world.elimination_left().ravel()]
        self.pub_credits.publish(msg)

    def _publish_visualization(self, only_watched=False):
        """Markers and credit maps of the current step (every publish_period steps and at the end)."""
        if not self._watched('viz', self._viz_pubs, only_watched):
            return
        stamp = conv.sim_time(self.world.step, self.step_ns)
        area = self.config.area_size
        self.pub_markers.publish(self._markers.update(self.world.survivors, self.world.positions(), stamp))
        self.pub_true_map.publish(viz.credit_grid(self.world.true_credit, area, stamp))
        self.pub_noisy_map.publish(viz.credit_grid(self.world.noisy_credit, area, stamp))

    def _publish_status(self, state):
        now = time.monotonic()
        s = self.world.summary()
        msg = m.WorldStatus()
        msg.header.stamp = conv.sim_time(self.world.step, self.step_ns)
        msg.header.frame_id = conv.FRAME
        msg.step = self.world.step
        msg.state = state
        msg.robots_joined = len(self.joined)
        msg.robots_expected = self.config.robots
        msg.survivors = s['survivors']
        msg.rescued = s['rescued']
        msg.eliminated = s['eliminated']
        msg.alive = s['alive']
        dt = now - self._t_status
        msg.steps_per_s = float((self.world.step - self._step_status) / dt) if dt > 0 else 0.0
        self._t_status, self._step_status = now, self.world.step
        msg.robots_late = list(self._late_now)
        msg.robots_lost = sorted(self.barrier.lost)
        self.pub_status.publish(msg)
        if self.output_dir:
            # the launcher (engine_ros) shows this as its progress line without joining the graph
            os.makedirs(self.output_dir, exist_ok=True)
            write_progress(os.path.join(self.output_dir, 'progress.json'), json.dumps(
                {'step': msg.step, 'state': int(state), 'rescued': msg.rescued, 'eliminated': msg.eliminated,
                 'alive': msg.alive, 'max_steps': self.config.max_steps, 'steps_per_s': round(msg.steps_per_s, 1)}))


class RadioNode(Node):
    """The radio: carries peer messages from outboxes to the inboxes of robots within range."""

    def __init__(self, world_node, **kwargs):
        super().__init__('radio', **kwargs)
        self.world_node = world_node
        self.radio = world_node.radio
        robots = world_node.config.robots
        self.pub_inbox_k, self.pub_inbox_h, self.sub_out_k, self.sub_out_h = {}, {}, {}, {}
        inbox_qos = peer_writer_qos(robots)
        for i in world_node.world.robot_ids:
            ns = f'/robot_{i}'
            self.pub_inbox_k[i] = self.create_publisher(m.KnowledgeShare, f'{ns}/inbox/knowledge', inbox_qos)
            self.pub_inbox_h[i] = self.create_publisher(m.Help, f'{ns}/inbox/help', inbox_qos)
            self.sub_out_k[i] = self.create_subscription(
                m.KnowledgeShare, f'{ns}/outbox/knowledge',
                lambda data, i=i: self._on_knowledge_raw(i, data), PEER_QOS, raw=True)
            self.sub_out_h[i] = self.create_subscription(
                m.Help, f'{ns}/outbox/help', lambda msg, i=i: self._on_outbox(i, msg, conv.help_from_msg), PEER_QOS)
        self.robots = robots
        c = world_node.config
        self.map_limits = (c.size, c.grid)   # what validation checks positions against
        self.pub_stats = self.create_publisher(m.RadioStats, '/radio/stats', LATCHED_QOS)

    def _on_knowledge_raw(self, robot_id, data):
        """As WorldNode._on_command_raw: another robot's sender id or a past step is refused from
        the first bytes (a flood's KnowledgeShare of 70 cells takes about 1 ms to deserialize)."""
        wn = self.world_node
        if wn.started and not wn.finished and wn.mode == 'lockstep':
            head = peek_after_header(data, '<IIi')
            if head is not None:
                step, _, sender = head
                if 0 <= sender < self.robots and sender != robot_id:
                    self.radio.reject('spoofed')
                    warn_limited(self, f'message on /robot_{robot_id}/outbox claims sender {sender}: rejected')
                    return
                if sender == robot_id and step < wn.world.step:
                    self.radio.reject('stale')
                    return
        # read with numpy (conversions.knowledge_from_cdr: a large share costs a tenth of
        # rclpy's take); anything it does not recognise takes rclpy's path, as before
        message = conv.knowledge_from_cdr(data)
        if message is not None:
            self._on_outbox(robot_id, message, _as_is)
            return
        try:
            msg = deserialize_message(data, m.KnowledgeShare)
        except Exception as e:  # never die on a peer's message
            self.radio.reject('malformed')
            warn_limited(self, f'message on /robot_{robot_id}/outbox dropped: unreadable ({type(e).__name__})')
            return
        self._on_outbox(robot_id, msg, conv.knowledge_from_msg)

    def _on_outbox(self, robot_id, msg, convert):
        try:
            message = convert(msg)
            why = validation.check_peer(message, self.robots, *self.map_limits)
        except Exception as e:  # never die on a peer's message
            why, message = f'unreadable ({e})', None
        if why:
            self.radio.reject('malformed')
            warn_limited(self, f'message on /robot_{robot_id}/outbox dropped: {why}')
            return
        if message.sender_id != robot_id:
            self.radio.reject('spoofed')
            warn_limited(self, f'message on /robot_{robot_id}/outbox claims sender {message.sender_id}: rejected')
            return
        self.world_node.on_outbox(robot_id, message)

    def publish_inboxes(self, deliveries):
        """Publish the radio's deliveries of a step, each on its receiver's inbox topic."""
        ns = self.world_node.step_ns
        # the radio delivers one copy object to every receiver in range (Radio.route): it is
        # converted once, not once per receiver; a share goes as the CDR bytes rclpy would make
        # of it (conversions.knowledge_to_cdr), without a Python message per mask cell
        built = {}
        for i in sorted(deliveries):
            for message in deliveries[i]:
                share = isinstance(message, KnowledgeShare)
                msg = built.get(id(message))
                if msg is None:
                    msg = built[id(message)] = (conv.knowledge_to_cdr(message, ns) if share
                                                else conv.help_to_msg(message, ns))
                (self.pub_inbox_k if share else self.pub_inbox_h)[i].publish(msg)

    def publish_stats(self, step):
        """Publish the radio's counters (latched /radio/stats)."""
        c = self.radio.counters
        msg = m.RadioStats(step=step, delivered=c['delivered'], out_of_range=c['out_of_range'], lost=c['lost'],
                           rejected_spoofed=c['rejected_spoofed'], rejected_malformed=c['rejected_malformed'],
                           rejected_stale=c['rejected_stale'])
        msg.header.stamp = conv.sim_time(step, self.world_node.step_ns)
        msg.header.frame_id = conv.FRAME
        self.pub_stats.publish(msg)


def main(args=None):
    """The `world` executable: the world and radio nodes in one process until the run ends."""
    # The world handles SIGINT and SIGTERM itself: after one it must still publish (tell every
    # robot that the run ended, with a done observation) and write its output with
    # ended=interrupted; rclpy's own handler would shut the context down before that.
    init_or_exit('world', args, signal_handler_options=SignalHandlerOptions.NO)
    node = build_or_exit('world', WorldNode)
    received = []

    def on_signal(signum, frame):
        received.append(signum)
        if len(received) > 1:
            raise KeyboardInterrupt   # a second signal: leave at once (output written in finally)

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    # EventsExecutor is 4x faster than SingleThreadedExecutor here; spin_once in a loop (not spin())
    # so that a signal ends it (ROS2_JAZZY_ON_PIP.md).
    executor = EventsExecutor() if node.get_parameter('executor').value == 'events' else SingleThreadedExecutor()
    executor.add_node(node)
    executor.add_node(node.radio_node)
    try:
        while rclpy.ok() and not node.finished and not received:
            executor.spin_once(timeout_sec=0.1)
        if received and not node.finished:
            node.interrupted = True
            node.get_logger().warning(f'{signal.Signals(received[0]).name} at step {node.world.step}: ending the run '
                                      f'(robots are told it ended, output written)')
            node._finish('interrupted')
        # let the final observations and status reach the robots before the publishers go: a
        # reliable publisher that exits at once loses what was not acknowledged yet (a recorder or
        # monitor then misses the end of the run)
        end = time.monotonic() + 1.0
        while rclpy.ok() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        # the done observation is what ends a robot: a robot that never gets it waits for a
        # restarted world for ever. A starved robot process on a loaded machine can take seconds
        # to acknowledge it (CI saw one miss a 2 s budget), so these get 10 s of their own.
        end = time.monotonic() + 10.0
        unacked = [i for i, pub in sorted(node.pub_obs.items())
                   if not pub.wait_for_all_acked(Duration(seconds=max(0.0, end - time.monotonic())))]
        if unacked:
            node.get_logger().warning(f'robots {unacked} did not acknowledge the end of the run in 10 s: '
                                      f'they keep waiting for a world (stop them by hand)')
        end = time.monotonic() + 2.0   # at most 2 s more, whatever the other subscribers do
        for n in (node, node.radio_node):
            for pub in n.publishers:
                left = end - time.monotonic()
                if left <= 0 or not pub.wait_for_all_acked(Duration(seconds=left)):
                    break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # nothing cuts the output or the teardown short now (a hung teardown still gets SIGKILL)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        if not node.output_written:       # never finished, or a signal cut _finish short
            node.write_output(node.ended or 'interrupted')
        executor.shutdown()
        node.radio_node.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
