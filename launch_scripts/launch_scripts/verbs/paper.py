"""`caepso paper`: the whole protocol of SPEC 5 -> results.md and figures."""
import os
import time

from .common import add_scheduler_arg, executor, path_arg, positive_int


HELP = 'the whole protocol of SPEC 5'
DESCRIPTION = 'Training, the four test sets and the recomputed-noise set; writes DIR/results.md.'


def add_arguments(parser):
    """The options of `caepso paper`."""
    parser.add_argument('--runs', type=positive_int, default=20, help='runs per method and set (default 20)')
    parser.add_argument('--jobs', type=positive_int, default=max(1, (os.cpu_count() or 1)),
                        help='runs in parallel (default: the CPU count)')
    parser.add_argument('--engine', choices=('inprocess', 'ros'), default='inprocess',
                        help='inprocess (default), or ros: every run a distributed mission (same results, '
                             'some 15 times slower; runs of the two engines are kept apart)')
    parser.add_argument('--steps', type=positive_int, default=20000, help='maximum steps per run (default 20000)')
    parser.add_argument('--sets', default=None, metavar='A,B',
                        help='only these testing sets (names as in results.md, e.g. '
                             'homogeneous-new,shift-noise-weights); default: all')
    parser.add_argument('--out', type=path_arg, required=True,
                        help='protocol directory (runs/, results.md, figures/); a rerun resumes')
    add_scheduler_arg(parser)


def main(a):
    """`caepso paper`: the whole protocol of SPEC 5 (training, test sets), results.md printed and
    written."""
    from ..batch.paper import protocol, run_paper, select_sets
    select_sets(protocol(a.runs, max_steps=a.steps)[1], a.sets)   # an unknown set: one line, before anything runs
    t0 = time.monotonic()
    with executor(a) as jobs:
        text = run_paper(os.path.abspath(a.out), a.runs, jobs, a.steps, engine=a.engine, sets=a.sets)
    print(text)
    print(f'caepso paper: {time.monotonic() - t0:.0f} s; results in {a.out}/results.md')
    return 0
