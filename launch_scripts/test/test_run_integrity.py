"""No result from a run that did not match the request or did not finish.

- Saved runs are reused only with the same config key (the whole spec, the controller parameters,
  the engine and the knowledge file's content): `caepso test` / `caepso train` into a folder of
  runs of another swarm size or knowledge run them again; a paper directory retrains a knowledge
  file of another training.
- A controller that raises ends the in-process run as failed: one line, exit 1, no summary
  counted as done (the distributed case is in test_join_checks.py).
- `caepso run --out` refuses a directory holding another run (unless --force); a write interrupted
  or failing on a full disk leaves no temporary file; set-up is interruptible.
The `caepso` command is the installed one, run as a user runs it.
"""
import json
import os
import select
import signal
import subprocess
import sys
import time

import pytest

import helpers
from caepso_ros.core.knowledge import PastKnowledge
from caepso_ros.knowledge_io import load_knowledge, save_knowledge
from launch_scripts.batch import experiment, runs
from launch_scripts.engines import inprocess
from launch_scripts.swarm import SwarmSpec
from world_sim.core import capacity
from caepso_common.files import write_atomic

pytestmark = pytest.mark.timeout(300)

CAEPSO = helpers.exe('launch_scripts', 'caepso')


def caepso(*args, cwd, timeout=240):
    return helpers.caepso(*args, cwd=cwd, timeout=timeout)


ok = helpers.ok


def one_line_error(r, code=2):
    assert r.returncode == code, f'exit {r.returncode}\nstdout:\n{r.stdout}\nstderr:\n{r.stderr}'
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in r.stderr, r.stderr
    return lines[0]


def knowledge_file(path, b=(5, 0, 0, 0, 0, 0, 0, 0), c=(5, 0, 0, 0, 0, 0, 0, 0)):
    save_knowledge(path, PastKnowledge((1,) * 8, b, c))
    return path


def summaries(root, method='caepso+pk'):
    runs = sorted(root.glob(f'runs/*/{method}/seed_*'))
    return {p.name: json.loads((p / 'summary.json').read_text()) for p in runs}


# --------------------------------------------------------------------------- 1. reuse of saved runs

def test_test_into_a_folder_of_another_swarm_size_runs_again(tmp_path):
    k = knowledge_file(tmp_path / 'k.yaml')
    ok(caepso('test', '--knowledge', k, '--runs', 1, '--steps', 300, '--jobs', 1, '--out', 'D', cwd=tmp_path))
    assert [s['robots'] for s in summaries(tmp_path / 'D').values()] == [5]
    ok(caepso('test', '--knowledge', k, '--runs', 1, '--steps', 300, '--jobs', 1, '--robots', 12, '--out', 'D',
              cwd=tmp_path))
    (again,) = summaries(tmp_path / 'D').values()
    assert again['robots'] == 12          # before: the 5-robot run, reused
    ok(caepso('test', '--knowledge', k, '--runs', 1, '--steps', 300, '--jobs', 1, '--robots', 12, '--out', 'F',
              cwd=tmp_path))
    (fresh,) = summaries(tmp_path / 'F').values()
    drop = ('wall_s', 'steps_per_s', 'digest')   # the digest covers the wall time too
    assert {k: v for k, v in again.items() if k not in drop} == {k: v for k, v in fresh.items() if k not in drop}


def test_test_with_another_knowledge_content_at_the_same_path_runs_again(tmp_path):
    k = knowledge_file(tmp_path / 'k.yaml')
    args = ('test', '--knowledge', k, '--runs', 1, '--steps', 300, '--jobs', 1, '--out', 'D')
    ok(caepso(*args, cwd=tmp_path))
    (first,) = summaries(tmp_path / 'D').values()
    run_dir = next((tmp_path / 'D').glob('runs/*/caepso+pk/seed_*'))
    stamp = (run_dir / 'events.jsonl').stat().st_mtime_ns
    ok(caepso(*args, cwd=tmp_path))        # the same file: reused, nothing run again
    assert (run_dir / 'events.jsonl').stat().st_mtime_ns == stamp
    knowledge_file(k, b=(0, 0, 0, 0, 0, 0, 0, 9), c=(0, 0, 0, 0, 0, 0, 0, 9))
    ok(caepso(*args, cwd=tmp_path))
    (second,) = summaries(tmp_path / 'D').values()
    assert (run_dir / 'events.jsonl').stat().st_mtime_ns != stamp     # before: the cached run
    assert second['config_key'] != first['config_key']
    spec = experiment.make_task('caepso+pk', SwarmSpec().with_world(max_steps=300), 1001, str(k)).spec
    assert second['config_key'] == experiment.run_config_key(spec)


def test_train_into_a_work_folder_of_another_swarm_size_counts_the_asked_runs(tmp_path):
    ok(caepso('train', '--runs', 1, '--steps', 300, '--jobs', 1, '--out', 'k5.yaml', '--work', 'W', cwd=tmp_path))
    ok(caepso('train', '--runs', 1, '--steps', 300, '--jobs', 1, '--robots', 12, '--out', 'k12.yaml',
              '--work', 'W', cwd=tmp_path))
    ok(caepso('train', '--runs', 1, '--steps', 300, '--jobs', 1, '--robots', 12, '--out', 'fresh.yaml',
              '--work', 'F', cwd=tmp_path))
    k12, fresh, k5 = (load_knowledge(tmp_path / n) for n in ('k12.yaml', 'fresh.yaml', 'k5.yaml'))
    assert (k12.a, k12.b, k12.c) == (fresh.a, fresh.b, fresh.c)
    assert (k12.a, k12.b, k12.c) != (k5.a, k5.b, k5.c)       # before: the 5-robot counts
    assert k12.provenance['world']['robots'] == '12'


def test_the_config_key_covers_every_field_generically(tmp_path):
    """Any field of WorldConfig, SwarmSpec or ControllerParams, present or added later, changes it."""
    from dataclasses import fields, replace
    from world_sim.core.config import WorldConfig
    base = SwarmSpec(controller='aepso').with_world(max_steps=300)
    key = experiment.run_config_key(base)
    assert key == experiment.run_config_key(SwarmSpec(controller='aepso').with_world(max_steps=300))
    for f in fields(WorldConfig):
        v = getattr(base.world, f.name)
        if isinstance(v, bool):
            changed = not v
        elif isinstance(v, (int, float)):
            changed = v + 1
        elif isinstance(v, str):
            changed = v + 'x'
        else:
            changed = v + (1,)
        assert experiment.run_config_key(base.with_world(**{f.name: changed})) != key, f.name
    assert experiment.run_config_key(replace(base, robot_overrides=(('w1', 0.3),))) != key
    assert experiment.run_config_key(replace(base, world_extra=(('lockstep_timeout', 9.0),))) != key
    assert experiment.run_config_key(base, engine='ros') != key
    # a knowledge file counts by content, not by path
    a, b = knowledge_file(tmp_path / 'a.yaml'), knowledge_file(tmp_path / 'b.yaml')
    ka, kb = (experiment.run_config_key(replace(base, controller='caepso', knowledge_file=str(p))) for p in (a, b))
    assert ka == kb
    knowledge_file(b, b=(1,) * 8)
    assert experiment.run_config_key(replace(base, controller='caepso', knowledge_file=str(b))) != ka


def test_a_batchs_distributed_run_has_its_robots_in_one_process_and_its_own_config_key():
    """batch_layout: a ros task of a batch runs its swarm in one `robots` process (a layout asked
    for is kept); an in-process task's spec, and so the key of every saved in-process run, is not
    touched."""
    from dataclasses import replace
    from launch_scripts.swarm import process_list
    base = SwarmSpec().with_world(max_steps=300, robots=7)
    ros = experiment.make_task('aepso', base, 3, engine='ros')
    assert ros.spec.robots_per_process == 7
    assert [p.name for p in process_list(ros.spec)] == ['world', 'robots_0-6']
    kept = experiment.make_task('aepso', replace(base, robots_per_process=3), 3, engine='ros')
    assert kept.spec.robots_per_process == 3
    inproc = experiment.make_task('aepso', base, 3)
    assert inproc.spec.robots_per_process == 1
    assert inproc.config_key == experiment.run_config_key(replace(base.with_world(seed=3), controller='aepso'))
    assert ros.config_key != experiment.run_config_key(replace(base.with_world(seed=3), controller='aepso'), 'ros')


def test_a_paper_directory_retrains_a_knowledge_file_of_another_training(tmp_path):
    base = SwarmSpec().with_world(max_steps=300)
    path = tmp_path / 'k.yaml'
    experiment.train(base, [1], str(path), str(tmp_path / 'W'), quiet=True)
    assert experiment.trained_knowledge_matches(str(path), base, [1])
    assert not experiment.trained_knowledge_matches(str(path), base.with_world(max_steps=400), [1])
    assert not experiment.trained_knowledge_matches(str(path), base, [1, 2])
    assert not experiment.trained_knowledge_matches(str(path), base, [1], engine='ros')
    assert not experiment.trained_knowledge_matches(str(tmp_path / 'missing.yaml'), base, [1])


# --------------------------------------------------------------------------- 2. a controller that raises

def failing_controllers(monkeypatch, robot=2, at_step=40):
    make = inprocess.make_controller

    def make_failing(name, i, *args, **kwargs):
        ctrl = make(name, i, *args, **kwargs)
        if i == robot:
            step = ctrl.step

            def failing(obs, inbox):
                if obs.step >= at_step:
                    raise OverflowError('int too large to convert to float')
                return step(obs, inbox)
            ctrl.step = failing
        return ctrl
    monkeypatch.setattr(inprocess, 'make_controller', make_failing)


def test_inprocess_controller_failure_is_a_failed_run(monkeypatch, tmp_path):
    failing_controllers(monkeypatch)
    spec = SwarmSpec(controller='aepso').with_world(max_steps=300)
    summary, _ = inprocess.run_inprocess(spec, out_dir=str(tmp_path / 'run'))
    assert summary['ended'] == 'failed'
    assert summary['failure'].startswith('robot 2 at step 40: controller failed (OverflowError')
    assert runs.finished_summary(str(tmp_path / 'run')) is None
    # a batch never counts it
    with pytest.raises(runs.RunNotFinished, match='failed.*robot 2 at step 40'):
        experiment.run_batch([experiment.make_task('aepso', spec, 7)], str(tmp_path / 'B'), quiet=True)


def test_cli_run_with_a_failing_controller_exits_1_with_one_line(monkeypatch, tmp_path, capsys):
    from launch_scripts import cli
    failing_controllers(monkeypatch)
    code = cli.main(['run', '--controller', 'aepso', '--steps', '300', '--out', str(tmp_path / 'run')])
    err = capsys.readouterr()
    assert code == 1
    lines = err.err.strip().splitlines()
    assert lines[-1].startswith('caepso: the run failed: robot 2 at step 40: controller failed (OverflowError')
    assert 'rescued' not in err.out          # no result printed
    assert json.loads((tmp_path / 'run' / 'summary.json').read_text())['ended'] == 'failed'


# --------------------------------------------------------------------------- 5. swarm size

def test_capacity_says_the_limit_and_why():
    capacity.check(5, 'inprocess', 20000, available=8000)
    capacity.check(5, 'ros', available=8000)
    with pytest.raises(ValueError) as e:
        capacity.check(100000, 'inprocess', 1, available=8000)
    msg = str(e.value)
    assert '\n' not in msg and '100000 robots' in msg and '7.8 GB available' in msg
    limit = int(msg.rsplit('at most ', 1)[1].split()[0])
    capacity.check(limit, 'inprocess', 1, available=8000)
    with pytest.raises(ValueError):
        capacity.check(limit + 1, 'inprocess', 1, available=8000)
    # a distributed swarm: ~80 MB a robot process, so 8 GB hold some 80 robots, not 100
    with pytest.raises(ValueError, match='80 MB a robot process'):
        capacity.check(100, 'ros', available=8000)
    capacity.check(100, 'ros', robots_per_process=25, available=8000)   # 4 processes
    with pytest.raises(ValueError, match='world node'):
        capacity.check(100000, 'world', available=8000)


def test_world_node_refuses_a_swarm_the_machine_cannot_hold(tmp_path):
    n = 240000   # valid for the map (500 x 500), 144 GB for the world node alone
    r = subprocess.run([helpers.exe('world_sim', 'world'), '--ros-args', '-p', f'robots:={n}'],
                       env=helpers.ros_env(), capture_output=True, text=True, timeout=60)
    line = one_line_error(r)
    assert line.startswith('world: invalid parameter robots: 240000 robots need about') and 'at most' in line


def interrupt_during_setup(cmd, cwd, marker, wait=4.0, started=None):
    """Start cmd, SIGINT it once `marker` would be under way (`wait` s after the start, or as soon as
    it prints a line starting with `started`: the set-up follows that line), return (seconds to
    exit, result)."""
    proc = subprocess.Popen(cmd, cwd=cwd, env=helpers.ros_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    first = ''
    try:
        if started is None:
            time.sleep(wait)
        else:
            ready, _, _ = select.select([proc.stdout], [], [], 60)
            first = proc.stdout.readline() if ready else ''
            assert first.startswith(started), f'{marker}: no start line in 60 s: {first!r}'
        assert proc.poll() is None, f'{marker}: ended before the interrupt: {proc.communicate()}'
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=90)
        return time.monotonic() - t0, proc.returncode, first + out, err
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def big_allowed_swarm(need, most=20000):
    """A swarm size whose set-up takes a while and that this machine accepts (capacity.check):
    `most` where memory allows, else 70 % of what capacity allows now (20000 robots need some 15 GB
    available for the world node, 10 GB in-process: a smaller or busier machine refuses them at once,
    and the interrupt would come after the end)."""
    budget = capacity.USABLE * capacity.available_mb()
    return max(1, min(most, int(0.7 * capacity._largest(lambda n: need(n) <= budget, 10 * most))))


def test_ctrl_c_during_a_big_world_set_up_exits_at_once(tmp_path):
    # 20000 robots where memory allows: some minutes of set-up (7 endpoints a robot)
    n = big_allowed_swarm(capacity.world_node_mb)
    took, code, out, err = interrupt_during_setup(
        [helpers.exe('world_sim', 'world'), '--ros-args', '-p', f'robots:={n}'], tmp_path, 'world')
    # "at once": long before the minutes of set-up; the bound leaves room for a loaded machine
    assert took < 60 and code == 130, (took, code, err[-2000:])
    assert 'Traceback' not in err and 'world: interrupted during set-up' in err


def test_ctrl_c_during_a_big_inprocess_set_up_exits_at_once(tmp_path):
    n = big_allowed_swarm(lambda k: capacity.inprocess_mb(k, 1))
    took, code, out, err = interrupt_during_setup(
        [CAEPSO, 'run', '--robots', str(n), '--steps', '1', '--controller', 'aepso', '--out', 'big'], tmp_path,
        'caepso run', started='caepso run: inprocess engine')
    assert took < 60 and code == 130, (took, code, err[-2000:])
    assert 'Traceback' not in err and 'interrupted' in err
    assert not (tmp_path / 'big' / 'summary.json').exists()    # nothing ran, nothing reported


# --------------------------------------------------------------------------- 6. --out, temporary files

def test_run_refuses_an_out_directory_of_another_run_unless_forced(tmp_path):
    out = tmp_path / 'mission'
    ok(caepso('run', '--controller', 'aepso', '--steps', 200, '--out', out, cwd=tmp_path))
    first = json.loads((out / 'summary.json').read_text())
    ok(caepso('run', '--controller', 'aepso', '--steps', 200, '--out', out, cwd=tmp_path))   # the same run
    line = one_line_error(caepso('run', '--controller', 'aepso', '--steps', 200, '--seed', 2, '--out', out,
                                 cwd=tmp_path))
    assert str(out) in line and '--force' in line
    assert json.loads((out / 'summary.json').read_text())['seed'] == first['seed'] == 1   # untouched
    ok(caepso('run', '--controller', 'aepso', '--steps', 200, '--seed', 2, '--out', out, '--force', cwd=tmp_path))
    assert json.loads((out / 'summary.json').read_text())['seed'] == 2
    # a directory of other files of a run (no summary: its configuration unknown) or a protocol
    other = tmp_path / 'other'
    other.mkdir()
    (other / 'events.jsonl').write_text('')
    assert 'events.jsonl' in one_line_error(caepso('run', '--steps', 10, '--out', other, cwd=tmp_path))


def test_run_again_into_the_directory_of_its_own_interrupted_run(tmp_path):
    """A run stopped before it returned (Ctrl-C of `--engine ros`: the world writes summary.json,
    ended interrupted, without config_key, which only a returning run adds) is this configuration's:
    the same command runs it again; another configuration is still refused."""
    out = tmp_path / 'mission'
    ok(caepso('run', '--controller', 'aepso', '--steps', 200, '--out', out, cwd=tmp_path))
    left = json.loads((out / 'summary.json').read_text())
    del left['config_key']
    left['ended'] = 'interrupted'
    (out / 'summary.json').write_text(json.dumps(left))
    ok(caepso('run', '--controller', 'aepso', '--steps', 200, '--out', out, cwd=tmp_path))
    assert json.loads((out / 'summary.json').read_text())['ended'] == 'done'
    (out / 'summary.json').write_text(json.dumps(left))
    line = one_line_error(caepso('run', '--controller', 'aepso', '--steps', 200, '--seed', 2, '--out', out,
                                 cwd=tmp_path))
    assert 'another configuration' in line and '--force' in line


def test_report_of_a_run_that_did_not_finish_is_no_result(tmp_path):
    """`caepso report RUN_DIR` of an interrupted or failed run: its figures marked partial, one line
    saying how it ended, exit 1 (as `caepso report BAG`); a finished run: exit 0."""
    out = tmp_path / 'mission'
    ok(caepso('run', '--controller', 'aepso', '--steps', 200, '--out', out, cwd=tmp_path))
    done = ok(caepso('report', out, cwd=tmp_path))
    assert done.stdout.startswith('rescued ')
    s = json.loads((out / 'summary.json').read_text())
    for ended, failure in (('interrupted', None), ('failed', 'robot 2 at step 40: controller failed (X: y)')):
        s.update(ended=ended, **({'failure': failure} if failure else {}))
        (out / 'summary.json').write_text(json.dumps(s))
        line = one_line_error(caepso('report', out, cwd=tmp_path), code=1)
        assert f"ended '{ended}'" in line and 'no result' in line and (failure or '') in line
        assert caepso('report', out, cwd=tmp_path).stdout.startswith('partial: rescued ')


def test_write_atomic_leaves_no_temporary_file_on_a_full_disk(tmp_path):
    """A real failing write: the file size limit (RLIMIT_FSIZE) makes write() fail with EFBIG, as
    a full disk makes it fail with ENOSPC; both for write_atomic and the run's npz."""
    code = f'''
import resource, signal, sys, os
sys.path[:0] = {sys.path!r}
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
from caepso_common.files import write_atomic
try:
    write_atomic({str(tmp_path / 'big.json')!r}, 'x' * 100000)
except OSError as e:
    print('failed', e.errno)
from launch_scripts.swarm import SwarmSpec
from launch_scripts.engines.inprocess import run_inprocess
try:
    run_inprocess(SwarmSpec(controller='random').with_world(max_steps=2000), out_dir={str(tmp_path / 'run')!r})
except OSError as e:
    print('failed', e.errno)
'''
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120, env=helpers.ros_env())
    assert r.stdout.split() == ['failed', '27', 'failed', '27'], (r.stdout, r.stderr)
    left = sorted(p.name for p in tmp_path.rglob('*'))
    assert not [n for n in left if 'tmp' in n or n.startswith('.trajectories')], left


def test_write_atomic_leaves_no_temporary_file_when_interrupted(tmp_path, monkeypatch):
    path = tmp_path / 'summary.json'
    write_atomic(str(path), 'old')

    def interrupted(fd):
        raise KeyboardInterrupt
    monkeypatch.setattr(os, 'fsync', interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_atomic(str(path), 'new')
    assert path.read_text() == 'old'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['summary.json']
