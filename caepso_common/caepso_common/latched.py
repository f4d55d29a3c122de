"""A latched publisher (qos.LATCHED_QOS) that is built only for a subscriber and never hands a new
subscriber an old message.

A watch topic is published only while someone subscribes (nobody's step should wait for it). The
history of a transient-local publisher outlives its subscribers: the next one to come would get,
first, the copy published when the last one left, stamped long before /clock. So when a
publication is skipped for want of a subscriber and a copy is held, the publisher is made anew,
with an empty history, and a late subscriber's first message is the next one published.
"""
from .qos import LATCHED_QOS


class FreshLatched:
    """publish(msg) or skipped() each time a message is due; watched() says which."""

    def __init__(self, node, msg_type, topic, qos=LATCHED_QOS):
        self._node, self._args = node, (msg_type, topic, qos)
        self._pub = node.create_publisher(msg_type, topic, qos)
        self._holds = False   # its history holds a message

    def watched(self):
        """Whether a subscriber is matched now."""
        return self._pub.get_subscription_count() > 0

    def publish(self, msg):
        """Publish msg (the history now holds it)."""
        self._pub.publish(msg)
        self._holds = True

    def skipped(self):
        """A message was due and nobody subscribes: forget the one held, if any."""
        if self._holds:
            self._node.destroy_publisher(self._pub)
            self._pub = self._node.create_publisher(*self._args)
            self._holds = False

    def get_subscription_count(self):
        """The publisher's matched subscribers, as rclpy's Publisher says."""
        return self._pub.get_subscription_count()
