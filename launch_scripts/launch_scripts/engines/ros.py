"""The `ros` engine: the distributed system, one process per node, in lockstep over real DDS.

It starts the processes of swarm.process_list (the same list the launch file uses) in one
ROS_DOMAIN_ID: the caller's (`caepso run`: $ROS_DOMAIN_ID or --domain, so that `ros2 topic echo`
and `caepso record` in another terminal see the run), or, for runs the project starts in parallel
(batches, tests), a private one that no other run holds (DomainLease). It waits for the world to
finish the mission and write its output directory, and stops every process it started, whatever
happens (Ctrl-C and SIGTERM included: SIGTERM is turned into an exception, so the world is stopped
with SIGINT and writes ended=interrupted). With record=BAG it starts `caepso record` first and the
world waits for it before step 0 (wait_for_recorder).
"""
import json
import os
from dataclasses import replace
import sys
import time

from ..processes import DomainLease, command_line, executable_path, sigterm_as_interrupt, start, stop_all
from ..swarm import RECORDER_NODE, process_list


class RunFailed(RuntimeError):
    """A distributed run that did not produce its result (a process failed, no summary, a timeout);
    the message names the log to read."""


class _UserDomain:
    """The domain the user chose: taken as it is (no lease; DomainLease's private ones are 1..101)."""

    def __init__(self, domain_id):
        self.domain_id = int(domain_id)

    def release(self):
        pass


def _read_progress(out_dir):
    """The world's latest status (progress.json, written every status_period steps), or None."""
    try:
        with open(os.path.join(out_dir, 'progress.json')) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def run_ros(spec, out_dir, domain_id=None, timeout=None, progress=None, extra_env=None, exact_domain=False,
            record=None, announce=None):
    """Run one distributed mission; returns the summary dict written to out_dir/summary.json.

    exact_domain: run in domain_id as given, in the caller's discovery range (a user's domain);
    otherwise in a private domain (domain_id preferred), discovered on this machine only.
    record: a bag directory: `caepso record` starts first, and the world waits until it has
    subscribed every swarm topic before step 0 (wait_for_recorder), so the bag holds the whole run.
    announce: called with the domain id once it is chosen (caepso run prints it)."""
    spec.validate()
    out_dir = os.path.abspath(out_dir)
    log_dir = os.path.join(out_dir, 'logs')
    os.makedirs(log_dir, exist_ok=True)
    summary_path = os.path.join(out_dir, 'summary.json')
    if os.path.exists(summary_path):
        os.remove(summary_path)
    if record:
        spec = replace(spec, world_extra=spec.world_extra + (('wait_for_recorder', RECORDER_NODE),))
    procs_spec = process_list(spec, output_dir=out_dir)
    lease = _UserDomain(domain_id) if exact_domain else DomainLease(domain_id)
    if announce is not None:
        announce(lease.domain_id)
    env = dict(os.environ)
    env.update({'ROS_DOMAIN_ID': str(lease.domain_id), 'ROS_LOG_DIR': log_dir, 'PYTHONUNBUFFERED': '1'})
    if not exact_domain:
        # a private domain: nobody else needs to hear it
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = env.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.update(extra_env or {})
    procs = {}
    t0 = time.monotonic()
    with sigterm_as_interrupt():
        try:
            if record:
                # first, so that it subscribes as the topics appear (the world waits for it anyway)
                procs['record'] = start([executable_path('launch_scripts', 'caepso'), 'record', '-o',
                                         os.path.abspath(record)], env, os.path.join(log_dir, 'record.log'))
            exits = _supervise(procs, procs_spec, env, log_dir, out_dir, t0, timeout, progress)
            if record:
                _wait_recorder(procs['record'], log_dir)
        finally:
            stop_all(list(procs.values()))
            lease.release()
    if not os.path.exists(summary_path):
        raise RunFailed(f'the world wrote no summary; see {log_dir}/world.log')
    with open(summary_path) as f:
        summary = json.load(f)
    summary.update(controller=spec.controller, engine='ros', domain_id=lease.domain_id,
                   **({'bag': os.path.abspath(record)} if record else {}),
                   knowledge=bool(spec.knowledge_file and spec.controller == 'caepso'),
                   robots_per_process=spec.robots_per_process,
                   robot_exits={k: v for k, v in sorted(exits.items())},
                   launcher_wall_s=round(time.monotonic() - t0, 3))
    from caepso_common.files import write_atomic
    write_atomic(summary_path, json.dumps(summary, indent=2, sort_keys=True) + '\n')
    return summary


def _supervise(procs, procs_spec, env, log_dir, out_dir, t0, timeout, progress):
    """Start the processes (into procs, so that the caller stops them whatever happens) and wait
    for the world to end; returns {process name: exit status} of robot processes that died during
    the run.

    A robot process that fails before the run starts (a bad parameter or knowledge file) fails the
    run at once (RunFailed). One that dies while the world runs does not: the world holds its
    robots still, declares them lost after lost_after late steps and finishes the mission with the
    others (docs/OPERATIONS.md "Faults and scale"); it is reported on stderr and in the summary. The world
    failing, or the timeout, raises RunFailed."""
    from caepso_msgs.msg import WorldStatus   # here: importing engines.ros stays free of ROS modules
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
            running = status is not None and status.get('state', WorldStatus.WAITING) != WorldStatus.WAITING
        for name, p in procs.items():
            if name == 'world' or name in exits or p.poll() in (None, 0):
                continue
            if name == 'record':
                raise RunFailed(f'the recorder exited with status {p.returncode}; see {log_dir}/record.log')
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


def _wait_recorder(proc, log_dir, timeout=15.0):
    """The recorder stops by itself shortly after the world's FINISHED status (caepso record --drain):
    wait for that, so that the bag holds the end of the run; a recorder still running after
    `timeout` s is stopped (SIGINT: it closes the bag properly) by the caller's stop_all."""
    end = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < end:
        time.sleep(0.1)
    if proc.returncode not in (None, 0):
        raise RunFailed(f'the recorder exited with status {proc.returncode}; see {log_dir}/record.log')
