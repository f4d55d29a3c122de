"""`caepso play BAG`: publish a recorded bag again, as `ros2 bag play` does, where rosbag2 is missing.

  caepso play BAG [--rate R] [--clock [HZ]] [--start-offset S] [--loop] [--topics T ...]
                  [--regex RE] [--exclude-regex RE] [--remap FROM:=TO ...] [--delay S]

The bag is opened with launch_scripts.bags.reader.open_bag, the same checks as `caepso report` (a
missing, damaged or foreign bag is one line, exit 2; a truncated one plays what it holds and says
so). Every message is published raw (the recorded CDR bytes, nothing decoded) on its topic, in the order of
its recorded time and at the recorded pace divided by --rate, with the QoS its publishers offered
when it was recorded (metadata.yaml's offered_qos_profiles, chosen as rosbag2's player chooses:
the recorded profile when all publishers offered the same one, so latched topics are played
transient local and a monitor or RViz that starts later still gets them; rosbag2's default
otherwise). Flags keep the names and meanings of `ros2 bag play` (Jazzy): --topics is a list of
topic names, --regex/-e a regular expression; --clock [HZ] publishes /clock (rosgraph_msgs/Clock,
best effort, at HZ, default 40) from the recording's times, and then the /clock recorded in the
bag is not played. /clock follows the wall clock times --rate but never passes the time of the
next message still to be published: a player held up on a loaded machine never tells a sim-time
subscriber that a time has come whose messages it has not had yet (nor a time past the recording).
One progress line on stderr; Ctrl-C stops it cleanly (exit 0). ROS_DOMAIN_ID is honoured (rclpy
reads it). At the end the player waits up to 3 s until every reliable subscriber has acknowledged
what was published, so the last messages are not lost with the process.
"""
import math
import re
import sys
import time

from .reader import open_bag
from .types import message_class

PLAYER_NODE = 'caepso_player'
ACK_TIMEOUT_S = 3.0


def parse_remaps(remaps):
    """{from: to} of FROM:=TO strings; ValueError (one line) on a bad one."""
    out = {}
    for r in remaps or ():
        src, sep, dst = r.partition(':=')
        if not sep or not src or not dst:
            raise ValueError(f'--remap {r!r}: expected FROM:=TO')
        for name in (src, dst):
            if not re.fullmatch(r'/?[A-Za-z_~][A-Za-z0-9_/~{}]*', name) or '//' in name or name.endswith('/'):
                raise ValueError(f'--remap {r!r}: {name!r} is not a topic name')
        out['/' + src.lstrip('/')] = '/' + dst.lstrip('/')
    return out


def select_topics(bag, topics=(), regex='', exclude_regex='', clock=False):
    """The bag's topics to play, in bag order; ValueError (one line) for a name or pattern that is wrong."""
    try:
        keep = re.compile(regex) if regex else None
        drop = re.compile(exclude_regex) if exclude_regex else None
    except re.error as e:
        raise ValueError(f'invalid regular expression: {e}') from None
    missing = [t for t in topics or () if t not in bag.topics]
    if missing:
        raise ValueError(f'{bag.path}: --topics {missing[0]} is not in the bag')
    chosen = [t for t in bag.topics
              if (not topics or t in topics) and (keep is None or keep.search(t))
              and not (drop is not None and drop.search(t))
              and not (clock and t == '/clock')]   # ros2 bag play --clock: the recorded /clock is excluded
    return chosen


def playback_qos(recorded):
    """The QoS to offer for a topic recorded with these offers (rosbags Qos list): rosbag2's rule."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    default = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
    if not recorded:
        return default
    kinds = {(q.reliability.value, q.durability.value) for q in recorded}
    if len(kinds) != 1:
        return default   # publishers offered different profiles: rosbag2 falls back to its default
    reliability, durability = kinds.pop()
    if reliability not in (1, 2) or durability not in (1, 2):   # RELIABLE / BEST_EFFORT, TRANSIENT_LOCAL / VOLATILE
        return default
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(1, max(int(q.depth) for q in recorded)),
                      reliability=ReliabilityPolicy(reliability), durability=DurabilityPolicy(durability))


class Progress:
    """One line on stderr, rewritten at most every `period` s."""

    def __init__(self, stream=sys.stderr, period=0.5):
        self.stream, self.period, self.last, self.shown = stream, period, 0.0, False

    def show(self, text, force=False):
        """Rewrite the progress line with text, at most once a period unless force."""
        now = time.monotonic()
        if force or now - self.last >= self.period:
            self.last = now
            self.shown = True
            print(f'\r{text}   ', end='', file=self.stream, flush=True)

    def end(self):
        """End the progress line (a newline) if one was shown, so later output starts on its own
        line."""
        if self.shown:
            print(file=self.stream, flush=True)
            self.shown = False


def play(bag, rate=1.0, topics=(), regex='', exclude_regex='', clock=0.0, loop=False, remap=(),
         start_offset=0.0, delay=0.0, say=print, progress=None):
    """Publish a bag's messages; returns {'messages': n, 'topics': k, 'interrupted': bool, 'loops': m}."""
    for name, v, positive in (('--rate', rate, True), ('--clock', clock, False),
                              ('--start-offset', start_offset, False), ('--delay', delay, False)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 and (v > 0 or not positive)):
            raise ValueError(f'{name} {v!r} must be finite and {"> 0" if positive else ">= 0"}')
    mapping = parse_remaps(remap)
    b = open_bag(bag)
    chosen = select_topics(b, topics, regex, exclude_regex, clock=bool(clock))
    if b.rebuilt or b.truncated:
        say(f'{bag}: {"; ".join(x for x in (b.rebuilt, b.truncated) if x)}; playing what it holds')
    out_names = {}
    for t in chosen:
        out_names.setdefault(mapping.get(t, t), []).append(t)
    clash = [(dst, src) for dst, src in out_names.items()
             if len({b.topics[s].type for s in src}) > 1 or (clock and dst == '/clock')]
    if clash:
        raise ValueError(f'--remap: {", ".join(clash[0][1]) or "/clock"} would be published on {clash[0][0]} '
                         'with another type')
    classes = {}
    for t in list(chosen):
        try:
            classes[t] = message_class(b.topics[t].type)
        except (ImportError, AttributeError, ValueError):
            say(f'skipping {t}: type {b.topics[t].type} is not installed here')
            chosen.remove(t)
    if not chosen and not clock:
        raise ValueError(f'{bag}: no topic to play (of {len(b.topics)} in the bag)')
    starts = b.info.get('starting_time') or {}
    bag_start = int(starts.get('nanoseconds_since_epoch') or 0) if isinstance(starts, dict) else 0
    duration_ns = int((b.info.get('duration') or {}).get('nanoseconds') or 0) \
        if isinstance(b.info.get('duration'), dict) else 0

    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    progress = progress or Progress()
    rclpy.init(args=['caepso_play'])
    node = rclpy.create_node(PLAYER_NODE)
    pubs = {}
    result = {'messages': 0, 'topics': len(chosen), 'interrupted': False, 'loops': 0}
    try:
        for t in chosen:
            pubs[t] = node.create_publisher(classes[t], mapping.get(t, t), playback_qos(b.topics[t].qos))
        clock_pub = None
        if clock:
            # rclcpp::ClockQoS, what ros2 bag play uses: best effort, volatile, depth 1
            clock_pub = node.create_publisher(Clock, '/clock', QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.VOLATILE))
        say(f'playing {bag}: {sum(b.topics[t].count for t in chosen)} messages on {len(chosen)} topics at rate '
            f'{rate:g}{", /clock at %g Hz" % clock if clock else ""} (Ctrl-C to stop)')
        offset_ns = int(round(start_offset * 1e9))
        while rclpy.ok():
            if delay:
                _sleep_until(time.monotonic() + delay, rclpy)
            first = None
            before = result['messages']
            t0 = time.monotonic()
            next_clock = t0
            for topic, _, stamp, raw in b.messages(chosen):
                if first is None:
                    first = min(stamp, bag_start) if bag_start else stamp
                    t0 = time.monotonic()
                    next_clock = t0
                if stamp - first < offset_ns:
                    continue
                due = t0 + (stamp - first - offset_ns) / 1e9 / rate
                while True:
                    now = time.monotonic()
                    if not rclpy.ok():
                        raise KeyboardInterrupt
                    if clock_pub is not None and now >= next_clock:
                        clock_pub.publish(_clock_msg(Clock, playback_ns(first + offset_ns, now - t0, rate, stamp)))
                        next_clock += 1.0 / clock
                    if now >= due:
                        break
                    wake = min(due, next_clock) if clock_pub is not None else due
                    time.sleep(min(max(0.0, wake - now), 0.05))
                pubs[topic].publish(raw)   # bytes: published as the serialized message
                result['messages'] += 1
                done_s = (stamp - first) / 1e9
                progress.show(f'caepso play: {done_s:.1f}/{duration_ns / 1e9:.1f} s of the bag, '
                              f'{result["messages"]} messages')
            result['loops'] += 1
            if not loop or result['messages'] == before:
                break   # a pass that played nothing (--start-offset past the end) would repeat at full speed
        progress.show(f'caepso play: {result["messages"]} messages published', force=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        result['interrupted'] = True
    finally:
        progress.end()
        try:
            if rclpy.ok():
                # reliable subscribers get what was sent before the publishers go away
                deadline = time.monotonic() + ACK_TIMEOUT_S
                for p in pubs.values():
                    left = deadline - time.monotonic()
                    if left <= 0:
                        break
                    if p.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                        p.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    return result


def playback_ns(start_ns, elapsed_s, rate, next_stamp_ns):
    """The recording time /clock tells elapsed_s of wall time after start_ns at --rate: the wall
    clock times the rate, held at the stamp of the next message still to be published."""
    return min(next_stamp_ns, start_ns + elapsed_s * rate * 1e9)


def _sleep_until(deadline, rclpy):
    while rclpy.ok() and time.monotonic() < deadline:
        time.sleep(min(0.05, max(0.0, deadline - time.monotonic())))
    if not rclpy.ok():
        raise KeyboardInterrupt


def _clock_msg(Clock, ns):
    from builtin_interfaces.msg import Time
    ns = int(ns)
    return Clock(clock=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000))


def play_command(a):
    """`caepso play` (arguments from launch_scripts.verbs.play)."""
    say = lambda text: print(f'caepso play: {text}', file=sys.stderr, flush=True)  # noqa: E731
    # a bad bag (BagError) or option (ValueError) is one line, exit 2, in cli.main
    r = play(a.bag, rate=a.rate, topics=a.topics, regex=a.regex, exclude_regex=a.exclude_regex,
             clock=a.clock, loop=a.loop, remap=a.remap, start_offset=a.start_offset, delay=a.delay, say=say)
    print(f'caepso play: {r["messages"]} messages on {r["topics"]} topics'
          f'{", stopped" if r["interrupted"] else ""}', flush=True)
    return 0
