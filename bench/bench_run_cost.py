"""What one distributed run costs besides its steps: the start, the end, and every process's CPU.

  . ./activate && python bench/bench_run_cost.py [--steps 1,2000] [--robots 5] [--runs 2]

Starts the processes of a CAEPSO run the way run_ros does (process_list, a private domain), once
with one process per robot and once in a batch's layout (experiment.batch_layout: the whole swarm
in one `robots` process), and prints for each: the seconds from the start to the world's "all
robots joined" line, the run itself (to its "run finished" line), how long after that the last
process exited, and the CPU (user + system, os.wait4) of every process. A 1-step run is the
cost of starting and stopping a swarm.
"""
import argparse
import os
import re
import sys
import tempfile
import time

from launch_scripts.batch.experiment import batch_layout
from launch_scripts.processes import DomainLease, command_line, start, stop_all
from launch_scripts.swarm import SwarmSpec, process_list


def stamp(text, pattern):
    """The ROS log time stamp (s) of the first line matching pattern."""
    return float(re.search(r'\[(\d+\.\d+)\] \[world\]: ' + pattern, text).group(1))


def one_run(spec):
    """(joined after s, run s, last exit after the finish s, {process: CPU s})."""
    out = tempfile.mkdtemp(prefix='bench-run-cost-')
    log_dir = os.path.join(out, 'logs')
    os.makedirs(log_dir)
    with DomainLease() as lease:
        env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id), ROS_LOG_DIR=log_dir, PYTHONUNBUFFERED='1',
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        t0 = time.time()
        procs = {ps.name: start(command_line(ps), env, os.path.join(log_dir, f'{ps.name}.log'))
                 for ps in process_list(spec, output_dir=out)}
        ends, cpu = {}, {}
        try:
            while len(ends) < len(procs) and time.time() - t0 < 300:
                for name, p in procs.items():
                    if name not in ends:
                        pid, _, usage = os.wait4(p.pid, os.WNOHANG)
                        if pid == p.pid:
                            ends[name], cpu[name] = time.time(), usage.ru_utime + usage.ru_stime
                            p.returncode = 0      # reaped here: Popen must not wait for it again
                time.sleep(0.005)
        finally:
            stop_all([p for name, p in procs.items() if name not in ends])
    with open(os.path.join(log_dir, 'world.log')) as f:
        text = f.read()
    joined, finished = stamp(text, r'all \d+ robots joined'), stamp(text, r'run finished')
    return joined - t0, finished - joined, max(ends.values()) - finished, cpu


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--steps', default='1,2000')
    ap.add_argument('--robots', type=int, default=5)
    ap.add_argument('--runs', type=int, default=2)
    a = ap.parse_args()
    base = SwarmSpec(controller='caepso')
    for steps in (int(s) for s in a.steps.split(',')):
        for _ in range(a.runs):
            for layout, make in (('a process per robot', lambda s: s), ('one robots process', batch_layout)):
                spec = make(base.with_world(seed=1, robots=a.robots, max_steps=steps))
                joined, run, end, cpu = one_run(spec)
                print(f'{steps:5d} steps, {layout:20s}: joined after {joined:.2f} s, run {run:.2f} s, last exit '
                      f'{end:.2f} s after the finish; CPU {sum(cpu.values()):.2f} s (world {cpu["world"]:.2f}, '
                      f'robots {sum(v for k, v in cpu.items() if k != "world"):.2f})', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
