"""launch/swarm.launch.py starts what `caepso run --engine ros` starts.

`launch` / `launch_ros` are not installable here (no PyPI wheels), so the launch file is compiled
and read, not run: it must take its processes from launch_scripts.swarm.process_list (through
launch_args.spec_from_arguments) and its bag topics from swarm_topics, and declare the standard
arguments. Then the process list itself is checked: the world plus one robot per id in
/robot_<i>, with the parameters the launcher passes on its command lines. `ros2 launch` itself can
only be run on a machine with ROS 2 Jazzy from apt.
"""
import ast
import py_compile

import pytest
import yaml

from helpers import ROOT

from launch_scripts.knowledge_files import bundled_knowledge
from launch_scripts.launch_args import ARGS, spec_from_arguments
from launch_scripts.processes import command_line
from launch_scripts.swarm import SwarmSpec, process_list, swarm_topics
from world_sim.core.config import WorldConfig

LAUNCH = ROOT / 'launch_scripts' / 'launch' / 'swarm.launch.py'
INSTALLED = ROOT / 'install' / 'launch_scripts' / 'share' / 'launch_scripts' / 'launch' / 'swarm.launch.py'
REQUIRED_ARGS = ('robots', 'controller', 'scenario', 'knowledge_file', 'seed', 'noise', 'mode', 'params_file',
                 'record', 'use_sim_time')


def _tree():
    return ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))


def _called_names(tree):
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            names.add(f.id if isinstance(f, ast.Name) else getattr(f, 'attr', None))
    return names


def test_launch_file_compiles_and_is_installed(tmp_path):
    py_compile.compile(str(LAUNCH), cfile=str(tmp_path / 'swarm.launch.pyc'), doraise=True)
    assert INSTALLED.exists(), 'make build installs launch/*.launch.py'
    assert INSTALLED.read_text() == LAUNCH.read_text()


def test_launch_file_uses_the_launchers_process_list_and_topics():
    tree = _tree()
    calls = _called_names(tree)
    for name in ('process_list', 'swarm_topics', 'spec_from_arguments', 'node_sections', 'LaunchDescription',
                 'Node', 'DeclareLaunchArgument', 'OpaqueFunction'):
        assert name in calls, f'the launch file does not call {name}'
    imported = {(n.module, a.name) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names}
    assert ('launch_scripts.swarm', 'process_list') in imported
    assert ('launch_scripts.swarm', 'swarm_topics') in imported
    assert ('launch_scripts.launch_args', 'spec_from_arguments') in imported
    assert ('launch_scripts.launch_args', 'node_sections') in imported
    funcs = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert 'generate_launch_description' in funcs
    # no sys.argv parsing inside the launch file (STYLE.md)
    assert 'sys.argv' not in LAUNCH.read_text()


def test_launch_arguments_are_declared_with_defaults():
    for name in REQUIRED_ARGS:
        assert name in ARGS, name
        default, description = ARGS[name]
        assert isinstance(default, str) and description
    # the launch file declares exactly ARGS (a loop over it)
    assert 'DeclareLaunchArgument(k, default_value=d, description=h) for k, (d, h) in ARGS.items()' in \
        LAUNCH.read_text()


def _launcher_spec(robots=5, controller='caepso', scenario='homogeneous', seed=1, noise=None,
                   mode='lockstep', knowledge=''):
    """The spec `caepso run --engine ros` builds for the same options (launch_scripts.verbs.run)."""
    return SwarmSpec(controller=controller, knowledge_file=knowledge, mode=mode).with_world(
        seed=seed, scenario=scenario, noise=noise or WorldConfig().noise, robots=robots)


def _param_values(cmd):
    """{name: value} of the -p name:=value pairs of a command line, parsed as ROS parses them."""
    out = {}
    for flag, arg in zip(cmd, cmd[1:]):
        if flag == '-p':
            name, text = arg.split(':=', 1)
            out[name] = yaml.safe_load(text)
    return out


def _same(a, b):
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        return list(a) == list(b)
    return a == b and type(a) is type(b)


CASES = [
    dict(),
    dict(robots='3', controller='pso', seed='7', noise='none'),
    dict(robots='8', controller='aepso', scenario='heterogeneous', seed='2', noise='relational', mode='realtime'),
    dict(controller='caepso', knowledge_file='KNOWLEDGE'),
    dict(controller='caepso', knowledge_file='none'),
]


@pytest.mark.parametrize('args', CASES)
def test_process_list_is_the_launchers(args):
    args = dict(args)
    if args.get('knowledge_file') == 'KNOWLEDGE':
        args['knowledge_file'] = bundled_knowledge()
    spec, output_dir = spec_from_arguments(args)
    controller = args.get('controller', 'caepso')
    # `caepso run` loads the bundled knowledge file unless --no-knowledge: so does the launch file
    # (knowledge_file:=none is --no-knowledge)
    knowledge = args.get('knowledge_file') or bundled_knowledge()
    knowledge = '' if knowledge == 'none' or controller != 'caepso' else knowledge
    launcher = _launcher_spec(robots=int(args.get('robots', 5)), controller=controller,
                              scenario=args.get('scenario', 'homogeneous'), seed=int(args.get('seed', 1)),
                              noise=args.get('noise', WorldConfig().noise), mode=args.get('mode', 'lockstep'),
                              knowledge=knowledge)
    assert spec == launcher
    procs = process_list(spec, output_dir=output_dir)
    assert procs == process_list(launcher)
    n = spec.world.robots
    assert [(p.package, p.executable) for p in procs] == [('world_sim', 'world')] + [('caepso_ros', 'robot')] * n
    assert procs[0].namespace == ''
    assert [p.namespace for p in procs[1:]] == [f'/robot_{i}' for i in range(n)]
    for i, proc in enumerate(procs[1:]):
        params = dict(proc.parameters)
        assert params['robot_id'] == i and params['controller'] == spec.controller
        assert 'seed' not in params    # the world hands each robot its own seed (SPEC 2.6)
        if spec.controller == 'caepso':    # '' too, so that a parameters file cannot add one
            assert params['knowledge_file'] == spec.knowledge_file
        # the world-derived values always, so that a parameters file cannot make them disagree
        assert params['swarm_size'] == n and params['size'] == spec.world.size
    world = dict(procs[0].parameters)
    assert world['robots'] == n and world['seed'] == spec.world.seed and world['mode'] == spec.mode
    assert world['noise'] == spec.world.noise and world['scenario'] == spec.world.scenario
    # what the launcher passes on its command lines is what the launch file passes as parameters
    for proc in procs:
        cmd = command_line(proc)
        if proc.namespace:
            assert cmd[cmd.index('-r') + 1] == f'__ns:={proc.namespace}'
        given = _param_values(cmd)
        params = dict(proc.parameters)
        assert set(given) == set(params)
        for k, v in params.items():
            assert _same(given[k], v), (proc.name, k, given[k], v)


def test_params_file_is_read_into_the_spec(tmp_path):
    # config/swarm.yaml holds the values `caepso run` uses: the same swarm as no file, and as
    # `caepso run --engine ros` (bundled knowledge)
    config = ROOT / 'launch_scripts' / 'config' / 'swarm.yaml'
    spec, _ = spec_from_arguments({'params_file': str(config)})
    assert process_list(spec) == process_list(spec_from_arguments({})[0])
    assert process_list(spec) == process_list(_launcher_spec(knowledge=bundled_knowledge()))
    custom = tmp_path / 'swarm.yaml'
    custom.write_text('/world:\n  ros__parameters:\n    comm_range: 50.0\n    seed: 99\n'
                      '/**/robot:\n  ros__parameters:\n    c1: 0.7\n    swarm_size: 99\n')
    spec, _ = spec_from_arguments({'params_file': str(custom), 'robots': '3'})
    assert spec.world.comm_range == 50.0
    assert spec.world.seed == 99           # no seed argument: the file's
    assert spec.world.robots == 3          # the robots argument wins over the file
    assert spec.controller_params().c1 == 0.7
    assert spec.controller_params().swarm_size == 3   # from the world, never from the robot section
    procs = process_list(spec)
    assert dict(procs[0].parameters)['comm_range'] == 50.0
    assert all(dict(p.parameters)['c1'] == 0.7 for p in procs[1:])
    # the file is given to every node before the process list's values: those must override the
    # file's swarm_size 99, or the robots would disagree with the world
    assert all(dict(p.parameters)['swarm_size'] == 3 for p in procs[1:])
    spec, _ = spec_from_arguments({'params_file': str(custom), 'seed': '4'})
    assert spec.world.seed == 4 and spec.world.robots == 5
    # every argument the file can set, from the file when not given
    custom.write_text('/world:\n  ros__parameters:\n    robots: 4\n    scenario: heterogeneous\n    noise: none\n'
                      '    mode: realtime\n/**/robot:\n  ros__parameters:\n    controller: aepso\n')
    spec, _ = spec_from_arguments({'params_file': str(custom)})
    assert (spec.world.robots, spec.world.scenario, spec.world.noise, spec.mode, spec.controller,
            spec.knowledge_file) == (4, 'heterogeneous', 'none', 'realtime', 'aepso', '')


def test_params_file_keys_follow_rcl(tmp_path):
    # rcl's node keys: names separated by '/', a wildcard is a whole name (* one, ** any number);
    # `/robot_*/robot` makes rcl refuse the whole file, so the launch refuses it too (one line)
    from launch_scripts.launch_args import _section_matches
    for key, node, want in (('/**', '/world', True), ('/**', '/robot_0/robot', True), ('/world', '/world', True),
                            ('world', '/world', True), ('/**/robot', '/robot_0/robot', True),
                            ('/*/robot', '/robot_0/robot', True), ('/*/robot', '/robot', False),
                            ('/**/robot', '/robot', True), ('/robot_1/robot', '/robot_0/robot', False),
                            ('/*', '/robot_0/robot', False), ('/world', '/robot_0/world', False)):
        assert _section_matches(key, node) == want, (key, node)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/robot_*/robot:\n  ros__parameters:\n    c1: 0.7\n')
    with pytest.raises(ValueError, match='not a name'):
        spec_from_arguments({'params_file': str(bad)})


def test_node_sections_name_every_node_of_the_process():
    # the launch's own values go into sections named after the nodes (rcl applies them after a
    # params file's /** and /world sections: tests/test_ros2_tools.py checks that through ros2 launch)
    from dataclasses import replace
    from launch_scripts.launch_args import node_sections
    spec = _launcher_spec(robots=3)
    procs = process_list(spec, output_dir='/tmp/x')
    world = node_sections(procs[0])
    assert list(world) == ['/world'] and world['/world']['ros__parameters']['output_dir'] == '/tmp/x'
    assert world['/world']['ros__parameters']['robots'] == 3
    robot = node_sections(procs[2], {'use_sim_time': True})
    assert list(robot) == ['/robot_1/robot']
    assert robot['/robot_1/robot']['ros__parameters']['robot_id'] == 1
    assert robot['/robot_1/robot']['ros__parameters']['use_sim_time'] is True
    grouped = process_list(replace(spec, robots_per_process=2))
    assert list(node_sections(grouped[1])) == ['/robot_0/robot', '/robot_1/robot']
    assert list(node_sections(grouped[2])) == ['/robot_2/robot']
    # yaml can write them (tuples as lists)
    assert yaml.safe_load(yaml.safe_dump(node_sections(grouped[1])))


def test_world_waits_for_the_recorder_on_the_recorders_topics():
    from world_sim.recorder_wait import SWARM_TOPICS
    from launch_scripts.swarm import RECORDER_NODE
    assert SWARM_TOPICS.pattern == swarm_topics()
    assert "super().__init__('" + RECORDER_NODE.strip('/') + "')" in (
        ROOT / 'launch_scripts' / 'launch_scripts' / 'bags' / 'recorder.py').read_text()


def test_swarm_yaml_is_written_from_the_parameter_classes():
    """config/swarm.yaml is launch_scripts.params_file's output (every parameter documented once, on
    its dataclass field), and it names every field of the four parameter classes with its default."""
    from dataclasses import fields
    from caepso_ros.core.params import ControllerParams
    from caepso_ros.node_params import RobotNodeParams
    from launch_scripts.params_file import params_file
    from world_sim.core.config import WorldConfig
    from world_sim.node_params import WorldNodeParams
    text = (ROOT / 'launch_scripts' / 'config' / 'swarm.yaml').read_text()
    assert text == params_file(), 'config/swarm.yaml is stale: python -m launch_scripts.params_file > it'
    doc = yaml.safe_load(text)
    world, robot = doc['/world']['ros__parameters'], doc['/**/robot']['ros__parameters']
    # empty lists have no type in a parameters file: those two are listed as comments
    arrays = {'robot_types', 'robot_start'}
    assert all(f'# {a}: [' in text for a in arrays)
    expected_world = {f.name: getattr(WorldConfig(), f.name) for f in fields(WorldConfig) if f.name not in arrays}
    expected_world.update({f.name: getattr(WorldNodeParams(), f.name) for f in fields(WorldNodeParams)})
    expected_robot = {f.name: getattr(ControllerParams(), f.name) for f in fields(ControllerParams)}
    expected_robot.update({f.name: getattr(RobotNodeParams(), f.name) for f in fields(RobotNodeParams)
                           if f.name != 'robot_id'})
    # the values are the defaults (seed: 1, as caepso run uses, instead of the world node's 0; a
    # robot has no seed parameter: the world hands each robot its own)
    expected_world['seed'] = 1
    assert world == expected_world
    assert robot == expected_robot


def test_interfaces_robot_table_lists_every_robot_node_parameter_with_its_default():
    """docs/INTERFACES.md "Robot parameters" is for people; its names and defaults are those of
    RobotNodeParams (the one source: the dataclass declares them to ROS)."""
    from dataclasses import fields
    import re
    from caepso_ros.node_params import RobotNodeParams
    text = (ROOT / 'docs' / 'INTERFACES.md').read_text()
    table = text[text.index('## Robot parameters'):]
    table = table[:table.index('\n\n', table.index('|'))]
    rows = {}
    for line in table.splitlines()[3:]:
        names_cell, defaults_cell = line.split('|')[1:3]
        names = re.findall(r'`([a-z_0-9]+)`', names_cell)
        defaults = [d.strip().split(' ')[0] for d in defaults_cell.split(',')]
        rows.update(zip(names, defaults) if len(defaults) == len(names) else ((n, None) for n in names))
    for f in fields(RobotNodeParams):
        default = getattr(RobotNodeParams(), f.name)
        assert rows.get(f.name) == ('""' if default == '' else str(default)), (f.name, rows.get(f.name))


def test_bag_topics_regex_matches_the_swarm_topics():
    import re
    rx = re.compile(swarm_topics())
    for topic in ('/clock', '/world/status', '/world/markers', '/radio/stats', '/robot_0/observation',
                  '/robot_12/outbox/help', '/robot_3/mask'):
        assert rx.match(topic), topic
    for topic in ('/rosout', '/parameter_events', '/robot_x/observation'):
        assert not rx.match(topic), topic


def test_interfaces_world_table_gives_the_defaults_of_the_world_node():
    """docs/INTERFACES.md "World parameters" is for people; every name it lists has the default
    WorldConfig or WorldNodeParams declares to ROS (the table once kept a default noise mode that
    the code had replaced), and the robot table lists every controller the registry builds."""
    import re
    from dataclasses import fields
    from caepso_ros.core.registry import CONTROLLERS
    from world_sim.core.config import WorldConfig
    from world_sim.node_params import WorldNodeParams
    text = (ROOT / 'docs' / 'INTERFACES.md').read_text()
    table = text[text.index('## World parameters'):]
    table = table[table.index('| parameter'):]
    table = table[:table.index('\n\n')]
    defaults = {f.name: getattr(cls(), f.name) for cls in (WorldConfig, WorldNodeParams) for f in fields(cls)}
    listed = 0
    for line in table.splitlines()[2:]:
        names_cell, defaults_cell = line.split('|')[1:3]
        names = re.findall(r'`([a-z_0-9]+)`', names_cell)
        values = [d.strip().split(' ')[0] for d in defaults_cell.split(',')]
        assert len(values) == len(names), line
        for name, value in zip(names, values):
            want = defaults[name]
            shown = {'true': True, 'false': False, '[]': (), '""': ''}.get(value, value)
            assert shown == want or str(want) == value, (name, value, want)
            listed += 1
    assert listed >= 30
    robot_table = text[text.index('## Robot parameters'):]
    row = next(line for line in robot_table.splitlines() if line.startswith('| `controller`'))
    assert set(re.findall(r'`([a-z-]+)`', row.split('|')[3])) == set(CONTROLLERS)
