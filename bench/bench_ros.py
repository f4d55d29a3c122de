"""Distributed (`ros`) engine against the raw DDS barrier, and its speed over a long mission.

  . ./activate && python bench/bench_ros.py [--robots 5,10,20,50] [--steps 3000] [--per-process 10]
        [--batch-layout] [--segments 20000] [--skip-sizes] [--skip-segments]

1. For each swarm size: a CAEPSO mission (lockstep, no early end) of --steps steps (fewer for
   large swarms, see STEPS), the world's steps/s; then, right after it in the same run, the raw
   rclpy lockstep barrier (bench/barrier.py: a world and one process per robot exchanging
   std_msgs/UInt64, EventsExecutor) for as many robots, and the ratio engine / barrier. At 50
   robots the engine runs --per-process robot nodes per process (the barrier one process per
   robot, as at every size: it is the transport's limit, not a layout). --batch-layout: each size
   also with the whole swarm in one `robots` process, the layout of a batch's distributed runs.
2. Segment rates: a 20,000-step (--segments) 5-robot mission with end_when_done off, steps/s of
   each 2,000-step segment, from the write times of the world's progress.json (written every
   status_period = 100 steps), and the last segment against the first.
The load average is printed with every figure: other processes on the machine change them.
"""
import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
from dataclasses import replace

from launch_scripts.engines.ros import run_ros
from launch_scripts.processes import DomainLease
from launch_scripts.swarm import SwarmSpec

HERE = os.path.dirname(os.path.abspath(__file__))
STEPS = {5: 3000, 10: 2000, 20: 1000, 50: 400}
SEGMENT = 2000


def load():
    return '/'.join(f'{v:.1f}' for v in os.getloadavg())


def spec_for(robots, steps, per_process=1, seed=1):
    spec = SwarmSpec(controller='caepso').with_world(seed=seed, robots=robots, max_steps=steps, end_when_done=False)
    return replace(spec, robots_per_process=per_process)


def barrier(robots, seconds):
    """steps/s of bench/barrier.py (its last output line), or None if it failed."""
    # a private domain, as the engine's runs get: another barrier or a test on the machine must
    # not answer this one's steps
    with DomainLease() as lease:
        # its own session: on a timeout the barrier's robot processes go with it (they stop only
        # once they see their parent gone, and a loaded machine left some running for minutes)
        proc = subprocess.Popen([sys.executable, os.path.join(HERE, 'barrier.py'), 'world', str(robots), str(seconds)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                                env=dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id),
                                         ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'))
        try:
            # barrier.py gives its robots 3 s each to join, then runs `seconds`
            out, err = proc.communicate(timeout=seconds + max(30, 3 * robots) + 60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            print(f'barrier {robots}: no figure (timed out)', flush=True)
            return None
    try:
        return float(out.strip().splitlines()[-1])
    except (IndexError, ValueError):
        print(f'barrier {robots}: failed ({out.strip()[-200:]} {err.strip()[-300:]})', flush=True)
        return None


def bench_sizes(sizes, steps, per_process, seconds, env=None, batch=False):
    """batch: each size also in a batch's layout (experiment.batch_layout: the swarm in one robots
    process), measured against the same barrier."""
    print('robots  processes  steps   ros steps/s   barrier steps/s   ratio   load (1/5/15 min)', flush=True)
    for n in sizes:
        ks = [per_process if n >= 50 else 1] + ([n] if batch and n > 1 else [])
        rates = []
        for k in ks:
            s = run_ros(spec_for(n, steps.get(n, 400), k), tempfile.mkdtemp(prefix=f'bench-ros-{n}-'), timeout=1800,
                        extra_env=env)
            rates.append((k, s))
        b = barrier(n, seconds)
        for k, s in rates:
            ratio = f'{s["steps_per_s"] / b:5.2f}' if b else '  -  '
            print(f'{n:6d}  {1 + -(-n // k):9d}  {s["steps_run"]:5d}  {s["steps_per_s"]:12.1f}  '
                  f'{b or 0:16.1f}   {ratio}   {load()}', flush=True)


class ProgressWatch(threading.Thread):
    """(step, write time) of each progress.json the world writes, by polling its mtime."""

    def __init__(self, path, period=0.02):
        super().__init__(daemon=True)
        self.path, self.period = path, period
        self.points = {}
        self.stop = threading.Event()

    def run(self):
        """Poll progress.json until stopped, recording (step, write time) of every new version."""
        last = None
        while not self.stop.is_set():
            try:
                st = os.stat(self.path)
                if st.st_mtime_ns != last:
                    with open(self.path) as f:
                        step = json.load(f)['step']
                    last = st.st_mtime_ns
                    self.points.setdefault(step, st.st_mtime_ns / 1e9)
            except (OSError, ValueError, KeyError):
                pass
            self.stop.wait(self.period)


def segment_rates(points, total, seg=SEGMENT):
    """steps/s of each seg-step segment [k*seg, (k+1)*seg), from {step: time} at the boundaries."""
    rates = []
    for a in range(0, total, seg):
        b = a + seg
        if a in points and b in points and points[b] > points[a]:
            rates.append(seg / (points[b] - points[a]))
        else:
            rates.append(None)
    return rates


def bench_segments(steps, robots=5, per_process=1, label='', env=None):
    out = tempfile.mkdtemp(prefix='bench-ros-seg-')
    watch = ProgressWatch(os.path.join(out, 'progress.json'))
    watch.start()
    try:
        s = run_ros(spec_for(robots, steps, per_process), out, timeout=3600, extra_env=env)
    finally:
        watch.stop.set()
        watch.join()
    # the end of the run is written as progress too (step == steps): the last boundary
    rates = segment_rates(watch.points, steps)
    shown = ', '.join('-' if r is None else f'{r:.0f}' for r in rates)
    known = [r for r in rates if r is not None]
    drift = f'{100 * (known[-1] / known[0] - 1):+.0f} %' if len(known) >= 2 else '-'
    print(f'segment rates{label}, {robots} robots, {s["steps_run"]} steps ({s["steps_per_s"]:.0f} steps/s overall), '
          f'steps/s per {SEGMENT} steps: {shown}; last vs first {drift}; load {load()}', flush=True)
    return rates, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--robots', default='5,10,20,50')
    ap.add_argument('--steps', type=int, default=None, help='steps per size (default: STEPS by size)')
    ap.add_argument('--per-process', type=int, default=10, help='robot nodes per process at 50 robots and more')
    ap.add_argument('--barrier-seconds', type=float, default=10.0)
    ap.add_argument('--segments', type=int, default=20000, help='steps of the segment-rate mission')
    ap.add_argument('--batch-layout', action='store_true',
                    help="each size also with the whole swarm in one robots process (a batch's layout)")
    ap.add_argument('--skip-sizes', action='store_true')
    ap.add_argument('--skip-segments', action='store_true')
    a = ap.parse_args()
    if not a.skip_sizes:
        steps = {n: a.steps for n in STEPS} if a.steps else STEPS
        bench_sizes([int(n) for n in a.robots.split(',')], steps, a.per_process, a.barrier_seconds,
                    batch=a.batch_layout)
    if not a.skip_segments:
        bench_segments(a.segments)
    return 0


if __name__ == '__main__':
    sys.exit(main())
