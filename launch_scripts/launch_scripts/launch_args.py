"""The arguments of launch/swarm.launch.py and the SwarmSpec they make (no `launch` needed here).

The launch file declares ARGS and turns their values into a SwarmSpec with spec_from_arguments;
then, like the `caepso run --engine ros` launcher, it starts swarm.process_list(spec). Keeping
this part out of the launch file lets the tests check it where `launch` is not installed.

params_file (a ROS parameters YAML such as config/swarm.yaml) is read into the spec: its world
section ('/world', '/**', ...) gives the WorldConfig values, its robot section ('/robot_*/robot',
'/**', ...) the controller parameters; then the arguments robots, controller, scenario, seed,
noise, mode and knowledge_file are applied on top (they always win). The file is also passed to
every node, so parameters that are not part of the spec (lockstep_timeout, publish_period,
inbox_timeout, mask_period, ...) reach the nodes too; the process list's own values come after it
and are the same values, so the two never disagree.
"""
import fnmatch
from dataclasses import fields

import yaml

from world_sim.config import WorldConfig

from caepso_ros.core.params import ControllerParams

from .swarm import SwarmSpec

# name: (default, description), in the order `ros2 launch -s` shows them
ARGS = {
    'robots': ('5', 'number of robots'),
    'controller': ('caepso', 'random, linear, pso, aepso or caepso'),
    'scenario': ('homogeneous', 'homogeneous or heterogeneous'),
    'knowledge_file': ('', 'past-knowledge YAML for caepso ("" for none)'),
    'seed': ('1', 'run seed'),
    'noise': ('illusion', 'illusion, illusion-recomputed, relational, random or none'),
    'mode': ('lockstep', 'lockstep or realtime'),
    'params_file': ('', 'ROS parameters YAML (e.g. config/swarm.yaml): the rest of the world and robot '
                        'parameters; the arguments above win over it'),
    'record': ('false', 'also record the swarm topics with ros2 bag record'),
    'bag': ('swarm_bag', 'bag directory when record:=true'),
    'use_sim_time': ('false', 'robots follow /clock (the world publishes it and always runs on steady time)'),
    'output_dir': ('', 'where the world writes summary.json, events.jsonl, trajectories.npz'),
}

WORLD_NODE, ROBOT_NODE = '/world', '/robot_0/robot'
# robot parameters the spec derives from the world's (controller_params): never from the robot section
_FROM_WORLD = {'size', 'area_size', 'vmax', 'max_steps', 'detection_radius', 'swarm_size', 'obstacle_clearance'}


def _section_matches(key, node):
    pattern = key if key.startswith('/') else '/' + key
    return fnmatch.fnmatchcase(node, pattern.replace('**', '*'))


def params_file_values(path):
    """({world parameter: value}, {robot parameter: value}) of a ROS parameters YAML file."""
    with open(path) as f:
        doc = yaml.safe_load(f) or {}
    if not isinstance(doc, dict):
        raise ValueError(f'{path}: not a ROS parameters file (a mapping of node names)')
    world, robot = {}, {}
    for key, body in doc.items():
        params = (body or {}).get('ros__parameters', {}) if isinstance(body, dict) else {}
        if _section_matches(str(key), WORLD_NODE):
            world.update(params)
        if _section_matches(str(key), ROBOT_NODE):
            robot.update(params)
    return world, robot


def spec_from_arguments(values):
    """(SwarmSpec, output_dir) of the launch arguments (strings, as LaunchConfiguration gives them)."""
    v = {k: d for k, (d, _) in ARGS.items()}
    v.update({k: val for k, val in values.items() if val is not None})
    world, robot = params_file_values(v['params_file']) if v['params_file'] else ({}, {})
    wnames = {f.name for f in fields(WorldConfig)}
    changes = {k: (tuple(val) if isinstance(val, list) else val) for k, val in world.items() if k in wnames}
    changes.update(robots=int(v['robots']), scenario=v['scenario'], seed=int(v['seed']), noise=v['noise'])
    cnames = {f.name for f in fields(ControllerParams)} - _FROM_WORLD
    overrides = tuple(sorted((k, val) for k, val in robot.items() if k in cnames))
    spec = SwarmSpec(controller=v['controller'], knowledge_file=v['knowledge_file'], mode=v['mode'],
                     robot_overrides=overrides).with_world(**changes)
    return spec.validate(), v['output_dir']
