"""The console entry points of caepso_ros (setup.py): each imports its module only once Ctrl-C is
handled (caepso_common.start says why)."""
from caepso_common.start import run


def robot():
    """`ros2 run caepso_ros robot`."""
    return run('robot', 'caepso_ros.robot_node:main')


def robots():
    """`ros2 run caepso_ros robots`."""
    return run('robots', 'caepso_ros.multi_robot_node:main')
