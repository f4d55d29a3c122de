"""`caepso sweep` and the batch executors: a tiny sweep through a real
dask.distributed LocalCluster of two worker processes gives the table, figures and events of
`--jobs 1`; a worker killed mid-run loses only that run, which Dask gives to another worker and
which then counts; the ros engine runs through the same executor; a bad sweep file is one line,
exit 2, before anything runs. Nothing is mocked: real Dask workers, real runs, real ROS processes.
"""
import os
import signal
import sys
import threading
import time

import pytest

from helpers import caepso, ok

# dask is a requirement (requirements.txt): without it this module fails, it is never skipped
from distributed import Client, LocalCluster

from launch_scripts import cli
from launch_scripts.batch import experiment, runs
from launch_scripts.batch.executor import DaskExecutor, LocalExecutor
from launch_scripts.swarm import SwarmSpec

TINY = """title: tiny
methods: [caepso+pk, random]
seeds: [1, 2]
base: {max_steps: 300}
grid:
  robots: [3, 5]
"""


@pytest.fixture(scope='module')
def cluster():
    """A LocalCluster of two single-threaded worker processes (what `dask worker` gives on a
    machine), and a client of the test's own to look at the scheduler."""
    import logging
    lc = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.CRITICAL)
    client = Client(lc)
    try:
        yield lc, client
    finally:
        client.close()
        lc.close()


def _transitions(client, prefix='caepso-run-'):
    """(key, finish state, worker) of every transition of the batch's tasks the scheduler logged."""
    def read(dask_scheduler, prefix=prefix):
        return [(str(t.key), t.finish) for t in dask_scheduler.transition_log if str(t.key).startswith(prefix)]
    return client.run_on_scheduler(read)


def _files(root, name):
    out = {}
    for d, _, names in os.walk(root):
        if name in names:
            with open(os.path.join(d, name), 'rb') as f:
                out[os.path.relpath(d, root)] = f.read()
    return out


@pytest.mark.timeout(240)
def test_tiny_sweep_on_a_local_cluster_equals_jobs_1(tmp_path, cluster):
    lc, client = cluster
    spec = tmp_path / 'tiny.yaml'
    spec.write_text(TINY)
    before = len([t for t in _transitions(client) if t[1] == 'memory'])
    ok(caepso('sweep', spec, '--out', tmp_path / 'local', '--jobs', '1', cwd=tmp_path))
    r = ok(caepso('sweep', spec, '--out', tmp_path / 'dask', '--scheduler', lc.scheduler_address, cwd=tmp_path))
    assert '2 workers' in r.stderr
    # the eight runs were Dask's: eight more tasks ended in a worker's memory
    assert len([t for t in _transitions(client) if t[1] == 'memory']) - before == 8
    for name in ('sweep.csv', 'sweep.md'):
        assert (tmp_path / 'local' / name).read_text() == (tmp_path / 'dask' / name).read_text(), name
    # not only the table: every run's event log, byte for byte
    local, dask = _files(tmp_path / 'local', 'events.jsonl'), _files(tmp_path / 'dask', 'events.jsonl')
    assert len(local) == 8 and local == dask
    rows = (tmp_path / 'dask' / 'sweep.csv').read_text().splitlines()
    assert rows[0].startswith('robots,method,runs,of,rescued_pct,rescued_pct_ci95,time_to_rescue,')
    assert len(rows) == 1 + 2 * 2 and all(',2,2,' in r for r in rows[1:])
    # the swept value reached the runs: 3 and 5 robots map different fractions of the map
    mapped = {tuple(r.split(',')[:2]): r.split(',')[-1] for r in rows[1:]}
    assert mapped['3', 'random'] != mapped['5', 'random']
    assert (tmp_path / 'dask' / 'figures' / 'robots.png').stat().st_size > 10000
    # caepso report DIR redraws the same table from the saved runs
    (tmp_path / 'dask' / 'sweep.csv').unlink()
    ok(caepso('report', tmp_path / 'dask', cwd=tmp_path))
    assert (tmp_path / 'dask' / 'sweep.csv').read_text() == (tmp_path / 'local' / 'sweep.csv').read_text()


@pytest.mark.timeout(240)
def test_a_killed_worker_loses_only_its_run_which_is_redone(tmp_path, cluster):
    lc, client = cluster
    client.wait_for_workers(2, timeout=60)
    # runs long enough (AEPSO never ends early in 3000 steps) to be killed in the middle
    base = SwarmSpec().with_world(max_steps=3000)
    tasks = [experiment.make_task('aepso', base, s) for s in (11, 12, 13)]
    pids = client.run(os.getpid)
    killed = {}

    def kill_one_mid_run():
        end = time.monotonic() + 120
        while time.monotonic() < end and not killed:
            running = client.run(lambda dask_worker: [str(ts.key) for ts in dask_worker.state.executing])
            for addr, keys in running.items():
                if keys:
                    time.sleep(0.5)   # well inside a run of some seconds
                    os.kill(pids[addr], signal.SIGKILL)
                    killed.update(addr=addr, keys=keys)
                    return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one_mid_run, daemon=True)
    killer.start()
    with DaskExecutor(lc.scheduler_address) as executor:
        results = experiment.run_batch(tasks, str(tmp_path / 'dask'), executor, quiet=True)
    killer.join(5)
    assert killed, 'no run was seen executing on a worker'
    # every run finished and counts, the killed one included
    assert sorted(results) == sorted(t.key for t in tasks)
    assert all(runs.finished_summary(str(tmp_path / 'dask' / t.key), t.config_key) for t in tasks)
    # the killed run went to a worker again: processing twice in the scheduler's log
    key = killed['keys'][0]
    assert [f for k, f in _transitions(client) if k == key].count('processing') >= 2
    # and it is the same run as one made here, event for event
    index = int(key.rsplit('-', 1)[1])
    redo = tasks[index]
    experiment.run_batch([redo], str(tmp_path / 'local'), LocalExecutor(1), quiet=True)
    assert _files(tmp_path / 'dask' / redo.key, 'events.jsonl') == _files(tmp_path / 'local' / redo.key, 'events.jsonl')
    # the nanny restarted the killed worker: two again for whoever comes next
    client.wait_for_workers(2, timeout=60)


@pytest.mark.timeout(240)
def test_ros_engine_sweep_through_the_cluster_gives_the_in_process_runs(tmp_path, cluster):
    lc, client = cluster
    client.wait_for_workers(2, timeout=60)
    text = """methods: [caepso]
seeds: [3]
engine: ENGINE
base: {max_steps: 80, robots: 2}
grid: {radio_loss: [0.0, 0.5]}
"""
    for engine in ('ros', 'inprocess'):
        (tmp_path / f'{engine}.yaml').write_text(text.replace('ENGINE', engine))
    ok(caepso('sweep', tmp_path / 'ros.yaml', '--out', tmp_path / 'ros', '--scheduler', lc.scheduler_address,
              cwd=tmp_path, timeout=200))
    ok(caepso('sweep', tmp_path / 'inprocess.yaml', '--out', tmp_path / 'inp', '--jobs', '1', cwd=tmp_path))
    assert (tmp_path / 'ros' / 'sweep.csv').read_text() == (tmp_path / 'inp' / 'sweep.csv').read_text()
    ros = {k.replace('-ros', ''): v for k, v in _files(tmp_path / 'ros', 'events.jsonl').items()}
    assert len(ros) == 2 and ros == _files(tmp_path / 'inp', 'events.jsonl')
    # distributed missions indeed: world and robot logs came back from the worker with the run
    logs = _files(tmp_path / 'ros', 'world.log')
    assert len(logs) == 2


@pytest.mark.parametrize('text, says', [
    (TINY.replace('robots:', 'robot:'),
     "unknown parameter 'robot': not a world or robot parameter; did you mean 'robots'?"),
    (TINY.replace('grid:', 'gird:'), "unknown key 'gird'; did you mean 'grid'?"),
    (TINY.replace('[3, 5]', '[3, -1]'), 'point robots=-1: invalid parameter robots=-1: must be >= 1'),
    (TINY.replace('[3, 5]', '[3, many]'), "robots='many': must be an integer"),
    (TINY.replace('random]', 'nope]'), "unknown method 'nope'"),
    (TINY.replace('max_steps: 300', 'swarm_size: 3'), "unknown parameter 'swarm_size'"),
    (TINY + '  comm_range: [fast\n', 'not YAML'),
], ids=['unknown-parameter', 'unknown-key', 'bad-value', 'bad-type', 'unknown-method', 'world-derived', 'not-yaml'])
def test_a_bad_sweep_file_is_one_line_exit_2_and_runs_nothing(tmp_path, capsys, text, says):
    spec = tmp_path / 'bad.yaml'
    spec.write_text(text)
    code = cli.main(['sweep', str(spec), '--out', str(tmp_path / 'out')])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and says in err[0], err
    assert not (tmp_path / 'out').exists()


def test_the_command_line_and_bad_executor_options(tmp_path):
    spec = tmp_path / 'bad.yaml'
    spec.write_text(TINY.replace('robots:', 'robtos:'))
    r = caepso('sweep', spec, '--out', tmp_path / 'out', cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "did you mean 'robots'" in r.stderr
    r = caepso('test', '--knowledge', spec, '--scheduler', 'not an address', cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and 'Dask scheduler address' in r.stderr
    assert not (tmp_path / 'out').exists()
    # the command and its parser never load dask (only a --scheduler batch does)
    import subprocess
    probe = ('import sys; from launch_scripts import cli; from launch_scripts.batch import experiment, sweep; '
             'cli.build_parser(); '
             'assert not [m for m in sys.modules if m.split(".")[0] in ("dask", "distributed")], "dask loaded"')
    r = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_the_shipped_example_sweeps_are_valid():
    from ament_index_python.packages import get_package_share_directory
    from launch_scripts.batch.sweep import load_sweep
    share = os.path.join(get_package_share_directory('launch_scripts'), 'sweeps')
    sweeps = {n: load_sweep(os.path.join(share, n)) for n in sorted(os.listdir(share))}
    assert sorted(sweeps) == ['radio-loss.yaml', 'swarm-size-x-comm-range.yaml']
    size = sweeps['swarm-size-x-comm-range.yaml']
    assert size.swept == ('robots', 'comm_range') and len(size.points) == 16
    assert {dict(p)['comm_range'] for p in size.points} == {25.0, 50.0, 100.0, 200.0}
    # every run of every point is a distinct configuration in a distinct directory
    for s in sweeps.values():
        tasks = list(s.tasks().values())
        assert len({t.key for t in tasks}) == len({t.config_key for t in tasks}) == len(tasks)


def test_a_failed_run_is_named_never_counted_and_the_others_go_on(monkeypatch, tmp_path, capsys):
    """A run whose controller raises ends `failed`: the batch finishes the other runs, names the
    failed one on its own line, and raises RunNotFinished at the end (exit 1 for the command)."""
    from launch_scripts.engines import inprocess
    make = inprocess.make_controller

    def make_failing(name, i, *args, **kwargs):
        ctrl = make(name, i, *args, **kwargs)
        if name == 'linear' and i == 1:
            def failing(obs, inbox):
                raise ZeroDivisionError('a bug in the controller')
            ctrl.step = failing
        return ctrl
    monkeypatch.setattr(inprocess, 'make_controller', make_failing)
    base = SwarmSpec().with_world(max_steps=200)
    tasks = [experiment.make_task('linear', base, 1), experiment.make_task('random', base, 1),
             experiment.make_task('random', base, 2)]
    with pytest.raises(runs.RunNotFinished, match="linear/seed_0001: the run ended 'failed'"):
        experiment.run_batch(tasks, str(tmp_path), LocalExecutor(1), label='batch')
    err = capsys.readouterr().err
    assert '1 failed' in err and '0 remaining' in err
    assert runs.finished_summary(str(tmp_path / tasks[0].key)) is None
    assert all(runs.finished_summary(str(tmp_path / t.key), t.config_key) for t in tasks[1:])


def test_a_list_of_points_takes_what_a_point_leaves_out_from_base_or_the_defaults():
    from launch_scripts.batch.sweep import SweepError, sweep_from_mapping
    s = sweep_from_mapping({'methods': ['random'], 'seeds': '1-2', 'base': {'max_steps': 100, 'comm_range': 50},
                            'points': [{'robots': 3}, {'robots': 5, 'comm_range': 80, 'share_period': 20}]}, 'x.yaml')
    assert s.swept == ('robots', 'comm_range', 'share_period')
    (n3, s3), (n5, s5) = s.point_specs()
    assert n3 == 'robots=3,comm_range=50,share_period=10' and n5 == 'robots=5,comm_range=80,share_period=20'
    assert (s3.world.robots, s3.world.comm_range, s3.world.max_steps) == (3, 50.0, 100)
    assert s5.controller_params().share_period == 20 and s5.controller_params().swarm_size == 5
    with pytest.raises(SweepError, match=r"points\[1\]: unknown parameter 'share_perod'"):
        sweep_from_mapping({'points': [{'robots': 3}, {'share_perod': 5}]}, 'x.yaml')
    with pytest.raises(SweepError, match='robots is both in base and in grid'):
        sweep_from_mapping({'grid': {'robots': [3]}, 'base': {'robots': 4}}, 'x.yaml')
