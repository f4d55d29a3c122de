"""The world's wait for a recorder (parameter wait_for_recorder): step 0 only once the bag can hold
the whole run, the joins of every robot included.

A recorder subscribes topics as discovery finds them, so the world waits until the named recorder
node has subscribed every swarm topic that has a publisher, and then until every robot has joined
again RECORDER_MARGIN s later (robots repeat their join until the run starts), so that the robot's
writer has matched the recorder too.
"""
import re
import time

# Every topic of a swarm: what wait_for_recorder waits for (launch_scripts.swarm.swarm_topics, the
# recorders' default; a test keeps the two equal).
SWARM_TOPICS = re.compile(r'^/(clock|world/.*|radio/.*|robot_[0-9]+/.*)$')
# s between the recorder subscribing every topic and the joins it must hear (discovery reaches the
# robots' writers a moment after the world)
RECORDER_MARGIN = 0.5


class RecorderWait:
    """Tells the world node when the recorder `recorder` ('': none) is ready (module docstring)."""

    def __init__(self, node, recorder, robot_ids):
        self.node = node
        self.recorder = recorder
        self.robot_ids = set(robot_ids)
        self._seen = None            # when the recorder had subscribed every swarm topic
        self._joined_after = set()   # robots whose join came RECORDER_MARGIN after that
        self._logged = 0.0

    def joined(self, robot_id):
        """A robot's join arrived: it counts once the recorder could hear it."""
        if self._seen is not None and time.monotonic() - self._seen > RECORDER_MARGIN:
            self._joined_after.add(robot_id)

    def _missing_topics(self):
        """Swarm topics (with a publisher) that the recorder has not subscribed yet."""
        node, missing = self.node, []
        for topic, _ in node.get_topic_names_and_types():
            if not SWARM_TOPICS.match(topic) or not node.get_publishers_info_by_topic(topic):
                continue
            subs = node.get_subscriptions_info_by_topic(topic)
            if not any(f'{s.node_namespace.rstrip("/")}/{s.node_name}' == self.recorder for s in subs):
                missing.append(topic)
        return missing

    def ready(self):
        """True without a recorder; with one, once it subscribes every swarm topic and every robot
        has joined since (RECORDER_MARGIN later)."""
        if not self.recorder:
            return True
        now = time.monotonic()
        if self._seen is None:
            missing = self._missing_topics()
            if missing:
                if now - self._logged > 5.0:
                    self._logged = now
                    self.node.get_logger().info(f'all robots joined; waiting for the recorder {self.recorder} '
                                                f'to subscribe {len(missing)} topics ({missing[0]}, ...)')
                return False
            self._seen = now
            self.node.get_logger().info(f'the recorder {self.recorder} subscribes every swarm topic')
        return self._joined_after >= self.robot_ids
