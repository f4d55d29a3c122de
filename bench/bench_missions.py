"""Missions per minute on the ros engine: a process per run (run_ros, what `caepso test --engine ros`
does today) against one graph that stays up and runs each mission as a RunMission goal.

  python bench/bench_missions.py --missions 20 --steps 100 --robots 3 --controller aepso

Both ways run the same missions (seeds first..first+N-1, the same steps) and must give the same
events for each (checked); the figures are wall time from the first process started to the last
result, so the one-graph figure includes bringing the graph up once. One mission at a time.
"""
import argparse
import json
import os
import sys
import tempfile
import time

from launch_scripts.engines.ros import run_ros
from launch_scripts.processes import DomainLease, command_line, start, stop_all
from launch_scripts.swarm import SwarmSpec, process_list, serving_missions

NEVER_LATE = (('lockstep_timeout', 1000.0),)


def events(folder):
    with open(os.path.join(folder, 'events.jsonl')) as f:
        return [json.loads(line) for line in f]


def per_run(spec, seeds, steps, root):
    t0 = time.monotonic()
    for seed in seeds:
        run_ros(spec.with_world(seed=seed, max_steps=steps), os.path.join(root, f'run-{seed}'))
    return time.monotonic() - t0


def one_graph(spec, seeds, steps, root):
    lease = DomainLease()
    env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1', ROS_LOG_DIR=os.path.join(root, 'logs'))
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    import rclpy
    from rclpy.action import ActionClient
    from caepso_msgs.action import RunMission
    out = os.path.join(root, 'graph')
    os.makedirs(env['ROS_LOG_DIR'], exist_ok=True)
    procs = []
    t0 = time.monotonic()
    rclpy.init()
    node = rclpy.create_node('bench_missions')
    client = ActionClient(node, RunMission, '/world/run_mission')
    try:
        for ps in process_list(serving_missions(spec), output_dir=out):
            procs.append(start(command_line(ps), env, os.path.join(env['ROS_LOG_DIR'], f'{ps.name}.log')))
        if not client.wait_for_server(timeout_sec=120):
            raise RuntimeError('no /world/run_mission server in 120 s')
        for seed in seeds:
            future = client.send_goal_async(RunMission.Goal(seed=seed, max_steps=steps))
            rclpy.spin_until_future_complete(node, future)
            handle = future.result()
            if not handle.accepted:
                raise RuntimeError(f'goal seed {seed} rejected (see the world log)')
            result = handle.get_result_async()
            rclpy.spin_until_future_complete(node, result)
            if result.result().result.ended != 'done':
                raise RuntimeError(f'mission seed {seed} ended {result.result().result.ended}')
        wall = time.monotonic() - t0
    finally:
        stop_all(procs)
        node.destroy_node()
        rclpy.shutdown()
        lease.release()
    return wall, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--missions', type=int, default=20)
    ap.add_argument('--steps', type=int, default=100)
    ap.add_argument('--robots', type=int, default=3)
    ap.add_argument('--controller', default='aepso')
    ap.add_argument('--first-seed', type=int, default=1)
    a = ap.parse_args(argv)
    spec = SwarmSpec(controller=a.controller, world_extra=NEVER_LATE).with_world(robots=a.robots, seed=a.first_seed)
    seeds = list(range(a.first_seed, a.first_seed + a.missions))
    root = tempfile.mkdtemp(prefix='bench_missions_')
    graph_wall, graph_out = one_graph(spec, seeds, a.steps, root)
    runs_wall = per_run(spec, seeds, a.steps, root)
    same = all(events(os.path.join(graph_out, f'mission-{k}')) == events(os.path.join(root, f'run-{seed}'))
               for k, seed in enumerate(seeds, start=1))
    n = len(seeds)
    print(f'{n} missions of {a.steps} steps, {a.robots} {a.controller} robots (output {root})')
    print(f'  process per run: {runs_wall:7.1f} s  {60 * n / runs_wall:6.1f} missions/min')
    print(f'  one graph      : {graph_wall:7.1f} s  {60 * n / graph_wall:6.1f} missions/min'
          f'  ({runs_wall / graph_wall:.1f}x)')
    print(f'  same events both ways: {same}')
    return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
