"""The arguments of launch/swarm.launch.py and the SwarmSpec they make (no `launch` needed here).

The launch file declares ARGS and turns their values into a SwarmSpec with spec_from_arguments;
then, like the `caepso run --engine ros` launcher, it starts swarm.process_list(spec). Keeping
this part out of the launch file lets the tests check it where `launch` is not installed.

params_file (a ROS parameters YAML such as config/swarm.yaml) is read into the spec: its world
section ('/world', '/**', ...) gives the WorldConfig values, its robot section ('/robot_*/robot',
'/**', ...) the controller parameters. The arguments robots, controller, scenario, seed, noise,
mode and knowledge_file are empty by default: given, they win over the file; empty, the file's
value is used, else the default of `caepso run` (5 caepso robots, homogeneous, seed 1, illusion,
lockstep, the bundled knowledge file; knowledge_file:=none for CAEPSO without it). The file is
also passed to every node, so parameters that are not part of the spec (lockstep_timeout,
publish_period, inbox_timeout, mask_period, ...) reach the nodes too; the process list's own
values come after it (every world field, and every robot value the spec sets or derives from the
world), so the two never disagree.
"""
import fnmatch
from dataclasses import fields

import yaml

from world_sim.config import WorldConfig

from caepso_ros.core.params import ControllerParams

from .swarm import WORLD_DERIVED, SwarmSpec

# name: (default, description), in the order `ros2 launch -s` shows them
ARGS = {
    'robots': ('', 'number of robots (empty: params_file, else 5)'),
    'controller': ('', 'random, linear, pso, aepso or caepso (empty: params_file, else caepso)'),
    'scenario': ('', 'homogeneous or heterogeneous (empty: params_file, else homogeneous)'),
    'knowledge_file': ('', 'past-knowledge YAML for caepso (empty: params_file, else the bundled file; '
                           'none: no past knowledge)'),
    'seed': ('', 'run seed (empty: params_file, else 1)'),
    'noise': ('', 'illusion, illusion-recomputed, relational, random or none (empty: params_file, else illusion)'),
    'mode': ('', 'lockstep or realtime (empty: params_file, else lockstep)'),
    'params_file': ('', 'ROS parameters YAML (e.g. config/swarm.yaml): the rest of the world and robot '
                        'parameters; the arguments above, when given, win over it'),
    'record': ('false', 'also record the swarm topics with ros2 bag record'),
    'bag': ('swarm_bag', 'bag directory when record:=true'),
    'use_sim_time': ('false', 'robots follow /clock (the world publishes it and always runs on steady time)'),
    'output_dir': ('', 'where the world writes summary.json, events.jsonl, trajectories.npz'),
}
# what an empty argument means when params_file does not set it either (those of `caepso run`)
DEFAULTS = {'robots': 5, 'controller': 'caepso', 'scenario': 'homogeneous', 'seed': 1, 'noise': 'illusion',
            'mode': 'lockstep'}

WORLD_NODE, ROBOT_NODE = '/world', '/robot_0/robot'
# robot parameters the spec derives from the world's (controller_params): never from the robot section
_FROM_WORLD = set(WORLD_DERIVED)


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
    from .cli import bundled_knowledge
    v = {k: d for k, (d, _) in ARGS.items()}
    v.update({k: val for k, val in values.items() if val is not None})
    world, robot = params_file_values(v['params_file']) if v['params_file'] else ({}, {})

    def pick(name, section, convert=str):
        if v[name] != '':
            return convert(v[name])
        return convert(section[name]) if section.get(name) not in (None, '') else DEFAULTS[name]

    wnames = {f.name for f in fields(WorldConfig)}
    changes = {k: (tuple(val) if isinstance(val, list) else val) for k, val in world.items() if k in wnames}
    changes.update(robots=pick('robots', world, int), scenario=pick('scenario', world),
                   seed=pick('seed', world, int), noise=pick('noise', world))
    controller = pick('controller', robot)
    knowledge = v['knowledge_file'] or str(robot.get('knowledge_file') or '') or bundled_knowledge()
    if knowledge == 'none' or controller != 'caepso':
        knowledge = ''
    cnames = {f.name for f in fields(ControllerParams)} - _FROM_WORLD
    overrides = tuple(sorted((k, val) for k, val in robot.items() if k in cnames))
    spec = SwarmSpec(controller=controller, knowledge_file=knowledge, mode=pick('mode', world),
                     robot_overrides=overrides).with_world(**changes)
    return spec.validate(), v['output_dir']
