"""Ctrl-C, SIGTERM and bad input for a swarm's commands, with real processes (docs/OPERATIONS.md
"Faults and scale"; test_faults.py has the faults of a running swarm: robots, world, radio).

- Ctrl-C and SIGTERM to `caepso run --engine ros`, `caepso paper` and `make run` end every process
  of the run (checked in /proc by an environment marker) and keep what was written.
- Bad knowledge files, bad arguments and corrupt run directories: one line, non-zero exit, no
  traceback, a good file never overwritten.
"""
import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest

import helpers
from swarm_harness import marked_processes, read_run, wait_exit, wait_no_marked
from test_faults import _marked_env
from caepso_ros.core.knowledge import PastKnowledge
from caepso_ros.knowledge_io import load_knowledge, save_knowledge
from launch_scripts.engines.inprocess import run_inprocess
from launch_scripts.swarm import SwarmSpec

pytestmark = pytest.mark.timeout(300)

CAEPSO = helpers.exe('launch_scripts', 'caepso')


# --------------------------------------------------------------------------- 4. Ctrl-C and SIGTERM

def _wait_progress(proc, out, step, timeout=90):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if json.loads((out / 'progress.json').read_text())['step'] >= step:
                return
        except (OSError, ValueError, KeyError):
            pass
        assert proc.poll() is None, f'{proc.name} exited with {proc.returncode}:\n{proc.output()[-3000:]}'
        time.sleep(0.1)
    raise AssertionError(f'{out}/progress.json never reached step {step}:\n{proc.output()[-3000:]}')


def _assert_interrupted_run(out, marker, proc, rc, want_rc):
    left = wait_no_marked(marker, 10)
    assert not left, f'processes of the run outlived it: {left}'
    assert rc == want_rc, f'exit {rc}:\n{proc.output()[-3000:]}'
    summary, events, pos = read_run(out)
    assert summary['ended'] == 'interrupted', summary
    assert summary['steps_run'] >= 200 and pos.shape[0] == summary['steps_run'] + 1
    assert 'Traceback' not in proc.output()
    for log in (out / 'logs').glob('*.log'):
        assert 'Traceback' not in log.read_text(errors='replace'), log


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_to_caepso_run_ros_stops_every_process(spawn, tmp_path, sig):
    marker, env = _marked_env()
    out = tmp_path / 'run'
    proc = spawn([CAEPSO, 'run', '--engine', 'ros', '--steps', 200000, '--out', out], env=env, name='caepso')
    _wait_progress(proc, out, 200)
    assert len(marked_processes(marker)) >= 6, 'the launcher, the world and 5 robots'
    os.kill(proc.pid, sig)        # the launcher only, as `kill PID` or Ctrl-C would (children have own sessions)
    # each robot now says it leaves and waits up to a second for the world to hear it: on a loaded
    # machine the whole stop took longer than 30 s once a full suite had run; the bound is a hang check
    rc = wait_exit({'caepso': proc}, 60)['caepso']
    _assert_interrupted_run(out, marker, proc, rc, 130 if sig == signal.SIGINT else 143)
    assert 'caepso: interrupted; finished runs and results written so far are kept' in proc.output()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_to_caepso_run_inprocess_keeps_the_run_so_far(spawn, tmp_path, sig):
    out = tmp_path / 'run'
    proc = spawn([CAEPSO, 'run', '--steps', 200000, '--out', out], name='caepso')
    deadline = time.monotonic() + 60
    while 'step 2000/' not in proc.output():          # the progress line, every 1000 steps
        assert proc.poll() is None, proc.output()[-3000:]
        assert time.monotonic() < deadline, proc.output()[-3000:]
        time.sleep(0.05)
    os.kill(proc.pid, sig)
    rc = wait_exit({'caepso': proc}, 30)['caepso']
    assert rc == (130 if sig == signal.SIGINT else 143), proc.output()[-3000:]
    summary, events, pos = read_run(out)
    assert summary['ended'] == 'interrupted' and summary['engine'] == 'inprocess', summary
    assert 2000 <= summary['steps_run'] < 200000 and pos.shape[0] == summary['steps_run'] + 1
    assert (out / 'trajectories.png').exists()
    assert 'partial: rescued' in proc.output()    # what it reached, never shown as a result
    assert 'caepso: interrupted; finished runs and results written so far are kept' in proc.output()
    assert 'Traceback' not in proc.output()


@pytest.mark.long
@pytest.mark.parametrize('how', ['group-SIGINT', 'make-SIGTERM'])
def test_ctrl_c_and_sigterm_on_make_run_stop_every_process(spawn, tmp_path, how):
    """`make run` as a user runs it: Ctrl-C (SIGINT to the terminal's foreground process group),
    or SIGTERM to make alone (a CI job cancelled)."""
    marker, env = _marked_env()
    out = tmp_path / 'run'
    proc = spawn(['make', '-C', str(helpers.ROOT), 'run',
                  f'CAEPSO_RUN=caepso run --engine ros --steps 200000 --out {out}'], env=env, name='make')
    _wait_progress(proc, out, 200, timeout=240)    # make first checks that the setup is up to date
    if how == 'group-SIGINT':
        sig = signal.SIGINT
        os.killpg(proc.pid, sig)
    else:
        sig = signal.SIGTERM
        os.kill(proc.pid, sig)     # make passes a fatal signal on to its recipe, then dies of it
    rc = wait_exit({'make': proc}, 30)['make']
    _assert_interrupted_run(out, marker, proc, rc, -sig)
    assert f'Error {128 + sig}' in proc.output()          # the caepso command ended by the signal
    assert 'caepso: interrupted' in proc.output()


@pytest.mark.long
def test_sigterm_on_caepso_paper_keeps_finished_runs(spawn, tmp_path):
    marker, env = _marked_env()
    out = tmp_path / 'paper'
    proc = spawn([CAEPSO, 'paper', '--runs', 2, '--steps', 2000, '--jobs', 2, '--out', out], env=env, name='paper')
    deadline = time.monotonic() + 180
    while not list(out.glob('runs/*/*/seed_*/summary.json')):
        assert proc.poll() is None, proc.output()[-3000:]
        assert time.monotonic() < deadline, 'no run finished in 180 s'
        time.sleep(0.1)
    # each phase (training, then each testing batch) has its own pool: between two phases only
    # caepso is alive, so wait for a moment when the next phase's two workers run
    while len(marked_processes(marker)) < 3:
        assert proc.poll() is None, proc.output()[-3000:]
        assert time.monotonic() < deadline + 60, 'caepso and its two workers never ran at once'
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGTERM)
    rc = wait_exit({'paper': proc}, 30)['paper']
    left = wait_no_marked(marker, 10)
    assert not left, f'processes of the paper run outlived it: {left}'
    assert rc == 143, proc.output()[-3000:]
    assert 'caepso: interrupted; finished runs and results written so far are kept' in proc.output()
    assert 'Traceback' not in proc.output()
    runs = [p for p in out.glob('runs/*/*/seed_*') if p.is_dir()]
    done = [p for p in runs if (p / 'summary.json').exists()]
    assert done, runs
    for p in done:     # every kept run is whole
        s = json.loads((p / 'summary.json').read_text())
        assert s['steps_run'] >= 1 and s['ended'] == 'done'
        assert (p / 'events.jsonl').exists()
        assert np.load(p / 'trajectories.npz')['positions'].shape[0] == s['steps_run'] + 1


# --------------------------------------------------------------------------- 5. bad input

def _knowledge_files(tmp_path):
    """A good knowledge file and bad ones, written from the good one's text."""
    good = tmp_path / 'good.yaml'
    save_knowledge(good, PastKnowledge(a=(4, 3, 2, 1, 0, 1, 2, 3), b=(5,) * 8, c=(1,) * 8,
                                       provenance={'seeds': [1]}))
    text = good.read_text()
    assert '\nversion: 1\n' in text and '  5: {a: 0, b: 5, c: 1}\n' in text and '  4: {a: 1,' in text
    bad = {
        'truncated': text[:len(text) // 2],
        'version': text.replace('\nversion: 1\n', '\nversion: 3\n'),
        'negative': text.replace('  4: {a: 1,', '  4: {a: -1,'),
        'no_direction_5': text.replace('  5: {a: 0, b: 5, c: 1}\n', ''),
    }
    paths = {}
    for name, body in bad.items():
        paths[name] = tmp_path / f'{name}.yaml'
        paths[name].write_text(body)
    return good, paths


def _run_all(cmds, cwd, timeout=60):
    """Run the commands at once (each is a second of start-up); {key: CompletedProcess-like}."""
    procs = {k: subprocess.Popen([str(a) for a in c], cwd=cwd, env=helpers.ros_env(), stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
                                 start_new_session=True)
             for k, c in cmds.items()}
    out = {}
    for k, p in procs.items():
        try:
            stdout, stderr = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            stdout, stderr = p.communicate()
            stderr += f'\n(still running after {timeout} s)'
        out[k] = subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr)
    return out


def test_bad_knowledge_files_arguments_and_run_dirs_give_one_line(tmp_path):
    good, bad = _knowledge_files(tmp_path)
    assert load_knowledge(good)
    run_dir = tmp_path / 'run'
    run_inprocess(SwarmSpec(controller='random').with_world(seed=1, max_steps=50), out_dir=str(run_dir))
    corrupt = {}
    for name, damage in (('summary',
                          lambda d: (d / 'summary.json').write_text((run_dir / 'summary.json').read_text()[:40])),
                         ('npz', lambda d: (d / 'trajectories.npz').write_bytes(b'PK\x03\x04garbage')),
                         ('paper', lambda d: (d / 'protocol.json').write_text('{"runs": 2, "max_st'))):
        d = tmp_path / f'corrupt-{name}'
        d.mkdir()
        for f in run_dir.iterdir():
            if f.is_file():
                (d / f.name).write_bytes(f.read_bytes())
        damage(d)
        corrupt[name] = d
    robot = [helpers.exe('caepso_ros', 'robot'), '--ros-args', '-r', '__ns:=/robot_0', '-p', 'robot_id:=0']
    robots = [helpers.exe('caepso_ros', 'robots'), '--ros-args', '-p', 'robot_ids:=[0,1]']
    cases = {   # key: (command, words the line must hold)
        **{f'test-{k}': ([CAEPSO, 'test', '--knowledge', p, '--runs', 1, '--steps', 10], [p.name])
           for k, p in bad.items()},
        'run-truncated': ([CAEPSO, 'run', '--knowledge', bad['truncated'], '--steps', 10], ['truncated.yaml']),
        'robot-no-direction': (robot + ['-p', f'knowledge_file:={bad["no_direction_5"]}'], ['no_direction_5.yaml']),
        'robots-version': (robots + ['-p', f'knowledge_file:={bad["version"]}'], ['version.yaml', 'version']),
        'robots-bad-ids': (robots[:2] + ['-p', 'robot_ids:=[1,1]'], ['robot_ids']),
        'robot-inbox-limit': (robot + ['-p', 'inbox_limit:=0'], ['inbox_limit']),
        'run-robots-0': ([CAEPSO, 'run', '--robots', 0], ['--robots']),
        'run-loss': ([CAEPSO, 'run', '--radio-loss', 1.5], ['--radio-loss', '1.5']),
        'run-steps': ([CAEPSO, 'run', '--steps', 'many'], ['--steps', 'many']),
        'run-knowledge-dir': ([CAEPSO, 'run', '--knowledge', tmp_path], ['--knowledge']),
        'train-seeds': ([CAEPSO, 'train', '--seeds', '5-x', '--out', tmp_path / 'k.yaml'], ['seeds', '5-x']),
        'test-methods': ([CAEPSO, 'test', '--knowledge', good, '--methods', 'pso,foo'], ['foo']),
        'paper-no-out': ([CAEPSO, 'paper', '--runs', 1], ['--out']),
        'report-summary': ([CAEPSO, 'report', corrupt['summary']], ['corrupt-summary', 'summary.json']),
        'report-npz': ([CAEPSO, 'report', corrupt['npz']], ['corrupt-npz', 'trajectories.npz']),
        'report-paper': ([CAEPSO, 'report', corrupt['paper']], ['corrupt-paper']),
    }
    results = _run_all({k: c for k, (c, _) in cases.items()}, cwd=tmp_path)
    problems = []
    for key, (cmd, words) in cases.items():
        r = results[key]
        lines = r.stderr.strip().splitlines()
        if r.returncode not in (1, 2) or len(lines) != 1 or 'Traceback' in r.stderr + r.stdout \
                or not all(str(w) in lines[0] for w in words):
            problems.append(f'{key}: exit {r.returncode}, stderr {r.stderr!r}')
    assert not problems, '\n'.join(problems)
    assert results['report-summary'].returncode == 2
    assert not (tmp_path / 'runs').exists() and not (tmp_path / 'k.yaml').exists()   # nothing was started


@pytest.mark.long
def test_interrupted_training_leaves_the_existing_knowledge_file_intact(spawn, tmp_path):
    good, _ = _knowledge_files(tmp_path)
    before = good.read_bytes()
    # interrupted after its first run: 4 runs of 5,000 steps are far from done then (a run of 20,000
    # steps, 3-8 s of CPU, took 40 s in CI beside the 50-robot test)
    proc = spawn([CAEPSO, 'train', '--runs', 4, '--steps', 5000, '--jobs', 1, '--out', good, '--work', tmp_path / 'W'],
                 cwd=tmp_path, name='train')
    deadline = time.monotonic() + 120
    while not list((tmp_path / 'W').glob('runs/*/aepso/seed_*/summary.json')):
        assert proc.poll() is None, proc.output()
        assert time.monotonic() < deadline, 'no training run finished in 120 s'
        time.sleep(0.1)
    os.kill(proc.pid, signal.SIGTERM)
    assert wait_exit({'train': proc}, 30)['train'] == 143, proc.output()
    assert good.read_bytes() == before
    assert load_knowledge(good).provenance == {'seeds': [1]}
    assert not [p for p in tmp_path.iterdir() if p.name.startswith('.good.yaml')], 'a temporary file was left'
    assert 'Traceback' not in proc.output()
