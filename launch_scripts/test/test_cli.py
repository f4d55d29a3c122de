"""The `caepso` command as installed (install/launch_scripts/lib/launch_scripts/caepso), run as a
user runs it: help, one-line usage errors (exit 2, no traceback), a short in-process mission, and
the training and testing phases on small batches, including the reuse of finished runs.
"""
import json
import re
import time

import pytest

from helpers import caepso, ok
from world_sim.core.config import WorldConfig
from caepso_ros.core.knowledge import PastKnowledge, counts_from_events, merge_counts
from caepso_ros.knowledge_io import dumps_knowledge, load_knowledge

pytestmark = pytest.mark.timeout(240)

SUBCOMMANDS = ('run', 'train', 'test', 'paper', 'sweep', 'report')
SUMMARY_KEYS = {'engine', 'controller', 'scenario', 'noise', 'seed', 'robots', 'steps_run', 'survivors',
                'rescued', 'eliminated', 'wall_s', 'steps_per_s'}
EVENT_KEYS = {'step', 'kind', 'robot_id', 'other_id', 'x', 'y', 'best_direction', 'positive', 'correct'}


# --------------------------------------------------------------------------- help and usage errors

@pytest.mark.parametrize('sub', ('',) + SUBCOMMANDS)
def test_help_exits_zero(tmp_path, sub):
    r = ok(caepso(*([sub] if sub else []), '--help', cwd=tmp_path))
    assert r.stdout.startswith('usage: caepso' + (f' {sub}' if sub else ''))
    if not sub:
        for name in SUBCOMMANDS:
            assert name in r.stdout


@pytest.mark.parametrize('args,named', [
    (['run', '--controller', 'bogus'], ['--controller', 'bogus']),
    (['run', '--seed', '-1'], ['--seed', '-1']),
    (['test', '--knowledge', '/nope'], ['--knowledge', '/nope']),
    (['train'], ['--out']),
    (['report', '{empty}'], ['not a run or paper directory']),
    # '' must not silently become the default directory (or the current one)
    (['run', '--out', ''], ['--out', 'empty']),
    (['train', '--out', ''], ['--out', 'empty']),
    (['train', '--out', 'k.yaml', '--work', ''], ['--work', 'empty']),
    (['test', '--knowledge', '{knowledge}', '--out', ''], ['--out', 'empty']),
    (['paper', '--out', ''], ['--out', 'empty']),
    # one seed rule for both engines, checked before anything starts
    (['run', '--seed', str(2 ** 63)], ['--seed', str(2 ** 63), str(2 ** 63 - 1)]),
    (['run', '--engine', 'ros', '--seed', str(2 ** 64 + 5)], ['--seed', str(2 ** 63 - 1)]),
    (['train', '--out', 'k.yaml', '--seeds', f'1,{2 ** 63}'], ['seed', str(2 ** 63 - 1)]),
    # a swarm the machine cannot hold, refused with the limit and why
    (['run', '--robots', '240000', '--steps', '1'], ['240000 robots', 'MB a robot', 'at most']),
    (['run', '--engine', 'ros', '--robots', '240000', '--steps', '1'], ['240000 robots', '80 MB a robot process']),
    (['test', '--knowledge', '{knowledge}', '--robots', '240000'], ['240000 robots', 'at most']),
], ids=['bad-controller', 'negative-seed', 'missing-knowledge', 'train-without-out', 'report-empty-dir',
        'run-out-empty', 'train-out-empty', 'train-work-empty', 'test-out-empty', 'paper-out-empty',
        'seed-2**63', 'ros-seed-2**64', 'train-seed-2**63', 'run-too-many-robots', 'ros-too-many-robots',
        'test-too-many-robots'])
def test_wrong_arguments_exit_2_with_one_line(tmp_path, args, named):
    empty = tmp_path / 'empty-dir'
    empty.mkdir()
    knowledge = tmp_path / 'k.yaml'
    knowledge.write_text(dumps_knowledge(PastKnowledge.empty()))
    t0 = time.monotonic()
    r = caepso(*[a.format(empty=empty, knowledge=knowledge) for a in args], cwd=tmp_path)
    assert time.monotonic() - t0 < 30, 'refused only after a long set-up'
    assert r.returncode == 2, r
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert 'Traceback' not in r.stderr + r.stdout
    assert lines[0].startswith('caepso')
    for word in named:
        assert word in lines[0], (word, lines[0])
    assert not (tmp_path / 'runs').exists()   # nothing was started


# --------------------------------------------------------------------------- one mission

def test_run_writes_its_output_directory(tmp_path):
    out = tmp_path / 'mission'
    r = ok(caepso('run', '--steps', 300, '--out', out, cwd=tmp_path))
    summary = json.loads((out / 'summary.json').read_text())
    assert SUMMARY_KEYS <= set(summary), SUMMARY_KEYS - set(summary)
    assert summary['engine'] == 'inprocess' and summary['controller'] == 'caepso'
    assert (summary['scenario'], summary['noise'], summary['seed'], summary['robots']) == \
        ('homogeneous', WorldConfig().noise, 1, 5)
    assert summary['steps_run'] == 300 and summary['survivors'] == 15
    assert summary['knowledge'] is True       # the bundled knowledge file by default
    assert summary['wall_s'] > 0 and summary['steps_per_s'] > 0
    events = [json.loads(line) for line in (out / 'events.jsonl').read_text().splitlines()]
    assert events and all(set(e) == EVENT_KEYS for e in events)
    assert sum(e['kind'] == 'rescued' for e in events) == summary['rescued']
    assert (out / 'trajectories.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert (out / 'trajectories.npz').exists()
    assert f'rescued {summary["rescued"]}/15' in r.stdout
    assert str(out) in r.stdout


# --------------------------------------------------------------------------- train and test

@pytest.fixture(scope='module')
def trained(tmp_path_factory):
    """`caepso train --runs 2 --steps 500` once for the module: (cwd, knowledge file, work dir, seconds)."""
    cwd = tmp_path_factory.mktemp('train')
    t0 = time.monotonic()
    r = ok(caepso('train', '--runs', 2, '--steps', 500, '--out', 'k.yaml', '--work', 'W', cwd=cwd))
    return cwd, cwd / 'k.yaml', cwd / 'W', time.monotonic() - t0, r


def test_train_writes_a_knowledge_file(trained):
    cwd, kfile, work, _, r = trained
    k = load_knowledge(kfile)
    assert k.provenance['seeds'] == [1, 2]
    assert k.provenance['controller'] == 'aepso' and k.provenance['runs'] == 2
    assert 'knowledge written to k.yaml' in r.stdout
    # the counts are those of the area choices of the two training runs
    runs = sorted(work.glob('runs/*/aepso/seed_*'))
    assert [p.name for p in runs] == ['seed_0001', 'seed_0002']
    total = PastKnowledge.empty()
    for run in runs:
        assert json.loads((run / 'summary.json').read_text())['steps_run'] == 500
        events = [json.loads(line) for line in (run / 'events.jsonl').read_text().splitlines()]
        total = merge_counts(total, counts_from_events(events))
    assert (k.a, k.b, k.c) == (total.a, total.b, total.c)
    assert sum(k.b) > 0


def test_train_rerun_reuses_the_runs(trained):
    cwd, kfile, work, first_s, _ = trained
    before = kfile.read_bytes()
    stamps = {p: p.stat().st_mtime_ns for p in work.rglob('*') if p.is_file()}
    t0 = time.monotonic()
    r = ok(caepso('train', '--runs', 2, '--steps', 500, '--out', 'k.yaml', '--work', 'W', cwd=cwd))
    again_s = time.monotonic() - t0
    assert kfile.read_bytes() == before
    assert {p: p.stat().st_mtime_ns for p in work.rglob('*') if p.is_file()} == stamps  # no run redone
    assert 'training:' not in r.stderr       # the progress line only counts new runs
    assert again_s < first_s, (again_s, first_s)


def test_test_phase_prints_a_rescue_line(trained, tmp_path):
    _, kfile, _, _, _ = trained
    r = ok(caepso('test', '--knowledge', kfile, '--runs', 2, '--steps', 500, '--out', 'T', cwd=tmp_path))
    lines = [line for line in r.stdout.splitlines() if line.strip()]
    assert len(lines) == 1, r.stdout
    m = re.fullmatch(r'caepso\+pk\s+rescued\s+([0-9.]+) % ± ([0-9.]+) over 2 runs', lines[0])
    assert m, lines[0]
    runs = sorted((tmp_path / 'T').glob('runs/*/caepso+pk/seed_*'))
    assert [p.name for p in runs] == ['seed_1001', 'seed_1002']
    sums = [json.loads((p / 'summary.json').read_text()) for p in runs]
    assert all(s['knowledge'] for s in sums)
    mean = sum(100.0 * s['rescued'] / s['survivors'] for s in sums) / 2
    assert float(m.group(1)) == pytest.approx(mean, abs=0.05)
