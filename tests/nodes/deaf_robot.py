"""A `robot` that sends but never hears: the real RobotNode and command line, its observations
dropped on arrival, as a robot whose reader never gets them would (seen in a 40-robot run under
load). It keeps sending its join, so the world loses it, takes it back, loses it again ...

  python deaf_robot.py --ros-args -r __ns:=/robot_1 -p robot_id:=1 ...
"""
from caepso_ros.robot_node import RobotNode, spin_robots
from caepso_common.entry import build_or_exit, init_or_exit
from rclpy.signals import SignalHandlerOptions


def build():
    node = RobotNode()
    node._on_observation_raw = lambda data: None
    # the subscription holds the bound method: replace its callback too
    for sub in node.subscriptions:
        if sub.topic_name.endswith('/observation'):
            sub.callback = lambda msg: None
    return node


def main():
    init_or_exit('robot', None, signal_handler_options=SignalHandlerOptions.NO)
    node = build_or_exit('robot', build)
    spin_robots([node], 'events')


if __name__ == '__main__':
    main()
