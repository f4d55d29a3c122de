"""The `robots` executable: several robot nodes in one process, spun by one executor.

Each id of `robot_ids` gets its own RobotNode in namespace /robot_<id>, exactly the node the
`robot` executable runs (same topics, same parameters, same controller), so a swarm of 50 robots
can run as a handful of processes instead of 50 (an idle rclpy process costs 65-77 MB; see
README "Faults and scale"). Every other parameter on the command line applies to all of them.

  ros2 run caepso_ros robots --ros-args -p robot_ids:=[0,1,2] -p controller:=caepso -p seed:=1

Do not give a namespace (-r __ns:=...): it would put every robot into the same one.
The process ends when every robot got the world's done observation, or on SIGINT/SIGTERM.
"""
import sys

from rclpy.node import Node
from rcl_interfaces.msg import ParameterDescriptor

from caepso_common.entry import build_or_exit, init_or_exit

from .robot_node import RobotNode, spin_robots


def read_robot_ids(context=None):
    """robot_ids (and executor) from the command line, through a short-lived node of their own."""
    host = Node('robots', context=context, automatically_declare_parameters_from_overrides=False)
    try:
        host.declare_parameter('robot_ids', [0], ParameterDescriptor(
            description='Ids of the robots this process hosts, each in namespace /robot_<id>.', read_only=True))
        host.declare_parameter('executor', 'events', ParameterDescriptor(
            description='Executor: events (fast) or single.', read_only=True))
        ids = list(host.get_parameter('robot_ids').value)
        executor = host.get_parameter('executor').value
    finally:
        host.destroy_node()
    if not ids or len(set(ids)) != len(ids) or any(not isinstance(i, int) or i < 0 for i in ids):
        raise ValueError(f'invalid parameter robot_ids={ids!r}: distinct ids >= 0')
    return ids, executor


def main(args=None):
    """Entry point of `robots`: several robot nodes in one process (one executor), for swarms too
    large for a process per robot."""
    init_or_exit('robots', args)

    def build():
        ids, executor = read_robot_ids()
        return [RobotNode(robot_id=i) for i in ids], executor
    nodes, executor = build_or_exit('robots', build)   # a bad parameter or file: one line, exit 2
    spin_robots(nodes, executor)
    if any(n.failure for n in nodes):
        sys.exit(1)   # a controller failed: the run is failed (the world says so in its summary)


if __name__ == '__main__':
    main()
