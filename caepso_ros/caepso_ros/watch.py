"""What a person watches of one robot, as messages: its state, its path and its mask grid.

Message building only (no rclpy), for the robot node's state, path and mask topics; none of it
feeds back into the run.
"""
from array import array

import numpy as np
from geometry_msgs.msg import Pose, PoseStamped
from nav_msgs.msg import OccupancyGrid, Path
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


def mask_to_grid(values, area_size, stamp, top=None):
    """A mask as an OccupancyGrid in frame map: one cell per area, 0..100 = value / top, where top
    is the mask's current maximum unless given (robot parameter mask_scale); values above a given
    top are shown as 100."""
    grid = OccupancyGrid()
    grid.header.stamp, grid.header.frame_id = stamp, FRAME
    rows, cols = values.shape
    grid.info.resolution = float(area_size)
    grid.info.width, grid.info.height = cols, rows
    grid.info.origin.orientation.w = 1.0
    top = float(values.max()) if top is None else float(top)
    if top > 0:
        scaled = np.minimum((values * (100.0 / top)).round(), 100.0).astype('int8')
    else:
        scaled = values.astype('int8') * 0
    grid.data = array('b', scaled.ravel().tobytes())   # int8[]: taken as it is, not value by value
    return grid
