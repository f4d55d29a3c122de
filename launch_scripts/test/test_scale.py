"""Larger swarms over real DDS: nothing lost, and the same run as the in-process engine.

Every distributed run here must answer every step (no robot_late), account for every copy the
radio routed (delivered, lost, out of range, or still queued at the end), and give exactly the
in-process run's events and trajectories. Several robots per process (the `robots` executable,
SwarmSpec.robots_per_process) must change nothing but the process count.
10, 20 and 50 robots are long tests (in `make test`, not in `make test-quick`); bench/bench_scale.py measures their
speed and memory.
"""
from dataclasses import replace

import numpy as np
import pytest

from swarm_harness import assert_same_radio, kinds, radio_accounting, read_run
from launch_scripts.engines.inprocess import run_inprocess
from launch_scripts.engines.ros import RunFailed, run_ros
from launch_scripts.swarm import SwarmSpec, process_list

pytestmark = pytest.mark.timeout(600)


def scale_spec(robots, steps, per_process=1, seed=4):
    # join_timeout: a swarm that never completes its discovery ends instead of hanging the test.
    # lockstep_timeout: "nothing lost" is about messages, not about a deadline. On a loaded 2-core
    # machine (CI after 400 tests) a DDS sample dropped from a full socket or shared-memory buffer
    # waits for the reliable protocol's heartbeat to be resent, and with 50 robots that can exceed
    # the default 5 s: the robot would be held still (robot_late) although no message is lost.
    return replace(SwarmSpec(controller='caepso', world_extra=(('join_timeout', 240.0),
                                                               ('lockstep_timeout', 30.0))).with_world(
        seed=seed, robots=robots, max_steps=steps), robots_per_process=per_process)


def run_both(spec, tmp_path, timeout):
    out = tmp_path / 'ros'
    try:
        summary = run_ros(spec, str(out), timeout=timeout)
    except RunFailed as e:
        # the world's log first (it says why the run ended), then two robots' (process output,
        # not the python_*.log files ROS writes beside them)
        logs = sorted((out / 'logs').glob('*.log'), key=lambda p: (p.name != 'world.log', p.name))
        logs = '\n'.join(f'--- {p.name}\n' + p.read_text(errors='replace')[-1500:]
                         for p in [p for p in logs if not p.name.startswith('python_')][:3])
        pytest.fail(f'{e}\n{logs}')
    _, events, pos = read_run(out)
    s_in, rec = run_inprocess(spec)
    return summary, events, pos, s_in, rec


def assert_nothing_lost(spec, summary, events, pos, s_in, rec):
    assert summary['ended'] == 'done' and summary['steps_run'] == spec.world.max_steps
    late = [(e['step'], e['robot_id']) for e in kinds(events, 'robot_late') + kinds(events, 'robot_lost')]
    assert not late, f'(step, robot) late or lost: {late[:20]}'
    routed, accounted = radio_accounting(summary)
    assert routed == accounted, summary['radio']
    assert summary['radio']['sent'] > 0 and summary['radio']['delivered'] > 0
    assert summary['rejected'] == {'command': 0, 'join': 0}
    assert summary['controllers'] == {str(i): 'caepso' for i in range(spec.world.robots)}
    assert events == rec.event_dicts(), 'the distributed run differs from the in-process run'
    assert np.array_equal(pos, np.asarray(rec.positions))
    assert_same_radio(summary, s_in)


def test_six_robots_in_two_processes_are_the_in_process_run(tmp_path):
    spec = scale_spec(6, 1000, per_process=3, seed=1)
    procs = process_list(spec)
    assert [p.name for p in procs] == ['world', 'robots_0-2', 'robots_3-5']
    assert dict(procs[1].parameters)['robot_ids'] == (0, 1, 2) and procs[1].executable == 'robots'
    summary, events, pos, s_in, rec = run_both(spec, tmp_path, 240)
    assert_nothing_lost(spec, summary, events, pos, s_in, rec)
    assert summary['robots_per_process'] == 3
    logs = {p.name: p.read_text() for p in (tmp_path / 'ros' / 'logs').glob('robots_*.log')}
    assert sorted(logs) == ['robots_0-2.log', 'robots_3-5.log']
    for name, text in logs.items():
        first = int(name.split('_')[1].split('-')[0])
        for i in range(first, first + 3):
            assert f'run ended: robot {i} exits' in text and f'robot {i}: 1000 steps decided' in text, text[-2000:]


@pytest.mark.long
@pytest.mark.parametrize('robots,steps', [(10, 600), (20, 400)], ids=['10-robots', '20-robots'])
def test_larger_swarms_lose_nothing(tmp_path, robots, steps):
    spec = scale_spec(robots, steps)
    assert_nothing_lost(spec, *run_both(spec, tmp_path, 400))


@pytest.mark.long
@pytest.mark.parametrize('per_process', [1, 10], ids=['50-processes', '5-processes'])
def test_fifty_robots_lose_nothing(tmp_path, per_process):
    spec = scale_spec(50, 300, per_process=per_process)
    summary, *rest = run_both(spec, tmp_path, 480)
    assert_nothing_lost(spec, summary, *rest)
    print(f'\n50 robots in {50 // per_process} processes: {summary["steps_per_s"]} steps/s, '
          f'launcher wall {summary["launcher_wall_s"]} s')
