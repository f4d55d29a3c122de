"""A `robot` whose controller raises from step FAIL_AT_STEP on (environment), as a controller bug
would: the real RobotNode, the real command line and DDS, with the controller's step replaced.

  python failing_robot.py --ros-args -r __ns:=/robot_2 -p robot_id:=2 ...   (FAIL_AT_STEP=40)
"""
import os
import sys

from caepso_ros.robot_node import RobotNode, spin_robots
from caepso_common.entry import build_or_exit, init_or_exit

FAIL_AT = int(os.environ.get('FAIL_AT_STEP', '40'))


def build():
    node = RobotNode()
    # the session builds its controller when a run starts (with the seed the world hands it): the
    # controller it builds is the one whose step fails
    make = node.session._make_controller

    def make_failing():
        controller = make()
        step = controller.step

        def failing(obs, inbox):
            if obs.step >= FAIL_AT:
                raise OverflowError('int too large to convert to float (injected)')
            return step(obs, inbox)
        controller.step = failing
        return controller
    node.session._make_controller = make_failing
    return node


def main():
    init_or_exit('robot', None)
    node = build_or_exit('robot', build)
    sys.exit(spin_robots([node], 'events'))


if __name__ == '__main__':
    main()
