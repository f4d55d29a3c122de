"""The `robots` executable: several robot nodes in one process, spun by one executor.

Each id of `robot_ids` gets its own RobotNode in namespace /robot_<id>, exactly the node the
`robot` executable runs (same topics, same parameters, same controller), so a swarm of 50 robots
can run as a handful of processes instead of 50 (an idle rclpy process costs 65-77 MB; see
docs/OPERATIONS.md "Faults and scale"). Every other parameter on the command line applies to all of them.

  ros2 run caepso_ros robots --ros-args -p robot_ids:=[0,1,2] -p controller:=caepso

Do not give a namespace (-r __ns:=...): it would put every robot into the same one.
The process ends when every robot got the world's done observation or was refused, or on SIGINT
or SIGTERM (each robot tells the world it leaves).
"""
import sys
from dataclasses import fields

from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from caepso_common.entry import build_or_exit, init_or_exit
from caepso_common.ros_params import declare_dataclass, note_declared, read_dataclass, refuse_undeclared

from .core.params import ControllerParams
from .node_params import RobotNodeParams, RobotsHostParams
from .robot_node import RobotNode, spin_robots


def read_host_params(context=None):
    """robot_ids and executor (RobotsHostParams) from the command line, through a short-lived node
    of their own. The command line's parameters reach the host and every robot node alike, so
    each accepts what the other declares and a name neither has is refused (ValueError)."""
    host = Node('robots', context=context, automatically_declare_parameters_from_overrides=False)
    try:
        names = declare_dataclass(host, RobotsHostParams)
        refuse_undeclared(host, declared=[f.name for cls in (RobotNodeParams, ControllerParams) for f in fields(cls)])
        note_declared(names)
        return read_dataclass(host, RobotsHostParams, names)
    finally:
        host.destroy_node()


def main(args=None):
    """Entry point of `robots`: several robot nodes in one process (one executor), for swarms too
    large for a process per robot."""
    # spin_robots handles SIGINT/SIGTERM, so that the robots can say they leave
    init_or_exit('robots', args, signal_handler_options=SignalHandlerOptions.NO)

    def build():
        host = read_host_params()
        return [RobotNode(robot_id=i) for i in host.robot_ids], host.executor
    nodes, executor = build_or_exit('robots', build)   # a bad parameter or file: one line, exit 2
    sys.exit(spin_robots(nodes, executor))   # 2: a robot refused, 1: a controller failed (exit_status)


if __name__ == '__main__':
    main()
