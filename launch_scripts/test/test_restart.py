"""Robots that come and go as a ROS user runs them (docs/SPEC.md 2.5, README "Starting a swarm by hand").

Real processes started with `ros2 run` (the launchers' own parameters), signals sent as a terminal
sends Ctrl-C (SIGINT to the process group) or as `kill PID` sends SIGTERM to the robot process,
SIGKILL for a robot that vanishes without a word:
- a robot stopped with SIGINT or SIGTERM says it leaves and the world marks it lost at once: the
  standstill it costs, read from the world's log, is at most 1 s, in lockstep and in realtime;
- a robot restarted with the id of one that left or died rejoins and the run finishes, after step
  0 and before it (a robot dead before step 0 drops out of the count, and the world names the
  missing ids in /world/status and its log);
- a second live robot with a taken id, or a robot of another configuration, is refused in one line
  on both sides (the world's log, the robot's exit 2) and the run goes on;
- a deaf robot (it sends, never hears) is given up after rejoin_limit rejoins: a bounded cost;
- one rule for the id: the namespace /robot_<id> or robot_id alone, a contradiction exits 2.
"""
import os
import re
import signal
import sys
import time
from pathlib import Path

import pytest

import helpers
from swarm_harness import Watcher, process_spec, read_run, start_swarm, wait_exit
from caepso_msgs import msg as m
from launch_scripts.swarm import SwarmSpec

pytestmark = pytest.mark.timeout(300)

NODES = helpers.ROOT / 'tests' / 'nodes'
# rclpy's console line: [LEVEL] [wall time] [logger]: text
LOG_LINE = re.compile(r'^\[(\w+)\] \[(\d+\.\d+)\] \[([^\]]+)\]: (.*)$')


def spec_of(mode='lockstep', robots=3, max_steps=400, **extra):
    """The defaults a user runs with (5 s x 10 late steps) unless extra says otherwise."""
    world_extra = {'join_timeout': 120.0, 'status_period': 20}
    world_extra.update(extra)
    if mode == 'realtime':
        world_extra.setdefault('realtime_rate', 25.0)
    return SwarmSpec(controller='aepso', mode=mode, world_extra=tuple(world_extra.items())).with_world(
        seed=3, robots=robots, max_steps=max_steps, end_when_done=False)


def ros2_run(spec, name, *more):
    """`ros2 run` of one process of spec, as a user types it (plus -p NAME:=VALUE in more)."""
    helpers.require_ros2_tools()
    ps = process_spec(spec, name)
    cmd = ['ros2', 'run', ps.package, ps.executable] + ps.ros_args()
    for p in more:
        cmd += ['-p', p]
    return cmd


def robot_pid(proc, timeout=20.0):
    """The robot process under `ros2 run` (the python child of the ros2 CLI), as `ps` shows it."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for task in Path(f'/proc/{proc.pid}/task').glob('*'):
            try:
                children = (task / 'children').read_text().split()
            except OSError:
                children = []
            if children:
                return int(children[0])
        time.sleep(0.05)
    raise AssertionError(f'{proc.name}: no child process under ros2 run')


def send(proc, sig):
    """SIGINT as a terminal's Ctrl-C (to the whole foreground group), SIGTERM as `kill PID` (to the
    robot process itself), SIGKILL to the robot process."""
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)
    else:
        os.kill(robot_pid(proc), sig)
    return time.time()


def world_lines(world):
    """(wall time, level, text) of every line of the world's log."""
    out = []
    for line in world.output().splitlines():
        hit = LOG_LINE.match(line.strip())
        if hit and hit.group(3) == 'world':
            out.append((float(hit.group(2)), hit.group(1), hit.group(4)))
    return out


def wait_line(world, pattern, timeout=60.0, after=0.0):
    """The first world log line matching pattern (a regex) logged after wall time `after`."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for t, level, text in world_lines(world):
            if t >= after and re.search(pattern, text):
                return t, level, text
        if world.poll() is not None:
            break
        time.sleep(0.05)
    raise AssertionError(f'the world never logged {pattern!r}; log:\n{world.output()[-4000:]}')


def progress_step(out):
    import json
    try:
        return json.loads((Path(out) / 'progress.json').read_text())['step']
    except (OSError, ValueError, KeyError):
        return -1


def wait_step(procs, out, step, timeout=120.0):
    deadline = time.monotonic() + timeout
    while progress_step(out) < step:
        for name, p in procs.items():
            assert p.poll() is None, f'{name} exited ({p.returncode}):\n{p.output()[-3000:]}'
        assert time.monotonic() < deadline, procs['world'].output()[-3000:]
        time.sleep(0.05)


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_a_leaving_robot_costs_at_most_1_s_and_a_restarted_one_finishes_the_run(spawn, tmp_path, mode):
    """Robot 1 stopped with Ctrl-C, robot 2 with `kill` (SIGTERM), each mid-run with the default
    timeouts (which alone would stall the swarm 50 s each): each is lost within 1 s by its own
    word, the standstill the world logs is under 1 s, and each restarted with the same command
    rejoins and ends with the run."""
    # lockstep runs at 150-1,000 steps/s (a loaded or a quiet machine) and a restart takes a few
    # seconds: 15,000 steps outlast two restarts at the fastest pace and end within 100 s at the slowest
    spec = spec_of(mode, max_steps=15000 if mode == 'lockstep' else 900)
    procs = {'world': spawn(ros2_run(spec, 'world') + ['-p', f'output_dir:={tmp_path}'], name='world')}
    for i in range(3):
        procs[f'robot_{i}'] = spawn(ros2_run(spec, f'robot_{i}'), name=f'robot_{i}')
    world = procs['world']
    figures = {}
    for victim, sig, at in ((1, signal.SIGINT, 100), (2, signal.SIGTERM, 300)):
        wait_step(procs, tmp_path, at)
        old = procs.pop(f'robot_{victim}')
        t_sig = send(old, sig)
        t_lost, _, text = wait_line(world, rf'robot {victim} left', 30, after=t_sig - 0.5)
        stall = float(re.search(r'waited ([0-9.]+) s|([0-9.]+) s after its last command', text).group(
            1 if mode == 'lockstep' else 2))
        figures[signal.Signals(sig).name] = (t_lost - t_sig, stall, text)
        assert old.wait(20) == 0, old.output()[-2000:]
        assert 'leaving' in old.output() or 'interrupted' in old.output(), old.output()[-2000:]
        assert t_lost - t_sig <= 1.0, f'{text!r} came {t_lost - t_sig:.2f} s after the signal'
        assert stall <= 1.0, text
        # the same command again: it rejoins and takes part from the next step on
        procs[f'robot_{victim}'] = spawn(ros2_run(spec, f'robot_{victim}'), name=f'robot_{victim}_again')
        wait_line(world, rf'robot {victim} rejoined', 60, after=t_lost)
    codes = wait_exit(procs, 240)
    for name, (dt, stall, text) in figures.items():
        print(f'\n{mode} {name}: lost {dt:.3f} s after the signal; world: "{text}"')
    assert codes == {n: 0 for n in procs}, {n: procs[n].output()[-2000:] for n, c in codes.items() if c}
    summary, events, _ = read_run(tmp_path)
    assert summary['ended'] == 'done' and summary['robots_lost'] == [], summary
    lost = [(e['robot_id'], e['kind']) for e in events if e['kind'] in ('robot_lost', 'robot_joined')]
    assert lost == [(1, 'robot_lost'), (1, 'robot_joined'), (2, 'robot_lost'), (2, 'robot_joined')], lost
    for i in (1, 2):
        assert 'run ended' in procs[f'robot_{i}'].output()
    assert 'run failed' not in world.output()


def test_a_killed_realtime_robot_is_lost_by_the_process_check_and_its_restart_rejoins(spawn, tmp_path):
    """Realtime mode waits for nobody, so a robot that vanishes without a word (SIGKILL) is found
    by the process check: lost within gone_check_after (1 s) and a check period of the kill, not
    held at its last command for the rest of the run; started again, it rejoins."""
    spec = spec_of('realtime', max_steps=900)
    procs = {'world': spawn(ros2_run(spec, 'world') + ['-p', f'output_dir:={tmp_path}'], name='world')}
    for i in range(3):
        procs[f'robot_{i}'] = spawn(ros2_run(spec, f'robot_{i}'), name=f'robot_{i}')
    world = procs['world']
    wait_step(procs, tmp_path, 100)
    killed = procs.pop('robot_1')
    t_kill = send(killed, signal.SIGKILL)
    t_lost, _, text = wait_line(world, r'the process of robot 1 is gone', 30, after=t_kill - 0.5)
    print(f'\nrealtime SIGKILL: lost {t_lost - t_kill:.2f} s after the kill; world: "{text}"')
    assert t_lost - t_kill <= 1.0 + 1.0, text     # gone_check_after 1 s, checked every 0.25 s
    killed.wait(20)
    procs['robot_1'] = spawn(ros2_run(spec, 'robot_1'), name='robot_1_again')
    wait_line(world, r'robot 1 rejoined', 60, after=t_lost)
    codes = wait_exit(procs, 200)
    assert codes == {n: 0 for n in procs}, {n: procs[n].output()[-2000:] for n, c in codes.items() if c}
    summary, _, _ = read_run(tmp_path)
    assert summary['ended'] == 'done' and summary['robots_lost'] == [], summary


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_a_robot_dead_before_step_0_drops_out_and_its_restart_runs(spawn, tmp_path, mode):
    """Robot 2 joins, is SIGKILLed while the world waits for robot 1: the world counts it out
    (robots_joined, robots_missing on /world/status, a log line naming the missing ids); started
    again, and robot 1 with it, the run starts and finishes."""
    spec = spec_of(mode, max_steps=150)
    watcher = Watcher('restart_watcher', clock=False)
    try:
        procs = {'world': spawn(ros2_run(spec, 'world') + ['-p', f'output_dir:={tmp_path}'], name='world')}
        world = procs['world']
        for i in (0, 2):
            procs[f'robot_{i}'] = spawn(ros2_run(spec, f'robot_{i}'), name=f'robot_{i}')
        wait_line(world, r'robot 2 joined', 60)
        t_kill = send(procs.pop('robot_2'), signal.SIGKILL)
        _, _, text = wait_line(world, r'robot 2 .*before step 0', 30, after=t_kill - 0.5)
        _, _, waiting = wait_line(world, r'waiting for robots \[1, 2\]', 30, after=t_kill - 0.5)

        def status_says_missing():
            got = [s for _, s in watcher.status if s.state == m.WorldStatus.WAITING]
            return got and list(got[-1].robots_missing) == [1, 2] and got[-1].robots_joined == 1
        watcher.spin_until(status_says_missing, 30, what='/world/status naming robots 1 and 2 missing')
        procs['robot_2'] = spawn(ros2_run(spec, 'robot_2'), name='robot_2_again')
        procs['robot_1'] = spawn(ros2_run(spec, 'robot_1'), name='robot_1')
        codes = wait_exit(procs, 200)
    finally:
        watcher.close()
    print(f'\n{mode}: "{text}" / "{waiting}"')
    assert codes == {n: 0 for n in procs}, {n: procs[n].output()[-2000:] for n, c in codes.items() if c}
    summary, _, _ = read_run(tmp_path)
    assert summary['ended'] == 'done' and summary['steps_run'] == 150 and summary['robots_lost'] == [], summary


def test_a_second_live_robot_or_a_misconfigured_one_is_refused_and_the_run_goes_on(spawn, tmp_path):
    """Mid-run, a second robot 1 (the same command) and a robot 1 of another map (size:=400): each
    refused in one line in the world's log and one line of its own (exit 2); the run finishes."""
    # realtime, so that the run lasts the same on a quiet machine and a loaded one (1,000 steps at 25
    # steps/s: at least 40 s): a lockstep run of 6,000 steps took 6 s on a quiet machine, and ended
    # before the second intruder joined. The refusal rules are those of lockstep.
    spec = spec_of('realtime', max_steps=1000)
    procs = start_swarm(spawn, spec, tmp_path)
    wait_step(procs, tmp_path, 50)
    twin = spawn(ros2_run(spec, 'robot_1'), name='robot_1_twin')
    assert twin.wait(60) == 2, twin.output()[-2000:]
    other = spawn(ros2_run(spec, 'robot_1', 'size:=400'), name='robot_1_size')
    assert other.wait(60) == 2, other.output()[-2000:]
    codes = wait_exit(procs, 200)
    assert codes == {n: 0 for n in procs}, {n: procs[n].output()[-2000:] for n, c in codes.items() if c}
    summary, _, _ = read_run(tmp_path)
    assert summary['ended'] == 'done' and summary['steps_run'] == 1000, summary
    assert summary['rejected']['join'] >= 2
    log = [text for _, _, text in world_lines(procs['world'])]
    dup = [t for t in log if 'second live robot 1' in t]
    conf = [t for t in log if 'robot 1 join refused: size=400 where the world has 500' in t]
    assert progress_step(tmp_path) == 1000
    assert len(dup) == 1 and len(conf) == 1, log
    for proc, why in ((twin, 'second live robot 1'), (other, 'size=400 where the world has 500')):
        lines = [line for line in proc.output().splitlines() if 'refused' in line]
        assert len(lines) == 1 and why in lines[0], proc.output()[-2000:]


def test_a_deaf_robot_is_given_up_after_rejoin_limit_rejoins(spawn, tmp_path):
    """A robot that sends (joins) but never hears its observations: lost after lost_after late
    steps, rejoined, lost again ... rejoin_limit times, then it stays lost with one warning and the
    run ends. Its cost is bounded: (rejoin_limit + 1) losses, each lost_after deadlines (the first
    step after a rejoin waits the rejoin grace instead of one deadline)."""
    # the run must outlast every loss and rejoin: while the deaf robot is lost the others step on
    # until its next join (re-sent every 0.5 s). Paced (lockstep_rate), a lost spell costs at most
    # 200 steps a second on any machine: the third loss came at step 104-147 here, and 1,500 steps
    # leave the two spells 7 s. Unpaced, 20,000 steps were needed for a quiet machine's 1,000 steps/s, and
    # took 54 s in CI at 450 steps/s.
    timeout, lost_after, limit, steps, rate = 0.5, 3, 2, 1500, 200.0
    spec = spec_of(max_steps=steps, lockstep_timeout=timeout, lost_after=lost_after, rejoin_limit=limit,
                   gone_check_after=0.0, lockstep_rate=rate)
    procs = start_swarm(spawn, spec, tmp_path, only=('world', 'robot_0', 'robot_2'))
    ps = process_spec(spec, 'robot_1')
    procs['robot_1'] = spawn([sys.executable, str(NODES / 'deaf_robot.py')] + ps.ros_args(), name='deaf_robot_1')
    world = procs.pop('world')
    assert world.wait(280) == 0, world.output()[-3000:]
    for p in procs.values():
        helpers.stop(p)
    summary, events, _ = read_run(tmp_path)
    assert summary['ended'] == 'done' and summary['steps_run'] == steps, summary
    losses = [e for e in events if e['kind'] == 'robot_lost' and e['robot_id'] == 1]
    rejoins = [e for e in events if e['kind'] == 'robot_joined' and e['robot_id'] == 1]
    assert len(losses) == limit + 1 and len(rejoins) == limit, (losses, rejoins)
    lines = world_lines(world)
    given_up = [(t, text) for t, _, text in lines if 'stays lost' in text]
    assert len(given_up) == 1 and 'robot 1' in given_up[0][1], given_up
    late = [(t, text) for t, _, text in lines if re.search(r'late, held still', text)]
    first_late = late[0][0]
    last_loss = [t for t, _, text in lines if re.search(r'robot 1 lost after', text)][-1]
    cost = last_loss - first_late + timeout
    from world_sim.core.world_run import REJOIN_GRACE
    bound = (limit + 1) * lost_after * timeout + limit * (REJOIN_GRACE - timeout)
    print(f'\ndeaf robot: lost {len(losses)} times (steps {[e["step"] for e in losses]}), cost {cost:.1f} s '
          f'(bound {bound:.1f} s at lockstep_timeout {timeout}, lost_after {lost_after}, rejoin_limit {limit})')
    assert cost <= bound + 5.0


def own_lines(proc):
    """The process's output lines without the one `ros2 run` adds about the exit status."""
    return [line for line in proc.output().splitlines() if line.strip() and not line.startswith('[ros2run]')]


def run_robot_alone(spawn, *args):
    """A robot with these --ros-args, no world: its joining line (or its error), then stopped."""
    proc = spawn(['ros2', 'run', 'caepso_ros', 'robot', '--ros-args', *args], name='robot-id-rule')
    try:
        helpers.wait_for_output(proc, 'joining', timeout=40)
    except RuntimeError:
        pass
    helpers.stop(proc)
    return proc


def test_one_rule_for_the_id(spawn):
    """The namespace alone gives the id, robot_id alone gives the namespace, a contradiction is
    one line and exit 2."""
    helpers.require_ros2_tools()
    by_ns = run_robot_alone(spawn, '-r', '__ns:=/robot_3', '-p', 'swarm_size:=5')
    assert re.search(r'\[robot_3\.robot\]: robot 3 \(caepso\) joining', by_ns.output()), by_ns.output()
    by_id = run_robot_alone(spawn, '-p', 'robot_id:=3', '-p', 'swarm_size:=5')
    assert re.search(r'\[robot_3\.robot\]: robot 3 \(caepso\) joining', by_id.output()), by_id.output()
    bad = spawn(['ros2', 'run', 'caepso_ros', 'robot', '--ros-args', '-r', '__ns:=/robot_1', '-p', 'robot_id:=0'],
                name='robot-contradiction')
    assert bad.wait(40) == 2
    lines = own_lines(bad)
    assert len(lines) == 1 and 'robot_id' in lines[0] and '/robot_1' in lines[0], lines
    neither = spawn(['ros2', 'run', 'caepso_ros', 'robot'], name='robot-no-id')
    assert neither.wait(40) == 2
    lines = own_lines(neither)
    assert len(lines) == 1 and 'robot_id' in lines[0], lines


def test_the_id_rule_is_one_function():
    from caepso_ros.node_params import resolve_robot_id
    assert resolve_robot_id('/robot_3', -1) == (3, '/robot_3')
    assert resolve_robot_id('/', 3) == (3, '/robot_3')
    assert resolve_robot_id('/robot_3', 3) == (3, '/robot_3')
    for ns, rid, why in (('/robot_1', 0, 'disagree'), ('/', -1, 'no robot id'), ('/foo', 2, 'not /robot_<id>'),
                         ('/robot_01', -1, 'not /robot_<id>')):
        with pytest.raises(ValueError, match=why):
            resolve_robot_id(ns, rid)


def test_an_instance_is_gone_only_when_it_names_a_local_process_that_ended():
    import socket
    import subprocess
    from caepso_common.joinkey import new_instance
    from world_sim.process_liveness import instance_gone
    assert not instance_gone(new_instance())                       # this process: alive
    ended = subprocess.Popen([sys.executable, '-c', 'pass'])
    ended.wait()
    host = socket.gethostname()
    assert instance_gone(f'{host}/{ended.pid}/1/0')
    assert not instance_gone(f'another-host/{ended.pid}/1/0')      # uncertain: never taken for gone
    assert not instance_gone('') and not instance_gone('garbage') and not instance_gone(None)
    stopped = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(30)'])
    try:
        os.kill(stopped.pid, signal.SIGSTOP)
        assert not instance_gone(f'{host}/{stopped.pid}/1/0')      # stopped is alive
    finally:
        stopped.kill()
        stopped.wait()
