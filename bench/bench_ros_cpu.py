"""Where the CPU of a distributed (`ros`) step goes: the CPU time of the world's and one robot's
threads (main thread, Fast DDS's threads) per step of a lockstep mission, and how many cores the
swarm's processes keep busy. When that is close to the machine's cores, the engine is CPU-bound and
only less work per step makes it faster; when it is well below, it waits on wake-ups.

  . ./activate && python bench/bench_ros_cpu.py [--robots 5] [--steps 6000] [--window 6]

The threads are read from /proc/<pid>/task/*/stat over --window seconds in the middle of the run;
the steps in that window from the world's progress.json.
"""
import argparse
import json
import os
import tempfile
import threading
import time

from bench_ros import spec_for
from launch_scripts.engines.ros import run_ros

HZ = os.sysconf('SC_CLK_TCK')


def threads(pid):
    """{thread id: (thread name, CPU seconds)} of a process."""
    out = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{tid}/stat') as f:
                stat = f.read()
        except OSError:
            continue
        fields = stat.rsplit(')', 1)[1].split()
        out[tid] = (stat[stat.index('(') + 1:stat.rindex(')')], (int(fields[11]) + int(fields[12])) / HZ)
    return out


def swarm_pids():
    """{'world': pid, 'robot': [pids]} of the running swarm."""
    found = {'world': None, 'robot': []}
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            with open(f'/proc/{pid}/cmdline') as f:
                cmd = f.read()
        except OSError:
            continue
        if 'lib/world_sim/world' in cmd:
            found['world'] = pid
        elif 'lib/caepso_ros/robot' in cmd:
            found['robot'].append(pid)
    return found


def progress_step(out_dir):
    try:
        with open(os.path.join(out_dir, 'progress.json')) as f:
            return json.load(f).get('step')
    except (OSError, ValueError):
        return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--robots', type=int, default=5)
    ap.add_argument('--steps', type=int, default=6000)
    ap.add_argument('--window', type=float, default=6.0)
    a = ap.parse_args()
    out_dir = tempfile.mkdtemp(prefix='bench-ros-cpu-')
    run = threading.Thread(target=run_ros, args=(spec_for(a.robots, a.steps), out_dir), kwargs={'timeout': 1800})
    run.start()
    while progress_step(out_dir) in (None, 0) and run.is_alive():
        time.sleep(0.2)
    time.sleep(2.0)      # past the start-up
    pids = swarm_pids()
    watched = {'world': pids['world'], 'robot 0': sorted(pids['robot'], key=int)[0]}
    every = [pids['world']] + pids['robot']
    before = {pid: threads(pid) for pid in every}
    step0, t0 = progress_step(out_dir), time.monotonic()
    time.sleep(a.window)
    after = {pid: threads(pid) for pid in every}
    steps, wall = progress_step(out_dir) - step0, time.monotonic() - t0
    run.join()
    busy = sum(c for pid in every for tid, (_, c) in after[pid].items() if tid in before[pid]) - \
        sum(c for pid in every for _, c in before[pid].values())
    print(f'{a.robots} robots, {steps} steps in {wall:.1f} s ({steps / wall:.0f} steps/s); the swarm kept '
          f'{busy / wall:.2f} of {os.cpu_count()} cores busy')
    for name, pid in watched.items():
        per = {}
        for tid, (thread, cpu) in after[pid].items():
            if tid in before[pid]:
                kind = 'main' if tid == pid else thread.split('.')[0] + '.' + thread.split('.')[1] \
                    if thread.startswith('dds.') else thread
                per[kind] = per.get(kind, 0.0) + cpu - before[pid][tid][1]
        line = ', '.join(f'{k} {v / steps * 1e3:.2f}' for k, v in sorted(per.items(), key=lambda kv: -kv[1]) if v > 0)
        print(f'{name}: ms of CPU per step by thread: {line}')


if __name__ == '__main__':
    main()
