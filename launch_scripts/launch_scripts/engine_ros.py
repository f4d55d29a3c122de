"""The `ros` engine: the distributed system, one process per node, in lockstep over real DDS.

It starts the processes of swarm.process_list (the same list the launch file uses) with their
own ROS_DOMAIN_ID, waits for the world to finish the mission and write its output directory, and
stops every process it started, whatever happens (Ctrl-C and SIGTERM included: SIGTERM is
turned into an exception, so the world is stopped with SIGINT and writes ended=interrupted).
"""
import json
import os
import sys
import time

from .processes import DomainLease, command_line, sigterm_as_interrupt, start, stop_all
from .swarm import process_list


class RunFailed(RuntimeError):
    pass


def _read_progress(out_dir):
    """The world's latest status (progress.json, written every status_period steps), or None."""
    try:
        with open(os.path.join(out_dir, 'progress.json')) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def run_ros(spec, out_dir, domain_id=None, timeout=None, progress=None, extra_env=None):
    """Run one distributed mission; returns the summary dict written to out_dir/summary.json."""
    spec.validate()
    out_dir = os.path.abspath(out_dir)
    log_dir = os.path.join(out_dir, 'logs')
    os.makedirs(log_dir, exist_ok=True)
    summary_path = os.path.join(out_dir, 'summary.json')
    if os.path.exists(summary_path):
        os.remove(summary_path)
    procs_spec = process_list(spec, output_dir=out_dir)
    lease = DomainLease(domain_id)
    env = dict(os.environ)
    env.update({'ROS_DOMAIN_ID': str(lease.domain_id), 'ROS_LOG_DIR': log_dir,
                'ROS_AUTOMATIC_DISCOVERY_RANGE': env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST'),
                'PYTHONUNBUFFERED': '1'})
    env.update(extra_env or {})
    procs = {}
    t0 = time.monotonic()
    with sigterm_as_interrupt():
        try:
            exits = _supervise(procs, procs_spec, env, log_dir, out_dir, t0, timeout, progress)
        finally:
            stop_all(list(procs.values()))
            lease.release()
    if not os.path.exists(summary_path):
        raise RunFailed(f'the world wrote no summary; see {log_dir}/world.log')
    with open(summary_path) as f:
        summary = json.load(f)
    summary.update(controller=spec.controller, engine='ros', domain_id=lease.domain_id,
                   knowledge=bool(spec.knowledge_file and spec.controller == 'caepso'),
                   robots_per_process=spec.robots_per_process,
                   robot_exits={k: v for k, v in sorted(exits.items())},
                   launcher_wall_s=round(time.monotonic() - t0, 3))
    from world_sim.recorder import write_atomic
    write_atomic(summary_path, json.dumps(summary, indent=2, sort_keys=True) + '\n')
    return summary


def _supervise(procs, procs_spec, env, log_dir, out_dir, t0, timeout, progress):
    """Start the processes (into procs, so that the caller stops them whatever happens) and wait
    for the world to end; returns {process name: exit status} of robot processes that died during
    the run.

    A robot process that fails before the run starts (a bad parameter or knowledge file) fails the
    run at once (RunFailed). One that dies while the world runs does not: the world holds its
    robots still, declares them lost after lost_after late steps and finishes the mission with the
    others (README "Faults and scale"); it is reported on stderr and in the summary. The world
    failing, or the timeout, raises RunFailed."""
    for ps in procs_spec:
        procs[ps.name] = start(command_line(ps), env, os.path.join(log_dir, f'{ps.name}.log'))
    world = procs['world']
    last = 0.0
    running = False
    exits = {}
    while world.poll() is None:
        time.sleep(0.1)
        if not running:
            status = _read_progress(out_dir)
            running = status is not None and status.get('state', 0) >= 1
        for name, p in procs.items():
            if name == 'world' or name in exits or p.poll() in (None, 0):
                continue
            if not running:
                raise RunFailed(f'{name} exited with status {p.returncode}; see {log_dir}/{name}.log')
            exits[name] = p.returncode
            print(f'\ncaepso: {name} exited with status {p.returncode} during the run; the world carries on '
                  f'without it once it is lost (see {log_dir}/{name}.log)', file=sys.stderr, flush=True)
        if timeout is not None and time.monotonic() - t0 > timeout:
            raise RunFailed(f'the run took longer than {timeout} s; see {log_dir}')
        if progress is not None and time.monotonic() - last > 1.0:
            last = time.monotonic()
            progress(time.monotonic() - t0, _read_progress(out_dir))
    if world.returncode != 0:
        raise RunFailed(f'world exited with status {world.returncode}; see {log_dir}/world.log')
    return exits
