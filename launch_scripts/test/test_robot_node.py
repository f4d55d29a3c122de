"""The `robot` node as `ros2 run caepso_ros robot` starts it: real processes over real DDS.

Each test starts the `world` executable and the `robot` executables (install/<pkg>/lib/<pkg>/...,
the files `ros2 run` runs) with the parameters of swarm.process_list, in this pytest run's own
ROS domain, and watches them with an rclpy observer node in a Context of its own:
- a short mission completes (every process exits 0) and rescues the survivors the robots start at;
- KnowledgeShare reaches a peer within comm_range and never one beyond it;
- a heterogeneous help request is acknowledged and the helper rescues the survivor;
- bad parameters or knowledge files end the node with one line on stderr, no traceback;
- the node publishes its mask (nav_msgs/OccupancyGrid) and its path (nav_msgs/Path).
Placement of survivors and obstacles depends only on the seed (robot_start moves only the
robots), so the pure World of the same seed says where to put the robots.
"""
import json
import math
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from nav_msgs.msg import OccupancyGrid, Path as PathMsg

import helpers
from caepso_msgs.msg import KnowledgeShare
from caepso_ros.core.knowledge import PastKnowledge
from caepso_ros.knowledge_io import save_knowledge
from caepso_common.conversions import area_grid
from launch_scripts.engines.inprocess import make_swarm, run_inprocess
from launch_scripts.swarm import SwarmSpec, process_list
from caepso_common import validation
from world_sim.core.config import WorldConfig
from caepso_common.conversions import sim_time
from world_sim.core.world import World
from caepso_common.qos import LATCHED_QOS, PEER_QOS

pytestmark = pytest.mark.timeout(240)

ROBOT = helpers.exe('caepso_ros', 'robot')
WORLD = helpers.exe('world_sim', 'world')
STEP_NS = 100_000_000       # the nodes' default step_duration (0.1 s of sim time per step)


# --------------------------------------------------------------------------- harness

class Observer:
    """An rclpy node of the test: subscriptions that record what they get, spun by the test."""

    def __init__(self, context, name='test_observer'):
        self.node = rclpy.create_node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.got = {}

        self.subs = {}

    def listen(self, msg_type, topic, qos):
        """Subscribe to topic and collect every message in self.got[topic]."""
        self.got[topic] = []
        self.subs[topic] = self.node.create_subscription(msg_type, topic, self.got[topic].append, qos)

    def wait_matched(self, timeout=30.0):
        """Spin until every subscription has a publisher (discovery can take a few seconds)."""
        deadline = time.monotonic() + timeout
        while True:
            missing = [t for t, sub in self.subs.items() if sub.get_publisher_count() == 0]
            if not missing:
                return
            if time.monotonic() > deadline:
                pytest.fail(f'no publisher on {missing} after {timeout} s')
            self.spin(0.05)

    def spin(self, seconds):
        """Spin this observer's executor for this many seconds."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        """Stop the executor and destroy the node (its Context is the test's)."""
        self.executor.shutdown()
        self.node.destroy_node()


def start_swarm(spawn, spec, out_dir, between=None, robots_first=False):
    """Spawn the world and the robots of spec with the launchers' command lines; returns {name: proc}.

    The mission starts once the world has heard every robot, so the first group started waits for
    the second: between() runs after the first group (an observer waits there for its matches, so
    that it misses nothing of a run that may last less than a discovery).
    """
    procs = {}
    spec.validate()
    specs = process_list(spec, output_dir=str(out_dir))
    groups = [specs[1:], specs[:1]] if robots_first else [specs[:1], specs[1:]]
    for n, group in enumerate(groups):
        for ps in group:
            cmd = [helpers.exe(ps.package, ps.executable)] + ps.ros_args()
            procs[ps.name] = spawn(cmd, name=ps.name)
        if n == 0 and between is not None:
            between()
    assert Path(procs['world'].args[0]) == Path(WORLD)
    assert all(Path(procs[f'robot_{i}'].args[0]) == Path(ROBOT) for i in range(spec.world.robots))
    return procs


def finish_swarm(procs, out_dir, timeout=90.0, observer=None):
    """Wait for the mission to end (world and every robot exit 0); returns summary, events, positions."""
    deadline = time.monotonic() + timeout
    while any(p.poll() is None for p in procs.values()):
        for name, p in procs.items():
            if p.poll() not in (None, 0):
                pytest.fail(f'{name} exited with {p.returncode}:\n{p.output()[-3000:]}')
        if time.monotonic() > deadline:
            alive = [n for n, p in procs.items() if p.poll() is None]
            pytest.fail(f'{alive} still running after {timeout} s; world:\n{procs["world"].output()[-3000:]}')
        if observer is not None:
            observer.spin(0.1)
        else:
            time.sleep(0.1)
    for name, p in procs.items():
        assert p.returncode == 0, f'{name} exited with {p.returncode}:\n{p.output()[-3000:]}'
    if observer is not None:
        observer.spin(0.3)      # anything still in flight from the last step
    out_dir = Path(out_dir)
    summary = json.loads((out_dir / 'summary.json').read_text())
    events = [json.loads(line) for line in (out_dir / 'events.jsonl').read_text().splitlines()]
    positions = np.load(out_dir / 'trajectories.npz')['positions']
    assert summary['ended'] == 'done', summary
    for i in range(summary['robots']):
        assert f'run ended: robot {i} exits' in procs[f'robot_{i}'].output()
    return summary, events, positions


def make_spec(controller='caepso', **world):
    # join_timeout: a robot that never joins ends the world instead of hanging the test
    return SwarmSpec(controller=controller, world_extra=(('join_timeout', 60.0),)).with_world(**world)


def free_spot(world, x, y, clearance=2.0):
    """(x, y) is on the map and clear of obstacles."""
    if not (0 <= x < world.config.size and 0 <= y < world.config.size):
        return False
    return all(math.hypot(ox - x, oy - y) > clearance for ox, oy in world.obstacles)


# --------------------------------------------------------------------------- a mission

def test_five_robot_processes_complete_a_mission_and_rescue(spawn, tmp_path):
    seed = 7
    world = World(WorldConfig(seed=seed))
    starts, chosen = [], []
    for s in world.survivors:
        if len(chosen) == 5:
            break
        for dx, dy in ((3, 0), (-3, 0), (0, 3), (0, -3)):
            if free_spot(world, s.x + dx, s.y + dy):
                starts += [float(s.x + dx), float(s.y + dy)]
                chosen.append(s.id)
                break
    assert len(chosen) == 5
    spec = make_spec('caepso', seed=seed, max_steps=150, robot_start=tuple(starts))
    procs = start_swarm(spawn, spec, tmp_path)
    summary, events, positions = finish_swarm(procs, tmp_path)
    assert summary['steps_run'] == 150
    assert summary['rescued'] >= 1
    rescued = {e['other_id']: e['robot_id'] for e in events if e['kind'] == 'rescued'}
    # every robot rescued the survivor it started 3 px from (within the 5 px radius)
    for rid, sid in enumerate(chosen):
        assert rescued.get(sid) == rid, (sid, rid, rescued)
    assert summary['rescued'] == len(rescued) >= 5
    assert positions.shape == (151, 5, 2)
    assert np.allclose(positions[0].ravel(), starts)
    assert summary['controllers'] == {str(i): 'caepso' for i in range(5)}


# --------------------------------------------------------------------------- knowledge by range

@pytest.mark.parametrize('distance,heard', [(300.0, False), (20.0, True)], ids=['far', 'near'])
def test_knowledge_share_only_within_comm_range(spawn, tmp_path, context, distance, heard):
    steps = 60      # at vmax 1 two robots 300 px apart are still > 180 px apart at the end
    x0, y = 100.0, 250.0
    spec = make_spec('caepso', seed=3, robots=2, comm_range=100.0, max_steps=steps,
                     robot_start=(x0, y, x0 + distance, y))
    obs = Observer(context)
    for i in (0, 1):
        obs.listen(KnowledgeShare, f'/robot_{i}/inbox/knowledge', PEER_QOS)   # the radio's output
    try:
        # world first: its inbox publishers exist (and the observer matches them) before any step
        procs = start_swarm(spawn, spec, tmp_path, between=obs.wait_matched)
        summary, events, positions = finish_swarm(procs, tmp_path, observer=obs)
    finally:
        obs.close()
    d = np.hypot(*(positions[:, 0] - positions[:, 1]).T)
    shares = [e for e in events if e['kind'] == 'knowledge_share']
    inbox = {i: obs.got[f'/robot_{i}/inbox/knowledge'] for i in (0, 1)}
    # both robots broadcast every share_period (10) steps in either case
    assert len(shares) == 2 * (steps // 10)
    for i in (0, 1):
        assert [e['step'] for e in shares if e['robot_id'] == i] == list(range(0, steps, 10)), i
    if heard:
        assert d.max() <= 100.0
        assert summary['radio']['delivered'] == 2 * (steps // 10) > 0
        assert summary['radio']['out_of_range'] == 0
        assert all(e['other_id'] == 1 for e in shares)
        for i in (0, 1):
            other = 1 - i
            assert [m.sender_id for m in inbox[i]] == [other] * (steps // 10)
            assert [(m.step, m.delivery_step) for m in inbox[i]] == [(t, t + 1) for t in range(0, steps, 10)]
    else:
        assert d.min() > 100.0
        assert summary['radio']['delivered'] == 0
        assert summary['radio']['out_of_range'] == 2 * (steps // 10)
        assert not [e for e in shares if e['other_id'] > 0]
        assert inbox == {0: [], 1: []}
    assert summary['radio']['sent'] == len(shares)


# --------------------------------------------------------------------------- heterogeneous help

def help_setup():
    """Seed, survivor and starts: robot 0 (type 0) 3 px from a type-1 survivor, robot 1 (type 1)
    60 px away, in comm range but far outside the 5 px detection radius.

    noise 'none': under the default illusion noise about 93 % of the areas look positive after the
    warm-up, so a receiver is nearly always exploiting and, as the help protocol says, forwards
    instead of acknowledging (see the report of this test's author); with true credits robot 1's
    area is zero and it is free to help.
    """
    seed = 1
    world = World(WorldConfig(seed=seed, scenario='heterogeneous', robots=2, noise='none'))
    for s in world.survivors:
        if s.type != 1:
            continue
        for sign in (-1, 1):
            p0, p1 = (s.x + sign * 3.0, float(s.y)), (s.x + sign * 60.0, float(s.y))
            if free_spot(world, *p0) and free_spot(world, *p1):
                others = [o for o in world.survivors if o.id != s.id
                          and min(math.hypot(o.x - p[0], o.y - p[1]) for p in (p0, p1)) < 30]
                if not others:
                    return seed, s, p0 + p1
    raise AssertionError('no survivor of type 1 with room for the two robots')


def test_heterogeneous_help_request_ack_and_rescue_by_the_helper(spawn, tmp_path):
    seed, survivor, starts = help_setup()
    spec = make_spec('caepso', seed=seed, robots=2, scenario='heterogeneous', noise='none',
                     robot_types=(0, 1), robot_start=starts, max_steps=120)
    assert math.dist(starts[2:], (survivor.x, survivor.y)) > spec.world.detection_radius
    assert math.dist(starts[:2], starts[2:]) <= spec.world.comm_range
    procs = start_swarm(spawn, spec, tmp_path)
    summary, events, _ = finish_swarm(procs, tmp_path)
    requests = [e for e in events if e['kind'] == 'help_request']
    acks = [e for e in events if e['kind'] == 'help_ack']
    rescues = [e for e in events if e['kind'] == 'rescued' and e['other_id'] == survivor.id]
    assert requests and requests[0]['robot_id'] == 0 and requests[0]['step'] == 0, requests
    assert acks and acks[0]['robot_id'] == 0 and acks[0]['other_id'] == 1, acks
    assert acks[0]['step'] == requests[0]['step'] + 1     # heard at the next step, answered at once
    assert len(rescues) == 1 and rescues[0]['robot_id'] == 1, rescues
    assert rescues[0]['step'] > acks[0]['step']
    # it walked there: about 57 px at vmax 1
    assert 50 <= rescues[0]['step'] <= 70
    # the distributed run is the in-process run
    _, rec = run_inprocess(spec)
    assert rec.event_dicts() == events
    assert summary['rescued'] >= 1


# --------------------------------------------------------------------------- bad input

def run_robot(args, timeout=30):
    return subprocess.run([ROBOT, '--ros-args', '-r', '__ns:=/robot_0'] + args, env=helpers.ros_env(),
                          capture_output=True, text=True, timeout=timeout)


def bad_version_file(tmp_path):
    good = tmp_path / 'good.yaml'
    save_knowledge(good, PastKnowledge.empty({'seeds': [1]}))
    bad = tmp_path / 'v99.yaml'
    text = good.read_text()
    assert '\nversion: 1\n' in text
    bad.write_text(text.replace('\nversion: 1\n', '\nversion: 99\n'))
    return str(bad)


@pytest.mark.parametrize('case', ['controller', 'robot_id', 'missing_knowledge', 'knowledge_version'])
def test_bad_parameters_give_one_line_and_a_nonzero_exit(tmp_path, case):
    params, named = {
        'controller': (['-p', 'robot_id:=0', '-p', 'controller:=bogus'], ['controller', 'bogus']),
        'robot_id': (['-p', 'robot_id:=-3'], ['robot_id', '-3']),
        'missing_knowledge': (['-p', 'robot_id:=0', '-p', 'knowledge_file:=/nonexistent.yaml'],
                              ['/nonexistent.yaml']),
        'knowledge_version': None,
    }[case] or (['-p', 'robot_id:=0', '-p', f'knowledge_file:={bad_version_file(tmp_path)}'],
                ['v99.yaml', 'version'])
    r = run_robot(params)
    assert r.returncode != 0, r
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert 'Traceback' not in r.stderr + r.stdout
    for word in named:
        assert word in lines[0], (word, lines[0])


def test_a_robot_declaring_another_type_is_refused_in_one_line(spawn, tmp_path):
    # homogeneous: the world gives every robot type 0; a robot started as type 1 is misconfigured
    spec = SwarmSpec(controller='random', world_extra=(('join_timeout', 4.0),),
                     robot_extra=(('robot_type', 1),)).with_world(seed=1, robots=1, max_steps=50)
    procs = start_swarm(spawn, spec, tmp_path)
    deadline = time.monotonic() + 60
    while procs['world'].poll() is None:
        assert time.monotonic() < deadline, procs['world'].output()[-2000:]
        time.sleep(0.1)
    out = procs['world'].output()
    refusals = [line for line in out.splitlines() if 'declares robot_type 1' in line]
    assert refusals and 'gives it type 0' in refusals[0] and 'join refused' in refusals[0], out[-2000:]
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['ended'] == 'join timeout' and summary['steps_run'] == 0, summary
    assert summary['rejected']['join'] >= 1
    assert 'Traceback' not in out


# --------------------------------------------------------------------------- what a person watches

@pytest.mark.parametrize('step_duration', [None, 0.25], ids=['default-step', 'step-0.25s'])
def test_robot_publishes_mask_and_path(spawn, tmp_path, context, step_duration):
    steps = 260
    spec = make_spec('caepso', seed=2, robots=2, max_steps=steps)
    step_ns = STEP_NS
    if step_duration is not None:
        # the world's sim seconds per step: the launcher passes them to the robots, whose stamps follow
        spec = replace(spec, world_extra=spec.world_extra + (('step_duration', step_duration),))
        step_ns = int(step_duration * 1e9)
        assert ('step_duration', step_duration) in process_list(spec)[1].parameters
    obs = Observer(context)
    for i in (0, 1):
        obs.listen(OccupancyGrid, f'/robot_{i}/mask', LATCHED_QOS)
        obs.listen(PathMsg, f'/robot_{i}/path', LATCHED_QOS)
    try:
        # robots first: they publish mask and path latched, but a run of 260 steps is over in
        # about as long as a slow discovery takes, so the observer matches them before it starts
        procs = start_swarm(spawn, spec, tmp_path, between=obs.wait_matched, robots_first=True)
        _, _, positions = finish_swarm(procs, tmp_path, observer=obs)
    finally:
        obs.close()
    mask_steps = list(range(0, steps, 50))
    # the same robots in-process: their masks at the steps the nodes published theirs
    world, radio, ctrls = make_swarm(spec)
    expected = {i: {} for i in (0, 1)}
    while not world.done:
        t = world.step
        deliveries = radio.deliveries(t)
        commands, pairs = {}, []
        for i in world.robot_ids:
            inbox = deliveries.get(i, [])
            commands[i] = ctrls[i].step(world.observe(i, len(inbox)), inbox)
            pairs += [(i, m) for m in commands[i].outbox if validation.check_peer(m, 2, 500, 25) is None]
            if t in mask_steps:
                expected[i][t] = area_grid(ctrls[i].mask()[0], 20, sim_time(t, step_ns)).data.tolist()
        radio.route(t, pairs, world.positions())
        world.apply(commands)
    for i in (0, 1):
        grids = obs.got[f'/robot_{i}/mask']
        assert grids, f'no mask from robot {i}'
        stamps = []
        for g in grids:
            assert g.header.frame_id == 'map'
            assert (g.info.width, g.info.height) == (25, 25)
            assert g.info.resolution == pytest.approx(20.0)
            assert g.info.origin.orientation.w == 1.0
            assert len(g.data) == 625
            assert min(g.data) >= 0 and max(g.data) <= 100
            step = (g.header.stamp.sec * 1_000_000_000 + g.header.stamp.nanosec) // step_ns
            stamps.append(step)
            assert list(g.data) == expected[i][step], f'robot {i} mask at step {step}'
        assert stamps[-1] == mask_steps[-1] and set(stamps) <= set(mask_steps)
        paths = obs.got[f'/robot_{i}/path']
        assert paths, f'no path from robot {i}'
        last = paths[-1]
        assert last.header.frame_id == 'map'
        assert len(last.poses) == 20       # a pose every 10 steps, published every 10 poses: 0..190
        for k, pose in enumerate(last.poses):
            assert pose.header.frame_id == 'map'
            step = (pose.header.stamp.sec * 1_000_000_000 + pose.header.stamp.nanosec) // step_ns
            assert step == 10 * k
            assert (pose.pose.position.x, pose.pose.position.y) == tuple(positions[step, i]), (i, step)
