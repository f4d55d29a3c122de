"""Missions as a ROS 2 action (caepso_msgs/action/RunMission at /world/run_mission).

Through the real tools: `ros2 launch launch_scripts swarm.launch.py robots:=3 missions:=action`
brings up a graph that stays up, and goals sent with the upstream `ros2 action send_goal --feedback`
each run one mission on it: each succeeds with feedback, and each mission's events are those of the
in-process run of its settings, the first, the second and a third with the first's seed again (no
state carried over). A goal while a mission runs is rejected; a cancel ends the mission as
interrupted with its files kept. The pure parts (mission.py) are tested without ROS.
"""
import json
import os
import re
import signal
import time
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import pytest

import helpers
from helpers import spawn, stop, wait_for_output
from launch_scripts.engines.inprocess import run_inprocess
from launch_scripts.launch_args import spec_from_arguments
from world_sim.core.config import WorldConfig
from world_sim.core.mission import goal_refusal, mission_config, mission_dir, result_fields

STEPS = 120
NEVER_LATE = 'lockstep_timeout: 1000.0'   # a late robot is held still: no equality with in-process


# ---- pure ----------------------------------------------------------------------------------------
def goal(**kw):
    base = dict(seed=-1, max_steps=0, scenario='', noise='', controller='', knowledge_file='')
    return SimpleNamespace(**{**base, **kw})


def test_a_goal_changes_only_what_it_names():
    base = WorldConfig(seed=1, max_steps=500, robots=3)
    assert mission_config(base) == base
    c = mission_config(base, seed=9, max_steps=40, scenario='heterogeneous', noise='random')
    assert c == replace(base, seed=9, max_steps=40, scenario='heterogeneous', noise='random')
    assert mission_config(base, seed=0).seed == 0


@pytest.mark.parametrize('kw, word', [(dict(noise='loud'), 'noise'), (dict(scenario='x'), 'scenario'),
                                      (dict(max_steps=-3), 'max_steps')])
def test_a_goal_the_world_refuses_says_which_field(kw, word):
    with pytest.raises(ValueError, match=f'invalid goal {word}'):
        mission_config(WorldConfig(), **kw)


def test_a_goal_for_another_controller_or_knowledge_is_refused_with_the_reason():
    joined = {0: 'aepso', 1: 'aepso'}
    assert goal_refusal(goal(), joined, WorldConfig()) is None
    assert goal_refusal(goal(controller='aepso'), joined, WorldConfig()) is None
    assert 'the robots run aepso' in goal_refusal(goal(controller='pso'), joined, WorldConfig())
    assert 'knowledge file' in goal_refusal(goal(knowledge_file='/k.yaml'), joined, WorldConfig())
    assert 'oracle' in goal_refusal(goal(noise='random'), {0: 'oracle'}, WorldConfig())


def test_result_fields_of_a_summary():
    summary = dict(survivors=10, rescued=3, eliminated=2, steps_run=120, mapped_fraction=0.25, ended='done')
    r = result_fields(summary, '/o/mission-2')
    assert (r['rescued'], r['eliminated'], r['steps'], r['mapped_percent'], r['ended'], r['failure']) == \
        (3, 2, 120, 25.0, 'done', '')
    assert json.loads(r['summary_json']) == summary
    assert mission_dir('/o', 2) == '/o/mission-2' and mission_dir('', 2) == ''


# ---- through the real tools ------------------------------------------------------------------------
@pytest.fixture
def graph(tmp_path):
    """A graph of 3 aepso robots that stays up (missions:=action)."""
    helpers.require_ros2_tools()
    env = {}   # the session's own domain (helpers.ros_env)
    params = tmp_path / 'world.yaml'
    params.write_text('/world:\n  ros__parameters:\n    ' + NEVER_LATE + '\n')
    out = tmp_path / 'out'
    args = dict(robots='3', controller='aepso', seed='1', missions='action', params_file=str(params),
                output_dir=str(out))
    launch = spawn(['ros2', 'launch', 'launch_scripts', 'swarm.launch.py'] + [f'{k}:={v}' for k, v in args.items()],
                   env=env, name='launch-missions')
    try:
        yield SimpleNamespace(launch=launch, env=env, out=out, spec=spec_from_arguments(args)[0])
    finally:
        stop(launch, grace=10.0)


def send_goal(graph, fields, name='send-goal'):
    text = '{' + ', '.join(f'{k}: {v}' for k, v in fields.items()) + '}'
    return spawn(['ros2', 'action', 'send_goal', '--feedback', '/world/run_mission', 'caepso_msgs/action/RunMission',
                  text], env=graph.env, name=name)


def finished(proc, timeout):
    end = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < end:
        time.sleep(0.1)
    assert proc.poll() is not None, f'ros2 action send_goal did not end in {timeout} s:\n{proc.output()}'
    return proc.output()


def result_value(text, name):
    found = re.search(rf'^\s*{name}: (.*)$', text.split('Result:', 1)[1], re.M)
    return found.group(1).strip().strip("'\"") if found else None


def events(folder):
    with open(Path(folder) / 'events.jsonl') as f:
        return [json.loads(line) for line in f]


@pytest.mark.timeout(900)
def test_goals_sent_with_ros2_action_each_equal_the_inprocess_run_and_a_cancel_keeps_the_files(graph, tmp_path):
    wait_for_output(graph.launch, 'robot 2 joined', timeout=120)
    missions = [(5, STEPS), (6, STEPS + 30), (5, STEPS)]     # the first seed again: nothing carried over
    for n, (seed, steps) in enumerate(missions, start=1):
        text = finished(send_goal(graph, dict(seed=seed, max_steps=steps), name=f'goal-{n}'), 300)
        assert 'Goal accepted' in text and 'Feedback:' in text, text
        assert 'Goal finished with status: SUCCEEDED' in text, text
        folder = graph.out / f'mission-{n}'
        assert result_value(text, 'ended') == 'done' and result_value(text, 'output_dir') == str(folder), text
        assert int(result_value(text, 'steps')) == steps
        reference = tmp_path / f'inprocess-{n}'
        run_inprocess(graph.spec.with_world(seed=seed, max_steps=steps), out_dir=str(reference))
        summary = json.loads((reference / 'summary.json').read_text())
        assert events(folder) == events(reference), f'mission {n} (seed {seed}) differs from the in-process run'
        assert int(result_value(text, 'rescued')) == summary['rescued']
        assert int(result_value(text, 'eliminated')) == summary['eliminated']

    # a long mission, a second goal while it runs (rejected), then a cancel (the tool's Ctrl-C)
    long = send_goal(graph, dict(seed=7, max_steps=20000), name='goal-long')
    wait_for_output(long, 'Feedback:', timeout=120)
    other = finished(send_goal(graph, dict(seed=8, max_steps=50), name='goal-busy'), 120)
    assert 'Goal was rejected' in other, other
    wait_for_output(graph.launch, 'RunMission goal rejected: mission 4 is under way', timeout=10)
    os.killpg(long.pid, signal.SIGINT)
    # the tool sends the cancel on Ctrl-C; its context is shut down by then, so it may not hear
    # the answer (it prints "Exception while canceling goal: None"): the world's side says it.
    # It cancels only a goal whose status it has seen, and rclpy's client drops the status
    # updates that come before the goal's response (a loaded machine made that happen): then a
    # user cancels by the action's own service (zero id and stamp: every goal)
    if 'Canceling goal' not in finished(long, 120):
        cancel = finished(spawn(['ros2', 'service', 'call', '/world/run_mission/_action/cancel_goal',
                                 'action_msgs/srv/CancelGoal', '{}'], env=graph.env, name='cancel-all'), 120)
        assert 'return_code=0' in cancel, cancel   # the world's side below says what it cancelled
    wait_for_output(graph.launch, 'mission 4 cancelled at step', timeout=30)
    folder = graph.out / 'mission-4'
    with open(folder / 'summary.json') as f:
        summary = json.load(f)
    assert summary['ended'] == 'interrupted' and 0 < summary['steps_run'] < 20000
    assert (folder / 'events.jsonl').exists() and (folder / 'trajectories.npz').exists()

    # the graph is still up: one more mission after the cancel succeeds
    text = finished(send_goal(graph, dict(seed=6, max_steps=40), name='goal-after'), 300)
    assert 'Goal finished with status: SUCCEEDED' in text, text
    assert graph.launch.poll() is None


@pytest.mark.timeout(900)
def test_a_robot_that_joins_between_missions_takes_part_in_the_next(tmp_path):
    """Robot 2's process is stopped after mission 1 and a new one started: mission 2 runs with it,
    and equals the in-process run of its seed (the new robot starts a run at the world's step 0)."""
    from launch_scripts.swarm import SwarmSpec, serving_missions
    from swarm_harness import command, process_spec, start_swarm
    helpers.require_ros2_tools()
    spec = SwarmSpec(controller='aepso', world_extra=(('lockstep_timeout', 1000.0),)).with_world(robots=3, seed=1)
    graph_spec, out = serving_missions(spec), tmp_path / 'out'
    procs = start_swarm(spawn, graph_spec, out)
    graph = SimpleNamespace(env={})
    try:
        wait_for_output(procs['world'], 'robot 2 joined', timeout=120)
        text = finished(send_goal(graph, dict(seed=5, max_steps=60), name='goal-1'), 300)
        assert 'Goal finished with status: SUCCEEDED' in text, text
        stop(procs['robot_2'])
        procs['robot_2'] = spawn(command(process_spec(graph_spec, 'robot_2')), name='robot_2-again')
        wait_for_output(procs['robot_2'], 'joining', timeout=60)
        text = finished(send_goal(graph, dict(seed=6, max_steps=80), name='goal-2'), 300)
        assert 'Goal finished with status: SUCCEEDED' in text, text
        assert procs['world'].output().count('all 3 robots joined: running') == 2
    finally:
        for p in procs.values():
            stop(p)
    run_inprocess(spec.with_world(seed=6, max_steps=80), out_dir=str(tmp_path / 'inprocess'))
    assert events(out / 'mission-2') == events(tmp_path / 'inprocess')
