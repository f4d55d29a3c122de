"""Bags of a swarm: `caepso record` writes one, `caepso report BAG` reads one offline.

  caepso record -o BAG [--topics REGEX] [--duration S] [--drain S]
  caepso report BAG [--out DIR]
  (caepso play BAG: launch_scripts.play, on open_bag below)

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
--drain seconds (for the last messages) after the run is FINISHED, and always closes the bag
properly (metadata.yaml is written last). FINISHED means what the monitor believes
(summary_from_messages: a FINISHED status confirmed by the ground truth of its step, the world's
end rule, nothing later), never one status message, which anyone on the domain can publish. The
bag is what rosbag2 Jazzy writes (bag_writer): type hashes and offered QoS in the MCAP channels,
`ros_distro: jazzy`, chunk CRCs.

What a bag holds depends on the QoS the swarm offers, as with `ros2 bag record`: the latched
world topics (depth 1) and /world/events (depth 1000) reach a recorder that subscribes late, so
the summary and the event log of a run are complete; the per-robot lockstep topics keep only 10
messages, so a recorder that subscribes late or falls behind (all cores busy with the swarm) misses
some observations; the report then takes those positions from the robots' paths where they have
them.

`report` opens a bag with open_bag (every check of metadata.yaml and of each MCAP record first: a
missing, damaged or foreign bag is one BagError line, exit 2; a file cut before its footer is read
up to its last whole record and said to be truncated; a bag without metadata.yaml, as a killed
recorder leaves it, is rebuilt from its MCAP file and said to be), reads its messages by the same
checked scan, one chunk at a time, and decodes them with rosbags' types from the bag's own schemas
(no ROS running; a swarm topic's schema must be this workspace's definition), exits 0 for a
finished run and 1 (`partial:`) for a bag without one, and writes into DIR (default BAG/report):
  summary.json       the keys of the run's summary.json that topics carry (summary_from_messages)
  events.jsonl       the run's event log, line for line as the world writes it
  trajectories.npz   positions[step, robot, 2] from /robot_<i>/observation, for steps without a
                     recorded observation from the robot's latched /robot_<i>/path (a pose every
                     path_period steps), NaN where neither has one; robot_ids, robot_types,
                     obstacles, survivors, like the run's own
  trajectories.png   the trajectory figure (launch_scripts.plots), gaps drawn as straight lines
"""
import errno
import glob
import importlib
import json
import math
import os
import re
import signal
import sys
import time
import zlib
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import summary_from_messages as from_messages

OBSERVATION = re.compile(r'^/robot_([0-9]+)/observation$')
PATH = re.compile(r'^/robot_([0-9]+)/path$')
ROBOT_STEP_NS = 100_000_000   # the robot node stamps its messages with step * 0.1 s (robot_node.step_ns)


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


# ---- writing: a rosbag2 bag as rosbag2 Jazzy writes it -------------------------------------------

ROS_DISTRO = 'jazzy'   # the types are Jazzy's (typestore()); rosbag2 writes $ROS_DISTRO here
CHUNK_SECONDS = 1.0    # a recording is on disk up to this long ago (bag_writer)


def bag_writer(out):
    """A rosbags Writer (version 9, MCAP) whose bag says what rosbag2 Jazzy's would.

    rosbags alone writes `ros_distro: rosbags`, MCAP channels with only `offered_qos_profiles`,
    and chunks without a CRC. rosbag2 Jazzy (rosbag2_storage_mcap) puts `offered_qos_profiles` and
    `topic_type_hash` (RIHS01) in each channel's metadata, `ros_distro: jazzy` in metadata.yaml and
    in the MCAP's rosbag2 metadata record, and a CRC on every chunk (so corruption is found).
    """
    from io import BytesIO
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.storage_mcap import (Channel, McapWriter, write_channel, write_record, write_string,
                                              write_uint32, write_uint64)

    class JazzyMcapWriter(McapWriter):
        # a chunk is closed and flushed to the file at least every CHUNK_SECONDS (rosbags closes
        # one at 1 MiB only): a recorder killed mid-run leaves what it wrote up to then readable
        _chunk_opened = None

        def write(self, connection, timestamp, data):
            super().write(connection, timestamp, data)
            now = time.monotonic()
            if self._chunk_opened is None:
                self._chunk_opened = now
            if self.chunk.msgs and now - self._chunk_opened >= CHUNK_SECONDS:
                self.close_chunk()
                self.bio.flush()

        def add_connection(self, connection, offered_qos_profiles):
            metadata = BytesIO()
            for key, value in (('offered_qos_profiles', offered_qos_profiles),
                               ('topic_type_hash', connection.digest)):
                write_string(metadata, key)
                write_string(metadata, value)
            self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                         connection.ext.serialization_format, metadata.getvalue()))
            self.channel_stats[connection.id] = 0
            write_channel(self.chunk.bio, self.channels[-1], self.schemas)

        def close_chunk(self):
            # McapWriter.close_chunk with the chunk's CRC (the MCAP spec's uncompressed_crc)
            raw = self.chunk.bio.getvalue()
            rec = BytesIO()
            write_uint64(rec, self.chunk.message_start_time)
            write_uint64(rec, self.chunk.message_end_time)
            write_uint64(rec, len(raw))
            write_uint32(rec, zlib.crc32(raw))
            compressed = self.compressor(raw)
            write_string(rec, self.compression)
            write_uint64(rec, len(compressed))
            rec.write(compressed)
            chunk_start = self.bio.tell()
            write_record(self.bio, 0x06, rec)
            chunk_end = self.bio.tell()
            offsets = []
            for cid, msgs in self.chunk.msgs.items():
                offsets.append((cid, self.bio.tell()))
                rec = BytesIO()
                rec.write(cid.to_bytes(2, 'little'))
                write_uint32(rec, len(msgs) * 16)
                for ts, offset in msgs:
                    write_uint64(rec, ts)
                    write_uint64(rec, offset)
                write_record(self.bio, 0x07, rec)
            rec = BytesIO()
            write_uint64(rec, self.chunk.message_start_time)
            write_uint64(rec, self.chunk.message_end_time)
            write_uint64(rec, chunk_start)
            write_uint64(rec, chunk_end - chunk_start)
            write_uint32(rec, len(offsets) * 10)
            for cid, offset in offsets:
                rec.write(cid.to_bytes(2, 'little'))
                write_uint64(rec, offset)
            write_uint64(rec, self.bio.tell() - chunk_end)
            write_string(rec, self.compression)
            write_uint64(rec, len(compressed))
            write_uint64(rec, len(raw))
            self.chunks.append(rec)
            self.chunk = type(self.chunk)(2**63 - 1, 0, BytesIO(), defaultdict(list))
            self._chunk_opened = time.monotonic()

        def close(self, version, metadata):
            super().close(version, _with_distro(metadata))

    class JazzyWriter(Writer):
        STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: JazzyMcapWriter}

        def close(self):
            # Writer.close writes metadata.yaml last (tmp + rename); it is written to a side file
            # here and renamed into place with the distro set, so metadata.yaml still comes last
            final, self.metapath = self.metapath, self.metapath.with_name('.metadata.rosbags.yaml')
            try:
                super().close()
                text = _with_distro(self.metapath.read_text())
                tmp = final.with_suffix('.yaml.tmp')
                tmp.write_text(text)
                tmp.replace(final)
            finally:
                self.metapath.unlink(missing_ok=True)
                self.metapath = final

    return JazzyWriter(out, version=9, storage_plugin=StoragePlugin.MCAP)


def _with_distro(text):
    """metadata YAML (rosbags' own dump) with ros_distro set to ROS_DISTRO."""
    out, n = re.subn(r'(?m)^(\s*)ros_distro: rosbags$', rf'\g<1>ros_distro: {ROS_DISTRO}', text)
    if n != 1:
        raise RuntimeError('rosbags wrote no ros_distro line: the bag writer needs updating')
    return out


# ---- record -------------------------------------------------------------------------------------

def _topic_type_hash(infos, say, topic):
    """The RIHS01 hash the publishers advertise, if they all agree (rosbag2's rule), else ''."""
    hashes = {str(i.topic_type_hash) for i in infos if str(i.topic_type_hash).startswith('RIHS01_')}
    if len(hashes) > 1:
        say(f'{topic}: publishers disagree on the type hash ({", ".join(sorted(hashes))})')
    return hashes.pop() if len(hashes) == 1 else ''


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
            self.finished_at = None   # monotonic time the end of the run was believed
            self._told = set()
            # the end of the run is judged from the run's public messages, as the monitor does
            # (summary_from_messages: a FINISHED status alone is a claim, not the end)
            self.run = from_messages.RunSummary()
            self._feed = {
                '/world/description': ('caepso_msgs/msg/WorldDescription', self.run.add_description,
                                       from_messages.description_dict),
                '/world/ground_truth': ('caepso_msgs/msg/GroundTruth', self.run.add_ground_truth,
                                        from_messages.truth_dict),
                '/world/events': ('caepso_msgs/msg/WorldEvents', self.run.add_events, from_messages.events_dict),
                '/world/status': ('caepso_msgs/msg/WorldStatus', self.run.add_status, from_messages.status_dict),
                '/radio/stats': ('caepso_msgs/msg/RadioStats', self.run.add_radio, from_messages.radio_dict)}
            self._classes = {}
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
                msgdef, _ = self.store.generate_msgdef(type_name, ros_version=2)
                # the hash the publishers advertise, as rosbag2 records it; the local definition's
                # otherwise. Both are RIHS01 of the same .msg, so they agree (launch_scripts/test/test_bags.py)
                rihs01 = _topic_type_hash(infos, say, topic) or self.store.hash_rihs01(type_name)
                conn = self.writer.add_connection(topic, type_name, msgdef=msgdef, rihs01=rihs01,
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
            feed = self._feed.get(topic)
            if feed is None:
                return
            type_name, add, convert = feed
            try:
                cls = self._classes.get(type_name) or self._classes.setdefault(type_name, message_class(type_name))
                add(convert(self._deserialize(raw, cls)))
            except Exception:
                return   # unreadable (anyone may publish): recorded as it came, not believed
            self._check_finish()

        def _check_finish(self):
            finished = self.run.finished
            if finished and self.finished_at is None:
                self.finished_at = time.monotonic()
                say(f'the run is FINISHED at step {self.run.finish()["step"]} (confirmed by the ground truth): '
                    'draining')
            elif not finished and self.finished_at is not None:
                self.finished_at = None
                say('the FINISHED status is contradicted by later messages: recording on')
            claims = self.run.claims()
            # only what the run still keeps (RunSummary.MAX_CLAIMS): a flood of fakes grows nothing here
            self._told &= {(c['step'], c['rescued'], c['eliminated'], c['alive']) for c, _ in claims}
            for claim, why in claims:
                key = (claim['step'], claim['rescued'], claim['eliminated'], claim['alive'])
                # told once the run has moved past it (or its step's truth is in): not before, as
                # the confirming truth of an honest end may come just after the status
                if key not in self._told and (self.run.last_step > claim['step'] or (
                        self.run.truth is not None and self.run.truth['step'] >= claim['step'])):
                    self._told.add(key)
                    say(f'a FINISHED status of step {claim["step"]} is not believed ({why}): recording on')

    return Recorder()


def check_seconds(name, value, minimum_exclusive=False):
    """value as seconds: a finite number >= 0 (> 0 when minimum_exclusive); ValueError (one line) if not."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} {value!r} is not a number of seconds') from None
    if not math.isfinite(v) or v < 0 or (minimum_exclusive and v == 0):
        raise ValueError(f'{name} {value!r} must be a finite number of seconds '
                         f'{"> 0" if minimum_exclusive else ">= 0"}')
    return v


def record(out, topics=None, duration=None, drain=1.0, stop_on_finish=True, say=print):
    """Record the matching topics into the new bag directory `out`; returns {topic: messages}."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from caepso_common.spin import spin_until
    from .swarm import swarm_topics

    if duration is not None:
        duration = check_seconds('--duration', duration, minimum_exclusive=True)
    drain = check_seconds('--drain', drain)
    try:
        pattern = re.compile(topics or swarm_topics())
    except re.error as e:
        raise ValueError(f'invalid --topics {topics!r}: {e}')
    if os.path.exists(out):
        raise FileExistsError(f'{out} exists already: a bag is written into a new directory')
    store = typestore()
    writer = bag_writer(out)
    rclpy.init(args=['caepso_record'])
    writer.open()
    node = None
    executor = EventsExecutor()   # keeps up better than SingleThreadedExecutor under a busy swarm
    t0 = time.monotonic()
    try:
        node = _make_recorder_node(writer, store, pattern, say)
        executor.add_node(node)
        say(f'recording topics matching {pattern.pattern} into {out} (Ctrl-C to stop)')

        def recorded_enough():
            now = time.monotonic()
            return ((duration is not None and now - t0 >= duration)
                    or (stop_on_finish and node.finished_at is not None and now - node.finished_at >= drain))
        spin_until(executor, recorded_enough)   # or SIGINT/SIGTERM, which shut the context down
    except KeyboardInterrupt:
        pass
    finally:
        # no callback may write while the bag closes
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        counts = dict(node.counts) if node is not None else {}
        # the bag first, then the DDS teardown: that teardown can hang (ROS2_JAZZY_ON_PIP.md) until
        # the launcher's SIGKILL, which left a bag without its metadata.yaml (CI saw it). Callbacks
        # run only inside spin_once, so none writes after this
        try:
            writer.close()
        finally:
            try:
                executor.shutdown()
                if node is not None:
                    node.destroy_node()
            finally:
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


# ---- opening a bag (report and play) -------------------------------------------------------------

class BagError(ValueError):
    """A bag that cannot be read: one line for the user (caepso exits 2)."""


MCAP_MAGIC = b'\x89MCAP0\r\n'
METADATA_VERSIONS = range(1, 10)   # what rosbags reads (rosbag2 Jazzy writes 9)
# MCAP record opcodes (the ones read here; any other up to LAST_OPCODE, Data End, is skipped)
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
LAST_OPCODE = 0x0F
# the largest record, and the largest chunk once decompressed, read from a bag: its declared size is
# checked before anything is read or decompressed, and one chunk at a time is held. rosbag2 closes a
# chunk at 768 KiB and caepso record at 1 MiB (or a second); only a single message of more than
# this (none of a swarm's is near) would need more.
MAX_CHUNK_BYTES = 64 << 20
MAX_METADATA_BYTES = 16 << 20   # metadata.yaml: some hundred bytes a topic


@dataclass
class TopicInfo:
    """One topic of a bag as metadata.yaml lists it: name, type, message count, the QoS its
    publishers offered and the type hash."""
    name: str
    type: str
    count: int
    qos: list             # rosbags Qos of each publisher offer recorded
    type_hash: str = ''


class _Damaged(Exception):
    pass


class _Cut(Exception):
    pass


def _u16(b, o):
    return int.from_bytes(b[o:o + 2], 'little')


def _u32(b, o):
    return int.from_bytes(b[o:o + 4], 'little')


def _u64(b, o):
    return int.from_bytes(b[o:o + 8], 'little')


def _string(b, o):
    """(str, next offset) of an MCAP string (uint32 length + UTF-8) at o inside record b."""
    n = _u32(b, o)
    if o + 4 + n > len(b):
        raise _Damaged('a string runs past its record')
    try:
        return bytes(b[o + 4:o + 4 + n]).decode('utf-8', errors='strict'), o + 4 + n
    except UnicodeDecodeError:   # the summary section has no CRC: a flipped byte lands here
        raise _Damaged('a string is not UTF-8') from None


def _string_map(b, o):
    n = _u32(b, o)
    end, o, out = o + 4 + n, o + 4, {}
    if end > len(b):
        raise _Damaged('a map runs past its record')
    while o < end:
        k, o = _string(b, o)
        v, o = _string(b, o)
        out[k] = v
    return out, end


def _decompress(compression, data, size):
    """The chunk's data decompressed, never more than size + 1 bytes (size, already checked
    against MAX_CHUNK_BYTES, is what the chunk declares: a frame that inflates past it is cut
    there and found wrong by the length check, not decompressed whole)."""
    if compression == '':
        return bytes(data)
    if compression == 'zstd':
        from backports import zstd
        return zstd.ZstdDecompressor().decompress(data, max_length=size + 1)
    if compression == 'lz4':
        from lz4.frame import LZ4FrameDecompressor
        return LZ4FrameDecompressor().decompress(bytes(data), max_length=size + 1)
    raise _Damaged(f'unknown chunk compression {compression!r}')


def _open_inside(path):
    """The storage file opened for reading, never through a symlink (O_NOFOLLOW: one put there
    after the metadata check is refused too)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise _Damaged('it is a symbolic link: a bag is read from its own files only') from None
        raise
    return os.fdopen(fd, 'rb')


class McapScan:
    """One pass over an MCAP file: its schemas and channels, every record checked.

    complete: the file ends with a footer and the closing magic (as a writer leaves it on close).
    cut: the byte offset where an incomplete file stops making sense (a record that does not fit),
    None for a complete file. Anything inconsistent before that point (an unknown record, a chunk
    whose CRC, size or contents are wrong, a message of an unknown channel) is damage: _Damaged.
    """

    def __init__(self, path):
        import mmap
        self.path = path
        self.schemas, self.channels = {}, {}   # id -> (name, encoding, data) / (topic, schema_id, encoding, metadata)
        self.messages = 0
        self.counts = {}      # channel id -> messages
        self.times = None     # (first, last) log time of the messages
        self.cut = None
        with _open_inside(path) as f:
            size = os.fstat(f.fileno()).st_size
            if size == 0:
                raise _Damaged('the file is empty')
            if size < len(MCAP_MAGIC) or f.read(len(MCAP_MAGIC)) != MCAP_MAGIC[:size]:
                raise _Damaged('not an MCAP file (no MCAP magic at its start)')
            if size < len(MCAP_MAGIC) + 9:
                self.complete, self.cut = False, size
                return
            f.seek(0)
            with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                self.complete = size >= 8 + 9 + 20 + 8 and mm[size - 8:] == MCAP_MAGIC and mm[size - 37] == FOOTER
                self._scan(mm, size)

    def _scan(self, mm, size, yield_messages=False):
        for _ in self.records(mm, size, yield_messages):
            pass

    def records(self, mm, size, yield_messages=True):
        """Walk the file; yields (channel_id, log_time, data) of each message when asked."""
        pos = len(MCAP_MAGIC)
        first = True
        try:
            while True:
                if pos + 9 > size:
                    raise _Cut(pos)
                op, length = mm[pos], _u64(mm, pos + 1)
                if not 1 <= op <= LAST_OPCODE:
                    raise _Damaged(f'unknown record 0x{op:02x} at byte {pos}')
                if first and op != HEADER:
                    raise _Damaged('no MCAP header record')
                first = False
                body_at = pos + 9
                if length > MAX_CHUNK_BYTES:
                    raise _Damaged(f'a record of {length} bytes at byte {pos}: more than the {MAX_CHUNK_BYTES} '
                                   'bytes this reader takes')
                if body_at + length > size:
                    raise _Cut(pos)
                body = mm[body_at:body_at + length]
                if op == FOOTER:
                    if length != 20:
                        raise _Damaged(f'a footer of {length} bytes at byte {pos}')
                    rest = size - (body_at + length)
                    if rest < len(MCAP_MAGIC) and bytes(mm[body_at + length:]) == MCAP_MAGIC[:rest]:
                        raise _Cut(pos)
                    if rest != len(MCAP_MAGIC) or bytes(mm[body_at + length:]) != MCAP_MAGIC:
                        raise _Damaged(f'{rest} bytes after the footer at byte {pos}')
                    return
                if op == CHUNK:
                    yield from self._chunk(body, pos, yield_messages)
                else:
                    yield from self._record(op, body, pos, yield_messages)
                pos = body_at + length
        except _Cut as e:
            if self.complete:
                raise _Damaged(f'a record at byte {e.args[0]} runs past the end of the file') from None
            self.cut = e.args[0]

    def _record(self, op, body, pos, yield_messages):
        if op == SCHEMA:
            sid = _u16(body, 0)
            name, o = _string(body, 2)
            encoding, o = _string(body, o)
            n = _u32(body, o)
            if o + 4 + n > len(body):
                raise _Damaged(f'schema record at byte {pos} is inconsistent')
            try:
                self.schemas[sid] = (name, encoding, bytes(body[o + 4:o + 4 + n]).decode())
            except UnicodeDecodeError:
                raise _Damaged(f'schema record at byte {pos} is not UTF-8') from None
        elif op == CHANNEL:
            cid, sid = _u16(body, 0), _u16(body, 2)
            topic, o = _string(body, 4)
            encoding, o = _string(body, o)
            metadata, o = _string_map(body, o)
            if sid and sid not in self.schemas:
                raise _Damaged(f'channel {topic} at byte {pos} names an unknown schema {sid}')
            self.channels[cid] = (topic, sid, encoding, metadata)
        elif op == MESSAGE:
            if len(body) < 22:
                raise _Damaged(f'message record at byte {pos} is too short')
            cid = _u16(body, 0)
            if cid not in self.channels:
                raise _Damaged(f'message at byte {pos} on an unknown channel {cid}')
            self.messages += 1
            self.counts[cid] = self.counts.get(cid, 0) + 1
            stamp = _u64(body, 6)
            self.times = (min(self.times[0], stamp), max(self.times[1], stamp)) if self.times else (stamp, stamp)
            if yield_messages:
                yield cid, _u64(body, 6), bytes(body[22:])

    def _chunk(self, body, pos, yield_messages):
        if len(body) < 40:
            raise _Damaged(f'chunk at byte {pos} is too short')
        size, crc = _u64(body, 16), _u32(body, 24)
        if size > MAX_CHUNK_BYTES:
            raise _Damaged(f'chunk at byte {pos} declares {size} bytes uncompressed, more than the '
                           f'{MAX_CHUNK_BYTES} this reader decompresses')
        compression, o = _string(body, 28)
        n = _u64(body, o)
        if o + 8 + n != len(body):
            raise _Damaged(f'chunk at byte {pos} is inconsistent')
        try:
            data = _decompress(compression, body[o + 8:], size)
        except _Damaged:
            raise
        except Exception as e:
            raise _Damaged(f'chunk at byte {pos} does not decompress ({e})') from None
        if len(data) != size:
            raise _Damaged(f'chunk at byte {pos}: {len(data)} bytes instead of {size}')
        if crc and zlib.crc32(data) != crc:
            raise _Damaged(f'chunk at byte {pos}: CRC mismatch (corrupted)')
        inner = memoryview(data)
        p = 0
        while p < size:
            if p + 9 > size:
                raise _Damaged(f'chunk at byte {pos}: a record cut inside it')
            op, length = inner[p], _u64(inner, p + 1)
            if op not in (SCHEMA, CHANNEL, MESSAGE) or p + 9 + length > size:
                raise _Damaged(f'chunk at byte {pos}: record 0x{op:02x} of {length} bytes inside it is wrong')
            yield from self._record(op, inner[p + 9:p + 9 + length], pos, yield_messages)
            p += 9 + length

    def iter_messages(self):
        """(channel_id, log_time, data) in file order, up to the cut."""
        import mmap
        with _open_inside(self.path) as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            size = len(mm)
            saved = (dict(self.schemas), dict(self.channels), self.messages, dict(self.counts), self.times, self.cut)
            try:
                yield from self.records(mm, size, True)
            finally:
                self.schemas, self.channels, self.messages, self.counts, self.times, self.cut = saved


def _yaml_error(e):
    mark = getattr(e, 'problem_mark', None)
    why = getattr(e, 'problem', None) or str(e).splitlines()[0]
    return f'{why} (line {mark.line + 1})' if mark is not None else why


def read_metadata(bag):
    """metadata.yaml's rosbag2_bagfile_information, checked; BagError (one line) if it is not usable."""
    import yaml
    from caepso_common.safe_yaml import safe_load
    path = os.path.join(bag, 'metadata.yaml')
    if not os.path.isdir(bag):
        raise BagError(f'{bag}: no such bag (a bag is a directory with metadata.yaml)')
    if not os.path.isfile(path):
        raise BagError(f'{bag}: not a rosbag2 bag (no metadata.yaml)')
    if os.path.islink(path):
        raise BagError(f'{bag}: metadata.yaml is a symbolic link: a bag is read from its own files only')
    try:
        with open(path, 'rb') as f:
            raw = f.read(MAX_METADATA_BYTES + 1)
        if len(raw) > MAX_METADATA_BYTES:
            raise BagError(f'{bag}: metadata.yaml is larger than {MAX_METADATA_BYTES} bytes: not a bag\'s')
        text = raw.decode('utf-8')
    except (OSError, UnicodeDecodeError) as e:
        raise BagError(f'{bag}: metadata.yaml is unreadable ({e})') from None
    if not text.strip():
        raise BagError(f'{bag}: metadata.yaml is empty')
    try:
        doc = safe_load(text)   # an alias bomb is refused as a YAMLError
    except yaml.YAMLError as e:
        raise BagError(f'{bag}: metadata.yaml is not valid YAML: {_yaml_error(e)}') from None
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(f'{bag}: metadata.yaml has no rosbag2_bagfile_information (truncated or not rosbag2)')
    version = info.get('version')
    if not isinstance(version, int) or isinstance(version, bool):
        raise BagError(f'{bag}: metadata.yaml has no version (truncated?)')
    if version not in METADATA_VERSIONS:
        raise BagError(f'{bag}: metadata.yaml version {version} is not one this reader knows '
                       f'(rosbag2 {METADATA_VERSIONS[0]}-{METADATA_VERSIONS[-1]}; Jazzy writes 9)')
    storage = info.get('storage_identifier')
    if storage != 'mcap':
        raise BagError(f'{bag}: stored as {storage!r}: caepso reads MCAP bags '
                       f'(ros2 bag record -s mcap, or caepso record)')
    if info.get('compression_mode') not in (None, ''):
        raise BagError(f'{bag}: compressed bags (compression_mode {info.get("compression_mode")!r}) are not '
                       f'read here; decompress it with ros2 bag convert')
    files = info.get('relative_file_paths')
    if not isinstance(files, list) or not files or not all(isinstance(f, str) and f for f in files):
        raise BagError(f'{bag}: metadata.yaml lists no storage file (truncated?)')
    for name in files:
        # a file of the bag, never one elsewhere (an absolute path or .. would read any file)
        if os.path.isabs(name) or os.path.normpath(name).startswith('..') or '/' in os.path.normpath(name):
            raise BagError(f'{bag}: metadata.yaml names {name!r}, which is not a file inside the bag')
        if os.path.islink(os.path.join(bag, name)):
            raise BagError(f'{bag}: {name} is a symbolic link: a bag is read from its own files only')
        if not os.path.isfile(os.path.join(bag, name)):
            raise BagError(f'{bag}: metadata.yaml names {name}, which is missing')
    topics = info.get('topics_with_message_count')
    if not isinstance(topics, list) or not all(
            isinstance(t, dict) and isinstance(t.get('topic_metadata'), dict)
            and isinstance(t['topic_metadata'].get('name'), str) and isinstance(t['topic_metadata'].get('type'), str)
            for t in topics):
        raise BagError(f'{bag}: metadata.yaml has no valid topic list (truncated?)')
    return info


class Bag:
    """A rosbag2 MCAP bag opened for reading, checked (open_bag)."""

    def __init__(self, path, info, files, scans):
        from rosbags.rosbag2.metadata import parse_qos
        self.path, self.info, self.files, self.scans = path, info, files, scans
        self.rebuilt = ''   # why metadata.yaml was rebuilt from the storage (open_bag), '' if it was read
        cut = [(f, s) for f, s in zip(files, scans) if not s.complete]
        self.truncated = ''
        if cut:
            name, at, size = os.path.basename(cut[0][0]), cut[0][1].cut, os.path.getsize(cut[0][0])
            self.truncated = (f'{name} is truncated at byte {size}, its end, without a footer' if at == size else
                              f'{name} is truncated at byte {at} of {size}') + ' (the recording did not close it)'
        self.topics = {}
        for t in info['topics_with_message_count']:
            meta = t['topic_metadata']
            try:
                offered = meta.get('offered_qos_profiles') or []
                if isinstance(offered, str):   # older bags, and MCAP channels: YAML in a string
                    from caepso_common.safe_yaml import safe_load
                    offered = safe_load(offered) or []
                qos = parse_qos(offered)
            except Exception as e:
                raise BagError(f'{path}: metadata.yaml: offered QoS of {meta["name"]} unreadable ({e})') from None
            self.topics[meta['name']] = TopicInfo(meta['name'], meta['type'], int(t.get('message_count') or 0),
                                                  qos, str(meta.get('type_description_hash') or ''))
        # the storage files must be this bag's: every channel a topic of metadata.yaml, same type
        for f, scan in zip(files, scans):
            for topic, sid, _, _ in scan.channels.values():
                schema = scan.schemas.get(sid, ('',))[0]
                known = self.topics.get(topic)
                if known is None or known.type != schema:
                    raise BagError(f'{path}: {os.path.basename(f)} holds {topic} ({schema}), which metadata.yaml '
                                   f'does not list: the file is not this bag\'s')
        self._store = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Nothing stays open between reads (each messages() opens its files); here so that a Bag
        is used as a context."""
        pass

    def _typestore(self):
        """The types of the schemas the bag carries (as AnyReader builds them)."""
        if self._store is None:
            from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
            types = {}
            try:
                for scan in self.scans:
                    for name, encoding, data in scan.schemas.values():
                        if encoding == 'ros2msg':
                            _add_types(types, get_types_from_msg(data, name))
                        elif encoding == 'ros2idl':
                            sep = '=' * 80 + '\n'
                            for part in (data.split(sep)[1:] if data.startswith(sep + 'IDL: ') else ['\n' + data]):
                                _add_types(types, get_types_from_idl(part.split('\n', 1)[1]))
            except Exception as e:   # a schema that does not parse, or two of one name
                raise BagError(f'{self.path}: damaged: its schemas do not define its types ({_one_line(e)})') from None
            store = get_typestore(Stores.EMPTY)
            try:
                store.register(types)
            except Exception as e:   # a forged schema: two definitions of one name, an unknown field type
                raise BagError(f'{self.path}: damaged: its schemas do not define its types ({_one_line(e)})') from None
            self._store = store
        return self._store

    def messages(self, topics=None):
        """(topic, type, log_time_ns, raw) of every message (of `topics`), in file order (the order
        its writer wrote them, which is time order for one writer), up to the cut of a truncated
        file.

        Read by the scan, as open_bag checked it: one chunk decompressed at a time, its declared
        size checked first (MAX_CHUNK_BYTES). rosbags' reader is not used: it trusts the summary
        section's chunk index and holds every chunk of overlapping times at once.
        """
        wanted = None if topics is None else set(topics)
        try:
            for scan in self.scans:
                for cid, stamp, raw in scan.iter_messages():
                    topic, sid, _, _ = scan.channels[cid]
                    if wanted is None or topic in wanted:
                        yield topic, scan.schemas[sid][0], stamp, raw
        except BagError:
            raise
        except _Damaged as e:
            raise BagError(f'{self.path}: damaged: {e}') from None
        except Exception as e:   # a record the scan did not expect
            raise BagError(f'{self.path}: damaged: {_one_line(e)}') from None

    def deserialize(self, raw, msgtype):
        """One message's CDR bytes decoded as msgtype; a message that does not decode is a BagError
        (the bag is damaged), not a crash."""
        store = self._typestore()
        try:
            return store.deserialize_cdr(raw, msgtype)
        except Exception as e:
            raise BagError(f'{self.path}: damaged: a {msgtype} message does not decode ({_one_line(e)})') from None


def _add_types(types, new):
    """types updated with new; a name defined twice otherwise (a schema forged under another's
    name, which every message of the first would be read as) is a BagError."""
    for name, definition in new.items():
        if name in types and types[name] != definition:
            raise ValueError(f'two schemas define {name} differently: one is forged')
        types[name] = definition


def _one_line(e):
    text = str(e).strip().splitlines()
    return text[0] if text else type(e).__name__


def open_bag(bag):
    """The one way report and play open a bag: every check, then a Bag. BagError: one line.

    Checks: the directory and metadata.yaml (present, not empty, YAML, rosbag2 version 1-9, MCAP
    storage, uncompressed, files inside the bag, present and not symbolic links, a topic list);
    each MCAP file scanned record by record (magic, header, record sizes, chunk sizes, CRCs and
    contents, channels and schemas) and matched against metadata.yaml. A file that stops before its
    footer (a recording killed, a copy cut short) is read up to the last whole record:
    Bag.truncated says so. A bag without metadata.yaml but with one MCAP file (a recorder killed
    before it closed the bag) has its metadata rebuilt from that file, as `ros2 bag reindex` does:
    Bag.rebuilt says so.
    """
    bag = str(bag)
    orphan = _unindexed_storage(bag)
    if orphan is not None:
        files = [os.path.join(bag, orphan)]
        scans = _scan_files(bag, files, expected_messages=True)
        info = _rebuilt_metadata(scans, [orphan])
        b = Bag(bag, info, files, scans)
        b.rebuilt = (f'metadata.yaml is missing (the recorder did not close the bag): rebuilt from {orphan}, '
                     f'{sum(s.messages for s in scans)} messages on {len(info["topics_with_message_count"])} topics')
        return b
    info = read_metadata(bag)
    files = [os.path.join(bag, name) for name in info['relative_file_paths']]
    scans = _scan_files(bag, files, any(t.get('message_count') for t in info['topics_with_message_count']))
    return Bag(bag, info, files, scans)


def _scan_files(bag, files, expected_messages):
    """McapScan of each file, any problem a BagError line."""
    scans = []
    for f in files:
        try:
            scans.append(McapScan(f))
        except _Damaged as e:
            raise BagError(f'{bag}: {os.path.basename(f)} is damaged: {e}') from None
        except OSError as e:
            raise BagError(f'{bag}: {os.path.basename(f)} is unreadable: {e.strerror or e}') from None
        if not scans[-1].channels and scans[-1].cut is not None and scans[-1].messages == 0 and expected_messages:
            raise BagError(f'{bag}: {os.path.basename(f)} is truncated to {os.path.getsize(f)} bytes: '
                           f'nothing of the recording is left')
    return scans


def _unindexed_storage(bag):
    """The name of the one MCAP file of a bag directory without metadata.yaml, or None (a bag
    with its metadata, or a directory that is no bag); BagError if there are several (their order
    is not known) or the one is a symbolic link."""
    if not os.path.isdir(bag) or os.path.lexists(os.path.join(bag, 'metadata.yaml')):
        return None
    names = sorted(n for n in os.listdir(bag) if n.endswith('.mcap'))
    if not names:
        return None
    if len(names) > 1:
        raise BagError(f'{bag}: no metadata.yaml, and {len(names)} MCAP files whose order is not known: '
                       'rebuild it with ros2 bag reindex')
    if os.path.islink(os.path.join(bag, names[0])):
        raise BagError(f'{bag}: {names[0]} is a symbolic link: a bag is read from its own files only')
    return names[0]


def _rebuilt_metadata(scans, names):
    """rosbag2_bagfile_information of storage files as their scans found them: every channel a
    topic (type from its schema, offered QoS and type hash from its metadata), with its messages."""
    topics, first, last = {}, None, None
    for scan in scans:
        for cid, (topic, sid, encoding, meta) in scan.channels.items():
            t = topics.setdefault(topic, {'topic_metadata': {
                'name': topic, 'type': scan.schemas.get(sid, ('',))[0], 'serialization_format': encoding,
                'offered_qos_profiles': meta.get('offered_qos_profiles', ''),
                'type_description_hash': meta.get('topic_type_hash', '')}, 'message_count': 0})
            t['message_count'] += scan.counts.get(cid, 0)
        if scan.times:
            first = scan.times[0] if first is None else min(first, scan.times[0])
            last = scan.times[1] if last is None else max(last, scan.times[1])
    return {'version': 9, 'storage_identifier': 'mcap', 'relative_file_paths': list(names),
            'topics_with_message_count': list(topics.values()),
            'message_count': sum(t['message_count'] for t in topics.values()),
            'starting_time': {'nanoseconds_since_epoch': first or 0},
            'duration': {'nanoseconds': (last or 0) - (first or 0)}}


# ---- report -------------------------------------------------------------------------------------

def is_bag(path):
    """Whether path is a bag directory (it holds metadata.yaml, or an MCAP file without it: a
    recording whose recorder was killed): what `caepso report` tells from a run directory."""
    return os.path.isfile(os.path.join(path, 'metadata.yaml')) or (
        os.path.isdir(path) and any(n.endswith('.mcap') for n in os.listdir(path)))


def read_bag(bag):
    """(RunSummary, {robot_id: {step: (x, y)}}, Bag) of a bag, read offline (open_bag; BagError if damaged)."""
    run = from_messages.RunSummary()
    feed = {'/world/description': (run.add_description, from_messages.description_dict),
            '/world/ground_truth': (run.add_ground_truth, from_messages.truth_dict),
            '/world/events': (run.add_events, from_messages.events_dict),
            '/world/status': (run.add_status, from_messages.status_dict),
            '/radio/stats': (run.add_radio, from_messages.radio_dict)}
    positions, sampled = {}, {}
    with open_bag(bag) as b:
        topics = [t for t in b.topics if t in feed or OBSERVATION.match(t) or PATH.match(t)]
        _check_schemas(b, topics)
        for topic, msgtype, _, raw in b.messages(topics):
            msg = b.deserialize(raw, msgtype)
            try:
                if topic in feed:
                    add, convert = feed[topic]
                    add(convert(msg))
                elif PATH.match(topic):
                    poses = sampled.setdefault(int(PATH.match(topic).group(1)), {})
                    for pose in msg.poses:
                        t = pose.header.stamp
                        poses[round((t.sec * 1_000_000_000 + t.nanosec) / ROBOT_STEP_NS)] = (
                            float(pose.pose.position.x), float(pose.pose.position.y))
                else:
                    positions.setdefault(int(msg.robot_id), {})[int(msg.step)] = (float(msg.position.x),
                                                                                  float(msg.position.y))
            except (AttributeError, TypeError) as e:
                raise BagError(f'{bag}: {topic} does not hold {msgtype} as the swarm sends it ({e})') from None
            except ValueError:
                run.refused += 1   # a message the world would not send (an unknown event kind): not believed
    # a step whose observation is not in the bag: the robot's path has a pose every path_period steps
    for rid, poses in sampled.items():
        own = positions.setdefault(rid, {})
        for step, xy in poses.items():
            own.setdefault(step, xy)
    return run, positions, b


def _check_schemas(b, topics):
    """Each of these topics' types defined in the bag as this workspace defines it (the same RIHS01
    hash of the whole definition): a schema forged under a swarm type's name would have its bytes
    read as other fields. BagError naming the topic otherwise."""
    installed = typestore()
    for topic in topics:
        msgtype = b.topics[topic].type
        if msgtype not in installed.fielddefs:
            continue   # not a type of ours: its messages are not read
        try:
            ours, theirs = installed.hash_rihs01(msgtype), b._typestore().hash_rihs01(msgtype)
        except BagError:
            raise
        except Exception as e:
            raise BagError(f'{b.path}: {topic}: its schema {msgtype} is incomplete ({_one_line(e)})') from None
        if ours != theirs:
            raise BagError(f'{b.path}: {topic}: its schema {msgtype} is not the definition this workspace has '
                           '(forged, or another version of the message)')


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
    """Write summary.json, events.jsonl, trajectories.npz/.png of a bag into out_dir.

    Returns (summary, out_dir, problems): problems lists why the bag holds no finished run (the
    bag is truncated, the run does not finish in it, a FINISHED status is not confirmed); empty
    for a complete run.
    """
    from caepso_common.files import write_atomic
    out_dir = out_dir or os.path.join(bag, 'report')
    run, positions, b = read_bag(bag)
    d = run.description_msg or {}
    if not run.description_msg and not run.status and not run.truth:
        raise BagError(f'{bag}: holds none of /world/description, /world/status, /world/ground_truth: '
                       'not a bag of a swarm')
    # positions of steps the run cannot have (anyone may publish an observation) are not drawn:
    # an observation of step 10**9 would otherwise size the trajectory array
    limit = d['max_steps'] if d else run.summary().get('steps_run', 0)
    positions = {rid: {k: xy for k, xy in p.items() if 0 <= k <= limit} for rid, p in positions.items()}
    os.makedirs(out_dir, exist_ok=True)
    summary = run.summary()
    write_atomic(os.path.join(out_dir, 'events.jsonl'),
                 ''.join(json.dumps(e, sort_keys=True) + '\n' for e in run.events()))
    traj = trajectories(run, positions)
    np.savez_compressed(os.path.join(out_dir, 'trajectories.npz'), **traj)
    import warnings
    from .plots import save_trajectories
    with warnings.catch_warnings():   # a bag without positions draws no line, and matplotlib says so
        warnings.simplefilter('ignore', UserWarning)
        save_trajectories(dict(traj, positions=interpolated(traj['positions'])),
                          os.path.join(out_dir, 'trajectories.png'),
                          title=f'bag {os.path.basename(os.path.abspath(bag))}, seed {d.get("seed", "?")}')
    write_atomic(os.path.join(out_dir, 'summary.json'), json.dumps(summary, indent=2, sort_keys=True) + '\n')
    problems = []
    if b.rebuilt:
        problems.append(b.rebuilt + (f'; {b.truncated}' if b.truncated else ''))
    elif b.truncated:
        problems.append(b.truncated)
    for claim, why in run.claims():
        problems.append(f'a FINISHED status of step {claim["step"]} is not believed: {why}')
    if not run.finished:
        problems.append('the run does not finish in this bag; the summary covers what it holds')
    return summary, out_dir, problems if not run.finished or b.truncated or b.rebuilt else []


def report_command(a):
    """`caepso report BAG [--out DIR]`: exit 0 for a finished run, 1 for what a partial bag holds."""
    s, out, problems = report(a.dir, getattr(a, 'out', None))
    print(f'{"partial: " if problems else ""}rescued {s.get("rescued")}/{s.get("survivors")}, '
          f'eliminated {s.get("eliminated")}, steps {s.get("steps_run")}, collisions {s.get("collisions")}')
    print(f'output: {out}/summary.json, events.jsonl, trajectories.npz, trajectories.png')
    for p in problems:
        print(f'caepso report: {a.dir}: {p}', file=sys.stderr)
    return 1 if problems else 0
