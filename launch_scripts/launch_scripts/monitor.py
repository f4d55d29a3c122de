"""The `monitor` node: watches a swarm from its public topics and sums the run up at the end.

  ros2 run launch_scripts monitor                                  # live status lines, then the summary
  ros2 run launch_scripts monitor --ros-args -p output:=summary.json

It subscribes only /world/description, /world/ground_truth, /world/events, /world/status and
/radio/stats, with the QoS their publishers offer (reliable, transient local: it may start after
the world and still gets the latched description, truth and status, and the last 1000 event
batches). It prints one line whenever the world's status changes, and at the end (a FINISHED
status, or Ctrl-C) the summary: the keys of the run's own summary.json that those topics carry
(launch_scripts.summary_from_messages says which, and which it cannot know), written to `output`
as JSON when that parameter is set. Only message contents count, never arrival times, so it works
the same on a bag replayed with `ros2 bag play --clock BAG` or `caepso play BAG`.

A FINISHED status is not taken on its word (anyone on the domain can publish one): it ends the
watch only once the ground truth confirms it (summary_from_messages: same step, same counts, the
world's end rule) and nothing of a later step arrives within `drain` seconds; a claim that is not
confirmed is reported in one line and ignored. It also says when /world/status has more than one
publisher (another process speaking as the world). docs/SECURITY.md says what this does not stop.
"""
import json
import math
import os
import time
from dataclasses import dataclass

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from caepso_msgs import msg as caepso_msg

from caepso_common.entry import build_or_exit, init_or_exit
from caepso_common.fielddoc import doc
from caepso_common.ros_params import declare_dataclass, read_dataclass, seal
from caepso_common.spin import close, spin_until
from caepso_common.files import write_atomic
from caepso_common.qos import LATCHED_QOS, PEER_QOS

from . import summary_from_messages as from_messages


@dataclass(frozen=True)
class MonitorParams:
    """The monitor node's parameters, each documented once (its ROS parameter's description)."""

    output: str = doc('', 'File to write the final summary to as JSON ("": print only).')
    exit_on_finish: bool = doc(True, 'Exit once the run is FINISHED and its final messages are in.')
    drain: float = doc(2.0, 'Seconds to wait after FINISHED for the final ground truth and radio stats.', low=0.0)

    def validate(self):
        """self, or ValueError naming a bad parameter in one line."""
        if not (self.drain >= 0 and math.isfinite(self.drain)):
            raise ValueError(f'invalid parameter drain={self.drain!r}: seconds, finite and >= 0')
        return self


class MonitorNode(Node):
    """Feeds the public messages of a run into a RunSummary and prints its status lines."""

    def __init__(self, **kwargs):
        super().__init__('monitor', **kwargs)
        params = read_dataclass(self, MonitorParams, declare_dataclass(self, MonitorParams))
        seal(self)
        self.output, self.exit_on_finish, self.drain = params.output, params.exit_on_finish, params.drain
        self.dropped = 0          # messages it could not read (anyone on the domain may publish)
        self.run = from_messages.RunSummary()
        self._last_line = None
        self.finished_at = None   # monotonic time the FINISHED was believed (only to bound the drain)
        self._claims_told = set()  # FINISHED claims already reported as not believed
        self._claim_seen = {}      # claim step -> monotonic time it arrived
        self._publishers_told = 0
        for msg_type, topic, handler, qos in (
                (caepso_msg.WorldDescription, '/world/description',
                 lambda msg: self.run.add_description(from_messages.description_dict(msg)), LATCHED_QOS),
                (caepso_msg.GroundTruth, '/world/ground_truth',
                 lambda msg: self.run.add_ground_truth(from_messages.truth_dict(msg)), LATCHED_QOS),
                (caepso_msg.WorldEvents, '/world/events',
                 lambda msg: self.run.add_events(from_messages.events_dict(msg)), PEER_QOS),
                (caepso_msg.RadioStats, '/radio/stats',
                 lambda msg: self.run.add_radio(from_messages.radio_dict(msg)), LATCHED_QOS),
                (caepso_msg.WorldStatus, '/world/status', self._on_status, LATCHED_QOS)):
            self.create_subscription(msg_type, topic, self._guarded(topic, handler), qos)

    def _guarded(self, topic, handler):
        """handler, but a message it cannot read is dropped, counted and reported, never fatal."""
        def on_message(msg):
            try:
                handler(msg)
            except Exception as e:
                self.dropped += 1
                self.get_logger().warning(f'message on {topic} dropped: {type(e).__name__}: {e}',
                                          throttle_duration_sec=5.0)
            self._check_finish()
        return on_message

    def _on_status(self, msg):
        d = from_messages.status_dict(msg)
        if not self.run.add_status(d):
            raise ValueError(f'status of step {d["step"]}, state {d["state"]} refused (beyond the run or unknown)')
        if d['state'] == from_messages.FINISHED:
            self._claim_seen.setdefault(d['step'], time.monotonic())
            n = self.count_publishers('/world/status')
            if n > 1 and n != self._publishers_told:
                self._publishers_told = n
                nodes = sorted({f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                                for i in self.get_publishers_info_by_topic('/world/status')})
                self.get_logger().warning(f'/world/status has {n} publishers ({", ".join(nodes)}): '
                                          'another process publishes as the world')
        line = self.run.status_line()
        if line != self._last_line:
            self._last_line = line
            self.get_logger().info(line)

    def _check_finish(self):
        """Track whether the end is believed now (a later message can take the belief back)."""
        finished = self.run.finished
        if finished and self.finished_at is None:
            self.finished_at = time.monotonic()
            line = self.run.status_line()
            if line != self._last_line:
                self._last_line = line
                self.get_logger().info(line)
        elif not finished and self.finished_at is not None:
            self.finished_at = None
            self.get_logger().warning('the FINISHED status is contradicted by later messages: still watching')
        now = time.monotonic()
        claims = self.run.claims()
        for claim, why in claims:
            key = (claim['step'], claim['rescued'], claim['eliminated'], claim['alive'])
            # a moment's grace: the confirming ground truth may arrive just after the status
            if key not in self._claims_told and now - self._claim_seen.get(claim['step'], now) >= self.drain:
                self._claims_told.add(key)
                self.get_logger().warning(f'a FINISHED status of step {claim["step"]} is not believed: {why}')
        # only what the run still keeps (RunSummary.MAX_CLAIMS): a flood of fakes grows nothing here
        self._claims_told &= {(c['step'], c['rescued'], c['eliminated'], c['alive']) for c, _ in claims}
        if len(self._claim_seen) > len(self.run.claim_steps()):
            steps = self.run.claim_steps()
            self._claim_seen = {k: t for k, t in self._claim_seen.items() if k in steps}

    def done(self):
        """The run is over and its final messages are in (or did not come within `drain` s)."""
        self._check_finish()
        if not self.exit_on_finish or self.finished_at is None:
            return False
        waited = time.monotonic() - self.finished_at
        # settled: the final truth and radio counters are in; a moment more for the last events
        return (self.run.settled() and waited > 0.5) or waited > self.drain

    def finish(self):
        """Print the summary and write it to `output` (if set); returns it."""
        s, log = self.run.summary(), self.get_logger()
        if not self.run.finished:
            log.warning('the run did not finish while watched; the summary covers what was seen')
        log.info(f'summary: rescued {s.get("rescued")}/{s.get("survivors")}, eliminated {s.get("eliminated")}, '
                 f'alive {s.get("alive")}, steps {s.get("steps_run")}, collisions {s.get("collisions")}')
        log.info(json.dumps(s, sort_keys=True))
        if self.dropped:
            log.warning(f'{self.dropped} unreadable messages dropped')
        if self.output:
            try:
                os.makedirs(os.path.dirname(os.path.abspath(self.output)), exist_ok=True)
                write_atomic(self.output, json.dumps(s, indent=2, sort_keys=True) + '\n')
                log.info(f'summary written to {self.output}')
            except OSError as e:
                log.error(f'cannot write the summary to {self.output}: {e}')
        return s


def main(args=None):
    """Entry point of `monitor`: watch a mission's public topics until the world finishes or
    Ctrl-C, then sum the run up (node.finish)."""
    init_or_exit('monitor', args)
    node = build_or_exit('monitor', MonitorNode)   # a bad parameter (type or value): one line, exit 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        # said once built and inside the try: a Ctrl-C after this line ends the watch (summary
        # printed), never the set-up
        node.get_logger().info('monitoring /world/* and /radio/stats')
        spin_until(executor, node.done)   # until the run is over, SIGINT/SIGTERM or Ctrl-C
    except KeyboardInterrupt:
        pass
    finally:
        node.finish()
        close(executor, [node])


if __name__ == '__main__':
    main()
