"""The swarm driven through the real upstream ROS 2 tools, as a user does it.

`ros2 launch`, `ros2 run`, `ros2 param`, `ros2 topic`, `ros2 node` are the upstream Jazzy tools:
on a PyPI-wheels machine `make setup` installs them from ../shared/ros2-upstream (scripts/setup.sh
tools), on a machine with ROS 2 from apt they are the system's. Where they are absent the tests say
in one line what is missing and how to get it (a skip with that reason; under CI=true, where they
are expected, a failure).

Each test takes a ROS domain of its own (no other test run holds it, and no process of an earlier
test can answer in it), bounds every command's time, and stops every process it started (process
groups: a launch's children too). The commands call the tools with --no-daemon where they have it,
so no ros2 daemon outlives a test.
"""
import json
import os
import re
import subprocess
import threading
import time
from pathlib import Path

import pytest
import yaml

import helpers
from helpers import spawn, stop, wait_for_output

ROOT = helpers.ROOT


@pytest.fixture(scope='module', autouse=True)
def tools():
    helpers.require_ros2_tools()


@pytest.fixture
def domain():
    """A ROS_DOMAIN_ID for this test alone (a lock file as helpers.pick_domain and DomainLease use)."""
    n = len(helpers.DOMAIN_RANGE)
    start = (os.getpid() * 7 + int(time.time())) % n
    for k in range(n):
        did = helpers.DOMAIN_RANGE[(start + k) % n]
        fd = helpers._lock_domain(did)
        if fd is not None:
            try:
                yield did
            finally:
                os.close(fd)
            return
    pytest.fail('no free ROS domain id in 1..101')


@pytest.fixture
def procs():
    """Processes of the test (stopped, with their groups, when it ends)."""
    started = []
    yield started
    for p in reversed(started):
        stop(p)


def _env(domain, **more):
    return helpers.ros_env(ROS_DOMAIN_ID=str(domain), **more)


def start(procs, cmd, domain, name=None, **env):
    p = spawn(cmd, env=_env(domain, **env), name=name)
    procs.append(p)
    return p


def ros2(domain, *args, timeout=30.0, env=None):
    """Run `ros2 ARGS` to its end (at most timeout s: then its group is stopped); (exit code, output).
    Without the daemon a tool spins a moment for discovery: 3 s (default 0.5 s, too short for a
    swarm of 7 participants on a busy machine)."""
    if '--no-daemon' in args and (args[0] != 'topic' or args[:2] == ('topic', 'info')):
        k = args.index('--no-daemon')
        args = args[:k + 1] + ('--spin-time', '3') + args[k + 1:]
    with _spawn_lock:    # helpers.spawn numbers the log files: one caller at a time (at_once)
        p = spawn(['ros2', *args], env={**_env(domain), **(env or {})}, name='ros2-' + '-'.join(args[:2]))
    end = time.monotonic() + timeout
    while p.poll() is None and time.monotonic() < end:
        time.sleep(0.05)
    rc = stop(p, grace=2.0)
    return rc, p.output()


_spawn_lock = threading.Lock()

# /world/status is latched (transient local) and, while the world waits, published only when
# something changes: `ros2 topic echo --no-daemon` that starts before it has discovered the
# publisher falls back to volatile QoS, misses the latched sample and waits for the next one (40 s
# here, every third run). A user reads a latched topic with its QoS, as the daemon's graph gives it.
LATCHED = ('--qos-durability', 'transient_local', '--qos-reliability', 'reliable')
STATUS_ECHO = ['topic', 'echo', '--once', '--no-daemon', *LATCHED, '/world/status']


def at_once(*calls):
    """Run the calls (functions of no argument: tool queries such as dump or until) at the same
    time, in threads; their results in order, or the first call's failure raised here. Each query
    is an independent read of a running swarm that mostly waits (interpreter start-up, then the
    3 s discovery spin, retried until the answer is there): one after the other they took most of
    these tests' time."""
    results, errors = [None] * len(calls), [None] * len(calls)

    def run(k):
        try:
            results[k] = calls[k]()
        except BaseException as e:   # noqa: BLE001 - pytest.fail too: raised in the test's thread
            errors[k] = e

    threads = [threading.Thread(target=run, args=(k,), daemon=True) for k in range(len(calls))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for e in errors:
        if e is not None:
            raise e
    return results


def until(domain, args, pattern='', timeout=90.0, each=40.0, want=None):
    """Repeat `ros2 ARGS` until its output matches the regex pattern (or want(output) is true):
    discovery takes a moment. Returns the match (for want: a match of the whole output). Fails with
    the last output."""
    end = time.monotonic() + timeout
    out = ''
    while time.monotonic() < end:
        _, out = ros2(domain, *tuple(args), timeout=min(each, max(1.0, end - time.monotonic())))
        found = re.search(pattern, out, re.M) if want is None else (re.fullmatch(r'(?s).*', out) if want(out) else None)
        if found:
            return found
        time.sleep(0.3)
    pytest.fail(f'`ros2 {" ".join(args)}` never showed {pattern or want!r} within {timeout} s; last output:\n{out}')


def param(domain, node, name):
    """`ros2 param get NODE NAME`, the value as the tool prints it."""
    return until(domain, ['param', 'get', '--no-daemon', node, name], r'value(?:s)? (?:is|are): (.*)$').group(1)


def dump(domain, node):
    """`ros2 param dump NODE` as a dict of parameter values."""
    text = until(domain, ['param', 'dump', '--no-daemon', node], r'ros__parameters').string
    return yaml.safe_load(text[text.index(node + ':'):])[node]['ros__parameters']


def share(*parts):
    _, out = ros2(0, 'pkg', 'prefix', 'launch_scripts', timeout=20)
    prefix = out.strip().splitlines()[-1]
    return os.path.join(prefix, 'share', 'launch_scripts', *parts)


def summary_of(folder, timeout=30.0):
    path = Path(folder) / 'summary.json'
    end = time.monotonic() + timeout
    while not path.exists() and time.monotonic() < end:
        time.sleep(0.1)
    assert path.exists(), f'no summary.json in {folder}'
    return json.loads(path.read_text())


# ---- the shipped params file, with ros2 run and ros2 launch ------------------------------------

@pytest.mark.timeout(120)
def test_shipped_params_file_is_read_by_rcl_with_ros2_run(domain, procs, tmp_path):
    """config/swarm.yaml, as its header says: `ros2 run ... --ros-args --params-file swarm.yaml`.
    rcl must accept it (the wildcard key is rcl syntax), and every node must take its section:
    `ros2 param dump` gives the file's values back, lists included (robot_start, robot_types)."""
    config = share('config', 'swarm.yaml')
    doc = yaml.safe_load(Path(config).read_text())
    world = start(procs, ['ros2', 'run', 'world_sim', 'world', '--ros-args', '--params-file', config,
                          '-p', f'output_dir:={tmp_path}'], domain, name='world')
    robot = start(procs, ['ros2', 'run', 'caepso_ros', 'robot', '--ros-args', '-r', '__ns:=/robot_0',
                          '-p', 'robot_id:=0', '--params-file', config], domain, name='robot_0')
    wait_for_output(world, 'world ready', timeout=40)
    wait_for_output(robot, 'joining', timeout=40)
    got, got_robot = at_once(lambda: dump(domain, '/world'), lambda: dump(domain, '/robot_0/robot'))
    for name, value in doc['/world']['ros__parameters'].items():
        if name != 'output_dir':
            assert got[name] == value, f'/world {name}: dump {got[name]!r}, file {value!r}'
    assert got['robot_start'] == [] and got['robot_types'] == []
    got = got_robot
    for name, value in doc['/**/robot']['ros__parameters'].items():
        assert got[name] == value, f'/robot_0/robot {name}: dump {got[name]!r}, file {value!r}'
    assert world.poll() is None and robot.poll() is None


@pytest.mark.timeout(180)
def test_launch_with_params_file_and_arguments_that_win(domain, procs, tmp_path):
    """`ros2 launch ... params_file:=FILE robots:=3 ...`: the arguments win over the file (robots,
    seed, controller, knowledge_file, output_dir), the file's other values reach the nodes, the
    robots get the world's swarm_size; then Ctrl-C stops every process and the world's output is in
    output_dir."""
    doc = yaml.safe_load(Path(share('config', 'swarm.yaml')).read_text())
    # realtime at 5 steps/s: the swarm is still running while the tools read it, however fast
    # the mission would end in lockstep
    doc['/world']['ros__parameters'].update(robots=4, seed=9, lockstep_timeout=7.5, output_dir='/nowhere',
                                            mode='realtime', realtime_rate=5.0)
    doc['/**/robot']['ros__parameters'].update(controller='pso', swarm_size=4, mask_period=77)
    params = tmp_path / 'my_swarm.yaml'
    params.write_text(yaml.safe_dump(doc))
    out = tmp_path / 'out'
    launch = start(procs, ['ros2', 'launch', 'launch_scripts', 'swarm.launch.py', f'params_file:={params}',
                           'robots:=3', 'seed:=2', 'controller:=aepso', f'output_dir:={out}'], domain, name='launch')
    wait_for_output(launch, 'all 3 robots joined', timeout=90)
    want = {'/world', '/radio', '/robot_0/robot', '/robot_1/robot', '/robot_2/robot'}
    world, robot, nodes, status = at_once(
        lambda: dump(domain, '/world'), lambda: dump(domain, '/robot_2/robot'),
        lambda: until(domain, ['node', 'list', '--no-daemon'], want=lambda out: want <= set(out.split())).string,
        lambda: until(domain, STATUS_ECHO, r'robots_expected: 3'))
    assert (world['robots'], world['seed'], world['output_dir']) == (3, 2, str(out))   # the arguments
    assert (world['lockstep_timeout'], world['mode'], world['realtime_rate']) == (7.5, 'realtime', 5.0)  # the file's
    assert (robot['controller'], robot['swarm_size'], robot['mask_period']) == ('aepso', 3, 77)
    assert 'seed' not in robot     # the world hands each robot its own seed (SPEC 2.6)
    assert robot['knowledge_file'] == ''    # aepso: none, whatever the file says
    assert not any(n.startswith('/robot_3') for n in nodes.split()), nodes
    assert 'robots_joined: 3' in status.string and 'state: 1' in status.string
    launch.send_signal(2)   # Ctrl-C in the launch's terminal: to the launch, which stops its nodes
    launch.wait(timeout=40)
    assert launch.returncode == 0, launch.output()[-3000:]
    s = summary_of(out)
    assert (s['robots'], s['seed'], s['ended']) == (3, 2, 'interrupted')
    assert s['controllers'] == {'0': 'aepso', '1': 'aepso', '2': 'aepso'}


@pytest.mark.timeout(150)
def test_launch_default_knowledge_and_record(domain, procs, tmp_path):
    """`ros2 launch ... record:=true bag:=B`: `caepso record` runs with the swarm and the world
    waits for it, so the bag holds every robot's join and the observation of step 0; the robots
    are caepso robots with the bundled knowledge file. The world runs in realtime mode at 5 steps/s
    (a params file without a knowledge_file): in lockstep this mission ended in 4 s, before
    `ros2 param get` could ask a robot (CI saw "Node not found")."""
    bag, out, params = tmp_path / 'bag', tmp_path / 'out', tmp_path / 'paced.yaml'
    params.write_text(yaml.safe_dump({'/world': {'ros__parameters': {'realtime_rate': 5.0}}}))
    launch = start(procs, ['ros2', 'launch', 'launch_scripts', 'swarm.launch.py', 'robots:=2', 'seed:=3',
                           'mode:=realtime', f'params_file:={params}', 'record:=true', f'bag:={bag}',
                           f'output_dir:={out}'], domain, name='launch')
    wait_for_output(launch, 'all 2 robots joined', timeout=90)
    knowledge, _ = at_once(lambda: param(domain, '/robot_1/robot', 'knowledge_file'),
                           lambda: (wait_for_output(launch, 'subscribes every swarm topic', timeout=60),
                                    wait_for_output(launch, 'running', timeout=30)))
    assert knowledge.endswith('learned-illusion-uncertain-homogeneous.yaml') and os.path.isfile(knowledge)
    time.sleep(2.0)
    launch.send_signal(2)
    launch.wait(timeout=40)
    assert (bag / 'metadata.yaml').exists(), launch.output()[-3000:]
    _assert_bag_has_joins_and_step0(bag, 2)


def _bag_messages(bag):
    from rosbags.highlevel import AnyReader
    from launch_scripts.bags.types import typestore
    got = {}
    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        for conn, _, raw in reader.messages():
            got.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return got


def _assert_bag_has_joins_and_step0(bag, robots):
    got = _bag_messages(bag)
    for i in range(robots):
        joins = got.get(f'/robot_{i}/join', [])
        assert joins and all(m.robot_id == i for m in joins), f'no join of robot {i} in the bag: {sorted(got)}'
        steps = [m.step for m in got.get(f'/robot_{i}/observation', [])]
        assert 0 in steps, f'robot {i}: no observation of step 0 in the bag (first: {sorted(steps)[:3]})'


# ---- ros2 run by the commands of docs/ROS.md, ros2 topic / node ---------------------------------

def _ros_doc_block(title):
    text = (ROOT / 'docs' / 'ROS.md').read_text()
    section = text[text.index(title):]
    return section[section.index('```bash') + 7:section.index('```', section.index('```bash') + 7)]


# the documented run, shortened and paced (realtime, 100 steps/s: 30 s): in lockstep these 5 robots
# ran 4,000 steps in 9.5 s on the CI machine, which a topic tool starting on a busy machine can miss
STEPS, RATE = 3000, 100.0


@pytest.mark.timeout(300)
def test_ros2_run_by_the_documented_commands_and_topic_tools(domain, procs, tmp_path):
    """docs/ROS.md "Start a swarm by hand": the world and every robot by its `ros2 run` command
    (max_steps and a realtime pace added: STEPS); then `ros2 topic hz/info/echo` and `ros2 node list`
    show what the docs say, and the world finishes by itself with its output written."""
    block = _ros_doc_block('## Start a swarm by hand')
    world_cmd = next(line for line in block.splitlines() if line.startswith('ros2 run world_sim world'))
    robot_lines = block[block.index('ros2 run caepso_ros robot'):].replace('\\\n', ' ').splitlines()[0]
    world_args = world_cmd.split('#')[0].split()
    world_args = [a.replace('/tmp/run1', str(tmp_path)) for a in world_args] + [
        '-p', f'max_steps:={STEPS}', '-p', 'mode:=realtime', '-p', f'realtime_rate:={RATE}']
    knowledge = share('knowledge', 'aepso-illusion-homogeneous.yaml')
    world = start(procs, world_args, domain, name='world')
    robots = []
    for i in range(5):
        cmd = robot_lines.split('#')[0].replace('$K', knowledge).replace('robot_0', f'robot_{i}')
        cmd = cmd.replace('robot_id:=0', f'robot_id:={i}') + f' -p max_steps:={STEPS}'  # the world's (docs/ROS.md)
        robots.append(start(procs, cmd, domain, name=f'robot_{i}'))
    wait_for_output(world, 'all 5 robots joined', timeout=120)
    hz = start(procs, ['ros2', 'topic', 'hz', '/robot_0/observation', '--window', '50'], domain, name='hz')
    # one publisher (robot 0) and one subscriber (the world), reliable and transient local as the
    # topic table of docs/INTERFACES.md says (without the daemon the tool may not know the node names yet)
    want = ('Type: caepso_msgs/msg/RobotCommand', 'Publisher count: 1', 'Subscription count: 1',
            'Reliability: RELIABLE', 'Durability: TRANSIENT_LOCAL')
    nodes = {'/world', '/radio'} | {f'/robot_{i}/robot' for i in range(5)}
    at_once(lambda: until(domain, ['topic', 'info', '-v', '--no-daemon', '/robot_0/command'],
                          want=lambda out: all(w in out for w in want)),
            lambda: until(domain, ['node', 'list', '--no-daemon'], want=lambda out: nodes <= set(out.split())))
    wait_for_output(hz, r'average rate: [0-9.]+', regex=True, timeout=90)
    rates = [float(r) for r in re.findall(r'average rate: ([0-9.]+)', hz.output())]
    # never above the world's pace; below it only as far as a busy machine holds the world back
    assert 1.0 < rates[-1] < 1.5 * RATE, hz.output()
    stop(hz)
    world.wait(timeout=200)
    assert world.returncode == 0, world.output()[-3000:]
    s = summary_of(tmp_path)
    assert s['ended'] == 'done' and s['robots'] == 5 and s['steps_run'] <= STEPS, s
    assert s['controllers'] == {str(i): 'caepso' for i in range(5)}
    for r in robots:
        r.wait(timeout=30)
        assert r.returncode == 0, r.output()[-2000:]


# ---- ros2 param on a waiting world; /world/status while waiting ---------------------------------

@pytest.mark.timeout(120)
def test_param_tools_and_status_while_waiting(domain, procs):
    """`ros2 param dump/get/describe /world`: the list parameters are there ([] or the given list);
    /world/status counts the robots that joined while the world waits for the others."""
    world = start(procs, ['ros2', 'run', 'world_sim', 'world', '--ros-args', '-p', 'robots:=3',
                          '-p', 'robot_types:=[0, 1, 0]', '-p', 'scenario:=heterogeneous'], domain, name='world')
    wait_for_output(world, 'world ready', timeout=40)
    types, start_poses, got, desc, status = at_once(   # nothing joins meanwhile: one world state
        lambda: param(domain, '/world', 'robot_types'), lambda: param(domain, '/world', 'robot_start'),
        lambda: dump(domain, '/world'),
        lambda: until(domain, ['param', 'describe', '--no-daemon', '/world', 'robot_start'], r'Description').string,
        lambda: until(domain, STATUS_ECHO, r'robots_expected: 3'))
    assert types == '[0, 1, 0]'
    assert start_poses == '[]'
    assert got['robot_types'] == [0, 1, 0] and got['robot_start'] == [] and got['robots'] == 3
    assert 'Explicit start poses' in desc and 'Read only: true' in desc, desc
    assert 'robots_joined: 0' in status.string and 'state: 0' in status.string
    start(procs, ['ros2', 'run', 'caepso_ros', 'robot', '--ros-args', '-r', '__ns:=/robot_1', '-p', 'robot_id:=1',
                  '-p', 'swarm_size:=3', '-p', 'controller:=random'], domain, name='robot_1')
    wait_for_output(world, 'robot 1 joined', timeout=60)
    status = until(domain, STATUS_ECHO, r'robots_joined: 1')
    assert 'state: 0' in status.string


# ---- caepso run --engine ros: the user's domain, and --record ----------------------------------

@pytest.mark.timeout(200)
def test_caepso_run_ros_honours_ros_domain_id_and_records_the_whole_run(domain, procs, tmp_path):
    """`caepso run --engine ros` in the ROS_DOMAIN_ID of its terminal (printed at start): the tools
    in another terminal of that domain see the swarm; with --record BAG the bag holds every join and
    the observation of step 0."""
    bag, out = tmp_path / 'bag', tmp_path / 'out'
    # another terminal of the same domain, listening before the run starts (latched, so it gets
    # the description whenever it matches)
    echo = start(procs, ['ros2', 'topic', 'echo', '--once', '--no-daemon', *LATCHED, '/world/description',
                         'caepso_msgs/msg/WorldDescription'], domain, name='echo')
    # the run of 400 random steps can end within seconds: the other terminal listens first
    helpers.wait_subscribed(domain, ['/world/description'], [echo])
    run = start(procs, ['caepso', 'run', '--engine', 'ros', '--robots', '2', '--steps', '400', '--controller',
                        'random', '--seed', '5', '--out', str(out), '--record', str(bag)], domain, name='caepso-run')
    wait_for_output(run, f'ROS_DOMAIN_ID {domain} (ROS_DOMAIN_ID)', timeout=30)
    wait_for_output(echo, 'seed: 5', timeout=90)
    run.wait(timeout=150)
    assert run.returncode == 0, run.output()[-3000:]
    s = json.loads((out / 'summary.json').read_text())
    assert s['domain_id'] == domain and s['ended'] == 'done' and s['bag'] == str(bag)
    _assert_bag_has_joins_and_step0(bag, 2)


def test_caepso_run_domain_option_is_checked(domain, tmp_path):
    """--domain: 0-232 or auto, one line and exit 2 otherwise; ROS_DOMAIN_ID is checked alike,
    before anything is created (in a folder of its own: the default --out is runs/... of the cwd)."""
    for args, env in ((['--domain', '300'], {}), (['--domain', 'x'], {}), ([], {'ROS_DOMAIN_ID': 'abc'})):
        p = subprocess.run(['caepso', 'run', '--engine', 'ros', '--steps', '1', *args], env={**_env(domain), **env},
                           capture_output=True, text=True, timeout=60, cwd=tmp_path)
        assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, (args, env, p.stderr)
        assert 'ROS_DOMAIN_ID' in p.stderr or '--domain' in p.stderr, p.stderr
        assert list(tmp_path.iterdir()) == [], (args, env, list(tmp_path.iterdir()))


@pytest.mark.timeout(200)
def test_world_waits_for_a_recorder_started_late(domain, procs, tmp_path):
    """wait_for_recorder: a world whose robots have all joined does not start step 0 until the
    recorder has subscribed every swarm topic (here started only once the world says it waits), and
    the bag then holds every robot's join and the observation of step 0 (without the wait the run
    would be over, and its first observations gone from the 10-deep history, before the recorder
    came)."""
    world = start(procs, ['ros2', 'run', 'world_sim', 'world', '--ros-args', '-p', 'robots:=2', '-p', 'max_steps:=400',
                          '-p', 'wait_for_recorder:=/caepso_recorder', '-p', f'output_dir:={tmp_path / "out"}'],
                  domain, name='world')
    for i in range(2):
        start(procs, ['ros2', 'run', 'caepso_ros', 'robot', '--ros-args', '-r', f'__ns:=/robot_{i}',
                      '-p', f'robot_id:={i}', '-p', 'swarm_size:=2', '-p', 'max_steps:=400',
                      '-p', 'controller:=random'],
              domain, name=f'robot_{i}')
    wait_for_output(world, 'waiting for the recorder /caepso_recorder', timeout=90)
    time.sleep(2.0)
    status = until(domain, STATUS_ECHO, r'robots_joined: 2')
    assert 'state: 0' in status.string and 'step: 0' in status.string   # all joined, still waiting
    bag = tmp_path / 'bag'
    recorder = start(procs, ['caepso', 'record', '-o', str(bag)], domain, name='record')
    wait_for_output(world, 'subscribes every swarm topic', timeout=60)
    world.wait(timeout=120)
    assert world.returncode == 0, world.output()[-3000:]
    recorder.wait(timeout=30)   # it stops by itself shortly after FINISHED
    assert recorder.returncode == 0, recorder.output()[-2000:]
    assert summary_of(tmp_path / 'out')['ended'] == 'done'
    _assert_bag_has_joins_and_step0(bag, 2)


def test_caepso_run_domain_comes_from_the_option_then_the_environment():
    from launch_scripts.verbs.run import run_domain
    assert run_domain(None, {})[0] == 0                       # ROS's default, as every ROS tool
    assert run_domain(None, {'ROS_DOMAIN_ID': ' 7 '}) == (7, 'ROS_DOMAIN_ID')
    assert run_domain(12, {'ROS_DOMAIN_ID': '7'}) == (12, '--domain')
    assert run_domain('auto', {'ROS_DOMAIN_ID': '7'}) == ('auto', '--domain')


@pytest.mark.timeout(150)
def test_caepso_run_domain_auto_takes_a_free_private_domain(domain, procs, tmp_path):
    out = tmp_path / 'out'
    run = start(procs, ['caepso', 'run', '--engine', 'ros', '--domain', 'auto', '--robots', '1', '--steps', '30',
                        '--controller', 'random', '--out', str(out)], domain, name='caepso-run')
    line = wait_for_output(run, r'ROS_DOMAIN_ID (\d+) \(a free private domain', regex=True, timeout=30)
    private = int(re.search(r'\d+', line).group(0))
    run.wait(timeout=120)
    assert run.returncode == 0, run.output()[-3000:]
    s = json.loads((out / 'summary.json').read_text())
    assert s['domain_id'] == private != domain and s['ended'] == 'done'
