"""Engine benchmark: steps/s of whole runs, in-process per controller and distributed per robot count.

  . ./activate && python bench/bench_engines.py [--steps 20000] [--ros-steps 2000] [--ros-robots 5,10,20]

Prints one line per case. The in-process runs use the default world (20,000 steps at most, ending
early when no survivor is left, as a mission does); the ros runs start the world and one robot
process per robot over DDS (lockstep) and report the world's own steps/s, wall time of the
launcher.
"""
import argparse
import sys
import tempfile
import time

from launch_scripts.engines.inprocess import run_inprocess
from launch_scripts.swarm import SwarmSpec


def bench_inprocess(steps, seed, controllers):
    for c in controllers:
        spec = SwarmSpec(controller=c).with_world(seed=seed, max_steps=steps)
        t0 = time.perf_counter()
        s, _ = run_inprocess(spec)
        wall = time.perf_counter() - t0
        print(f'inprocess {c:7s}: {s["steps_run"]:6d} steps in {wall:6.2f} s = {s["steps_run"] / wall:7.0f} steps/s '
              f'(rescued {s["rescued"]}/{s["survivors"]})', flush=True)
    # a fixed 20,000-step run (no early end): the in-process figure of bench/README.md "Speed"
    spec = SwarmSpec(controller='caepso').with_world(seed=seed, max_steps=steps, end_when_done=False)
    t0 = time.perf_counter()
    s, _ = run_inprocess(spec)
    wall = time.perf_counter() - t0
    print(f'inprocess caepso, full {s["steps_run"]} steps (no early end): {wall:.2f} s = '
          f'{s["steps_run"] / wall:.0f} steps/s', flush=True)


def bench_ros(steps, seed, robot_counts, controller):
    from launch_scripts.engines.ros import run_ros
    for n in robot_counts:
        spec = SwarmSpec(controller=controller).with_world(seed=seed, robots=n, max_steps=steps,
                                                           end_when_done=False)
        out = tempfile.mkdtemp(prefix=f'bench-ros-{n}-')
        t0 = time.perf_counter()
        s = run_ros(spec, out)
        wall = time.perf_counter() - t0
        print(f'ros {controller} {n:3d} robots: {s["steps_run"]} steps, world {s["steps_per_s"]:6.0f} steps/s, '
              f'launcher wall {wall:6.1f} s (start-up and discovery included)', flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--steps', type=int, default=20000)
    ap.add_argument('--ros-steps', type=int, default=2000)
    ap.add_argument('--ros-robots', default='5,10,20')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--controllers', default='random,linear,pso,aepso,caepso')
    ap.add_argument('--skip-ros', action='store_true')
    a = ap.parse_args()
    bench_inprocess(a.steps, a.seed, a.controllers.split(','))
    if not a.skip_ros:
        bench_ros(a.ros_steps, a.seed, [int(n) for n in a.ros_robots.split(',')], 'caepso')
    return 0


if __name__ == '__main__':
    sys.exit(main())
