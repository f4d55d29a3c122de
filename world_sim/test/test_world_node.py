"""The `world` node (and the `radio` node it hosts) as real processes, with scripted stand-in robots.

Each test starts the installed `world` executable and tests/nodes/standin_robot.py processes on
this run's ROS domain (conftest), lets a short mission run to its end, and checks what the world
wrote (summary.json, events.jsonl, trajectories.npz), what each stand-in answered and received,
and what the world said on /world/status. No rclpy mock: DDS, QoS and discovery are the real ones.
A hostile process (tests/nodes/hostile_peer.py) publishes garbage on a robot's topics.
"""
import json
import sys
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

import helpers
from caepso_msgs import msg as m
from caepso_common.qos import LATCHED_QOS
from caepso_common.spin import TEARDOWN_LIMIT_S

NODES = helpers.ROOT / 'tests' / 'nodes'
STANDIN = NODES / 'standin_robot.py'
HOSTILE = NODES / 'hostile_peer.py'
RUN_TIMEOUT = 45.0    # one whole run, discovery included; a healthy one takes a few seconds


# --------------------------------------------------------------------------- helpers

def _param(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(_param(v) for v in value) + ']'
    if isinstance(value, float):
        return repr(value)
    return str(value)


def world_cmd(out_dir, **params):
    """Command line of `world` for a short, deterministic run (overridable by params)."""
    p = dict(robots=3, max_steps=60, survivors=1, obstacles=0, noise='none', illusion_warmup=0,
             output_dir=str(out_dir), lockstep_timeout=5.0, end_when_done=False, join_timeout=30.0)
    p.update(params)
    args = [helpers.exe('world_sim', 'world'), '--ros-args']
    for k, v in p.items():
        args += ['-p', f'{k}:={_param(v)}']
    return args


def standin_cmd(rid, out, *extra):
    return [sys.executable, str(STANDIN), '--id', str(rid), '--out', str(out), *map(str, extra)]


def wait_exit(proc, timeout, spin=None):
    """Wait for proc to exit (calling spin() meanwhile, if given); returns its exit code."""
    deadline = time.monotonic() + timeout
    while proc.poll() is None:
        if time.monotonic() > deadline:
            raise AssertionError(f'{proc.name} still running after {timeout} s; output:\n{proc.output()}')
        if spin is not None:
            spin()
        else:
            time.sleep(0.05)
    return proc.returncode


class Run:
    """A world process, its stand-ins, and what they left behind once finished."""

    def __init__(self, spawn, tmp_path, robots, before_robots=None, **params):
        """robots: one list of extra stand-in arguments per robot id; before_robots(): called
        once the world is started, before the robots are."""
        self.out = tmp_path / 'world'
        self.robot_out = [tmp_path / f'robot_{i}.json' for i in range(len(robots))]
        self.world = spawn(world_cmd(self.out, robots=len(robots), **params), name='world')
        if before_robots is not None:
            before_robots(self.world)
        self.robots = [spawn(standin_cmd(i, self.robot_out[i], *extra), name=f'standin_{i}')
                       for i, extra in enumerate(robots)]
        self.t0 = time.monotonic()

    def finish(self, spin=None):
        """Wait for the world and the stand-ins to exit 0, then read the run's summary, events,
        trajectories and the stand-ins' records."""
        rc = wait_exit(self.world, RUN_TIMEOUT, spin)
        self.wall = time.monotonic() - self.t0
        self.log = self.world.output()
        assert rc == 0, f'world exited with {rc}:\n{self.log}'
        for p in self.robots:
            # a stand-in whose DDS teardown deadlocks (spin.close) ends at TEARDOWN_LIMIT_S
            assert wait_exit(p, TEARDOWN_LIMIT_S + 10.0) == 0, f'{p.name}:\n{p.output()}'
        self.summary = json.loads((self.out / 'summary.json').read_text())
        self.events = [json.loads(line) for line in (self.out / 'events.jsonl').read_text().splitlines()]
        self.standins = [json.loads(path.read_text()) for path in self.robot_out]
        with np.load(self.out / 'trajectories.npz') as z:
            self.positions = z['positions']
        return self

    def events_of(self, kind):
        """The recorded events of one kind."""
        return [e for e in self.events if e['kind'] == kind]


def assert_answered_every_step(standins, steps):
    for i, s in enumerate(standins):
        assert s['steps'] == list(range(steps)), f'robot {i} answered {s["steps"]}'
        assert s['done'], f'robot {i} never got the final (done) observation'


# --------------------------------------------------------------------------- 1. lockstep

class StatusObserver:
    """An rclpy node in this test process, in a Context of its own, recording /world/status."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('status_observer', context=self.context)
        self.seen = []   # (step, state, robots_joined)
        self.node.create_subscription(
            m.WorldStatus, '/world/status',
            lambda msg: self.seen.append((msg.step, msg.state, msg.robots_joined)), LATCHED_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self):
        """Spin the observer once (up to 50 ms)."""
        self.executor.spin_once(timeout_sec=0.05)

    def spin_until(self, condition, timeout):
        """Spin until condition() holds or timeout s pass; returns condition()."""
        deadline = time.monotonic() + timeout
        while not condition() and time.monotonic() < deadline:
            self.spin()
        return condition()

    def close(self):
        """Stop the executor, destroy the node and drop its subscriptions."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def status_observer():
    obs = StatusObserver()
    yield obs
    obs.close()


def test_lockstep_run_completes_every_step_once(spawn, tmp_path, status_observer):
    steps = 60
    start = [50.0, 50.0, 150.0, 300.0, 400.0, 400.0]
    vel = [(1.0, 0.0), (0.0, 0.5), (0.0, 0.0)]
    obs = status_observer

    def heard_world(world):
        # the observer must be matched with the world before the (short) run begins
        waiting = lambda: any(state == m.WorldStatus.WAITING for _, state, _ in obs.seen)  # noqa: E731
        assert obs.spin_until(waiting, 20.0), f'no WAITING status heard; world:\n{world.output()}'

    # slow robots (10 ms per answer) so that the observer sees several RUNNING statuses
    run = Run(spawn, tmp_path, [['--vx', vx, '--vy', vy, '--delay', 0.01] for vx, vy in vel],
              before_robots=heard_world, max_steps=steps, robot_start=start, status_period=10)
    run.finish(spin=obs.spin)
    obs.spin_until(lambda: obs.seen and obs.seen[-1][1] == m.WorldStatus.FINISHED, 5.0)

    s = run.summary
    assert s['steps_run'] == steps
    assert s['ended'] == 'done'
    assert s['robots'] == 3
    assert s['controllers'] == {'0': 'standin', '1': 'standin', '2': 'standin'}
    assert_answered_every_step(run.standins, steps)
    assert (run.out / 'events.jsonl').is_file()
    assert not run.events_of('robot_late') and not run.events_of('robot_lost'), run.events
    # the commands were applied: each robot moved by its velocity on every step (no obstacles)
    assert run.positions.shape == (steps + 1, 3, 2)
    for i, (vx, vy) in enumerate(vel):
        x0, y0 = start[2 * i], start[2 * i + 1]
        assert run.positions[0, i].tolist() == [x0, y0]
        assert run.positions[-1, i] == pytest.approx([x0 + steps * vx, y0 + steps * vy])

    seen = obs.seen
    assert seen, 'no /world/status received'
    running = [step for step, state, _ in seen if state == m.WorldStatus.RUNNING]
    assert len(set(running)) >= 2, f'/world/status did not advance while running: {seen}'
    assert [st for st, _, _ in seen] == sorted(st for st, _, _ in seen), f'step went back: {seen}'
    assert seen[-1][:2] == (steps, m.WorldStatus.FINISHED), seen
    assert seen[-1][2] == 3
    states = [state for _, state, _ in seen]   # WAITING < RUNNING < FINISHED, never back
    assert states == sorted(states) and states.count(m.WorldStatus.FINISHED) == 1, seen


# --------------------------------------------------------------------------- 2. range

def test_radio_delivers_within_comm_range_only(spawn, tmp_path):
    steps = 40
    # robot 1 is exactly R_c = 100 px from robot 0; robot 2 is 101 px from robot 1, 201 from robot 0
    start = [100.0, 100.0, 200.0, 100.0, 301.0, 100.0]
    run = Run(spawn, tmp_path, [[], ['--knowledge'], ['--knowledge']],
              max_steps=steps, robot_start=start, comm_range=100.0).finish()
    assert run.summary['steps_run'] == steps
    assert_answered_every_step(run.standins, steps)
    r0, r1, r2 = run.standins

    # robot 0 hears robot 1 (at exactly 100 px) on every step after the first, one step later
    assert r0['inbox'] == [{'sender': 1, 'step': t, 'delivery_step': t + 1} for t in range(steps - 1)]
    assert r0['inbox_counts'] == {str(t): (0 if t == 0 else 1) for t in range(steps)}
    # robot 2's messages (101 and 201 px away) reach nobody, and robot 2 hears nobody
    assert r1['inbox'] == [] and r2['inbox'] == []
    assert set(r1['inbox_counts'].values()) == {0} and set(r2['inbox_counts'].values()) == {0}

    radio = run.summary['radio']
    # per step: robot 1 -> robot 0 kept, -> robot 2 out of range; robot 2 -> 0 and 1 out of range.
    # The copies sent on the last step are due after the end: queued, never delivered.
    assert radio['sent'] == 2 * steps
    assert radio['out_of_range'] == 3 * steps
    assert radio['delivered'] == steps - 1
    assert radio['lost'] == 0
    assert radio['rejected_spoofed'] == radio['rejected_malformed'] == radio['rejected_stale'] == 0
    shares = run.events_of('knowledge_share')
    assert sorted((e['robot_id'], e['other_id']) for e in shares if e['step'] == 5) == [(1, 1), (2, 0)]
    assert len(shares) == 2 * steps


# --------------------------------------------------------------------------- 3. spoofing

def test_spoofed_sender_is_rejected_and_run_completes(spawn, tmp_path):
    steps = 30
    # all three within range of each other: a spoofed message that got through would be delivered
    start = [100.0, 100.0, 150.0, 100.0, 120.0, 130.0]
    # robot 0 claims to be robot 1 on its own outbox. Its announced message never passes the radio,
    # so robot 0 never completes a step: held still (late) each step until lost after lost_after.
    run = Run(spawn, tmp_path, [['--knowledge', '--claim', 1], [], []],
              max_steps=steps, robot_start=start, lockstep_timeout=0.4, lost_after=3).finish()
    s = run.summary
    assert s['steps_run'] == steps and s['ended'] == 'done'
    radio = s['radio']
    spoofer = run.standins[0]
    assert radio['rejected_spoofed'] > 0
    assert radio['rejected_spoofed'] == len(spoofer['steps'])   # every message it sent
    assert radio['sent'] == 0 and radio['delivered'] == 0
    for i, r in enumerate(run.standins):
        assert r['inbox'] == [], f'robot {i} received {r["inbox"]}'
    assert 'claims sender 1: rejected' in run.log
    # the honest robots are unaffected; the spoofer is late on steps 0..2, then lost (it keeps
    # sending Join, so it may rejoin later and be lost again)
    assert_answered_every_step(run.standins[1:], steps)
    late = run.events_of('robot_late')
    assert [e['step'] for e in late][:3] == [0, 1, 2] and {e['robot_id'] for e in late} == {0}
    lost = run.events_of('robot_lost')
    assert (lost[0]['step'], lost[0]['robot_id']) == (2, 0) and {e['robot_id'] for e in lost} == {0}
    assert set(spoofer['steps']) <= {e['step'] for e in late}   # each step it answered was late
    assert (run.positions[:, 0] == [100.0, 100.0]).all()   # held still throughout


# --------------------------------------------------------------------------- 5. malformed

def test_malformed_messages_are_dropped_counted_and_logged(spawn, tmp_path):
    steps, hold = 40, 10
    gate = tmp_path / 'hostile-done'
    start = [100.0, 100.0, 150.0, 100.0, 120.0, 130.0]
    # robot 0 does not answer step `hold` before the hostile process has published its batch and
    # the world acknowledged it, so the garbage arrives while the world waits on that step
    run = Run(spawn, tmp_path, [['--hold-at', hold, '--until-file', gate], [], []],
              max_steps=steps, robot_start=start, lockstep_timeout=20.0)
    hostile = spawn([sys.executable, str(HOSTILE), '--id', 0, '--step', hold, '--done-file', gate],
                    name='hostile')
    assert wait_exit(hostile, RUN_TIMEOUT) == 0, hostile.output()
    run.finish()
    hostile_log = hostile.output()
    assert hostile_log.count('hostile: ') == 16 and 'all acked: True' in hostile_log, hostile_log

    s = run.summary
    assert s['steps_run'] == steps and s['ended'] == 'done'
    assert_answered_every_step(run.standins, steps)
    assert not run.events_of('robot_late'), run.events_of('robot_late')
    # no hostile command moved robot 0 (it stands still; the hostile's moved +x or was NaN)
    assert (run.positions[:, 0] == [100.0, 100.0]).all()
    for i, r in enumerate(run.standins):
        assert r['inbox'] == [], f'robot {i} received {r["inbox"]}'

    # commands: NaN velocity, claims robot 1, unknown robot 42 are counted; the three for a
    # wrong step are dropped silently by design (stale commands are normal after a restart)
    assert s['rejected'] == {'command': 3, 'join': 1}
    radio = s['radio']
    assert radio['rejected_malformed'] == 5    # cell 9999, NaN expertness, sender 42, hops 200, kind 7
    assert radio['rejected_spoofed'] == 1
    assert radio['rejected_stale'] == 2        # one step behind, 1000 steps ahead
    assert radio['sent'] == 0 and radio['delivered'] == 0

    warnings = [line for line in run.log.splitlines() if '[WARN]' in line]
    cmd, out = 'command on /robot_0/command dropped: ', 'message on /robot_0/outbox dropped: '
    for reason in (cmd + 'non-finite velocity', cmd + 'claims robot_id 1', cmd + 'unknown robot id 42',
                   'join on /robot_0/join claims robot_id 42: dropped', out + 'cell index 9999',
                   out + 'non-finite expertness', out + 'unknown robot id 42',
                   'outbox claims sender 1: rejected', out + 'hop count 200',
                   out + 'unknown help kind 7', out + 'step 1010 is ahead of the world'):
        assert any(reason in w for w in warnings), f'no warning with {reason!r}:\n' + '\n'.join(warnings)
    assert 'Traceback' not in run.log
