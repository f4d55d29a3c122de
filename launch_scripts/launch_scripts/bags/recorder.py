"""`caepso record`: the recorder node and its loop (record), what `ros2 bag record -e` does where
rosbag2 is missing; the package's docstring (launch_scripts.bags) says what it subscribes and when
it stops."""
import math
import os
import re
import signal
import time

from .. import summary_from_messages as from_messages
from .types import message_class, offered_qos, register_package, subscription_qos, typestore
from .writer import bag_writer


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
    from ..swarm import swarm_topics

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
    """`caepso record` (arguments from launch_scripts.verbs.record)."""
    record(a.output, topics=a.topics, duration=a.duration, drain=a.drain,
           say=lambda text: print(f'caepso record: {text}', flush=True))
    return 0
