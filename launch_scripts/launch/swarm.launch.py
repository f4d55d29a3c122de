"""Launch a whole swarm: the world (with its radio) and one robot node per id.

  ros2 launch launch_scripts swarm.launch.py robots:=5 controller:=caepso seed:=1   # bundled knowledge
  ros2 launch launch_scripts swarm.launch.py knowledge_file:=none                   # without it
  ros2 launch launch_scripts swarm.launch.py params_file:=my_swarm.yaml record:=true bag:=run1

The processes come from launch_scripts.swarm.process_list, the same list the `caepso run
--engine ros` launcher starts, so both start exactly the same nodes with the same parameters;
launch_scripts.launch_args turns the arguments (and params_file) into the SwarmSpec. Every robot
is a `robot` node in its own group with namespace /robot_<id>. `ros2 launch -s` lists the
arguments.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, GroupAction, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node, PushROSNamespace, SetParameter

from launch_scripts.launch_args import ARGS, spec_from_arguments
from launch_scripts.swarm import process_list, swarm_topics


def _nodes(context):
    values = {k: LaunchConfiguration(k).perform(context) for k in ARGS}
    spec, output_dir = spec_from_arguments(values)
    params_file = [values['params_file']] if values['params_file'] else []
    actions = []
    for proc in process_list(spec, output_dir=output_dir):
        # no node name: the world process also holds the radio node, and a name would rename both
        node = Node(package=proc.package, executable=proc.executable,
                    parameters=params_file + [dict(proc.parameters)], output='screen')
        if proc.namespace:
            actions.append(GroupAction([
                PushROSNamespace(proc.namespace),
                SetParameter('use_sim_time', LaunchConfiguration('use_sim_time')),
                node]))
        else:
            actions.append(node)
    return actions


def generate_launch_description():
    args = [DeclareLaunchArgument(k, default_value=d, description=h) for k, (d, h) in ARGS.items()]
    record = ExecuteProcess(
        cmd=['ros2', 'bag', 'record', '-s', 'mcap', '-o', LaunchConfiguration('bag'), '-e', swarm_topics()],
        condition=IfCondition(LaunchConfiguration('record')), output='screen')
    return LaunchDescription(args + [record, OpaqueFunction(function=_nodes)])
