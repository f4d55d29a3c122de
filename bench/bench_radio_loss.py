"""Rescue rate under radio loss: CAEPSO with the bundled past knowledge at 0, 10 and 30 % loss.

  . ./activate && python bench/bench_radio_loss.py [--seeds 1001-1020] [--loss 0,0.1,0.3] [--jobs 2]

Each run is the in-process engine, which gives the distributed run's events exactly for the same
seed and loss (launch_scripts/test/test_faults.py proves it at 30 % loss), at a fraction of the time. Prints,
per loss level, the rescued % (mean and 95 % CI over the seeds), eliminated survivors, radio
copies sent / lost / delivered and mean steps.
"""
import argparse
import os
import sys
import tempfile

from launch_scripts.batch import experiment
from launch_scripts.knowledge_files import PAST_KNOWLEDGE, bundled_knowledge
from launch_scripts.batch.experiment import parse_seeds
from launch_scripts.batch.paper import ci95
from launch_scripts.swarm import SwarmSpec


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seeds', default='1001-1020')
    ap.add_argument('--loss', default='0,0.1,0.3')
    ap.add_argument('--jobs', type=int, default=2)
    a = ap.parse_args()
    seeds = parse_seeds(a.seeds)
    knowledge = bundled_knowledge(PAST_KNOWLEDGE)   # caepso+pk: the paper's kind
    root = tempfile.mkdtemp(prefix='bench-loss-')
    for loss in (float(x) for x in a.loss.split(',')):
        base = SwarmSpec().with_world(radio_loss=loss)
        tasks = [experiment.make_task('caepso+pk', base, s, knowledge) for s in seeds]
        res = experiment.run_batch(tasks, os.path.join(root, f'loss-{loss:.2f}'), a.jobs, label=f'loss {loss:.0%}')
        runs = [res[t.key] for t in tasks]
        rescued = [100.0 * r['rescued'] / r['survivors'] for r in runs]
        m, ci = ci95(rescued)
        radio = {k: sum(r['radio'][k] for r in runs) for k in ('sent', 'lost', 'delivered')}
        print(f'radio loss {loss:4.0%}: rescued {m:5.1f} +- {ci:4.1f} % over {len(runs)} runs, '
              f'eliminated {sum(r["eliminated"] for r in runs) / len(runs):.1f}, '
              f'steps {sum(r["steps_run"] for r in runs) / len(runs):.0f}, '
              f'radio copies lost {radio["lost"]} of {radio["lost"] + radio["delivered"]}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
