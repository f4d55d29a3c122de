"""Where each robot is, as ROS tools expect it: /tf and /robot_<i>/pose, published by the world.

The world owns the true pose (a robot only knows what its observation says), so the world
publishes it, at the sim time of the step it shows:

  /tf                tf2_msgs/TFMessage, one transform map -> robot_<i>/base_link per robot
  /robot_<i>/pose    geometry_msgs/PoseStamped in frame map

PoseStamped, not nav_msgs/Odometry: the world knows a pose and nothing of the uncertainty or the
twist an Odometry carries, and a covariance of zeros would claim a certainty no odometer has.
The heading is the direction of the robot's last move (the model has no orientation), so RViz's
axes point where the robot went; it is 0 until it first moves.

Both are streams (reliable, volatile, as tf2 publishes /tf): a late subscriber gets the next step,
never an old one. They are built only while someone subscribes: nobody's step waits for them.

tf2_msgs comes with every ROS 2 install from apt, but not with the PyPI wheels alone (this
workspace's set-up builds it from ../shared/ros2-upstream): without it the world publishes no /tf,
says so once, and runs on; the poses are still on /robot_<i>/pose.
"""
import math

from geometry_msgs.msg import PoseStamped, TransformStamped
try:
    from tf2_msgs.msg import TFMessage
except ImportError:   # wheels without the upstream interfaces: no /tf (the docstring)
    TFMessage = None

from caepso_common import conversions
from caepso_common.qos import STREAM_QOS


def child_frame(robot_id):
    """A robot's frame: robot_<i>/base_link, under its namespace as tf2 users expect."""
    return f'robot_{robot_id}/base_link'


class PoseTopics:
    """The /tf and per-robot pose publishers of a world node."""

    def __init__(self, node, world, step_ns):
        self.world, self.step_ns = world, step_ns
        self.pub_tf = node.create_publisher(TFMessage, '/tf', STREAM_QOS) if TFMessage else None
        if TFMessage is None:
            node.get_logger().warning('tf2_msgs is not installed: no /tf (poses on /robot_<i>/pose)')
        self.pub_pose = {i: node.create_publisher(PoseStamped, f'/robot_{i}/pose', STREAM_QOS)
                         for i in world.robot_ids}
        self._last = {}                               # robot id -> (x, y) last published
        self._yaw = {i: 0.0 for i in world.robot_ids}

    def _headings(self, positions):
        for i, (x, y) in positions.items():
            last = self._last.get(i)
            if last is not None and (x, y) != last:
                self._yaw[i] = math.atan2(y - last[1], x - last[0])
            self._last[i] = (x, y)

    def publish(self, only_watched=True):
        """The current step's poses (only for subscribers when only_watched)."""
        tf_watched = self.pub_tf is not None and self.pub_tf.get_subscription_count() > 0
        watched = [i for i, p in self.pub_pose.items() if p.get_subscription_count()]
        positions = self.world.positions()
        self._headings(positions)
        if only_watched and not tf_watched and not watched:
            return
        stamp = conversions.sim_time(self.world.step, self.step_ns)
        transforms = []
        for i in sorted(positions):
            x, y = float(positions[i][0]), float(positions[i][1])
            qz, qw = math.sin(self._yaw[i] / 2), math.cos(self._yaw[i] / 2)
            if self.pub_tf is not None and (tf_watched or not only_watched):
                t = TransformStamped()
                t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, conversions.FRAME, child_frame(i)
                t.transform.translation.x, t.transform.translation.y = x, y
                t.transform.rotation.z, t.transform.rotation.w = qz, qw
                transforms.append(t)
            if i in watched or not only_watched:
                pose = PoseStamped()
                pose.header.stamp, pose.header.frame_id = stamp, conversions.FRAME
                pose.pose.position.x, pose.pose.position.y = x, y
                pose.pose.orientation.z, pose.pose.orientation.w = qz, qw
                self.pub_pose[i].publish(pose)
        if transforms:
            self.pub_tf.publish(TFMessage(transforms=transforms))
