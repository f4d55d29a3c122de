"""The arguments of launch/swarm.launch.py and the SwarmSpec they make (no `launch` needed here).

The launch file declares ARGS and turns their values into a SwarmSpec with spec_from_arguments;
then, like the `caepso run --engine ros` launcher, it starts swarm.process_list(spec). Keeping
this part out of the launch file lets the tests check it where `launch` is not installed.

params_file (a ROS parameters YAML such as config/swarm.yaml) is read into the spec: its world
section ('/world', '/**', ...) gives the WorldConfig values, its robot section ('/**/robot',
'/*/robot', '/robot_0/robot', '/**', ...) the controller parameters; keys follow rcl's rules
(a wildcard is a whole name), and a key rcl would refuse is refused here too. The arguments
robots, controller, scenario, seed, noise, mode and knowledge_file are empty by default: given,
they win over the file; empty, the file's value is used, else the default of `caepso run`
(5 caepso robots, homogeneous, seed 1, WorldConfig's noise, lockstep, the bundled knowledge file;
knowledge_file:=none for CAEPSO without it). The file is also passed to every node, so parameters
that are not part of the spec (lockstep_timeout, publish_period, inbox_timeout, mask_period, ...)
reach the nodes too; the process list's own values come after it in a section named after the
node itself (node_sections), which rcl applies after the file's sections, so the two never
disagree.
"""
import difflib
import re
from dataclasses import fields


from caepso_common import geometry
from caepso_common.safe_yaml import safe_load
from world_sim.core.config import WorldConfig
from world_sim.core.noise import MODES as NOISE_MODES

from caepso_ros.core.params import ControllerParams
from caepso_ros.core.registry import CONTROLLERS

from .swarm import SwarmSpec, serving_missions

# name: (default, description), in the order `ros2 launch -s` shows them
ARGS = {
    'robots': ('', 'number of robots (empty: params_file, else 5)'),
    'controller': ('', ', '.join(CONTROLLERS) + ' (empty: params_file, else caepso)'),
    'scenario': ('', 'homogeneous or heterogeneous (empty: params_file, else homogeneous)'),
    'knowledge_file': ('', 'past-knowledge YAML for caepso (empty: params_file, else the bundled file; '
                           'none: no past knowledge)'),
    'seed': ('', 'run seed (empty: params_file, else 1)'),
    'noise': ('', ', '.join(NOISE_MODES) + f' (empty: params_file, else {WorldConfig().noise})'),
    'mode': ('', 'lockstep or realtime (empty: params_file, else lockstep)'),
    'params_file': ('', 'ROS parameters YAML (e.g. config/swarm.yaml): the rest of the world and robot '
                        'parameters; the arguments above, when given, win over it'),
    'record': ('false', 'also record the swarm topics into bag with caepso record; the world waits for it '
                        'before step 0, so the bag holds the whole run'),
    'bag': ('swarm_bag', 'bag directory when record:=true'),
    'use_sim_time': ('false', 'robots follow /clock (the world publishes it and always runs on steady time)'),
    'output_dir': ('', 'where the world writes summary.json, events.jsonl, trajectories.npz'),
    'missions': ('one', 'one: run one mission and exit; action: the world and robots stay up and the world runs '
                        'a mission for each goal of /world/run_mission (caepso_msgs/action/RunMission)'),
}
# what an empty argument means when params_file does not set it either (those of `caepso run`)
DEFAULTS = {'robots': 5, 'controller': 'caepso', 'scenario': 'homogeneous', 'seed': 1, 'noise': WorldConfig().noise,
            'mode': 'lockstep'}

WORLD_NODE, ROBOT_NODE = '/world', '/robot_0/robot'
# robot parameters the spec derives from the world's (controller_params): never from the robot section
_FROM_WORLD = set(geometry.FROM_WORLD)


_TOKEN = re.compile(r'^([A-Za-z0-9_]+|\*|\*\*)$')


def _section_matches(key, node):
    """Whether a node section key of a ROS parameters file applies to the node `node`, as rcl reads
    it: names separated by '/', where a wildcard is a whole name (`*` one name, `**` any number).
    A key rcl refuses (`/robot_*/robot`) raises ValueError: every node would exit on that file."""
    tokens = [t for t in key.strip('/').split('/')]
    bad = [t for t in tokens if not _TOKEN.match(t)]
    if bad:
        raise ValueError(f'node section {key!r}: {bad[0]!r} is not a name (letters, digits, _) nor a whole '
                         f'wildcard (* or **); rcl refuses the file (e.g. /**/robot, /*/robot)')
    rx = ''.join('(/[^/]+)*' if t == '**' else '/[^/]+' if t == '*' else '/' + re.escape(t) for t in tokens)
    return re.fullmatch(rx, node) is not None


def check_arguments(argv):
    """ValueError (one line) when argv (`name:=value` strings, as ros2 launch passes them) names an
    argument ARGS does not declare: launch would keep it as a configuration nothing reads."""
    given = [a.split(':=', 1)[0] for a in argv or () if ':=' in a]
    unknown = [name for name in given if name not in ARGS]
    if unknown:
        close = difflib.get_close_matches(unknown[0], list(ARGS), n=1)
        hint = f' (did you mean {close[0]}?)' if close else ''
        raise ValueError(f'unknown launch argument {unknown[0]}{hint}: swarm.launch.py takes '
                         f'{", ".join(ARGS)} (`ros2 launch -s launch_scripts swarm.launch.py` describes them)')


def params_file_values(path):
    """({world parameter: value}, {robot parameter: value}) of a ROS parameters YAML file."""
    with open(path) as f:
        doc = safe_load(f) or {}   # bounded alias expansion: a params file may come from anyone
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
    from .knowledge_files import bundled_knowledge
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
    if v['missions'] not in ('one', 'action'):
        raise ValueError(f"invalid argument missions:={v['missions']}: must be one or action")
    if v['missions'] == 'action':
        spec = serving_missions(spec)
    return spec.validate(), v['output_dir']


def node_names(proc):
    """Fully qualified names of the nodes a swarm.ProcessSpec starts (the world process also holds
    /radio, which declares no parameters)."""
    if proc.executable == 'world':
        return ['/world']
    ids = dict(proc.parameters).get('robot_ids')
    if ids is not None:
        return [f'/robot_{i}/robot' for i in ids]
    return [f'{proc.namespace}/robot']


def node_sections(proc, extra=None):
    """A ROS parameters document of the process's own values, in sections named after its nodes.

    Why not a plain dict for launch_ros: it writes those into a `/**` section, and rcl merges
    sections of the same name and applies sections in the order it first saw their names, so a
    params file's `/**` (first) and then `/world` would be applied after the launch's values and
    win over the arguments. A section named after the node comes after every section of the file
    that is not that name, and merged into the file's own section of that name it is the later one.
    """
    values = {k: (list(v) if isinstance(v, tuple) else v) for k, v in proc.parameters}
    values.update(extra or {})
    return {name: {'ros__parameters': dict(values)} for name in node_names(proc)}
