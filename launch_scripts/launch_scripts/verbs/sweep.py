"""`caepso sweep`: runs over a grid of world/robot parameters -> sweep.md, sweep.csv, figures."""
import os
import sys
import time

from .common import add_scheduler_arg, executor, path_arg, positive_int, readable_file


HELP = 'runs over a grid of world/robot parameters x methods x seeds'
DESCRIPTION = ('Run every point of SPEC (YAML: methods, seeds, base, grid or points; README "Sweeps and clusters"); '
               'writes DIR/sweep.md, sweep.csv, figures/.')


def add_arguments(parser):
    """The options of `caepso sweep`."""
    parser.add_argument('spec', type=readable_file, help='sweep YAML file (examples in launch_scripts/sweeps/)')
    parser.add_argument('--out', type=path_arg, required=True,
                        help='sweep directory (points/, sweep.md ...); a rerun resumes')
    parser.add_argument('--seeds', default=None, help="A-B or a,b,c: these seeds instead of the file's (a smaller try)")
    parser.add_argument('--jobs', type=positive_int, default=max(1, (os.cpu_count() or 1)),
                        help='runs in parallel (default: the CPU count)')
    add_scheduler_arg(parser)


def main(a):
    """`caepso sweep`: every point of a sweep file by every method and seed, then sweep.md,
    sweep.csv and the figures."""
    from ..batch.sweep import load_sweep, run_sweep
    sweep = load_sweep(a.spec, a.seeds)   # the whole file checked before anything runs (one line, exit 2)
    t0 = time.monotonic()
    with executor(a) as jobs:
        print(f'caepso sweep: {len(sweep.points)} points x {len(sweep.methods)} methods x {len(sweep.seeds)} seeds '
              f'on {jobs.describe()}', file=sys.stderr, flush=True)
        text = run_sweep(sweep, os.path.abspath(a.out), jobs)
    print(text)
    print(f'caepso sweep: {time.monotonic() - t0:.0f} s; results in {a.out}/sweep.md, sweep.csv, figures/')
    return 0
