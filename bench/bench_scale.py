"""Scale benchmark of the distributed system: speed and memory by swarm size, dead-robot detection,
memory over a long run.

  . ./activate && python bench/bench_scale.py [--robots 5,10,20,50] [--per-process 5]
        [--long-steps 20000] [--skip-sizes] [--skip-detect] [--skip-long]

1. For each swarm size, a CAEPSO mission of a few hundred to a few thousand steps with one robot
   process per robot, then with --per-process robot nodes per `robots` process: the world's
   steps/s, and the peak memory (VmHWM, sampled from /proc every 0.5 s) of all processes summed,
   of the world, and per robot ((sum - world) / robots).
2. Dead-robot detection: a robot SIGKILLed mid-run, wall time and steps from the kill to the
   world's robot_lost: with the default timeouts (5 s x 10) and the process check
   (gone_check_after 1 s), and by the deadlines alone (1.0 s x 5, check off: a robot on another
   host); then a robot SIGSTOPped for 20 s with the defaults: late steps, and whether it was lost.
3. Memory over a long run (--long-steps, 20,000 by default, 5 robots, no early end): VmRSS of the
   world and of robot 0 every 2 s; flat means the last sample is within 10 % of the one taken at
   20 % of the run (samples from the first step to before the final output is written).
Processes are found by an environment marker, so nothing else on the machine is measured.
"""
import argparse
import json
import os
import re
import signal
import sys
import tempfile
import threading
import time
import uuid
from dataclasses import replace

from launch_scripts.engines.ros import run_ros
from launch_scripts.swarm import SwarmSpec

STEPS = {5: 3000, 10: 1500, 20: 800, 50: 300}


def _read(path):
    try:
        with open(path, 'rb') as f:
            return f.read()
    except OSError:
        return None


def marked(marker):
    """{pid: role} of the live processes carrying the marker: world, robot or robots."""
    out = {}
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        env = _read(f'/proc/{entry}/environ')
        if env is None or marker.encode() not in env:
            continue
        # the executables are Python scripts: argv is [python, <prefix>/lib/<pkg>/<exe>, ...]
        for arg in (_read(f'/proc/{entry}/cmdline') or b'').split(b'\0')[:3]:
            arg = arg.decode(errors='replace')
            if '/lib/' in arg and os.path.basename(arg) in ('world', 'robot', 'robots'):
                out[int(entry)] = os.path.basename(arg)
                break
    return out


def vm(pid, key):
    text = _read(f'/proc/{pid}/status')
    if text is None:
        return None
    for line in text.decode().splitlines():
        if line.startswith(key + ':'):
            return int(line.split()[1])
    return None


class Sampler(threading.Thread):
    """Samples VmHWM (peak) and VmRSS of the marked processes until stopped."""

    def __init__(self, marker, period=0.5, progress=None):
        super().__init__(daemon=True)
        self.marker, self.period, self.progress = marker, period, progress
        self.steps = []       # the world's progress step of each sample (-1: unknown)
        self.peak = {}        # pid -> (role, highest VmHWM seen)
        self.rss = []         # (seconds, {pid: (role, VmRSS)})
        self.stop = threading.Event()
        self.t0 = time.monotonic()

    def _step(self):
        try:
            with open(self.progress) as f:
                return json.load(f)['step']
        except (TypeError, OSError, ValueError, KeyError):
            return -1

    def run(self):
        """Sample the marked processes' memory (VmHWM, VmRSS) and the world's step every period
        until stopped."""
        while not self.stop.is_set():
            sample = {}
            for pid, role in marked(self.marker).items():
                hwm, rss = vm(pid, 'VmHWM'), vm(pid, 'VmRSS')
                if hwm is not None:
                    self.peak[pid] = (role, max(hwm, self.peak.get(pid, (role, 0))[1]))
                if rss is not None:
                    sample[pid] = (role, rss)
            self.rss.append((time.monotonic() - self.t0, sample))
            self.steps.append(self._step())
            self.stop.wait(self.period)


def measured_run(spec, period=0.5, **kw):
    marker = f'caepso-bench-{uuid.uuid4().hex}'
    out = tempfile.mkdtemp(prefix=f'bench-scale-{spec.world.robots}-')
    sampler = Sampler(marker, period, os.path.join(out, 'progress.json'))
    sampler.start()
    try:
        summary = run_ros(spec, out, extra_env={'CAEPSO_BENCH_MARK': marker}, **kw)
    finally:
        sampler.stop.set()
        sampler.join()
    return summary, sampler, out


def spec_for(robots, steps, per_process=1, seed=1):
    return replace(SwarmSpec(controller='caepso').with_world(seed=seed, robots=robots, max_steps=steps,
                                                             end_when_done=False),
                   robots_per_process=per_process)


def bench_sizes(sizes, per_process):
    print('robots  processes  steps   steps/s   peak memory (VmHWM): all / world / per robot', flush=True)
    for n in sizes:
        layouts = [1] + ([per_process] if 1 < per_process <= n else [])
        for k in layouts:
            spec = spec_for(n, STEPS.get(n, 500), k)
            s, sampler, _ = measured_run(spec, timeout=1800)
            peaks = sampler.peak.values()
            total = sum(p for _, p in peaks)
            world = sum(p for role, p in peaks if role == 'world')
            procs = 1 + -(-n // k)
            print(f'{n:6d}  {procs:9d}  {s["steps_run"]:5d}  {s["steps_per_s"]:8.1f}   '
                  f'{total / 1024:7.0f} MB / {world / 1024:5.0f} MB / {(total - world) / 1024 / n:5.1f} MB'
                  + (f'   ({len(sampler.peak)} processes seen)' if len(sampler.peak) != procs else ''), flush=True)


def bench_detection(robots=5, timeout=1.0, lost_after=5, gone_check_after=0.0, stop_for=None):
    spec = replace(spec_for(robots, 100000), world_extra=(('lockstep_timeout', timeout), ('lost_after', lost_after),
                                                          ('gone_check_after', gone_check_after),
                                                          ('status_period', 10)))
    marker = f'caepso-bench-{uuid.uuid4().hex}'
    out = tempfile.mkdtemp(prefix='bench-detect-')
    result = {}

    def killer():
        deadline = time.monotonic() + 120
        progress = os.path.join(out, 'progress.json')
        while time.monotonic() < deadline:
            try:
                with open(progress) as f:
                    if json.load(f)['step'] >= 300:
                        break
            except (OSError, ValueError, KeyError):
                pass
            time.sleep(0.05)
        victim = [pid for pid, role in marked(marker).items() if role == 'robot'][-1]
        if stop_for:
            os.kill(victim, signal.SIGSTOP)
            time.sleep(stop_for)
            os.kill(victim, signal.SIGCONT)
            time.sleep(10.0)                 # it answers again; then end the run
        else:
            os.kill(victim, signal.SIGKILL)
            result['t_kill'] = time.monotonic()
            events = os.path.join(out, 'logs', 'world.log')
            while time.monotonic() < deadline:   # the world logs "robot N lost ..." at once
                text = _read(events) or b''
                if re.search(rb'robot \d+ lost ', text):
                    result['t_lost'] = time.monotonic()
                    break
                time.sleep(0.01)
        # end the run: SIGINT to the world (it writes its output, ended=interrupted)
        for pid, role in marked(marker).items():
            if role == 'world':
                os.kill(pid, signal.SIGINT)

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    try:
        run_ros(spec, out, extra_env={'CAEPSO_BENCH_MARK': marker}, timeout=300)
    except RuntimeError:
        pass        # the killed robot's exit status ends the launcher: expected
    th.join()
    with open(os.path.join(out, 'events.jsonl')) as f:
        events = [json.loads(line) for line in f]
    late = [e for e in events if e['kind'] == 'robot_late']
    lost = [e for e in events if e['kind'] == 'robot_lost']
    how = (f'{robots} robots, lockstep_timeout {timeout} s, lost_after {lost_after}, '
           f'gone_check_after {gone_check_after} s')
    if stop_for:
        print(f'stopped robot ({how}): SIGSTOP for {stop_for:.0f} s: {len(late)} late steps, '
              f'{len(lost)} robot_lost; the run went on to step {len(events) and events[-1]["step"]}', flush=True)
        return
    if not lost or 't_lost' not in result:
        print('dead-robot detection: no robot_lost event (see ' + out + ')', flush=True)
        return
    print(f'dead-robot detection ({how}): '
          f'robot_lost {result["t_lost"] - result["t_kill"]:.2f} s after the SIGKILL, '
          f'{lost[0]["step"] - late[0]["step"] + 1} late steps (steps {late[0]["step"]}..{lost[0]["step"]}); '
          f'the rest of the swarm carried on', flush=True)


def bench_long(steps, robots=5):
    spec = spec_for(robots, steps)
    s, sampler, _ = measured_run(spec, period=2.0, timeout=3600)
    # samples of the run itself: from its first step to before the world writes its output at
    # the end (the final write allocates for a moment; it is not the run's footprint)
    samples = [(t, smp) for (t, smp), step in zip(sampler.rss, sampler.steps)
               if smp and 0 < step < steps]
    if len(samples) < 5:
        print('memory over a long run: too few samples', flush=True)
        return

    def series(role):
        out = []
        for t, smp in samples:
            vals = sorted((pid, rss) for pid, (r, rss) in smp.items() if r == role)
            if vals:
                out.append((t, vals[0][1]))
        return out
    print(f'memory over {s["steps_run"]} steps ({robots} robots, {s["steps_per_s"]:.0f} steps/s, '
          f'{len(samples)} samples every 2 s):', flush=True)
    for role in ('world', 'robot'):
        ser = series(role)
        at20 = ser[int(0.2 * len(ser))][1]
        last = ser[-1][1]
        flat = abs(last - at20) <= 0.1 * at20
        print(f'  {role:5s} VmRSS: first {ser[0][1] / 1024:.1f} MB, at 20 % {at20 / 1024:.1f} MB, '
              f'last {last / 1024:.1f} MB, max {max(v for _, v in ser) / 1024:.1f} MB -> '
              f'{"flat" if flat else "NOT flat"} ({100 * (last - at20) / at20:+.1f} %)', flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--robots', default='5,10,20,50')
    ap.add_argument('--per-process', type=int, default=5, help='robot nodes per process for the multi-robot layout')
    ap.add_argument('--long-steps', type=int, default=20000)
    ap.add_argument('--skip-long', action='store_true')
    ap.add_argument('--skip-detect', action='store_true')
    ap.add_argument('--skip-sizes', action='store_true')
    a = ap.parse_args()
    if not a.skip_sizes:
        bench_sizes([int(n) for n in a.robots.split(',')], a.per_process)
    if not a.skip_detect:
        bench_detection(timeout=5.0, lost_after=10, gone_check_after=1.0)      # the defaults
        bench_detection(timeout=1.0, lost_after=5, gone_check_after=0.0)      # the deadlines alone
        bench_detection(timeout=5.0, lost_after=10, gone_check_after=1.0, stop_for=20.0)
    if not a.skip_long:
        bench_long(a.long_steps)


if __name__ == '__main__':
    sys.exit(main())
