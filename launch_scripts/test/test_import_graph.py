"""The package graph: caepso_ros and world_sim both depend on caepso_common, neither on
the other, and caepso_common on neither; the pure cores import no rclpy; and no module of the
project imports, directly or through others, a module that imports it back (no import circle).

Read two ways: every import statement of the sources (ast, so an import inside a function counts
too), and what a process really loads when it imports a robot (sys.modules), which also catches an
import made through a third module.
"""
import ast
import subprocess
import sys

import pytest

from catkin_pkg.package import parse_package

import helpers

ROOT = helpers.ROOT

# package: top-level modules it must never import
FORBIDDEN = {
    'caepso_common': {'world_sim', 'caepso_ros', 'launch_scripts'},
    'caepso_ros': {'world_sim', 'launch_scripts'},
    'world_sim': {'caepso_ros', 'launch_scripts'},
}
# the pure cores: plain Python + numpy, run by the in-process engine and the nodes alike. Every
# module under a package's core/ is pure; what is not stays beside it, in the package's nodes.
PURE = [ROOT / 'caepso_ros' / 'caepso_ros' / 'core', ROOT / 'world_sim' / 'world_sim' / 'core',
        ROOT / 'caepso_common' / 'caepso_common' / 'protocol.py', ROOT / 'caepso_common' / 'caepso_common' / 'grid.py',
        ROOT / 'caepso_common' / 'caepso_common' / 'rng.py', ROOT / 'caepso_common' / 'caepso_common' / 'validation.py']


def imported_roots(path):
    """Top-level names of every module a source file imports (absolute imports; relative ones stay
    inside the package)."""
    tree = ast.parse(path.read_text(), str(path))
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots |= {a.name.split('.')[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split('.')[0])
    return roots


def sources(path):
    return [path] if path.is_file() else sorted(path.rglob('*.py'))


@pytest.mark.parametrize('package', sorted(FORBIDDEN))
def test_no_source_imports_a_package_it_must_not(package):
    bad = {str(f.relative_to(ROOT)): sorted(imported_roots(f) & FORBIDDEN[package])
           for f in sources(ROOT / package / package)}
    bad = {f: names for f, names in bad.items() if names}
    assert not bad, f'{package} imports what it must not: {bad}'


@pytest.mark.parametrize('package', sorted(FORBIDDEN))
def test_package_xml_declares_no_forbidden_dependency(package):
    pkg = parse_package(str(ROOT / package / 'package.xml'))
    declared = {d.name for d in pkg.build_depends + pkg.exec_depends + pkg.build_export_depends}
    assert not declared & FORBIDDEN[package], sorted(declared & FORBIDDEN[package])
    if package != 'caepso_common':
        assert 'caepso_common' in declared


def test_the_pure_cores_import_no_rclpy():
    bad = {str(f.relative_to(ROOT)): sorted(imported_roots(f) & {'rclpy', 'caepso_msgs', 'rosidl_runtime_py'})
           for p in PURE for f in sources(p)}
    assert not {f: n for f, n in bad.items() if n}, bad


def test_a_core_module_imports_nothing_of_its_package_outside_core():
    """A relative import out of core/ (`from ..radio_node import`) is not seen by the rclpy check
    above: a core module reaches only core modules and caepso_common."""
    bad = []
    for package in ('world_sim', 'caepso_ros'):
        for f in sources(ROOT / package / package / 'core'):
            for node in ast.walk(ast.parse(f.read_text(), str(f))):
                if isinstance(node, ast.ImportFrom) and node.level > 1:
                    bad.append((str(f.relative_to(ROOT)), '.' * node.level + (node.module or '')))
                names = ([node.module or ''] if isinstance(node, ast.ImportFrom) and node.level == 0
                         else [a.name for a in node.names] if isinstance(node, ast.Import) else [])
                bad += [(str(f.relative_to(ROOT)), n) for n in names
                        if n.split('.')[0] == package and not n.startswith(f'{package}.core')]
    assert not bad, bad


def test_loading_the_cores_loads_no_rclpy():
    """What importing every core module really loads (through caepso_common too): no rclpy."""
    modules = [f'{package}.core.{f.stem}' for package in ('world_sim', 'caepso_ros')
               for f in sorted((ROOT / package / package / 'core').glob('*.py')) if f.stem != '__init__']
    code = (f'import importlib, sys; [importlib.import_module(m) for m in {modules!r}]; '
            'print(sorted({m.split(".")[0] for m in sys.modules} & {"rclpy", "caepso_msgs", "rosidl_runtime_py"}))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == '[]', out.stdout


PROJECT = ('caepso_common', 'world_sim', 'caepso_ros', 'launch_scripts')


def project_modules():
    """{dotted module name: (source path, is a package's __init__)} of every project module."""
    modules = {}
    for package in PROJECT:
        base = ROOT / package
        for f in sources(base / package):
            parts = list(f.relative_to(base).with_suffix('').parts)
            is_package = parts[-1] == '__init__'
            modules['.'.join(parts[:-1] if is_package else parts)] = (f, is_package)
    return modules


def import_graph(modules):
    """{module: project modules it imports}, from every import statement (a function's too, ast),
    relative ones resolved; `from a import b` names the module a.b if there is one, else a."""
    def known(name):
        parts = name.split('.')
        while parts and '.'.join(parts) not in modules:
            parts.pop()
        return '.'.join(parts) or None

    graph = {}
    for name, (path, is_package) in modules.items():
        package = name if is_package else name.rpartition('.')[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                edges |= {known(a.name) for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = package.split('.')
                    base = '.'.join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module else []))
                else:
                    base = node.module
                edges |= {known(f'{base}.{a.name}') if f'{base}.{a.name}' in modules else known(base)
                          for a in node.names}
        graph[name] = edges - {None, name}
    return graph


def import_circles(graph):
    """The strongly connected components of more than one module (Tarjan's algorithm, iterative):
    each is a set of modules every one of which imports all the others, through the rest."""
    index, low, stack, on_stack, circles = {}, {}, [], set(), []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1:
                    circles.append(sorted(component))
    return circles


def test_the_circle_finder_finds_a_circle_through_three_modules():
    assert import_circles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == [['a', 'b', 'c']]
    assert import_circles({'a': {'b'}, 'b': set()}) == []


def test_no_module_imports_itself_back_through_others():
    """An import circle (a imports b, b imports a, at module level or inside a function) makes the
    order of imports matter and each module unusable without the other: a shared piece belongs in a
    module both import (knowledge_files, runs, caepso_common.files)."""
    modules = project_modules()
    assert 'launch_scripts.cli' in modules and 'caepso_common.protocol' in modules
    graph = import_graph(modules)
    assert 'launch_scripts.swarm' in graph['launch_scripts.batch.experiment']   # relative imports are read
    assert import_circles(graph) == []


def test_a_robot_process_loads_no_simulator_module():
    """What `ros2 run caepso_ros robot` imports, transitively: no world_sim module at all."""
    code = ('import sys, caepso_ros.robot_node, caepso_ros.multi_robot_node; '
            'print(sorted({m.split(".")[0] for m in sys.modules} & {"world_sim", "launch_scripts"}))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == '[]', out.stdout


def test_every_parameter_is_documented_once_on_its_field():
    """The world's and the robots' parameters carry their description on the dataclass field
    (fielddoc.doc), which the nodes give to ROS as the descriptor (ros2 param describe shows it:
    test_ros2_tools); no node keeps a second copy."""
    from dataclasses import fields
    from caepso_common.fielddoc import doc_of
    from caepso_ros.core.params import ControllerParams
    from caepso_ros.node_params import RobotNodeParams, RobotsHostParams
    from launch_scripts.monitor import MonitorParams
    from world_sim.core.config import WorldConfig
    from world_sim.node_params import WorldNodeParams
    for cls in (WorldConfig, WorldNodeParams, ControllerParams, RobotNodeParams, RobotsHostParams, MonitorParams):
        undocumented = [f.name for f in fields(cls) if not (doc_of(f) or '').strip()]
        assert not undocumented, (cls.__name__, undocumented)
    # every node declares its parameters from a dataclass (ros_params.declare_dataclass): a
    # declare_parameter call anywhere else would be a parameter documented somewhere else
    for package in ('caepso_common', 'world_sim', 'caepso_ros', 'launch_scripts'):
        for path in (ROOT / package / package).rglob('*.py'):
            if path.name != 'ros_params.py':
                assert 'declare_parameter(' not in path.read_text(), path
