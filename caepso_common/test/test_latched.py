"""caepso_common.latched.FreshLatched: a late subscriber of a latched watch topic never gets a copy
published before a skipped one, only what is published after it came (real rclpy, own context)."""
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import String

from helpers import spin_until
from caepso_common.latched import FreshLatched
from caepso_common.qos import LATCHED_QOS


def test_a_late_subscriber_gets_the_next_message_not_the_one_held_before_a_skip():
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('latched_test', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        pub = FreshLatched(node, String, '/latched_test')
        pub.publish(String(data='old'))      # held in the history
        pub.skipped()                        # due again, nobody listens: forgotten
        got = []
        node.create_subscription(String, '/latched_test', lambda m: got.append(m.data), LATCHED_QOS)
        assert spin_until(executor, pub.watched)
        spin_until(executor, lambda: got, timeout=1.0)
        assert got == [], 'the copy held before the skip reached the late subscriber'
        pub.publish(String(data='new'))
        assert spin_until(executor, lambda: got) and got == ['new']
    finally:
        rclpy.try_shutdown(context=context)


def test_without_a_skip_a_late_subscriber_gets_the_latched_copy():
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('latched_test_kept', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        pub = FreshLatched(node, String, '/latched_test_kept')
        pub.publish(String(data='current'))
        got = []
        node.create_subscription(String, '/latched_test_kept', lambda m: got.append(m.data), LATCHED_QOS)
        assert spin_until(executor, lambda: got) and got == ['current']
    finally:
        rclpy.try_shutdown(context=context)
