"""Faults of a distributed swarm, with real processes over real DDS (docs/OPERATIONS.md "Faults and scale").

- A robot process SIGKILLed mid-run is seen late within lockstep_timeout and lost after lost_after
  late steps (event, /world/status, summary); the rest of the swarm finishes the mission; the same
  robot started again rejoins at the pose the world kept and takes part again.
- With the default timeouts (5 s x 10), a SIGKILLed robot on this host is lost within seconds
  (its process is gone: gone_check_after), not after 50 s; a robot SIGSTOPped for 20 s is late,
  never lost, and takes part again after SIGCONT.
- The world interrupted (SIGINT) tells the robots that the run ended (they exit 0 with "run
  ended") and writes ended=interrupted; a world that vanishes (SIGKILL) leaves its robots waiting,
  and a restarted world with the same parameters runs a new mission with them, equal to the
  in-process run.
- Radio loss and delay: a lossy, delayed mission completes, is the same twice, and is the same in
  both engines.
Ctrl-C, SIGTERM and bad input are test_faults_signals.py.
"""
import json
import os
import signal
import subprocess
import sys
import time
import uuid

import numpy as np
import pytest

import helpers
from swarm_harness import (Watcher, assert_same_radio, kinds, marked_processes, process_spec, radio_accounting,
                           read_run, start_swarm_watched, command, wait_exit)
from launch_scripts.engines.inprocess import run_inprocess
from launch_scripts.engines.ros import run_ros
from launch_scripts.swarm import SwarmSpec

pytestmark = pytest.mark.timeout(300)

CAEPSO = helpers.exe('launch_scripts', 'caepso')


def fault_spec(robots=5, max_steps=6000, timeout=0.5, lost_after=4, gone_check_after=1.0, **world):
    """A CAEPSO swarm whose world gives up on a silent robot quickly and whose robots re-send
    their join after 0.5 s of silence."""
    return SwarmSpec(controller='caepso',
                     world_extra=(('lockstep_timeout', timeout), ('lost_after', lost_after),
                                  ('gone_check_after', gone_check_after),
                                  ('join_timeout', 60.0), ('status_period', 50)),
                     robot_extra=(('rejoin_after', 0.5),)).with_world(
        seed=1, robots=robots, max_steps=max_steps, end_when_done=False, **world)


@pytest.fixture
def watcher():
    w = Watcher()
    yield w
    w.close()


def _marked_env():
    """A marker for the environment of every process a test starts (marked_processes finds them)."""
    marker = f'caepso-fault-{uuid.uuid4().hex}'
    return marker, {'CAEPSO_TEST_MARK': marker}


# --------------------------------------------------------------------------- 1. a robot killed

@pytest.mark.long
def test_killed_robot_is_lost_then_rejoins_where_it_stopped(spawn, tmp_path, watcher):
    # 3000 steps: the restarted robot rejoined at steps 589-889 in runs of 62-215 steps/s (its
    # start-up slows with the stepping), so the run goes on for twice as long after a late rejoin
    timeout, lost_after, victim, steps = 0.5, 4, 2, 3000
    # the deadline path (what a robot on another host gets): the process check off
    spec = fault_spec(max_steps=steps, timeout=timeout, lost_after=lost_after, gone_check_after=0.0)
    procs = start_swarm_watched(spawn, spec, tmp_path, watcher)
    w = watcher
    w.spin_until(lambda: w.step >= 150, 90, procs, 'step 150')
    killed = procs.pop(f'robot_{victim}')
    os.killpg(killed.pid, signal.SIGKILL)
    t_kill, step_kill = time.monotonic(), w.step
    w.spin_until(lambda: w.first('robot_lost', victim), 30, procs, f'robot_lost of robot {victim}')
    t_late, late = w.first('robot_late', victim)
    t_lost, lost = w.first('robot_lost', victim)
    # the world says it on /world/status too
    w.spin_until(lambda: any(victim in s.robots_lost for _, s in w.status), 10, procs, 'robots_lost status')
    print(f'\ndead robot detection: killed at step ~{step_kill}; first robot_late (step {late.step}) '
          f'{t_late - t_kill:.2f} s after the kill; robot_lost (step {lost.step}) {t_lost - t_kill:.2f} s '
          f'after the kill, {lost.step - late.step + 1} late steps '
          f'(lockstep_timeout {timeout} s x lost_after {lost_after})')
    # seconds, on the lockstep timeout's scale, not the 20 s DDS lease: wall-clock bounds wide
    # enough for a loaded machine (CI saw the first late step 1.55 s after the kill, timeout 0.5)
    assert t_late - t_kill <= timeout + 5.0
    assert lost.step - late.step + 1 == lost_after
    assert lost_after * timeout - 0.5 <= t_lost - t_kill <= lost_after * timeout + 6.0

    # the same robot again: it rejoins, from the next step, where the world kept it
    procs[f'robot_{victim}_again'] = spawn(command(process_spec(spec, f'robot_{victim}')), name='robot_again')
    w.spin_until(lambda: w.first('robot_joined', victim), 60, procs, f'robot_joined of robot {victim}')
    joined = w.first('robot_joined', victim)[1]
    rc = wait_exit(procs, 120, spin=w.spin)
    assert rc == {n: 0 for n in procs}, {n: (c, procs[n].output()[-2000:]) for n, c in rc.items() if c}
    assert killed.wait(5) == -signal.SIGKILL

    summary, events, pos = read_run(tmp_path)
    assert summary['ended'] == 'done' and summary['steps_run'] == steps
    assert summary['robots_lost'] == []
    assert joined.step < steps - 100, f'rejoined at step {joined.step}: too late to show it moving'
    late_steps = [e['step'] for e in kinds(events, 'robot_late') if e['robot_id'] == victim]
    # another robot may miss the 0.5 s deadline of a step on a loaded machine (the restart's start-up
    # takes a core for a second or two): late then, but never lost, which only the victim is
    assert [(e['step'], e['robot_id']) for e in kinds(events, 'robot_lost')] == [(lost.step, victim)]
    before = [s for s in late_steps if s < joined.step]
    assert before == list(range(late.step, lost.step + 1)), late_steps
    assert [(e['step'], e['robot_id']) for e in kinds(events, 'robot_joined')] == [(joined.step, victim)]
    # held still from the first late step to the rejoin, then moving again from that very pose
    held = pos[late.step:joined.step + 2, victim]
    assert (held == held[0]).all(), 'the lost robot moved while lost'
    assert tuple(pos[joined.step + 1, victim]) == tuple(held[0])
    after = pos[joined.step + 1:, victim]
    assert np.abs(np.diff(after, axis=0)).sum(axis=1).astype(bool).sum() > 0.5 * len(after), \
        'the rejoined robot hardly moved'
    # and it answers the later steps, never lost again (above). The restarted robot may miss a step's
    # 0.5 s deadline now and then on a loaded machine, as the others may: once in a clean clone
    # beside a CPU hog (step 1140 of 3000). Late on more than 1 % of them, it is not answering.
    after = [s for s in late_steps if s > joined.step]
    assert len(after) <= 0.01 * (steps - joined.step), after
    assert f'run ended: robot {victim} exits' in procs[f'robot_{victim}_again'].output()
    others = [i for i in range(spec.world.robots) if i != victim]
    assert all(np.abs(np.diff(pos[:, i], axis=0)).sum() > 0 for i in others)
    routed, accounted = radio_accounting(summary)
    assert routed == accounted, summary['radio']


@pytest.mark.long
def test_launcher_finishes_the_mission_when_a_robot_process_dies(tmp_path):
    """run_ros (caepso run --engine ros): a robot process killed mid-run does not abort the run;
    the world loses it and the others finish; the exit is reported in the summary."""
    import threading
    marker, env = _marked_env()
    out = tmp_path / 'run'
    # 1500 steps: the kill comes at step 200 (progress.json every 50 steps) and the lockstep waits
    # for the killed robot until it is lost (steps 202-221 in four runs), long before the end
    spec = fault_spec(max_steps=1500)
    killed = {}

    def kill_robot_2():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and 'pid' not in killed:
            try:
                if json.loads((out / 'progress.json').read_text())['step'] >= 200:
                    for pid in marked_processes(marker):
                        line = open(f'/proc/{pid}/cmdline', 'rb').read().replace(b'\0', b' ')
                        if b'/caepso_ros/robot ' in line and b'robot_id:=2 ' in line:
                            os.kill(pid, signal.SIGKILL)
                            killed['pid'] = pid
            except (OSError, ValueError, KeyError):
                pass
            time.sleep(0.05)

    th = threading.Thread(target=kill_robot_2, daemon=True)
    th.start()
    summary = run_ros(spec, str(out), timeout=240, extra_env=env)
    th.join()
    assert 'pid' in killed
    assert summary['ended'] == 'done' and summary['steps_run'] == 1500
    assert summary['robots_lost'] == [2] and summary['robot_exits'] == {'robot_2': -signal.SIGKILL}
    _, events, _ = read_run(out)
    assert [e['robot_id'] for e in kinds(events, 'robot_lost')] == [2]


def test_barrier_gives_up_a_gone_robot_in_the_step_under_way():
    from world_sim.core.lockstep import StepBarrier
    from caepso_common.protocol import Command
    b = StepBarrier([0, 1, 2], lost_after=10)
    b.add_command(Command(step=0, robot_id=0, vx=0.0, vy=0.0), 0)
    assert not b.ready() and b.missing() == [1, 2]
    assert b.give_up(1) and not b.give_up(0) and not b.give_up(7)   # answered, unknown: refused
    assert not b.ready()                                             # robot 2 is still waited for
    b.add_command(Command(step=0, robot_id=2, vx=0.0, vy=0.0), 0)
    assert b.ready()
    commands, _, late, lost = b.close()
    assert late == [1] and lost == [1] and commands[1] is None and b.active == {0, 2}
    assert not b.gone and b.rejoin(1) and b.active == {0, 1, 2}


def test_gone_check_sees_a_dead_process_and_not_a_stopped_one():
    from world_sim.process_liveness import pid_bits_alive
    stopped = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])
    dead = subprocess.Popen([sys.executable, '-c', 'pass'])
    try:
        os.kill(stopped.pid, signal.SIGSTOP)
        while dead.poll() is None and open(f'/proc/{dead.pid}/stat').read().rsplit(')', 1)[1].split()[0] != 'Z':
            time.sleep(0.01)
        time.sleep(0.1)
        assert pid_bits_alive(stopped.pid & 0xFFFF) and pid_bits_alive(os.getpid() & 0xFFFF)
        dead_bits = dead.pid & 0xFFFF
        if not any(os.path.exists(f'/proc/{p}') and p != dead.pid
                   for p in range(dead_bits, 1 << 22, 0x10000)):
            assert not pid_bits_alive(dead_bits)        # a zombie (not reaped yet) is dead
            dead.wait()
            assert not pid_bits_alive(dead_bits)        # and so is a reaped one
    finally:
        os.kill(stopped.pid, signal.SIGCONT)
        stopped.kill()
        stopped.wait()
        dead.wait()


def default_timeout_spec(steps):
    """The defaults a user runs with: a step waits 5 s for a robot, a robot is lost after 10 late steps."""
    return SwarmSpec(controller='caepso',
                     world_extra=(('lockstep_timeout', 5.0), ('lost_after', 10), ('join_timeout', 60.0),
                                  ('status_period', 50)),
                     robot_extra=(('rejoin_after', 2.0),)).with_world(
        seed=1, robots=3, max_steps=steps, end_when_done=False)


@pytest.mark.long
def test_default_timeouts_lose_a_killed_robot_in_seconds_and_never_a_stopped_one(spawn, tmp_path, watcher):
    """One mission with the defaults a user runs with (5 s x 10 late steps), two faults in turn
    (each robot's events checked by its id; one swarm instead of one per fault): robot 1 SIGKILLed
    is lost within seconds (its process is gone: gone_check_after), not after 50 s; then robot 2
    SIGSTOPped for 20 s is late, never lost, and takes part again after SIGCONT."""
    killed_id, stopped_id, steps, stop = 1, 2, 1500, 20.0
    spec = default_timeout_spec(steps)
    procs = start_swarm_watched(spawn, spec, tmp_path, watcher)
    w = watcher
    w.spin_until(lambda: w.step >= 100, 120, procs, 'step 100')

    # 1. robot 1 killed
    killed = procs.pop(f'robot_{killed_id}')
    os.killpg(killed.pid, signal.SIGKILL)
    t_kill = time.monotonic()
    w.spin_until(lambda: w.first('robot_lost', killed_id), 60, procs, f'robot_lost of robot {killed_id}')
    t_lost, lost = w.first('robot_lost', killed_id)
    print(f'\ndead robot (SIGKILL) lost {t_lost - t_kill:.2f} s after the kill, step {lost.step} '
          f'(the deadlines alone: 5 s x 10 = 50 s)')
    # 50 s before; the check runs 1 s into a step (gone_check_after): 15 s is far beyond any load
    assert t_lost - t_kill < 15.0
    late = [e for _, e in w.events if e.kind == 'robot_late' and e.robot_id == killed_id]
    assert [e.step for e in late] == [lost.step], 'lost in the step it was first missing'

    # 2. robot 2 stopped for 20 s (four or so steps of 5 s: late each time, never lost)
    p = procs[f'robot_{stopped_id}']
    os.killpg(p.pid, signal.SIGSTOP)
    t_stop = time.monotonic()
    try:
        w.spin(stop)
        step_stopped = w.step
    finally:
        os.killpg(p.pid, signal.SIGCONT)
    t_cont = time.monotonic()
    rc = wait_exit(procs, 300, spin=w.spin)
    assert rc == {n: 0 for n in procs}, {n: (c, procs[n].output()[-2000:]) for n, c in rc.items() if c}
    killed.wait(5)
    summary, events, pos = read_run(tmp_path)
    assert summary['ended'] == 'done' and summary['steps_run'] == steps
    assert summary['robots_lost'] == [killed_id]
    world_log = procs['world'].output()
    assert f'the process of robot {killed_id} is gone' in world_log

    late = kinds(events, 'robot_late', stopped_id)
    print(f'\nstopped robot: {t_cont - t_stop:.1f} s stopped, {len(late)} late steps, '
          f'{len(kinds(events, "robot_lost", stopped_id))} lost')
    assert late, 'the stopped robot was never late'
    assert {e['robot_id'] for e in kinds(events, 'robot_late')} == {killed_id, stopped_id}, 'another robot was late'
    assert [e['step'] for e in kinds(events, 'robot_late', killed_id)] == [lost.step]
    assert [(e['step'], e['robot_id']) for e in kinds(events, 'robot_lost')] == [(lost.step, killed_id)]
    assert not [line for line in world_log.splitlines() if 'is gone' in line and f'robot {killed_id} ' not in line]
    # it moves again after SIGCONT
    after = pos[step_stopped + 2:, stopped_id]
    assert np.abs(np.diff(after, axis=0)).sum() > 0, 'the robot never moved again after SIGCONT'


# --------------------------------------------------------------------------- 2. the world stopped

def test_interrupted_world_tells_the_robots_and_keeps_its_output(spawn, tmp_path, watcher):
    spec = fault_spec(robots=3, max_steps=200000)
    procs = start_swarm_watched(spawn, spec, tmp_path, watcher)
    watcher.spin_until(lambda: watcher.step >= 200, 90, procs, 'step 200')
    os.killpg(procs['world'].pid, signal.SIGINT)
    t0 = time.monotonic()
    rc = wait_exit(procs, 20, spin=watcher.spin)
    took = time.monotonic() - t0
    assert rc == {n: 0 for n in procs}, {n: procs[n].output()[-2000:] for n, c in rc.items() if c}
    assert took < 10, f'the swarm took {took:.1f} s to end after SIGINT to the world'
    summary, events, pos = read_run(tmp_path)
    assert summary['ended'] == 'interrupted'
    assert summary['steps_run'] >= 200 and pos.shape[0] == summary['steps_run'] + 1
    log = procs['world'].output()
    assert 'SIGINT at step' in log and 'Traceback' not in log
    for i in range(3):
        out = procs[f'robot_{i}'].output()
        assert f'run ended: robot {i} exits (the world ended the run at step {summary["steps_run"]})' in out, out
        assert 'Traceback' not in out


def test_robots_wait_for_a_restarted_world_and_run_its_mission(spawn, tmp_path, watcher):
    """A world that vanishes (SIGKILL: no done observation) leaves its robots waiting; a new world
    with the same parameters starts a new run with them, from step 0, and it is the same run as
    the in-process one (the robots rebuilt their controllers)."""
    steps = 3000     # long enough that the kill at step >= 100 comes well before the end
    # compared with the in-process run: no robot may be late, so a deadline no load can reach
    spec = fault_spec(robots=3, max_steps=steps, timeout=1000.0)
    first, second = tmp_path / 'first', tmp_path / 'second'
    procs = start_swarm_watched(spawn, spec, first, watcher)
    watcher.spin_until(lambda: watcher.step >= 100, 90, procs, 'step 100')
    world = procs.pop('world')
    os.killpg(world.pid, signal.SIGKILL)
    assert world.wait(5) == -signal.SIGKILL
    assert not (first / 'summary.json').exists()
    time.sleep(3.0)   # silence: the robots must neither crash nor leave
    for name, p in procs.items():
        assert p.poll() is None, f'{name} ended without its world:\n{p.output()[-2000:]}'
        # said once the silence passed rejoin_after (2 s): a tick or two later on a busy machine
        helpers.wait_for_output(p, 'waiting for the world, re-sending join', timeout=30)
    procs['world'] = spawn(command(process_spec(spec, 'world', second)), name='world_again')
    rc = wait_exit(procs, 120, spin=watcher.spin)
    assert rc == {n: 0 for n in procs}, {n: procs[n].output()[-2000:] for n, c in rc.items() if c}
    summary, events, _ = read_run(second)
    assert summary['ended'] == 'done' and summary['steps_run'] == steps
    assert not kinds(events, 'robot_late'), kinds(events, 'robot_late')[:5]
    for i in range(3):
        out = procs[f'robot_{i}'].output()
        assert 'a new run; controller rebuilt' in out and 'in 2 run(s)' in out, out[-2000:]
        assert f'run ended: robot {i} exits (the world ended the run at step {steps})' in out
    _, rec = run_inprocess(spec)
    assert rec.event_dicts() == events, 'the new run differs from the in-process run'


# --------------------------------------------------------------------------- 3. radio loss and delay

# In-process runs by spec, each run once in the session: three of the whole lossy missions (seed 1
# and 2 at 30 % loss, seed 1 without loss) are the runs the reproducibility test compares.
_INPROCESS = {}


def inprocess_once(spec):
    """run_inprocess(spec) as (summary, event dicts), run once per spec."""
    if spec not in _INPROCESS:
        summary, rec = run_inprocess(spec)
        _INPROCESS[spec] = (summary, rec.event_dicts())
    return _INPROCESS[spec]


def lossy_mission(seed, loss):
    """A whole CAEPSO mission (up to 20,000 steps) with the bundled knowledge, at that radio loss."""
    from launch_scripts.knowledge_files import bundled_knowledge
    return SwarmSpec(controller='caepso', knowledge_file=bundled_knowledge()).with_world(seed=seed, radio_loss=loss)


def test_lossy_radio_is_reproducible():
    """The loss draws are seeded: the same seed gives the same events, another seed others."""
    spec = lossy_mission(1, 0.3)
    s1, e1 = inprocess_once(spec)
    s2, r2 = run_inprocess(spec)          # the same spec run again (never the run kept above)
    assert e1 == r2.event_dicts()
    assert s1['radio'] == s2['radio'] and s1['radio']['lost'] > 0
    r = s1['radio']
    # every copy in range is lost with probability 0.3 (hundreds of draws: within 0.2..0.4)
    assert 0.2 < r['lost'] / (r['lost'] + r['delivered']) < 0.4, r
    assert r['sent'] * (s1['robots'] - 1) >= r['delivered'] + r['lost'] + r['out_of_range']
    _, other = inprocess_once(lossy_mission(2, 0.3))
    assert other != e1
    _, lossless = inprocess_once(lossy_mission(1, 0.0))
    assert lossless != e1


@pytest.mark.long
def test_lossy_radio_missions_complete_and_rescue():
    """Whole missions (up to 20,000 steps) with 0, 10 and 30 % loss on three seeds: each ends
    (no deadlock: the lockstep never waits for a lost copy); the rescue rates are printed."""
    lines = []
    for loss in (0.0, 0.1, 0.3):
        rescued = []
        for seed in (1, 2, 3):
            s, _ = inprocess_once(lossy_mission(seed, loss))
            assert s['ended'] == 'done' and (s['steps_run'] == 20000 or s['alive'] == 0), s
            assert (s['radio']['lost'] > 0) == (loss > 0)
            rescued.append(s['rescued'] / s['survivors'])
        lines.append(f'radio loss {loss:.0%}: rescued {100 * np.mean(rescued):.1f} % '
                     f'({", ".join(f"{100 * r:.0f}" for r in rescued)} on seeds 1-3)')
    print('\n' + '\n'.join(lines))


def test_lossy_delayed_radio_is_the_same_in_both_engines(tmp_path):
    # compared with the in-process run: a deadline no load can reach, so no robot is ever late
    spec = SwarmSpec(controller='caepso', world_extra=(('lockstep_timeout', 1000.0),)).with_world(
        seed=1, max_steps=1200, radio_loss=0.3, radio_delay=2)
    summary = run_ros(spec, str(tmp_path / 'ros'), timeout=180)
    s_in, rec = run_inprocess(spec)
    _, events, pos = read_run(tmp_path / 'ros')
    assert summary['ended'] == 'done' and summary['steps_run'] == 1200
    assert not kinds(events, 'robot_late')
    assert events == rec.event_dicts()
    assert np.array_equal(pos, np.asarray(rec.positions))
    assert_same_radio(summary, s_in)
    assert summary['radio']['lost'] > 0
    routed, accounted = radio_accounting(summary)
    assert routed == accounted, summary
