"""Faults of a distributed swarm, with real processes over real DDS (README "Faults and scale").

- A robot process SIGKILLed mid-run is seen late within lockstep_timeout and lost after lost_after
  late steps (event, /world/status, summary); the rest of the swarm finishes the mission; the same
  robot started again rejoins at the pose the world kept and takes part again.
- The world interrupted (SIGINT) tells the robots that the run ended (they exit 0 with "run
  ended") and writes ended=interrupted; a world that vanishes (SIGKILL) leaves its robots waiting,
  and a restarted world with the same parameters runs a new mission with them, equal to the
  in-process run.
- Radio loss and delay: a lossy, delayed mission completes, is the same twice, and is the same in
  both engines.
- Ctrl-C and SIGTERM to `caepso run --engine ros`, `caepso paper` and `make run` end every process
  of the run (checked in /proc by an environment marker) and keep what was written.
- Bad knowledge files, bad arguments and corrupt run directories: one line, non-zero exit, no
  traceback, a good file never overwritten.
"""
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import helpers
from swarm_harness import (Watcher, kinds, marked_processes, process_spec, radio_accounting, read_run,
                           start_swarm, command, wait_exit, wait_no_marked)
from caepso_ros.core.knowledge import PastKnowledge, load_knowledge, save_knowledge
from launch_scripts.engine_inprocess import run_inprocess
from launch_scripts.engine_ros import run_ros
from launch_scripts.swarm import SwarmSpec

pytestmark = pytest.mark.timeout(300)

CAEPSO = helpers.exe('launch_scripts', 'caepso')


def fault_spec(robots=5, max_steps=6000, timeout=0.5, lost_after=4, **world):
    """A CAEPSO swarm whose world gives up on a silent robot quickly and whose robots re-send
    their join after 0.5 s of silence."""
    return SwarmSpec(controller='caepso',
                     world_extra=(('lockstep_timeout', timeout), ('lost_after', lost_after),
                                  ('join_timeout', 60.0), ('status_period', 50)),
                     robot_extra=(('rejoin_after', 0.5),)).with_world(
        seed=1, robots=robots, max_steps=max_steps, end_when_done=False, **world)


@pytest.fixture
def watcher():
    w = Watcher()
    yield w
    w.close()


# --------------------------------------------------------------------------- 1. a robot killed

@pytest.mark.long
def test_killed_robot_is_lost_then_rejoins_where_it_stopped(spawn, tmp_path, watcher):
    timeout, lost_after, victim, steps = 0.5, 4, 2, 6000
    spec = fault_spec(max_steps=steps, timeout=timeout, lost_after=lost_after)
    procs = start_swarm(spawn, spec, tmp_path)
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
    assert t_late - t_kill <= timeout + 1.0
    assert lost.step - late.step + 1 == lost_after
    assert lost_after * timeout - 0.5 <= t_lost - t_kill <= lost_after * timeout + 2.0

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
    late_steps = [e['step'] for e in kinds(events, 'robot_late')]
    assert {e['robot_id'] for e in kinds(events, 'robot_late')} == {victim}, 'another robot was late'
    assert [e['step'] for e in kinds(events, 'robot_lost')] == [lost.step]
    assert late_steps == list(range(late.step, lost.step + 1)), late_steps
    assert [(e['step'], e['robot_id']) for e in kinds(events, 'robot_joined')] == [(joined.step, victim)]
    # held still from the first late step to the rejoin, then moving again from that very pose
    held = pos[late.step:joined.step + 2, victim]
    assert (held == held[0]).all(), 'the lost robot moved while lost'
    assert tuple(pos[joined.step + 1, victim]) == tuple(held[0])
    after = pos[joined.step + 1:, victim]
    assert np.abs(np.diff(after, axis=0)).sum(axis=1).astype(bool).sum() > 0.5 * len(after), \
        'the rejoined robot hardly moved'
    # and it answers every later step (no late step after the rejoin); the others are unaffected
    assert max(late_steps) < joined.step
    assert f'run ended: robot {victim} exits' in procs[f'robot_{victim}_again'].output()
    others = [i for i in range(spec.world.robots) if i != victim]
    assert all(np.abs(np.diff(pos[:, i], axis=0)).sum() > 0 for i in others)
    routed, accounted = radio_accounting(summary)
    assert routed == accounted, summary['radio']
