"""A distributed run never gives a result the request did not ask for.

Real world and robot processes over real DDS (swarm_harness): a robot started with another map
size, max_steps or controller parameters is refused at its join (no robot has a seed to give: the
world hands each its own); a second robot with the id of a live one is refused (exit 2) and the run
goes on; a robot whose controller raises makes the run fail (summary ended=failed, a
one-line `failure`, the robot exits 1) instead of holding still while the rest is reported as a
result; a robot refuses an observation for a step beyond its max_steps.
"""
import json
import sys
import time
from pathlib import Path

import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message

import helpers
from swarm_harness import command, process_spec, read_run, start_swarm, wait_exit
from caepso_ros.robot_node import RobotNode
from launch_scripts.swarm import SwarmSpec
from caepso_common import conversions as conv
from world_sim.core.config import WorldConfig
from world_sim.core.world import World

pytestmark = pytest.mark.timeout(240)

NODES = helpers.ROOT / 'tests' / 'nodes'


def spec_of(max_steps=400, **extra):
    # join_timeout: the four misconfigured swarms start together (16 processes on 2 cores beside
    # the other test worker); in CI's run of 2026-12-25 even a well-configured robot had not joined
    # after 15 s
    return SwarmSpec(controller='aepso', world_extra=(('join_timeout', 30.0), ('status_period', 20)) + tuple(
        extra.items())).with_world(seed=1, robots=3, max_steps=max_steps, end_when_done=False)


def summary_of(out):
    return json.loads((Path(out) / 'summary.json').read_text())


def with_params(ps, *params):
    """The command line of process spec ps with extra -p name:=value (the last one wins)."""
    cmd = command(ps)
    for p in params:
        cmd += ['-p', p]
    return cmd


MISCONFIGURED = {   # case: robot 1's parameter, the reason the world's refusal gives
    'size': ('size:=400', 'size=400 where the world has 500'),
    'max_steps': ('max_steps:=999', 'max_steps=999 where the world has 400'),
    'controller-parameter': ('w1:=0.3', 'config key'),
}


@pytest.fixture(scope='module')
def misconfigured_runs(tmp_path_factory):
    """Each case's swarm (robot 1 with the case's parameter, robots 0 and 2 as the world asks), all
    at once, each in a ROS domain of its own: the four 30 s join timeouts pass together instead of
    one after the other. {case: (the world's summary, its log)}."""
    from launch_scripts.processes import DomainLease
    spec = spec_of()
    runs, leases, started = {}, [], []
    try:
        for case, (param, _) in MISCONFIGURED.items():
            leases.append(DomainLease())
            env = {'ROS_DOMAIN_ID': leases[-1].domain_id}
            out = tmp_path_factory.mktemp(f'misconfigured-{case}')
            procs = start_swarm(helpers.spawn, spec, out, env=env, only=('world', 'robot_0', 'robot_2'))
            procs['robot_1'] = helpers.spawn(with_params(process_spec(spec, 'robot_1'), param), env=env,
                                             name=f'robot_1-{case}')
            started += procs.values()
            runs[case] = (out, procs['world'])
        for out, world in runs.values():
            wait_exit({'world': world}, 90)
        return {case: (summary_of(out), world.output()) for case, (out, world) in runs.items()}
    finally:
        for p in started:
            helpers.stop(p)
        for lease in leases:
            lease.release()


@pytest.mark.parametrize('case', list(MISCONFIGURED))
def test_a_robot_of_another_configuration_is_refused(misconfigured_runs, case):
    s, log = misconfigured_runs[case]
    why = MISCONFIGURED[case][1]
    assert s['ended'] == 'join timeout' and s['steps_run'] == 0, s     # before: it ran with it
    assert s['rejected']['join'] >= 1
    assert f'robot 1 join refused: {why}' in log


# A run that outlasts a robot's start-up and refusal on any machine, without using 2 cores for it:
# paced at 200 steps/s at most (the world's lockstep_rate; about 150 here), 2,000 steps last 10 s
# or more. Unpaced, 6,000 steps took 6 s on a quiet machine and 28-32 s in CI.
OUTLAST = dict(max_steps=2000, lockstep_rate=200.0)


def test_a_second_robot_with_a_live_robots_id_is_refused_and_the_run_goes_on(spawn, tmp_path):
    spec = spec_of(**OUTLAST)    # the second robot starts and is refused meanwhile
    procs = start_swarm(spawn, spec, tmp_path)
    deadline = time.monotonic() + 60
    while True:   # running: the progress file of the world says so
        try:
            if json.loads((tmp_path / 'progress.json').read_text())['step'] >= 20:
                break
        except (OSError, ValueError, KeyError):
            pass
        assert time.monotonic() < deadline, procs['world'].output()[-3000:]
        time.sleep(0.1)
    again = spawn(command(process_spec(spec, 'robot_1')), name='robot_1_again')
    assert again.wait(60) == 2, again.output()[-2000:]      # refused, in one line of its own
    assert 'the world refused this robot: join refused: a second live robot 1' in again.output()
    codes = wait_exit(procs, 120)
    s = summary_of(tmp_path)
    assert s['ended'] == 'done' and s['steps_run'] == OUTLAST['max_steps'], s     # before: ended failed
    assert codes == {n: 0 for n in procs}, codes
    assert s['rejected']['join'] >= 1 and 'failure' not in s


def test_two_robots_started_with_one_id_run_as_one(spawn, tmp_path):
    # the twin must be up while the world runs: 300 steps took 0.6 s in CI, and once the world has
    # exited the twin rightly waits for the next world instead of being refused
    spec = spec_of(**OUTLAST)
    procs = start_swarm(spawn, spec, tmp_path)
    twin = spawn(command(process_spec(spec, 'robot_1')), name='robot_1_twin')
    codes = wait_exit({**procs, 'twin': twin}, 120)
    s = summary_of(tmp_path)
    assert s['ended'] == 'done' and s['steps_run'] == OUTLAST['max_steps'], s     # before: ended failed
    # whichever joined first is robot 1; the other is refused (exit 2) and the run goes on
    assert sorted([codes['robot_1'], codes['twin']]) == [0, 2], codes
    assert [c for n, c in codes.items() if n not in ('robot_1', 'twin')] == [0] * 3, codes


def test_a_robot_whose_controller_raises_fails_the_distributed_run(spawn, tmp_path):
    spec = spec_of()
    procs = start_swarm(spawn, spec, tmp_path, only=('world', 'robot_0', 'robot_1'))
    ps = process_spec(spec, 'robot_2')
    procs['robot_2'] = spawn([sys.executable, str(NODES / 'failing_robot.py')] + ps.ros_args(),
                             env={'FAIL_AT_STEP': '40'}, name='robot_2')
    codes = wait_exit(procs, 90)
    s, events, _ = read_run(tmp_path)
    assert s['ended'] == 'failed', s            # before: 'done', a result with robot 2 held still
    assert s['failure'].startswith('robot 2 at step 40: controller failed (OverflowError'), s['failure']
    assert s['steps_run'] == 40
    assert codes['robot_2'] == 1 and codes['world'] == 0, codes
    assert 'failed: robot 2 at step 40' in procs['robot_2'].output()


def test_a_robot_refuses_an_observation_beyond_its_max_steps(context):
    node = RobotNode(robot_id=0, context=context, parameter_overrides=[
        Parameter('swarm_size', value=3), Parameter('controller', value='aepso'),
        Parameter('max_steps', value=50)])
    try:
        world = World(WorldConfig(seed=1, robots=3, max_steps=50))
        msg = conv.observation_to_msg(world.observe(0, 0), 100_000_000)
        node._on_observation_raw(serialize_message(msg))
        assert node.session.decided == 1
        for step in (50, 51, 2 ** 32 - 1):
            msg.step = step
            node._on_observation_raw(serialize_message(msg))
        assert node.session.decided == 1 and node.session.pending is None    # before: decided steps 50 and on
        assert node.session.dropped['invalid'] == 3
    finally:
        node.destroy_node()
