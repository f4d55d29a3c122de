"""Bags of a swarm: `caepso record` writes one, `caepso report BAG` reads one offline.

  caepso record -o BAG [--topics REGEX] [--duration S]
  caepso report BAG [--out DIR]

`record` is what `ros2 bag record -e REGEX -o BAG` does on a machine with ROS 2 Jazzy from apt,
for machines without rosbag2 (the PyPI setup): a standard rosbag2 bag (metadata.yaml version 9,
one MCAP file) written with rosbags from the raw serialized messages (rclpy subscriptions with
raw=True, nothing is decoded or re-encoded). It polls the graph for topics matching REGEX (default
launch_scripts.swarm.swarm_topics(): every topic of a swarm) and subscribes each one, once it has
a publisher, with a QoS compatible with what its publishers offer: reliable and transient local
when they all are, so the latched /world/description and /world/ground_truth published before
the recorder started are in the bag. Each topic's offered QoS is stored in the bag (as
`ros2 bag record` stores it), so `ros2 bag play` republishes latched topics latched. Messages are
stamped with the wall time they were received (the default of `ros2 bag record`); their headers
carry the sim time of their step. It stops on Ctrl-C / SIGTERM, after --duration seconds, or
once /world/status says FINISHED (after --drain seconds for the last messages), and always closes
the bag properly (metadata.yaml is written last).

What a bag holds depends on the QoS the swarm offers, as with `ros2 bag record`: the latched
world topics (depth 1) and /world/events (depth 1000) reach a recorder that subscribes late, so
the summary and the event log of a run are complete; the per-robot lockstep topics keep only 10
messages, so a recorder that subscribes late or falls behind (all cores busy with the swarm) misses
some observations; the report then takes those positions from the robots' paths where they have
them.

`report` reads a bag with rosbags.highlevel.AnyReader (no ROS running) and writes into DIR
(default BAG/report):
  summary.json       the keys of the run's summary.json that topics carry (summary_from_messages)
  events.jsonl       the run's event log, line for line as the world writes it
  trajectories.npz   positions[step, robot, 2] from /robot_<i>/observation, for steps without a
                     recorded observation from the robot's latched /robot_<i>/path (a pose every
                     path_period steps), NaN where neither has one; robot_ids, robot_types,
                     obstacles, survivors, like the run's own
  trajectories.png   the trajectory figure (launch_scripts.plots), gaps drawn as straight lines
"""
import glob
import importlib
import json
import os
import re
import signal
import sys
import time
from pathlib import Path

import numpy as np

from . import summary_from_messages as sfm

STATUS_TOPIC = '/world/status'
FINISHED = 2   # WorldStatus.FINISHED
OBSERVATION = re.compile(r'^/robot_([0-9]+)/observation$')
PATH = re.compile(r'^/robot_([0-9]+)/path$')
ROBOT_STEP_NS = 100_000_000   # the robot node stamps its messages with step * 0.1 s (robot_node.step_ns)
REPORT_TOPICS = ('/world/description', '/world/ground_truth', '/world/events', '/world/status',
                 '/radio/stats')


# ---- types and QoS ------------------------------------------------------------------------------

def typestore():
    """rosbags' Jazzy types plus every caepso_msgs message, registered from the installed .msg files."""
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    register_package(store, 'caepso_msgs')
    return store


def register_package(store, package):
    """Register every msg/*.msg of an installed package (share/<package>/msg) in a rosbags store."""
    from ament_index_python.packages import get_package_share_directory
    from rosbags.typesys import get_types_from_msg
    types = {}
    for path in sorted(glob.glob(os.path.join(get_package_share_directory(package), 'msg', '*.msg'))):
        types.update(get_types_from_msg(Path(path).read_text(), f'{package}/msg/{Path(path).stem}'))
    store.register(types)
    return sorted(types)


def message_class(type_name):
    """The Python class of 'pkg/msg/Name' (what rosidl_runtime_py.utilities.get_message does)."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def _qos_time(duration):
    ns = duration.nanoseconds
    return ns // 1_000_000_000, ns % 1_000_000_000


def offered_qos(profile):
    """An rclpy QoSProfile (as a publisher offers it) as a rosbags Qos for metadata.yaml."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=QosTime(*_qos_time(profile.deadline)), lifespan=QosTime(*_qos_time(profile.lifespan)),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=QosTime(*_qos_time(profile.liveliness_lease_duration)),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def subscription_qos(profiles):
    """A QoS that matches every offer: reliable / transient local only when all offers are.

    The depth is deep (1000) so that the history a transient-local publisher replays to a late
    subscriber, and bursts of several messages per step, are all kept until written.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


# ---- record -------------------------------------------------------------------------------------

def _make_recorder_node(writer, store, pattern, say):
    """The recorder node (made inside a function so that importing this module needs no rclpy)."""
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message

    class Recorder(Node):
        """Subscribes every matching topic raw and writes each message as it arrives."""

        def __init__(self):
            super().__init__('caepso_recorder')
            self.writer, self.store, self.pattern = writer, store, pattern
            self.topics = {}          # topic -> (connection, subscription)
            self.skipped = set()
            self.counts = {}
            self.finished_at = None
            self._status_cls = message_class('caepso_msgs/msg/WorldStatus')
            self._deserialize = deserialize_message
            self.create_timer(0.2, self.discover)
            self.discover()

        def discover(self):
            for topic, types in self.get_topic_names_and_types():
                if topic in self.topics or topic in self.skipped or not self.pattern.match(topic):
                    continue
                infos = self.get_publishers_info_by_topic(topic)
                if not infos:
                    continue   # only subscribers so far: its QoS offer is not known yet
                type_name = types[0]
                if type_name not in self.store.fielddefs:
                    try:
                        register_package(self.store, type_name.split('/')[0])
                    except Exception:
                        pass
                if type_name not in self.store.fielddefs:
                    self.skipped.add(topic)
                    say(f'skipping {topic}: type {type_name} is unknown')
                    continue
                profiles = [i.qos_profile for i in infos]
                conn = self.writer.add_connection(topic, type_name, typestore=self.store,
                                                  offered_qos_profiles=[offered_qos(p) for p in profiles])
                qos = subscription_qos(profiles)
                sub = self.create_subscription(message_class(type_name), topic,
                                               lambda raw, t=topic, c=conn: self.on_message(t, c, raw), qos,
                                               raw=True)
                self.topics[topic] = (conn, sub)
                self.counts[topic] = 0
                say(f'recording {topic} ({type_name}, {qos.reliability.name.lower()}, '
                    f'{qos.durability.name.lower()})')

        def on_message(self, topic, conn, raw):
            self.writer.write(conn, time.time_ns(), raw)
            self.counts[topic] += 1
            if topic == STATUS_TOPIC and self.finished_at is None:
                if self._deserialize(raw, self._status_cls).state == FINISHED:
                    self.finished_at = time.monotonic()
                    say('the run is FINISHED: draining')

    return Recorder()


def record(out, topics=None, duration=None, drain=1.0, stop_on_finish=True, say=print):
    """Record the matching topics into the new bag directory `out`; returns {topic: messages}."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rosbags.rosbag2 import StoragePlugin, Writer
    from .swarm import swarm_topics

    try:
        pattern = re.compile(topics or swarm_topics())
    except re.error as e:
        raise ValueError(f'invalid --topics {topics!r}: {e}')
    if os.path.exists(out):
        raise FileExistsError(f'{out} exists already: a bag is written into a new directory')
    store = typestore()
    writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    rclpy.init(args=['caepso_record'])
    writer.open()
    node = None
    executor = EventsExecutor()   # keeps up better than SingleThreadedExecutor under a busy swarm
    t0 = time.monotonic()
    try:
        node = _make_recorder_node(writer, store, pattern, say)
        executor.add_node(node)
        say(f'recording topics matching {pattern.pattern} into {out} (Ctrl-C to stop)')
        # spin_once in a loop: SIGINT/SIGTERM shut the context down and end it
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
            now = time.monotonic()
            if duration is not None and now - t0 >= duration:
                break
            if stop_on_finish and node.finished_at is not None and now - node.finished_at >= drain:
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # no callback may write while the bag closes
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        counts = dict(node.counts) if node is not None else {}
        try:
            executor.shutdown()
            if node is not None:
                node.destroy_node()
        finally:
            writer.close()
            rclpy.try_shutdown()
            signal.signal(signal.SIGINT, signal.default_int_handler)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
    say(f'bag {out}: {sum(counts.values())} messages on {len(counts)} topics')
    return counts


def record_command(a):
    """`caepso record` (arguments from cli.build_parser)."""
    record(a.output, topics=a.topics, duration=a.duration, drain=a.drain,
           say=lambda text: print(f'caepso record: {text}', flush=True))
    return 0


# ---- report -------------------------------------------------------------------------------------

def is_bag(path):
    return os.path.isfile(os.path.join(path, 'metadata.yaml'))


def read_bag(bag):
    """(RunSummary, {robot_id: {step: (x, y)}}) of a bag, read offline with rosbags."""
    from rosbags.highlevel import AnyReader
    run = sfm.RunSummary()
    feed = {'/world/description': (run.add_description, sfm.description_dict),
            '/world/ground_truth': (run.add_ground_truth, sfm.truth_dict),
            '/world/events': (run.add_events, sfm.events_dict),
            '/world/status': (run.add_status, sfm.status_dict),
            '/radio/stats': (run.add_radio, sfm.radio_dict)}
    positions, sampled = {}, {}
    with AnyReader([Path(bag)]) as reader:
        conns = [c for c in reader.connections
                 if c.topic in feed or OBSERVATION.match(c.topic) or PATH.match(c.topic)]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic in feed:
                add, convert = feed[conn.topic]
                add(convert(msg))
            elif PATH.match(conn.topic):
                poses = sampled.setdefault(int(PATH.match(conn.topic).group(1)), {})
                for pose in msg.poses:
                    t = pose.header.stamp
                    poses[round((t.sec * 1_000_000_000 + t.nanosec) / ROBOT_STEP_NS)] = (
                        float(pose.pose.position.x), float(pose.pose.position.y))
            else:
                positions.setdefault(int(msg.robot_id), {})[int(msg.step)] = (float(msg.position.x),
                                                                              float(msg.position.y))
    # a step whose observation is not in the bag: the robot's path has a pose every path_period steps
    for rid, poses in sampled.items():
        own = positions.setdefault(rid, {})
        for step, xy in poses.items():
            own.setdefault(step, xy)
    return run, positions


def trajectories(run, positions):
    """The arrays of a run's trajectories.npz, from what a bag holds."""
    d = run.description_msg or {}
    ids = list(d.get('robot_ids') or sorted(positions))
    steps = max([run.summary().get('steps_run', 0)] + [max(p) for p in positions.values() if p])
    pos = np.full((steps + 1, len(ids), 2), np.nan)
    for k, rid in enumerate(ids):
        for step, xy in positions.get(rid, {}).items():
            pos[step, k] = xy
    truth = run.truth['survivors'] if run.truth else []
    survivors = np.array([[s['x'], s['y'], s['type'], s['elimination_step'], s['state'], s['rescued_by'],
                           s['end_step']] for s in truth], dtype=np.float64).reshape(-1, 7)
    obstacles = np.asarray(d.get('obstacles', []), dtype=np.float64).reshape(-1, 2).astype(np.int64)
    return dict(positions=pos, robot_ids=np.asarray(ids), robot_types=np.asarray(d.get('robot_types', [])),
                obstacles=obstacles, survivors=survivors)


def interpolated(positions):
    """positions with the NaN steps between two known ones filled linearly (for drawing only)."""
    out = positions.copy()
    steps = np.arange(len(positions))
    for k in range(positions.shape[1]):
        known = ~np.isnan(positions[:, k, 0])
        if known.sum() < 2:
            continue
        inside = (steps >= steps[known][0]) & (steps <= steps[known][-1])
        for c in (0, 1):
            out[inside, k, c] = np.interp(steps[inside], steps[known], positions[known, k, c])
    return out


def report(bag, out_dir=None):
    """Write summary.json, events.jsonl, trajectories.npz/.png of a bag into out_dir; returns the summary."""
    from world_sim.recorder import write_atomic
    out_dir = out_dir or os.path.join(bag, 'report')
    run, positions = read_bag(bag)
    os.makedirs(out_dir, exist_ok=True)
    summary = run.summary()
    write_atomic(os.path.join(out_dir, 'events.jsonl'),
                 ''.join(json.dumps(e, sort_keys=True) + '\n' for e in run.events()))
    traj = trajectories(run, positions)
    np.savez_compressed(os.path.join(out_dir, 'trajectories.npz'), **traj)
    d = run.description_msg or {}
    from .plots import save_trajectories
    save_trajectories(dict(traj, positions=interpolated(traj['positions'])), os.path.join(out_dir, 'trajectories.png'),
                      title=f'bag {os.path.basename(os.path.abspath(bag))}, seed {d.get("seed", "?")}')
    write_atomic(os.path.join(out_dir, 'summary.json'), json.dumps(summary, indent=2, sort_keys=True) + '\n')
    if not run.finished:
        print(f'caepso report: {bag}: the run does not finish in this bag; the summary covers what it holds',
              file=sys.stderr)
    return summary, out_dir


def report_command(a):
    """`caepso report BAG [--out DIR]`."""
    s, out = report(a.dir, getattr(a, 'out', None))
    print(f'rescued {s.get("rescued")}/{s.get("survivors")}, eliminated {s.get("eliminated")}, '
          f'steps {s.get("steps_run")}, collisions {s.get("collisions")}')
    print(f'output: {out}/summary.json, events.jsonl, trajectories.npz, trajectories.png')
    return 0
