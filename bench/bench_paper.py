"""Wall time of `caepso paper`: the whole protocol, or a few runs per set scaled to 20.

  . ./activate && python bench/bench_paper.py [--runs 2 | --full] [--jobs 2] [--steps 20000] [--out DIR]

--full runs the protocol exactly as `caepso paper` does by default (every set its own number of
runs), in an empty directory, and prints its wall time: the last figure of bench/README.md "Speed". With --runs K the
protocol's size is linear in K, so the wall time times 20 / K estimates it; roughly: the first K
seeds of a set stand for all of them (the committed docs/results run took a sum of per-run wall
times the script also prints, for comparison, when given --compare DIR).
It also prints where the time goes: per method, runs, steps and microseconds per step.
"""
import argparse
import collections
import glob
import json
import os
import subprocess
import sys
import tempfile
import time


def per_method(root):
    """{method: (runs, steps, summed wall_s)} over the run directories under root."""
    acc = collections.defaultdict(lambda: [0, 0, 0.0])
    for f in glob.glob(os.path.join(root, 'runs', '*', '*', 'seed_*', 'summary.json')):
        with open(f) as fh:
            s = json.load(fh)
        m = f.split(os.sep)[-3]
        acc[m][0] += 1
        acc[m][1] += s['steps_run']
        acc[m][2] += s['wall_s']
    return acc


def print_methods(acc, title):
    print(title)
    total = sum(v[2] for v in acc.values())
    for m in sorted(acc):
        runs, steps, wall = acc[m]
        print(f'  {m:30s} {runs:4d} runs {steps / max(runs, 1):8.0f} steps/run '
              f'{1e6 * wall / max(steps, 1):6.0f} us/step '
              f'{wall:7.1f} s ({100 * wall / total:4.1f} %)')
    print(f'  sum of run wall times: {total:.0f} s')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=2)
    ap.add_argument('--full', action='store_true', help="the default protocol (caepso paper's own runs per set)")
    ap.add_argument('--out', default=None, help='the paper directory (default: a new temporary one); must be empty')
    ap.add_argument('--jobs', type=int, default=2)
    ap.add_argument('--steps', type=int, default=20000)
    ap.add_argument('--compare', default=None, help='a finished paper directory to summarise too')
    a = ap.parse_args()
    out = a.out or tempfile.mkdtemp(prefix='bench-paper-')
    if os.path.isdir(out) and os.listdir(out):
        print(f'bench_paper: {out} is not empty (cached runs would not be timed)', file=sys.stderr)
        return 2
    runs = [] if a.full else ['--runs', str(a.runs)]
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    subprocess.run(['caepso', 'paper', *runs, '--jobs', str(a.jobs), '--steps', str(a.steps), '--out', out],
                   check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    acc = per_method(out)
    n = sum(v[0] for v in acc.values())
    loads = f'load average {load0:.1f} at the start, {os.getloadavg()[1]:.1f} over the last 5 min'
    if a.full:
        print(f'caepso paper --jobs {a.jobs} (the full protocol): {n} runs in {wall:.0f} s wall '
              f'({wall / 60:.1f} min); {loads}')
    else:
        print(f'caepso paper --runs {a.runs} --jobs {a.jobs}: {n} runs in {wall:.0f} s wall '
              f'({wall / 60:.1f} min); scaled to --runs 20: ~{wall * 20 / a.runs / 60:.0f} min; {loads}')
    print_methods(acc, f'where the time goes ({"full" if a.full else f"--runs {a.runs}"}, {out}):')
    if a.compare:
        print_methods(per_method(a.compare), f'the finished protocol in {a.compare}:')
    return 0


if __name__ == '__main__':
    sys.exit(main())
