"""The two engines are one system: the in-process loop and the distributed run (one world process,
one `robot` process per id, real DDS) give the same run for the same SwarmSpec.

For every controller (CAEPSO without and with a past-knowledge file) and for a heterogeneous swarm,
a short mission in both engines must produce the same events.jsonl (parsed, line by line), the same
trajectories (every step of every robot, bit for bit) and the same summary figures. The seeds are
ones where something happens in 1200 steps (rescues, knowledge shares, a help request and its ack).
Two distributed runs at the same time (threads calling run_ros) must not hear each other: each
takes its own ROS domain, and each equals its in-process twin. Those two are the 'pso' and 'aepso'
cases (one pair of parallel missions serves both checks, instead of two more runs).
"""
import json
import os
import threading
from collections import Counter
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from caepso_ros.core.knowledge import PastKnowledge
from caepso_ros.knowledge_io import load_knowledge, save_knowledge
from launch_scripts.engines.inprocess import run_inprocess
from launch_scripts.engines.ros import RunFailed, run_ros
from launch_scripts.swarm import SwarmSpec
from swarm_harness import assert_same_radio

# Distributed runs of 1200 steps take 5-10 s each (about 300 steps/s plus start-up): the whole
# file is about a minute and a half, so it stays in the default suite (`make test`).
pytestmark = pytest.mark.timeout(600)

STEPS = 1200
RUN_TIMEOUT = 180.0        # seconds for one distributed run before it counts as hung

# controller, seed, world changes, with knowledge, event kinds that must occur
CASES = [
    ('random', 1, {}, False, {'rescued'}),
    ('linear', 2, {}, False, {'rescued'}),
    ('pso', 8, {}, False, {'knowledge_share'}),       # a seed where PSO robots move at all
    ('aepso', 5, {}, False, {'rescued', 'area_choice', 'knowledge_share'}),
    ('caepso', 1, {}, False, {'rescued', 'area_choice', 'knowledge_share'}),
    ('caepso', 1, {}, True, {'rescued', 'area_choice', 'knowledge_share'}),
    ('caepso', 1, {'scenario': 'heterogeneous'}, False,
     {'rescued', 'area_choice', 'knowledge_share', 'help_request', 'help_ack'}),
]
IDS = ['random', 'linear', 'pso', 'aepso', 'caepso', 'caepso+pk', 'caepso-heterogeneous']
# The cases whose distributed runs run at the same time (test_parallel_distributed_runs_...): two
# controllers that share knowledge on the same robot topic names, other seeds, no knowledge file.
PARALLEL = ('pso', 'aepso')
# A case run paced (the world's lockstep_rate, steps per second): the same run, and it took at
# least its steps at that rate (200: slower than any machine's unpaced 1,200-step run, so the
# pace, not the machine, sets its length; 6-8 s).
PACED = {'linear': 200.0}

SUMMARY_KEYS = ('survivors', 'rescued', 'eliminated', 'alive', 'steps_run', 'mapped_fraction',
                'collisions', 'rescue_steps', 'radio', 'scenario', 'noise', 'seed', 'robots',
                'ended', 'knowledge', 'controller')


@pytest.fixture(scope='module')
def knowledge_file(tmp_path_factory):
    """A small past-knowledge file with skewed counts, so that it changes CAEPSO's choices."""
    path = tmp_path_factory.mktemp('knowledge') / 'k.yaml'
    save_knowledge(path, PastKnowledge(a=(40, 3, 2, 30, 1, 0, 5, 9), b=(20,) * 8,
                                       c=(60, 0, 0, 40, 0, 0, 2, 8),
                                       provenance={'seeds': [901, 902], 'source': 'test_engines'}))
    load_knowledge(path)
    return str(path)


# A distributed run equals the in-process one only if no robot is ever late: a lockstep_timeout
# beyond RUN_TIMEOUT makes lateness impossible, however loaded the machine (the default 5 s is not,
# on a loaded machine). A test that wants lateness sets its own.
NEVER_LATE = (('lockstep_timeout', 1000.0),)


def make_spec(controller, seed, world=None, knowledge=''):
    return SwarmSpec(controller=controller, knowledge_file=knowledge, world_extra=NEVER_LATE).with_world(
        seed=seed, max_steps=STEPS, **(world or {}))


def read_run(out_dir):
    out_dir = Path(out_dir)
    with open(out_dir / 'summary.json') as f:
        summary = json.load(f)
    with open(out_dir / 'events.jsonl') as f:
        events = [json.loads(line) for line in f]
    with np.load(out_dir / 'trajectories.npz') as z:
        traj = {k: z[k].copy() for k in z.files}
    return summary, events, traj


def failure_text(e, out_dir):
    """A failed distributed run's error, with the tail of every process log."""
    logs = []
    log_dir = Path(out_dir) / 'logs'
    for log in sorted(log_dir.glob('*.log')):
        logs.append(f'--- {log.name}\n' + '\n'.join(log.read_text(errors='replace').splitlines()[-15:]))
    return f'distributed run failed: {e}\n' + '\n'.join(logs)


def ros_run(spec, out_dir):
    """run_ros, with the tail of every process log in the failure message."""
    try:
        return run_ros(spec, str(out_dir), timeout=RUN_TIMEOUT)
    except RunFailed as e:
        pytest.fail(failure_text(e, out_dir))


@pytest.fixture(scope='module')
def parallel_runs(tmp_path_factory):
    """The PARALLEL cases' distributed runs, at once (threads calling run_ros): their specs, output
    folders, summaries, errors, and the threads still alive after the wait."""
    base = tmp_path_factory.mktemp('parallel')
    cases = {case: c for case, c in zip(IDS, CASES) if case in PARALLEL}
    assert not any(c[3] for c in cases.values()), 'the parallel cases take no knowledge file'
    specs = {case: make_spec(c[0], c[1], c[2]) for case, c in cases.items()}
    dirs = {case: base / f'ros-{case}' for case in specs}
    summaries, errors = {}, {}

    def run(case):
        try:
            summaries[case] = run_ros(specs[case], str(dirs[case]), timeout=RUN_TIMEOUT)
        except RunFailed as e:
            errors[case] = failure_text(e, dirs[case])
        except BaseException as e:   # noqa: BLE001 - reported by the tests
            errors[case] = repr(e)

    threads = [threading.Thread(target=run, args=(case,), name=f'run_ros-{case}', daemon=True) for case in specs]
    for t in threads:
        t.start()
    for t in threads:
        t.join(RUN_TIMEOUT + 30)
    alive = [t.name for t in threads if t.is_alive()]
    return SimpleNamespace(base=base, specs=specs, dirs=dirs, summaries=summaries, errors=errors, alive=alive)


def assert_same_run(inproc_dir, ros_dir, spec):
    s_in, ev_in, tr_in = read_run(inproc_dir)
    s_ros, ev_ros, tr_ros = read_run(ros_dir)
    assert s_in['engine'] == 'inprocess' and s_ros['engine'] == 'ros'
    assert s_ros['ended'] == 'done', s_ros
    # a late robot (lockstep timeout) would make the runs differ for a reason that is not the model
    late = [e for e in ev_ros if e['kind'] in ('robot_late', 'robot_lost')]
    assert not late, f'robots late in the distributed run: {late[:5]}'
    assert len(ev_in) == len(ev_ros), (Counter(e['kind'] for e in ev_in), Counter(e['kind'] for e in ev_ros))
    for n, (a, b) in enumerate(zip(ev_in, ev_ros)):
        assert a == b, f'event {n} differs: inprocess {a} != ros {b}'
    assert ev_in == ev_ros
    assert tr_in['positions'].shape == (spec.world.max_steps + 1, spec.world.robots, 2)
    assert tr_in['positions'].shape == tr_ros['positions'].shape
    assert np.array_equal(tr_in['positions'][-1], tr_ros['positions'][-1]), 'final positions differ'
    for key in tr_in:
        assert np.array_equal(tr_in[key], tr_ros[key]), f'trajectories.npz {key!r} differs'
    for key in SUMMARY_KEYS:
        if key != 'radio':
            assert s_in.get(key) == s_ros.get(key), \
                f'summary {key}: inprocess {s_in.get(key)!r} != ros {s_ros.get(key)!r}'
    # the radio's counters too, but for the stale rejections of a step the world asked again (a
    # robot slower than 0.5 s on a loaded machine re-sends its outbox: seen in a run of this file)
    assert_same_radio(s_ros, s_in)
    assert s_ros['controllers'] == {str(i): spec.controller for i in range(spec.world.robots)}
    assert s_ros['rejected'] == {'command': 0, 'join': 0}
    return s_in, ev_in


@pytest.mark.parametrize('controller,seed,world,with_knowledge,kinds', CASES, ids=IDS)
def test_engines_give_the_same_run(request, tmp_path, knowledge_file, controller, seed, world, with_knowledge,
                                   kinds):
    spec = make_spec(controller, seed, world, knowledge_file if with_knowledge else '')
    case = request.node.callspec.id
    if case in PACED:
        spec = replace(spec, world_extra=spec.world_extra + (('lockstep_rate', PACED[case]),))
    summary_in, _ = run_inprocess(spec, out_dir=str(tmp_path / 'inprocess'))
    if case in PARALLEL:      # run at the same time as the other parallel case (see parallel_runs)
        runs = request.getfixturevalue('parallel_runs')
        assert runs.specs[case] == spec
        if case not in runs.summaries:
            pytest.fail(runs.errors.get(case) or f'the distributed run {case} did not end')
        summary_ros, ros_dir = runs.summaries[case], runs.dirs[case]
    else:
        summary_ros, ros_dir = ros_run(spec, tmp_path / 'ros'), tmp_path / 'ros'
    summary, events = assert_same_run(tmp_path / 'inprocess', ros_dir, spec)
    if case in PACED:   # every step lasted 1 / rate at least
        assert summary_ros['wall_s'] >= summary_ros['steps_run'] / PACED[case], summary_ros
    assert summary_in['rescued'] == summary_ros['rescued'] == summary['rescued']
    assert summary_in['eliminated'] == summary_ros['eliminated']
    assert summary_ros['knowledge'] is with_knowledge and summary_in['knowledge'] is with_knowledge
    # the seed was chosen so that the run exercises what the controller does
    seen = Counter(e['kind'] for e in events)
    assert kinds <= set(seen), f'expected event kinds {sorted(kinds)}, got {dict(seen)}'
    if 'knowledge_share' in kinds:
        assert sum(e['other_id'] for e in events if e['kind'] == 'knowledge_share') > 0
        assert summary['radio']['delivered'] > 0
    positions = np.load(ros_dir / 'trajectories.npz')['positions']
    assert np.abs(positions[-1] - positions[0]).sum() > 0, 'no robot moved: a trivial comparison'


def test_knowledge_file_changes_the_run(knowledge_file):
    """The knowledge case above is not the no-knowledge case twice: the file changes CAEPSO's run."""
    _, with_pk = run_inprocess(make_spec('caepso', 1, knowledge=knowledge_file))
    _, without = run_inprocess(make_spec('caepso', 1))
    assert with_pk.event_dicts() != without.event_dicts()


def test_parallel_distributed_runs_do_not_hear_each_other(parallel_runs):
    """Two distributed runs at once (same robot topic names, other controllers and seeds) stay
    apart: each takes its own domain and equals its in-process twin."""
    runs = parallel_runs
    assert not runs.alive, f'a distributed run did not end: {runs.alive}'
    assert not runs.errors, runs.errors
    a, b = (runs.summaries[case] for case in PARALLEL)
    assert a['domain_id'] != b['domain_id']
    assert os.environ['ROS_DOMAIN_ID'] not in (str(a['domain_id']), str(b['domain_id']))
    first = {}
    for case in PARALLEL:
        spec = runs.specs[case]
        run_inprocess(spec, out_dir=str(runs.base / f'inprocess-{case}'))
        summary, events = assert_same_run(runs.base / f'inprocess-{case}', runs.dirs[case], spec)
        assert summary['seed'] == spec.world.seed
        first[case] = events
    assert first[PARALLEL[0]] != first[PARALLEL[1]]


def test_domain_lease_takes_the_asked_domain_and_never_a_test_runs():
    """run_ros's DomainLease shares its lock files with tests/helpers.py: the domain this pytest run
    holds is never handed to a launcher, a held one is skipped, and a free preferred one is given."""
    from launch_scripts.processes import DomainLease
    mine = int(os.environ['ROS_DOMAIN_ID'])
    with DomainLease(mine) as lease:
        taken = lease.domain_id
        assert taken != mine
        with DomainLease(taken) as second:
            assert second.domain_id not in (mine, taken)
    with DomainLease(taken) as again:      # released a moment ago: free, and given as asked
        assert again.domain_id == taken
