"""The workspace itself: ROS 2 runtime, built interfaces, installed executables, package manifests,
the activated environment, a real two-process DDS exchange, and the process helpers.

These run on the PyPI wheels (Debian, CI) and on an apt ROS 2 Jazzy alike; none of them skips:
a missing piece is a failure that says what to build or install.
"""

import array
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from catkin_pkg.package import parse_package
from rclpy.serialization import deserialize_message, serialize_message

import helpers
from caepso_msgs.msg import Detection, KnowledgeShare, MaskCell, Observation

ROOT = helpers.ROOT

EXECUTABLES = [
    ('world_sim', 'world'),
    ('caepso_ros', 'robot'),
    ('launch_scripts', 'caepso'),
    ('launch_scripts', 'monitor'),
]

BUILD_TYPES = {
    'caepso_msgs': 'ament_cmake',
    'caepso_common': 'ament_python',
    'world_sim': 'ament_python',
    'caepso_ros': 'ament_python',
    'launch_scripts': 'ament_python',
}

# the least each manifest must declare; that it declares exactly what its modules import is
# test_ros_conventions.py's check
REQUIRED_DEPENDS = {
    'caepso_msgs': {'std_msgs', 'geometry_msgs', 'rosidl_default_runtime'},
    'caepso_common': {'rclpy', 'caepso_msgs', 'rcl_interfaces', 'geometry_msgs', 'builtin_interfaces',
                      'python3-numpy', 'python3-yaml'},
    'world_sim': {'rclpy', 'caepso_msgs', 'caepso_common', 'geometry_msgs', 'nav_msgs', 'visualization_msgs',
                  'rosgraph_msgs', 'tf2_msgs', 'python3-numpy'},
    'caepso_ros': {'rclpy', 'caepso_msgs', 'caepso_common', 'geometry_msgs', 'nav_msgs', 'python3-numpy',
                   'python3-yaml'},
    'launch_scripts': {'rclpy', 'caepso_msgs', 'caepso_common', 'world_sim', 'caepso_ros', 'launch', 'launch_ros',
                       'python3-numpy', 'python3-yaml', 'python3-matplotlib'},
}


def assert_msg_equal(a, b, path='msg'):
    """Field-by-field equality of two ROS messages (arrays and nested messages included)."""
    assert type(a) is type(b), f'{path}: {type(a).__name__} != {type(b).__name__}'
    if hasattr(a, 'get_fields_and_field_types'):
        for field in a.get_fields_and_field_types():
            assert_msg_equal(getattr(a, field), getattr(b, field), f'{path}.{field}')
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), f'{path}: length {len(a)} != {len(b)}'
        for i, (x, y) in enumerate(zip(a, b)):
            assert_msg_equal(x, y, f'{path}[{i}]')
    elif isinstance(a, (np.ndarray, array.array)):
        assert np.array_equal(np.asarray(a), np.asarray(b)), f'{path}: {a!r} != {b!r}'
    else:
        assert a == b, f'{path}: {a!r} != {b!r}'


# --------------------------------------------------------------------------- runtime

def test_rclpy_init_shutdown_uses_the_run_domain():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        assert ctx.ok()
        assert ctx.get_domain_id() == int(os.environ['ROS_DOMAIN_ID'])
        node = rclpy.create_node('workspace_probe', context=ctx)
        assert node.get_fully_qualified_name() == '/workspace_probe'
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert not ctx.ok()


def test_session_env_is_private():
    env = helpers.ros_env()
    domain = int(env['ROS_DOMAIN_ID'])
    assert 0 <= domain <= 232
    if not os.environ.get(helpers.DOMAIN_ENV):
        assert domain in helpers.DOMAIN_RANGE
    for key in ('ROS_LOG_DIR', 'ROS_HOME'):
        assert Path(env[key]).is_dir() and os.access(env[key], os.W_OK), key
        assert Path(env[key]).is_relative_to(helpers.session_dir())


def _wait_gone(pid, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with open(f'/proc/{pid}/stat') as f:
                if f.read().split(')')[-1].split()[0] == 'Z':
                    return True      # a zombie: it ended, only its parent has not reaped it
        except OSError:
            return True              # gone (between two checks, too)
        time.sleep(0.1)
    return False


def test_the_ros2_daemons_of_the_session_are_stopped_and_no_other(tmp_path):
    """A `ros2` command without --no-daemon leaves a daemon running after the suite; the session's
    end stops those its own commands started (found by its folder in their environment), and leaves
    a daemon of anyone else alone. (An earlier test of the session may have started its daemon
    already: `ros2 daemon start` then leaves that one running.)"""
    from launch_scripts.processes import DomainLease
    helpers.require_ros2_tools()
    lease = DomainLease()      # another domain: two daemons of one domain would share its port
    other_env = dict(helpers.ros_env(), ROS_LOG_DIR=str(tmp_path / 'log'), ROS_HOME=str(tmp_path / 'home'),
                     ROS_DOMAIN_ID=str(lease.domain_id))
    ours = subprocess.run(['ros2', 'daemon', 'start'], env=helpers.ros_env(), capture_output=True, text=True,
                          timeout=60)
    assert ours.returncode == 0, ours
    other = subprocess.run(['ros2', 'daemon', 'start'], env=other_env, capture_output=True, text=True, timeout=60)
    assert other.returncode == 0, other
    try:
        theirs = helpers.daemons_naming(tmp_path)
        session = helpers.session_daemons()
        assert session and len(theirs) == 1 and theirs[0] not in session, (session, theirs)
        assert sorted(helpers.stop_session_daemons()) == sorted(session)
        assert all(_wait_gone(pid) for pid in session)
        assert not helpers.session_daemons()
        assert helpers.daemons_naming(tmp_path) == theirs
        status = subprocess.run(['ros2', 'daemon', 'status'], env=other_env, capture_output=True, text=True,
                                timeout=60)
        assert 'is running' in status.stdout, status
    finally:
        subprocess.run(['ros2', 'daemon', 'stop'], env=other_env, capture_output=True, timeout=60)
        lease.release()


# --------------------------------------------------------------------------- interfaces

def make_observation():
    msg = Observation()
    msg.header.frame_id = 'map'
    msg.header.stamp.sec = 12
    msg.header.stamp.nanosec = 345
    msg.step = 17
    msg.robot_id = 3
    msg.robot_type = 1
    msg.position.x, msg.position.y = 101.5, 233.25
    msg.velocity.x, msg.velocity.y = -1.5, 2.0
    msg.area_row, msg.area_col = 11, 5
    msg.window_credit = [float(i) - 1.0 for i in range(25)]
    msg.window_obstacle_share = [i / 25 for i in range(25)]
    det = Detection(kind=Detection.SURVIVOR, id=42, survivor_type=1, elimination_step=12000)
    det.position.x, det.position.y = 99.0, 230.0
    msg.detections = [det, Detection(kind=Detection.OBSTACLE, id=7)]
    msg.collided = True
    msg.rescued_ids = [4, 9]
    msg.inbox_count = 2
    msg.initial_map = [0.5 * i for i in range(625)]
    msg.done = False
    return msg


def make_knowledge_share():
    msg = KnowledgeShare()
    msg.header.frame_id = 'map'
    msg.step = 8
    msg.delivery_step = 9
    msg.sender_id = 2
    msg.seq = 1
    msg.expertness = 0.625
    msg.personal_best.x, msg.personal_best.y = 310.0, 45.5
    msg.personal_best_fitness = 3.25
    msg.cells = [MaskCell(index=0, value=1.5, flag=MaskCell.SELF_OBSERVATION),
                 MaskCell(index=624, value=-2.0, flag=MaskCell.NEIGHBOR_SPECULATION)]
    return msg


@pytest.mark.parametrize('make', [make_observation, make_knowledge_share],
                         ids=['Observation', 'KnowledgeShare'])
def test_message_round_trip_through_cdr(make):
    msg = make()
    data = serialize_message(msg)
    assert isinstance(data, bytes) and len(data) > 0
    back = deserialize_message(data, type(msg))
    assert_msg_equal(msg, back)
    # (re-serialised bytes may differ from data in padding: compare messages, not bytes)
    assert_msg_equal(msg, deserialize_message(serialize_message(back), type(msg)))


# --------------------------------------------------------------------------- install tree

@pytest.mark.parametrize('package,executable', EXECUTABLES, ids=[e for _, e in EXECUTABLES])
def test_executable_installed(package, executable):
    path = ROOT / 'install' / package / 'lib' / package / executable
    assert path.is_file(), (
        f'{path} is missing: the console script {executable!r} of {package} was not installed. '
        f'Check entry_points in {package}/setup.py and the [develop]/[install] script dirs in '
        f'{package}/setup.cfg, then `make build`.')
    assert os.access(path, os.X_OK), f'{path} is not executable'
    shebang = path.read_text().splitlines()[0]
    assert shebang.startswith('#!'), f'{path}: no shebang'
    interpreter = shebang[2:].split()[0]
    assert os.access(interpreter, os.X_OK), f'{path}: interpreter {interpreter} missing'
    assert helpers.exe(package, executable) == str(path)


def test_caepso_is_on_path():
    found = shutil.which('caepso')
    assert found, 'caepso is not on PATH: `. ./activate` puts install/launch_scripts/lib/launch_scripts there'
    assert Path(found).resolve() == (ROOT / 'install/launch_scripts/lib/launch_scripts/caepso').resolve()


def test_launch_scripts_share_folders_installed():
    share = ROOT / 'install/launch_scripts/share/launch_scripts'
    assert (share / 'package.xml').is_file()
    for sub in ('launch', 'config'):
        for src in sorted((ROOT / 'launch_scripts' / sub).glob('*')):
            if src.name != '.gitkeep' and (src.name.endswith('.yaml') or src.name.endswith('.launch.py')):
                assert (share / sub / src.name).exists(), f'{src} not installed: `make build`'


@pytest.mark.parametrize('name', sorted(BUILD_TYPES))
def test_package_xml(name):
    path = ROOT / name / 'package.xml'
    assert path.is_file(), f'{path} missing'
    pkg = parse_package(str(path))   # validates: format 3, names, maintainer e-mail, ...
    assert pkg.name == name
    assert pkg.package_format == 3
    assert pkg.get_build_type() == BUILD_TYPES[name]
    pkg.evaluate_conditions(os.environ)
    declared = {d.name for d in pkg.build_depends + pkg.exec_depends + pkg.build_export_depends
                + pkg.buildtool_depends + pkg.test_depends}
    missing = REQUIRED_DEPENDS[name] - declared
    assert not missing, f'{name}/package.xml does not declare {sorted(missing)}'
    if BUILD_TYPES[name] == 'ament_python':
        assert 'python3-pytest' in {d.name for d in pkg.test_depends}
        assert (ROOT / name / 'resource' / name).is_file(), f'{name}/resource/{name} missing'
        cfg = (ROOT / name / 'setup.cfg').read_text()
        assert f'script_dir=$base/lib/{name}' in cfg
        assert f'install_scripts=$base/lib/{name}' in cfg


def test_activate_from_a_bare_shell():
    """`. ./activate` alone (no venv, no ROS in the environment) gives rclpy, the messages, the
    three Python packages and caepso on PATH."""
    script = textwrap.dedent('''
        set -e
        . ./activate
        python -c "import rclpy; from caepso_msgs.msg import Observation; \
          import caepso_common, world_sim, caepso_ros, launch_scripts; print('imports-ok')"
        command -v caepso
        . ./activate
        python -c "import rclpy; print('twice-ok')"
    ''')
    env = {'PATH': '/usr/local/bin:/usr/bin:/bin', 'HOME': os.environ.get('HOME', '/tmp'),
           'ROS_LOG_DIR': os.environ['ROS_LOG_DIR'], 'ROS_DOMAIN_ID': os.environ['ROS_DOMAIN_ID']}
    done = subprocess.run(['bash', '-c', script], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'imports-ok' in done.stdout and 'twice-ok' in done.stdout
    assert 'install/launch_scripts/lib/launch_scripts/caepso' in done.stdout


def test_activate_gives_the_ros2_tools():
    """From a bare shell, `. ./activate` gives the ros2 tools (make setup: scripts/setup.sh tools, or
    the system's): they find the workspace's packages, interfaces and launch file; the interface
    package holds messages only (no service that no node serves)."""
    script = textwrap.dedent('''
        set -e
        . ./activate
        command -v ros2 >/dev/null || { echo "no ros2 command"; exit 3; }
        python -c "import launch_ros, ros2cli" || exit 3
        ros2 pkg prefix launch_scripts
        ros2 interface list | grep caepso_msgs/ || true
        ros2 interface show caepso_msgs/msg/WorldStatus
        ros2 launch launch_scripts swarm.launch.py -s
    ''')
    env = {'PATH': '/usr/local/bin:/usr/bin:/bin', 'HOME': os.environ.get('HOME', '/tmp'),
           'ROS_LOG_DIR': os.environ['ROS_LOG_DIR'], 'ROS_DOMAIN_ID': os.environ['ROS_DOMAIN_ID']}
    done = subprocess.run(['bash', '-c', script], cwd=ROOT, env=env, capture_output=True, text=True, timeout=180)
    if done.returncode == 3:
        helpers.require_ros2_tools()   # skips only where the tools are really not installed
    assert done.returncode == 0, done.stdout + done.stderr
    out = done.stdout
    assert str(helpers.INSTALL / 'launch_scripts') in out
    assert 'caepso_msgs/msg/WorldStatus' in out and 'caepso_msgs/srv/' not in out
    assert '1 RUNNING' in out and 'robots_joined' in out          # the state's comment, shown by the tool
    assert "'params_file':" in out and "'record':" in out          # the launch file's arguments


# --------------------------------------------------------------------------- DDS, two processes

PUBLISHER = textwrap.dedent('''
    import sys
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from caepso_msgs.msg import KnowledgeShare, MaskCell

    rclpy.init()
    node = rclpy.create_node('workspace_publisher')
    pub = node.create_publisher(KnowledgeShare, sys.argv[1], 10)
    count = [0]

    def tick():
        msg = KnowledgeShare(step=count[0], sender_id=7, seq=1, expertness=0.75)
        msg.cells = [MaskCell(index=300, value=4.5, flag=MaskCell.NEIGHBOR_OBSERVATION)]
        pub.publish(msg)
        count[0] += 1

    node.create_timer(0.05, tick)
    print('publishing on domain', node.context.get_domain_id(), flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print('publisher done', flush=True)
''')


def test_two_process_pub_sub_over_dds(context, spawn):
    topic = f'/workspace_test/knowledge_{os.getpid()}'
    proc = spawn([sys.executable, '-c', PUBLISHER, topic], name='publisher')
    helpers.wait_for_output(proc, 'publishing on domain', timeout=30)
    assert f'publishing on domain {os.environ["ROS_DOMAIN_ID"]}' in proc.output()

    node = rclpy.create_node('workspace_subscriber', context=context)
    got = []
    node.create_subscription(KnowledgeShare, topic, got.append, 10)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + 20
    while not got and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
        assert proc.poll() is None, f'publisher died:\n{proc.output()}'
    executor.shutdown()
    node.destroy_node()
    assert got, f'no message from the publisher within 20 s; its output:\n{proc.output()}'
    msg = got[0]
    assert (msg.sender_id, msg.seq, msg.expertness) == (7, 1, 0.75)
    assert [(c.index, c.value, c.flag) for c in msg.cells] == [(300, 4.5, 3)]

    assert helpers.stop(proc, grace=5.0) == 0, proc.output()   # SIGINT: clean rclpy shutdown
    assert 'publisher done' in proc.output()


# --------------------------------------------------------------------------- process helpers

STUBBORN = textwrap.dedent('''
    import signal, subprocess, sys, time
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'])
    print('ready', child.pid, flush=True)
    time.sleep(120)
''')


def test_stop_escalates_to_sigkill_and_ends_the_whole_group():
    proc = helpers.spawn([sys.executable, '-c', STUBBORN], name='stubborn')
    helpers.wait_for_output(proc, 'ready', timeout=20)
    grandchild = int(proc.output().split()[1])
    assert proc in helpers.live_processes()
    t0 = time.monotonic()
    rc = helpers.stop(proc, grace=0.5)
    assert rc == -9
    assert time.monotonic() - t0 < 10
    assert proc not in helpers.live_processes()
    assert not helpers._group_members(proc.pid)
    stat = Path(f'/proc/{grandchild}/stat')
    assert not stat.exists() or stat.read_text().split(')')[1].split()[0] == 'Z', \
        'the grandchild survived'
    assert helpers.stop(proc) == -9   # twice is fine


def test_stop_on_sigint_is_graceful(ros_env, spawn):
    assert ros_env['ROS_DOMAIN_ID'] == os.environ['ROS_DOMAIN_ID']
    proc = spawn([sys.executable, '-c',
                  'import time\ntry:\n    print("up", flush=True); time.sleep(60)\n'
                  'except KeyboardInterrupt:\n    print("bye", flush=True)'],
                 env={'CAEPSO_MARK': 'x'}, name='polite')
    helpers.wait_for_output(proc, 'up')
    assert helpers.stop(proc, grace=5.0) == 0
    assert 'bye' in proc.output()


def test_colcon_finds_only_the_workspace_packages():
    """`make build` crawls the workspace root: it must find the five packages and nothing of what
    setup puts inside it (.venv, build-ros2-upstream/ with the ros2 tools' sources: composition_
    interfaces twice, launch, ros2cli, ... would make colcon fail on a duplicate name). Each of
    those folders carries a COLCON_IGNORE that scripts/setup.sh itself creates."""
    done = subprocess.run(
        [sys.executable, '-c', 'import sys; from colcon_core.command import main; sys.argv[0] = "colcon"; '
                               'sys.exit(main())', '--log-base', os.devnull, 'list', '--names-only'],
        cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert sorted(done.stdout.split()) == sorted(BUILD_TYPES), done.stdout
    setup = (ROOT / 'scripts' / 'setup.sh').read_text()
    assert 'touch "$TOOLS_DIR/COLCON_IGNORE"' in setup and 'touch "$VENV/COLCON_IGNORE"' in setup


def test_setup_from_an_activated_venv_picks_the_interpreter_the_venv_was_made_from():
    """With .venv activated (its python3.11 first on PATH, as in every terminal of a user who ran
    `. ./activate`, and in this suite), setup must still see the interpreter .venv was made from:
    taking the venv's own python for "another interpreter" made a `make run` after a change of
    requirements.txt delete .venv under the running shell."""
    env = {**os.environ, 'PATH': f'{ROOT / ".venv" / "bin"}:{os.environ["PATH"]}'}
    assert subprocess.run(['bash', '-c', 'command -v python3.11'], env=env, capture_output=True,
                          text=True).stdout.startswith(str(ROOT / '.venv'))
    done = subprocess.run(['bash', str(ROOT / 'scripts' / 'setup.sh'), 'interpreter'], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    picked = done.stdout.strip()
    assert not picked.startswith(str(ROOT / '.venv')), picked
    recorded = (ROOT / '.venv' / '.caepso' / 'venv.id').read_text().split(maxsplit=1)
    if recorded[0] == 'wheels':    # system mode takes /usr/bin/python3 without looking
        assert picked == recorded[1].strip(), (picked, recorded)
