"""`caepso test`: the CAEPSO testing phase with a knowledge file (and, with --methods, the others)."""
import os

from ..swarm import SwarmSpec
from .common import (UsageError, add_scheduler_arg, add_world_args, executor, path_arg, positive_int,
                     readable_file, seed_list)


HELP = 'CAEPSO testing phase'
DESCRIPTION = 'Run CAEPSO with a knowledge file (and, with --methods, the others).'


def add_arguments(parser):
    """The options of `caepso test`."""
    parser.add_argument('--knowledge', type=readable_file, required=True, help='past-knowledge file from caepso train')
    parser.add_argument('--runs', type=positive_int, default=20, help='testing runs per method (default 20)')
    parser.add_argument('--seeds', default=None, help='A-B or a,b,c (default 1001-(1000+RUNS))')
    add_world_args(parser)
    parser.add_argument('--methods', default=None,
                        help='comma-separated, of: random,linear,pso,aepso,caepso,caepso+pk,caepso+lk '
                             '(default: caepso+pk, or caepso+lk for a learned knowledge file)')
    parser.add_argument('--jobs', type=positive_int, default=max(1, (os.cpu_count() or 1)),
                        help='runs in parallel (default: the CPU count)')
    add_scheduler_arg(parser)
    parser.add_argument('--out', type=path_arg, default='runs/test',
                        help='directory for the testing runs (default runs/test)')


def main(a):
    """`caepso test`: runs of the chosen methods on a test set, with the mean rescued fraction and
    its 95 % CI."""
    from ..batch.experiment import METHODS, test
    from ..batch.paper import ci95
    if a.methods is None:
        from caepso_ros.knowledge_io import load_knowledge
        from caepso_ros.core.learned import LearnedKnowledge
        a.methods = 'caepso+lk' if isinstance(load_knowledge(a.knowledge), LearnedKnowledge) else 'caepso+pk'
    methods = tuple(m.strip() for m in a.methods.split(','))
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise UsageError(f'caepso test: unknown method {bad[0]!r} (choose from {", ".join(METHODS)})')
    seeds = seed_list(a.seeds, list(range(1001, 1001 + a.runs)))
    base = SwarmSpec().with_world(scenario=a.scenario, noise=a.noise, robots=a.robots, max_steps=a.steps)
    base.validate()
    from world_sim.core import capacity
    capacity.check(a.robots, 'inprocess', a.steps, who='caepso test')
    with executor(a) as jobs:
        res = test(base, seeds, a.knowledge, a.out, jobs, methods)
    for m, sums in res.items():
        mu, hw = ci95([100.0 * s['rescued'] / s['survivors'] for s in sums])
        print(f'{m:10s} rescued {mu:5.1f} % ± {hw:.1f} over {len(sums)} runs')
    return 0
