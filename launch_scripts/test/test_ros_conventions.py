"""The conventions a ROS user relies on, checked through the upstream tools as that user runs them.

- A typo'd parameter (command line or params file) or launch argument: one line, exit 2; a
  params file's wildcard section may carry parameters of other nodes.
- `-p comm_range:=100` (an integer for a double) starts a world; `ros2 param describe` shows a
  range; use_sim_time is read-only like every other parameter.
- /tf names every robot's frame, /robot_<i>/pose is a PoseStamped in map, a latched marker array is
  of the current step; Ctrl-C mid-run and at start-up ends every process without a traceback; the
  robots' last lines reach /rosout with a severity; launch labels the processes after the robots.
- `. ./activate` sets ROS_DISTRO, ROS_VERSION, ROS_PYTHON_VERSION; a LICENSE; each package.xml
  declares what its modules import, and nothing else.
- `colcon test` runs a package's tests and `colcon test-result --all` counts them.
"""
import ast
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

import helpers
from helpers import spawn, stop, wait_for_output

ROOT = helpers.ROOT
PACKAGES = ('caepso_common', 'world_sim', 'caepso_ros', 'launch_scripts')


@pytest.fixture(scope='module', autouse=True)
def tools():
    helpers.require_ros2_tools()


def run(cmd, timeout=120, **kw):
    """cmd to its end in this run's ROS environment: (exit code, stdout + stderr)."""
    p = subprocess.run(cmd, env=helpers.ros_env(), capture_output=True, text=True, timeout=timeout, **kw)
    return p.returncode, p.stdout + p.stderr


def own_lines(out):
    """The lines a program wrote, less ros2 run's own and launch's [INFO] lines."""
    return [line for line in out.splitlines()
            if line.strip() and not line.startswith(('[ros2run]', '[INFO] [launch]'))]


def ros2_until(args, want, timeout=60.0):
    """`ros2 ARGS` again until its output holds want (discovery takes a moment); its last output."""
    end, out = time.monotonic() + timeout, ''
    while time.monotonic() < end:
        try:
            _, out = run(['ros2', *args], timeout=30)
        except subprocess.TimeoutExpired:
            continue
        if want in out:
            return out
        time.sleep(0.5)
    pytest.fail(f'`ros2 {" ".join(args)}` never said {want!r}; last:\n{out[-2000:]}')


def no_crash(out):
    """Neither a traceback, a FATAL line, nor a node killed by its signal."""
    assert 'Traceback' not in out and '[FATAL]' not in out, out[-4000:]
    assert 'exit code -2' not in out and 'publisher\'s context is invalid' not in out, out[-4000:]


# ---- parameters --------------------------------------------------------------------------------

@pytest.mark.parametrize('package, executable, given, bad, good', [
    ('caepso_ros', 'robot', ['robot_id:=0', 'controler:=pso'], 'controler', 'controller'),
    ('caepso_ros', 'robots', ['robot_ids:=[0,1]', 'inbox_limt:=3'], 'inbox_limt', 'inbox_limit'),
    ('world_sim', 'world', ['radio_los:=0.5'], 'radio_los', 'radio_loss'),
    ('launch_scripts', 'monitor', ['exit_on_finsh:=false'], 'exit_on_finsh', 'exit_on_finish'),
], ids=['robot', 'robots', 'world', 'monitor'])
def test_a_typod_parameter_is_one_line_and_exit_2(package, executable, given, bad, good):
    args = [a for g in given for a in ('-p', g)]
    rc, out = run(['ros2', 'run', package, executable, '--ros-args', *args])
    lines = own_lines(out)
    assert rc == 2 and len(lines) == 1, out
    assert f'unknown parameter {bad} (did you mean {good}?)' in lines[0], lines[0]


def test_a_params_file_typo_is_refused_and_its_wildcard_section_may_serve_other_nodes(tmp_path):
    shared = tmp_path / 'shared.yaml'
    # controller is a robot's parameter: in /** it is for the robots, not a typo of the world
    shared.write_text('/**:\n  ros__parameters:\n    controller: pso\n'
                      '/world:\n  ros__parameters:\n    robots: 1\n    join_timeout: 0.5\n')
    rc, out = run(['ros2', 'run', 'world_sim', 'world', '--ros-args', '--params-file', str(shared)])
    assert rc == 0 and 'did not join within 0.5 s' in out, out
    typo = tmp_path / 'typo.yaml'
    typo.write_text('/world:\n  ros__parameters:\n    max_step: 5\n')
    rc, out = run(['ros2', 'run', 'world_sim', 'world', '--ros-args', '--params-file', str(typo)])
    lines = own_lines(out)
    assert rc == 2 and len(lines) == 1 and 'unknown parameter max_step (did you mean max_steps?)' in lines[0], out


def test_a_typod_launch_argument_is_one_line_and_exit_2():
    rc, out = run(['ros2', 'launch', 'launch_scripts', 'swarm.launch.py', 'robots:=9', 'contoller:=pso'])
    lines = own_lines(out)
    assert rc == 2 and len(lines) == 1, out
    assert 'unknown launch argument contoller (did you mean controller?)' in lines[0], lines[0]
    assert 'process started' not in out, 'nothing starts'


def test_a_world_takes_an_integer_for_a_double_shows_ranges_and_keeps_use_sim_time():
    world = spawn(['ros2', 'run', 'world_sim', 'world', '--ros-args', '-p', 'comm_range:=100', '-p', 'robots:=1'],
                  name='world-int')
    try:
        wait_for_output(world, 'world ready', timeout=60)
        ros2_until(['param', 'get', '/world', 'comm_range'], 'Double value is: 100.0')
        described = ros2_until(['param', 'describe', '/world', 'radio_loss'], 'Min value: 0.0')
        assert 'Max value: 1.0' in described and 'Type: double' in described, described
        assert 'Min value: 1' in ros2_until(['param', 'describe', '/world', 'robots'], 'Min value')
        _, answer = run(['ros2', 'param', 'set', '/world', 'use_sim_time', 'true'], timeout=60)
        assert 'Set parameter successful' not in answer and 'read-only' in answer, answer
        assert 'Read only: true' in ros2_until(['param', 'describe', '/world', 'use_sim_time'], 'Read only')
    finally:
        rc = stop(world)
    assert rc == 0, world.output()[-3000:]
    no_crash(world.output())


# ---- poses, latched topics, Ctrl-C ---------------------------------------------------------------

def _stamp(text):
    """The first sec/nanosec pair of an echoed message, in seconds."""
    m = re.search(r'sec: (\d+)\s+nanosec: (\d+)', text)
    assert m, text[-2000:]
    return int(m.group(1)) + int(m.group(2)) * 1e-9


def test_tf_and_poses_at_sim_time_current_markers_and_ctrl_c_mid_run(tmp_path):
    params = tmp_path / 'long.yaml'
    params.write_text('/world:\n  ros__parameters:\n    max_steps: 20000\n    end_when_done: false\n')
    # /rosout's echo, before the swarm: rcl's /rosout writers keep 10 s of history for a reader that
    # asks for it (transient local), so it hears each robot's start-up lines once matched
    rosout = spawn(['ros2', 'topic', 'echo', '/rosout', '--qos-reliability', 'reliable',
                    '--qos-durability', 'transient_local', '--qos-depth', '1000'], name='rosout')
    launch = spawn(['ros2', 'launch', 'launch_scripts', 'swarm.launch.py', 'robots:=2', 'controller:=random',
                    f'params_file:={params}', f'output_dir:={tmp_path / "run"}'], name='launch-poses')
    try:
        wait_for_output(launch, 'all 2 robots joined', timeout=90)
        tf = ros2_until(['topic', 'echo', '--once', '/tf'], 'child_frame_id: robot_')
        assert 'frame_id: map' in tf and re.search(r'child_frame_id: robot_[01]/base_link', tf), tf
        pose = ros2_until(['topic', 'echo', '--once', '/robot_1/pose'], 'frame_id: map')
        assert 'position:' in pose and 'orientation:' in pose, pose
        # a latched copy published before this subscriber came is never older than the clock was then
        before = _stamp(ros2_until(['topic', 'echo', '--once', '/clock'], 'clock:'))
        markers = ros2_until(['topic', 'echo', '--once', '/world/markers', '--field', 'markers'], 'stamp=')
        m = re.search(r'stamp=builtin_interfaces\.msg\.Time\(sec=(\d+), nanosec=(\d+)\)', markers)
        assert m, markers[-2000:]
        # publish_period is 10 steps (1 s of sim time): the copy is at most that much behind
        assert int(m.group(1)) + int(m.group(2)) * 1e-9 >= before - 1.0, (markers[:300], before)
        # each robot's writer matched the echo (it heard that robot): their last lines will reach it.
        # The graph showing the echo's reader was not enough: under load a robot's writer had not
        # matched it when the robot logged its last line and exited
        for i in range(2):
            wait_for_output(rosout, rf'name: robot_{i}\.robot\s', timeout=60, regex=True)
    finally:
        os.killpg(launch.pid, signal.SIGINT)    # what Ctrl-C in its terminal sends
        launch.wait(timeout=60)
    # the robots' last lines reach /rosout, with their severity (30: WARN for an interrupted robot)
    wait_for_output(rosout, r'name: robot_\d\.robot\s+msg: .*robot \d\b.*exits', timeout=30, regex=True)
    stop(rosout)
    assert re.search(r"level: (20|30)\s+name: robot_\d\.robot\s+msg: '?(interrupted|run ended): robot \d\b[^\n]*exits",
                     rosout.output()), rosout.output()[-3000:]
    out = launch.output()
    assert re.search(r'\[robot_0-\d+\] ', out) and re.search(r'\[robot_1-\d+\] ', out), 'labels after the ids'
    assert launch.returncode == 0, out[-4000:]
    no_crash(out)
    assert 'process has died' not in out, out[-4000:]
    for i in range(2):   # each says how it ended, through its logger: ended by the world, or interrupted
        assert re.search(rf'\[robot_{i}\.robot\]: (run ended|interrupted): robot {i}\b[^\n]*exits', out), out[-4000:]


def _node_pids(group):
    """Pids of the world and robot processes of process group `group` (their executables' paths)."""
    pids = []
    for entry in Path('/proc').iterdir():
        try:
            cmd = (entry / 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if entry.name.isdigit() and any(c.endswith((b'lib/world_sim/world', b'lib/caepso_ros/robot')) for c in cmd):
            try:
                if os.getpgid(int(entry.name)) == group:
                    pids.append(int(entry.name))
            except OSError:
                continue
    return pids


def _past_python_start_up(pid):
    """True once the process runs this project's code: caepso_common.start.run catches SIGTERM
    first thing (Python itself never does), so the kernel lists it as caught or, later, ignored."""
    try:
        status = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return True   # gone already
    lines = [line.split(':\t') for line in status.splitlines() if line.startswith(('SigCgt', 'SigIgn'))]
    masks = {k: int(v, 16) for k, v in lines}
    sigterm = 1 << (signal.SIGTERM - 1)
    return bool((masks.get('SigCgt', 0) | masks.get('SigIgn', 0)) & sigterm)


def _loading_rclpy(pid):
    try:
        return 'rclpy' in Path(f'/proc/{pid}/maps').read_text()
    except OSError:
        return True   # gone already: nothing more to wait for


def test_ctrl_c_during_start_up_ends_every_node_without_a_traceback():
    """Ctrl-C once every node process is past Python's own start-up and one is loading rclpy (its
    extension is mapped): the nodes are then importing, building their node, or just ready.

    Earlier than that a process is still in Python's own start-up (site, the wheels' bootstrapper,
    setuptools' entry script), before any code of this project runs: a signal there is Python's."""
    launch = spawn(['ros2', 'launch', 'launch_scripts', 'swarm.launch.py', 'robots:=3', 'controller:=pso'],
                   name='launch-startup')
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end:
            pids = _node_pids(launch.pid)
            if len(pids) == 4 and all(map(_past_python_start_up, pids)) and any(map(_loading_rclpy, pids)):
                break
            time.sleep(0.01)
        else:
            pytest.fail(f'the 4 nodes never got past start-up with one loading rclpy:\n{launch.output()[-3000:]}')
    finally:
        os.killpg(launch.pid, signal.SIGINT)
        launch.wait(timeout=60)
    out = launch.output()
    no_crash(out)
    assert out.count('process has finished cleanly') + out.count('interrupted during set-up') >= 4, out[-4000:]


# ---- packages ----------------------------------------------------------------------------------

def test_activate_sets_what_a_sourced_jazzy_sets():
    out = subprocess.run(['bash', '-c', '. ./activate && echo "$ROS_DISTRO $ROS_VERSION $ROS_PYTHON_VERSION"'],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ['jazzy', '2', '3'], out.stdout + out.stderr


def test_a_license_file_holds_the_license_the_manifests_declare():
    text = (ROOT / 'LICENSE').read_text()
    assert 'Apache License' in text and 'Version 2.0, January 2004' in text
    for name in PACKAGES + ('caepso_msgs',):
        assert parse_package(str(ROOT / name / 'package.xml')).licenses == ['Apache-2.0']


# imported module -> rosdep key; pip-only modules (no key) must be named in a comment instead
KEYS = {'numpy': 'python3-numpy', 'yaml': 'python3-yaml', 'matplotlib': 'python3-matplotlib'}
PIP_ONLY = {'rosbags': 'rosbags', 'distributed': 'dask.distributed', 'lz4': 'lz4', 'backports': 'backports.zstd'}


def _imports(package):
    """Top-level modules the package's code imports (its modules and launch files), less its own
    and the standard library's."""
    roots = set()
    for f in sorted((ROOT / package / package).rglob('*.py')) + sorted((ROOT / package).glob('launch/*.py')):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                roots |= {a.name.split('.')[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                roots.add(node.module.split('.')[0])
    return roots - set(sys.stdlib_module_names) - {package}


@pytest.mark.parametrize('package', PACKAGES)
def test_a_manifest_declares_what_its_package_imports_and_nothing_else(package):
    path = ROOT / package / 'package.xml'
    pkg = parse_package(str(path))
    declared = {d.name for d in pkg.build_depends + pkg.exec_depends}
    imported = _imports(package)
    needed = {KEYS.get(m, m) for m in imported if m not in PIP_ONLY}
    assert needed - declared == set(), f'{package} imports undeclared {sorted(needed - declared)}'
    assert declared - needed == set(), f'{package} declares unused {sorted(declared - needed)}'
    text = path.read_text()
    for module in imported & set(PIP_ONLY):
        assert PIP_ONLY[module] in text, f'{package}: pip-only {module} not said in a comment'
    assert 'python3-pytest' in {d.name for d in pkg.test_depends}


def test_colcon_test_runs_a_packages_tests_and_test_result_counts_them(tmp_path):
    """`colcon test --packages-select caepso_common` (its test/ folder), as a ROS CI calls it."""
    results = tmp_path / 'results'
    rc, out = run(['colcon', '--log-base', str(tmp_path / 'log'), 'test', '--packages-select', 'caepso_common',
                   '--test-result-base', str(results), '--event-handlers', 'console_direct-'],
                  timeout=600, cwd=ROOT)
    assert rc == 0, out[-4000:]
    rc, out = run(['colcon', 'test-result', '--all', '--test-result-base', str(results)], cwd=ROOT)
    m = re.search(r'Summary: (\d+) tests, (\d+) errors, (\d+) failures, (\d+) skipped', out)
    assert m, out
    tests, errors, failures, _ = map(int, m.groups())
    collected = len(re.findall(r'^def test_', (ROOT / 'caepso_common/test/test_grid.py').read_text(), re.M))
    assert rc == 0 and errors == 0 and failures == 0 and tests >= collected > 0, out
