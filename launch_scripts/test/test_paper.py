"""`caepso paper` end to end on a small protocol: every set and method reported, a rerun resumes
without running anything again, `caepso report` redraws the same page, and (long) the whole
protocol by the distributed engine gives the in-process report's numbers.
"""
import json
import re

import pytest

from test_cli import caepso, ok

pytestmark = pytest.mark.timeout(600)

STEPS = 300       # short runs: some survivors are found, none is eliminated before step 5000


def table_rows(text):
    """{(set, method label): the row's cells after the label} of a results.md."""
    rows, section = {}, None
    for line in text.splitlines():
        if line.startswith('## '):
            section = line[3:].split(' (')[0]
        elif line.startswith('| ') and not line.startswith('| method') and section:
            cells = [c.strip() for c in line.strip('|').split('|')]
            rows[section, cells[0]] = cells[1:]
    return rows


def summaries(out):
    return {str(p.relative_to(out)): p.stat().st_mtime_ns for p in out.glob('runs/*/*/seed_*/summary.json')}


# the distributed engine on a few sets only (each run is a world and 5 robot processes): the main
# pair of each scenario and a shift set with per-run world changes
ROS_SETS = 'homogeneous-new,heterogeneous-new,shift-noise-weights'


def run_small_paper(tmp_path, engine, jobs=2, sets=None):
    out = tmp_path / f'paper-{engine}'
    extra = ('--sets', sets) if sets else ()
    r = ok(caepso('paper', '--runs', 1, '--steps', STEPS, '--jobs', jobs, '--engine', engine, '--out', out,
                  *extra, cwd=tmp_path, timeout=560))
    return out, r


@pytest.mark.timeout(1800)   # three protocol commands of up to 560 s each on a loaded machine
def test_small_paper_reports_every_set_resumes_and_redraws(tmp_path):
    out, r = run_small_paper(tmp_path, 'inprocess')
    proto = json.loads((out / 'protocol.json').read_text())
    assert proto['engine'] == 'inprocess' and proto['runs'] == 1 and proto['max_steps'] == STEPS
    text = (out / 'results.md').read_text()
    assert r.stdout.startswith(text)            # what it printed is the page it wrote
    rows = table_rows(text)
    for name, s in proto['sets'].items():
        assert len([k for k in rows if k[0] == name]) == len(s['methods']), (name, rows.keys())
    assert not [k for k, cells in rows.items() if 'not run yet' in cells[0] or ' of ' in k[1]], rows
    for name in proto['sets']:
        assert (out / 'figures' / f'rescues-{name}.png').stat().st_size > 1000
    assert (out / 'figures' / 'trajectories.png').stat().st_size > 1000
    for scen in ('homogeneous', 'heterogeneous'):
        assert 'Past knowledge, ' + scen in text and (out / f'knowledge-{scen}.yaml').exists()
        assert 'Learned knowledge, ' + scen in text and (out / f'learned-{scen}.yaml').exists()
        assert (out / 'figures' / f'learned-weights-{scen}.png').stat().st_size > 1000
    # the learned method is in every set of the protocol's main four
    for name in ('homogeneous-same', 'homogeneous-new', 'heterogeneous-same', 'heterogeneous-new'):
        assert (name, 'CAEPSO + learned knowledge') in rows

    before = summaries(out)
    assert len(before) >= 30
    # (a rerun redraws every figure of the report: minutes on a loaded machine)
    r2 = ok(caepso('paper', '--runs', 1, '--steps', STEPS, '--jobs', 2, '--out', out, cwd=tmp_path, timeout=560))
    assert summaries(out) == before, 'a rerun of a finished protocol ran something again'
    assert (out / 'results.md').read_text() == text
    (out / 'results.md').unlink()
    ok(caepso('report', out, cwd=tmp_path, timeout=560))
    assert (out / 'results.md').read_text() == text
    assert 'caepso paper:' in r2.stdout


@pytest.mark.long
def test_paper_by_the_ros_engine_gives_the_in_process_numbers(tmp_path):
    ros, _ = run_small_paper(tmp_path, 'ros', sets=ROS_SETS)
    inproc, _ = run_small_paper(tmp_path, 'inprocess', sets=ROS_SETS)
    assert set(json.loads((ros / 'protocol.json').read_text())['sets']) == set(ROS_SETS.split(','))
    assert json.loads((ros / 'protocol.json').read_text())['engine'] == 'ros'
    runs = list(ros.glob('runs/*/*/seed_*/summary.json'))
    assert runs and all(re.search(r'-ros/', str(p)) for p in runs)
    assert {json.loads(p.read_text())['engine'] for p in runs} == {'ros'}
    # a batch's distributed run: its five robots nodes of one process (experiment.batch_layout)
    assert {json.loads(p.read_text())['robots_per_process'] for p in runs} == {5}
    assert all((p.parent / 'logs' / 'robots_0-4.log').exists() for p in runs)
    a, b = table_rows((ros / 'results.md').read_text()), table_rows((inproc / 'results.md').read_text())
    assert a.keys() == b.keys()
    for k in a:
        # rescued, eliminated, mapped, collisions, steps, messages, help: everything but the paper column
        assert a[k][:1] + a[k][2:] == b[k][:1] + b[k][2:], k
    for scen in ('homogeneous', 'heterogeneous'):
        counts = [re.findall(r'^  [1-8]: .*$', (d / name).read_text(), re.M)
                  for d, name in ((ros, f'knowledge-{scen}-ros.yaml'), (inproc, f'knowledge-{scen}.yaml'))]
        assert counts[0] == counts[1] and len(counts[0]) == 8


def test_an_unknown_set_is_one_line_and_runs_nothing(tmp_path):
    r = caepso('paper', '--runs', 1, '--sets', 'homogeneous-new,no-such-set', '--out', tmp_path / 'p', cwd=tmp_path)
    assert r.returncode == 2, r
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "'no-such-set'" in lines[0] and 'homogeneous-new' in lines[0], r.stderr
    assert not (tmp_path / 'p').exists()
