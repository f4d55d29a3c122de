"""A robot node that told the world it leaves sends no join after it: its timer re-sends joins in
its first seconds (and after a silence), and one after the leave would ask the world to take back
a robot that is about to exit. A real RobotNode and a listener in one rclpy context."""
import rclpy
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
