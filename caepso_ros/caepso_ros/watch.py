"""What a person watches of one robot, as messages: its state, its path and its mask grid.

Message building only (no rclpy), for the robot node's state, path and mask topics; none of it
feeds back into the run.
"""

from geometry_msgs.msg import Pose, PoseStamped
from nav_msgs.msg import Path
from caepso_msgs import msg as caepso_msg

from caepso_common.conversions import FRAME


def state_msg(session, command, step, stamp):
    """The RobotState of a decided step: what the controller chose and the session's counters."""
    state = caepso_msg.RobotState(
        step=step, robot_id=session.robot_id, controller=session.controller_name,
        behaviour=command.behaviour, target_row=command.target_row, target_col=command.target_col,
        expertness=float(command.expertness), total_reward=float(command.total_reward),
        total_punishment=float(command.total_punishment), sent=session.sent, received=session.received,
        rejected=session.rejected + session.controller.rejected)
    mask = session.controller.mask()
    if mask is not None:
        state.observed_cells = int(((mask[1] == 1) | (mask[1] == 3)).sum())
    state.header.stamp, state.header.frame_id = stamp, FRAME
    return state


def pose_msg(x, y, stamp):
    """One pose of the path: the robot at (x, y), heading not shown."""
    pose = PoseStamped()
    pose.header.stamp, pose.header.frame_id = stamp, FRAME
    pose.pose = Pose()
    pose.pose.position.x, pose.pose.position.y = x, y
    pose.pose.orientation.w = 1.0
    return pose


def path_msg(poses, stamp):
    """The path of the poses kept (oldest first)."""
    path = Path(poses=list(poses))
    path.header.stamp, path.header.frame_id = stamp, FRAME
    return path
