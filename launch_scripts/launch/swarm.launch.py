"""Launch a whole swarm: the world (with its radio) and one robot node per id.

  ros2 launch launch_scripts swarm.launch.py robots:=5 controller:=caepso seed:=1   # bundled knowledge
  ros2 launch launch_scripts swarm.launch.py knowledge_file:=none                   # without it
  ros2 launch launch_scripts swarm.launch.py params_file:=my_swarm.yaml record:=true bag:=run1

The processes come from launch_scripts.swarm.process_list, the same list the `caepso run
--engine ros` launcher starts, so both start exactly the same nodes with the same parameters;
launch_scripts.launch_args turns the arguments (and params_file) into the SwarmSpec. Every robot
is a `robot` node with namespace /robot_<id>. Each node gets params_file (when given), then its
own values in a section named after it (launch_args.node_sections), so the arguments win over the
file. record:=true starts `caepso record` and sets the world's wait_for_recorder. `ros2 launch -s`
lists the arguments; one it does not list is refused in one line and exit status 2 before anything
starts (launch itself would keep it as a configuration nothing reads). Each process is labelled
after what it runs (world, robot_0, robot_1, ..., record), so `[robot_0-3]` is robot 0.
"""
import os
import sys
import shutil
import tempfile
from dataclasses import replace

import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnShutdown
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from ament_index_python.packages import get_package_prefix

from launch_scripts.launch_args import ARGS, check_arguments, node_sections, spec_from_arguments
from launch_scripts.swarm import RECORDER_NODE, process_list, swarm_topics


def _check_arguments(context):
    try:
        check_arguments(context.argv)
    except ValueError as e:
        # an exception here is launch's multi-line "Caught exception in launch" and exit 1; a typo
        # is bad input like a node's unknown parameter: one line, exit 2. Nothing has started yet.
        print(f'swarm.launch.py: {e}', file=sys.stderr, flush=True)
        os._exit(2)
    return []


def _nodes(context):
    values = {k: LaunchConfiguration(k).perform(context) for k in ARGS}
    spec, output_dir = spec_from_arguments(values)
    params_file = [os.path.abspath(values['params_file'])] if values['params_file'] else []
    use_sim_time = values['use_sim_time'].strip().lower() in ('true', '1', 'yes')
    if values['record'].strip().lower() in ('true', '1', 'yes'):
        spec = replace(spec, world_extra=spec.world_extra + (('wait_for_recorder', RECORDER_NODE),))
    # the launch's own values go into a section named after each node, in a file passed after
    # params_file: rcl then applies them last, so the arguments win over the file (node_sections)
    folder = tempfile.mkdtemp(prefix='caepso_launch_')
    actions = []
    for proc in process_list(spec, output_dir=output_dir):
        extra = {} if proc.executable == 'world' else {'use_sim_time': use_sim_time}
        own = os.path.join(folder, f'{proc.name}.yaml')
        with open(own, 'w') as f:
            yaml.safe_dump(node_sections(proc, extra), f, sort_keys=False)
        # no node name: the world process also holds the radio node, and a name would rename both;
        # exec_name only labels the process (robot_0, not robot-3)
        actions.append(Node(package=proc.package, executable=proc.executable, namespace=proc.namespace or None,
                            exec_name=proc.name, parameters=params_file + [own], output='screen'))
    actions.append(RegisterEventHandler(OnShutdown(on_shutdown=lambda event, ctx: shutil.rmtree(folder, True))))
    return actions


def generate_launch_description():
    """The launch description ros2 launch reads: the arguments of launch_args.ARGS, the world and
    robot nodes of the chosen swarm, and the recorder when record:=true."""
    args = [DeclareLaunchArgument(k, default_value=d, description=h) for k, (d, h) in ARGS.items()]
    # `caepso record` (launch_scripts.bags.recorder): what `ros2 bag record -e` does, also where rosbag2 is not
    # installed (PyPI); with record:=true the world waits until it has subscribed every swarm topic
    # before step 0 (wait_for_recorder, set in _nodes), so the bag holds the whole mission
    record = ExecuteProcess(
        cmd=[os.path.join(get_package_prefix('launch_scripts'), 'lib', 'launch_scripts', 'caepso'), 'record',
             '-o', LaunchConfiguration('bag'), '--topics', swarm_topics()],
        name='record', condition=IfCondition(LaunchConfiguration('record')), output='screen')
    return LaunchDescription(args + [OpaqueFunction(function=_check_arguments), record,
                                     OpaqueFunction(function=_nodes)])
