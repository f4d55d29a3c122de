"""`caepso train`: the AEPSO training phase -> a past-knowledge YAML (SPEC 4.4.1), or with --learned
the learned knowledge (SPEC 4.5)."""
import os

from ..swarm import SwarmSpec
from .common import add_scheduler_arg, add_world_args, executor, path_arg, positive_int, seed_list


HELP = 'AEPSO training phase -> knowledge file'
DESCRIPTION = 'Run AEPSO on the training seeds and count its area choices (SPEC 4.4.1).'


def add_arguments(parser):
    """The options of `caepso train`."""
    parser.add_argument('--runs', type=positive_int, default=20, help='training runs (default 20)')
    parser.add_argument('--seeds', default=None, help='A-B or a,b,c (default 1-RUNS)')
    add_world_args(parser)
    parser.add_argument('--jobs', type=positive_int, default=max(1, (os.cpu_count() or 1)),
                        help='runs in parallel (default: the CPU count)')
    add_scheduler_arg(parser)
    parser.add_argument('--work', type=path_arg, default='runs/train', help='directory for the training runs')
    parser.add_argument('--out', type=path_arg, required=True, help='knowledge YAML to write')
    parser.add_argument('--learned', action='store_true',
                        help='fit the learned knowledge (SPEC 4.5: a model of the noise, from the training '
                             'worlds; no runs) instead of counting AEPSO area choices')


def main(a):
    """`caepso train`: the training runs (AEPSO, SPEC 5.2) and the past-knowledge file counted from
    them, or, with --learned, learned knowledge fitted on training worlds."""
    from ..batch.experiment import train
    from caepso_ros.core.knowledge import as_table
    seeds = seed_list(a.seeds, list(range(1, a.runs + 1)))
    base = SwarmSpec().with_world(scenario=a.scenario, noise=a.noise, robots=a.robots, max_steps=a.steps)
    base.validate()
    if a.learned:
        from ..batch.experiment import SOFTWARE
        from ..batch.learning import train_learned
        k = train_learned(base.world, seeds, a.out, SOFTWARE)
        q = k.quality['held_out']
        print(f'learned knowledge fitted on {len(seeds)} training worlds: on {q["maps"]} held-out worlds '
              f'top-K precision {q["precision_at_k"]:.3f}, at threshold {k.threshold:.3f} precision '
              f'{q["precision"]:.3f}, recall {q["recall"]:.3f}')
        print(f'knowledge written to {a.out}')
        return 0
    from world_sim.core import capacity
    capacity.check(a.robots, 'inprocess', a.steps, who='caepso train')
    with executor(a) as jobs:
        k = train(base, seeds, a.out, a.work, jobs)
    print(as_table(k))
    print(f'knowledge written to {a.out}')
    return 0
