"""CPU time of one in-process CAEPSO mission, the least of several runs: the figure to compare two
versions of the code back to back on a noisy machine (wall time moves with the neighbours; the
least CPU time of a few runs much less).

  . ./activate && python bench/bench_inprocess_cpu.py [--steps 8000] [--runs 5]

To compare with another version, run it from that version's checkout (its own `make build`),
right before or after this one.
"""
import argparse
import time

from launch_scripts.engines.inprocess import run_inprocess
from launch_scripts.swarm import SwarmSpec


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--steps', type=int, default=8000)
    ap.add_argument('--runs', type=int, default=5)
    ap.add_argument('--seed', type=int, default=1)
    a = ap.parse_args()
    spec = SwarmSpec(controller='caepso').with_world(seed=a.seed, max_steps=a.steps, end_when_done=False)
    times = []
    for _ in range(a.runs):
        t0 = time.process_time()
        run_inprocess(spec)
        times.append(time.process_time() - t0)
    print(f'in-process caepso, {a.steps} steps, no early end: least CPU {min(times):.2f} s of {a.runs} runs '
          f'(all: {", ".join(f"{t:.2f}" for t in times)})')


if __name__ == '__main__':
    main()
