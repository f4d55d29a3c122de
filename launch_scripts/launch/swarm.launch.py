"""Launch a whole swarm: the world (with its radio) and one robot node per id.

  ros2 launch launch_scripts swarm.launch.py robots:=5 controller:=caepso seed:=1 \
      knowledge_file:=$(ros2 pkg prefix launch_scripts)/share/launch_scripts/knowledge/aepso-illusion-homogeneous.yaml

The processes come from launch_scripts.swarm.process_list, the same list the `caepso run
--engine ros` launcher starts, so both start exactly the same nodes with the same parameters.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, GroupAction, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node, PushROSNamespace, SetParameter

from launch_scripts.swarm import SwarmSpec, process_list, swarm_topics

ARGS = {
    'robots': ('5', 'number of robots'),
    'controller': ('caepso', 'random, linear, pso, aepso or caepso'),
    'scenario': ('homogeneous', 'homogeneous or heterogeneous'),
    'knowledge_file': ('', 'past-knowledge YAML for caepso ("" for none)'),
    'seed': ('1', 'run seed'),
    'noise': ('illusion', 'illusion, illusion-recomputed, relational, random or none'),
    'mode': ('lockstep', 'lockstep or realtime'),
    'params_file': ('', 'parameters YAML applied to every node (e.g. config/swarm.yaml)'),
    'record': ('false', 'also record the swarm topics with ros2 bag record'),
    'bag': ('swarm_bag', 'bag directory when record:=true'),
    'use_sim_time': ('true', 'nodes follow /clock'),
    'output_dir': ('', 'where the world writes summary.json, events.jsonl, trajectories.npz'),
}


def _nodes(context):
    v = {k: LaunchConfiguration(k).perform(context) for k in ARGS}
    spec = SwarmSpec(controller=v['controller'], knowledge_file=v['knowledge_file'], mode=v['mode']).with_world(
        robots=int(v['robots']), scenario=v['scenario'], seed=int(v['seed']), noise=v['noise'])
    spec.validate()
    extra = [v['params_file']] if v['params_file'] else []
    actions = []
    for proc in process_list(spec, output_dir=v['output_dir']):
        node = Node(package=proc.package, executable=proc.executable, name=None if proc.name.startswith('robot') else proc.name,
                    parameters=extra + [dict(proc.parameters)], output='screen')
        if proc.namespace:
            actions.append(GroupAction([PushROSNamespace(proc.namespace), node]))
        else:
            actions.append(node)
    return actions


def generate_launch_description():
    args = [DeclareLaunchArgument(k, default_value=d, description=h) for k, (d, h) in ARGS.items()]
    record = ExecuteProcess(
        cmd=['ros2', 'bag', 'record', '-o', LaunchConfiguration('bag'), '--include-hidden-topics',
             '-e', swarm_topics()],
        condition=IfCondition(LaunchConfiguration('record')), output='screen')
    return LaunchDescription(args + [SetParameter('use_sim_time', LaunchConfiguration('use_sim_time')),
                                     record, OpaqueFunction(function=_nodes)])
