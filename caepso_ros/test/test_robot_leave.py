"""A robot node that told the world it leaves sends no join after it: its timer re-sends joins in
its first seconds (and after a silence), and one after the leave would ask the world to take back
a robot that is about to exit. A real RobotNode and a listener in one rclpy context."""
import subprocess
import sys
import threading

import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.logging import LoggingSeverity
from rclpy.parameter import Parameter

from helpers import spin_until
from caepso_common.qos import STREAM_QOS
from caepso_msgs import msg as m
from caepso_ros.robot_node import RobotNode


def test_after_its_leave_a_robot_sends_no_join():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        robot = RobotNode(robot_id=0, context=ctx, parameter_overrides=[Parameter('swarm_size', value=2)])
        robot.get_logger().set_level(LoggingSeverity.ERROR)
        listener = rclpy.create_node('join_listener', context=ctx)
        heard = []
        listener.create_subscription(m.Join, '/robot_0/join', heard.append, STREAM_QOS)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(robot)
        executor.add_node(listener)
        # joins go out every 0.5 s in the robot's first 3 s: the listener hears one once matched
        assert spin_until(executor, lambda: any(not j.leaving for j in heard), 10.0), heard
        robot.leave()
        left_at = len(heard)
        spin_until(executor, lambda: False, 1.6)       # three ticks of its timer, still in its first 3 s
        after = heard[left_at:]
        assert [j.leaving for j in after] == [True], [(j.leaving, j.instance) for j in after]
        executor.shutdown()
        listener.destroy_node()
        robot.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


# A reader in its own process: within one process Fast DDS delivers intra-process and counts a
# sample acknowledged at once, which would hide the heartbeat's delay.
LISTENER = """
import rclpy
from caepso_common.qos import STREAM_QOS
from caepso_msgs import msg as m
rclpy.init()
node = rclpy.create_node('join_listener')
node.create_subscription(m.Join, '/robot_0/join', lambda msg: print('leave' if msg.leaving else 'join', flush=True),
                         STREAM_QOS)
rclpy.spin(node)
"""


def test_a_leave_is_acknowledged_without_waiting_for_a_periodic_heartbeat():
    """A robot waits for its leave to be acknowledged before it exits (spin_robots). Fast DDS
    attaches a heartbeat to a sample only when the writer's history is full, else the reader acks
    at the next periodic heartbeat (every 3 s): the join writer keeps one message (JOIN_WRITER_QOS),
    so each leave is acknowledged at once. Three in a row: by chance alone, with a deeper history,
    each would be acknowledged within its second about one time in three."""
    listener = subprocess.Popen([sys.executable, '-c', LISTENER], stdout=subprocess.PIPE, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        robot = RobotNode(robot_id=0, context=ctx, parameter_overrides=[Parameter('swarm_size', value=2)])
        robot.get_logger().set_level(LoggingSeverity.ERROR)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(robot)
        lines = []
        threading.Thread(target=lambda: lines.extend(listener.stdout), daemon=True).start()
        # the listener heard a join: it is matched and its acknowledgements flow
        assert spin_until(executor, lambda: 'join\n' in lines, 20.0), lines
        for _ in range(3):
            publisher = robot.leave()
            assert publisher.wait_for_all_acked(Duration(seconds=1.0)), 'a leave waited for a periodic heartbeat'
        executor.shutdown()
        robot.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        listener.kill()
        listener.wait()
