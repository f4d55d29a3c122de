"""Shared harness of the fault, hostile-peer and scale tests: real swarm processes and a watcher.

- start_swarm(spawn, spec, out_dir): the world and robot processes of swarm.process_list, started
  with the launchers' own command lines (helpers.spawn: own process group, log file, stopped at
  the end of the test);
- Watcher: an rclpy node of the test in a Context of its own that records /world/events (with the
  wall time each arrived), /world/status and /clock, spun by the test while it waits;
- wait_exit / finish: wait for processes, read what the world wrote (summary, events, positions);
- marked_processes: the live processes whose environment holds a marker (orphan checks), and
  vm_kb: VmRSS / VmHWM of a process from /proc.
No mock anywhere: DDS, QoS and discovery are the real ones.
"""
import json
import os
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

import helpers
from caepso_msgs import msg as m
from launch_scripts.swarm import process_list
from caepso_common.conversions import event_from_msg
from caepso_common.qos import LATCHED_QOS, PEER_QOS, STREAM_QOS

STEP_NS = 100_000_000


def command(ps):
    return [helpers.exe(ps.package, ps.executable)] + ps.ros_args()


def start_swarm(spawn, spec, out_dir, env=None, only=None):
    """Spawn the processes of spec (world first); returns {name: Popen}. only: names to start."""
    spec.validate()
    procs = {}
    for ps in process_list(spec, output_dir=str(out_dir)):
        if only is None or ps.name in only:
            procs[ps.name] = spawn(command(ps), env=env, name=ps.name)
    return procs


def start_swarm_watched(spawn, spec, out_dir, watcher, env=None):
    """start_swarm, but the robots only once the watcher hears the world: a short run on a quiet
    machine can be over before a watcher started with it has even discovered the world (discovery
    takes up to ~3 s here), and the world does not step before its robots have joined."""
    procs = start_swarm(spawn, spec, out_dir, env=env, only=('world',))
    watcher.wait_matched([t for t in ('/world/status', '/world/events', '/clock') if t in watcher.subs])
    robots = [ps.name for ps in process_list(spec) if ps.name != 'world']
    procs.update(start_swarm(spawn, spec, out_dir, env=env, only=robots))
    return procs


def process_spec(spec, name, out_dir=''):
    return next(ps for ps in process_list(spec, output_dir=str(out_dir)) if ps.name == name)


class Watcher:
    """Records /world/events (arrival wall time, Event), /world/status and /clock."""

    def __init__(self, name='watcher', clock=True):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.events = []        # (monotonic arrival time, protocol.Event)
        self.status = []        # (monotonic arrival time, WorldStatus)
        self.step = -1          # latest /clock step
        self.got, self.subs = {}, {}
        self.subs['/world/events'] = self.node.create_subscription(m.WorldEvents, '/world/events',
                                                                   self._on_events, PEER_QOS)
        self.subs['/world/status'] = self.node.create_subscription(m.WorldStatus, '/world/status',
                                                                   self._on_status, LATCHED_QOS)
        if clock:
            self.subs['/clock'] = self.node.create_subscription(Clock, '/clock', self._on_clock, STREAM_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def listen(self, msg_type, topic, qos):
        """Record every message of a topic (in self.got[topic]); returns that list."""
        got = self.got.setdefault(topic, [])
        self.subs[topic] = self.node.create_subscription(msg_type, topic, got.append, qos)
        return got

    def wait_matched(self, topics, timeout=30.0):
        """Spin until every one of these topics has a publisher (discovery takes a few seconds);
        AssertionError after timeout."""
        deadline = time.monotonic() + timeout
        while any(self.subs[t].get_publisher_count() == 0 for t in topics):
            if time.monotonic() > deadline:
                raise AssertionError(f'no publisher on {[t for t in topics if not self.subs[t].get_publisher_count()]}')
            self.spin(0.05)

    def _on_events(self, msg):
        now = time.monotonic()
        self.events.extend((now, event_from_msg(e)) for e in msg.events)

    def _on_status(self, msg):
        self.status.append((time.monotonic(), msg))

    def _on_clock(self, msg):
        self.step = max(self.step, (msg.clock.sec * 1_000_000_000 + msg.clock.nanosec) // STEP_NS)

    def spin(self, seconds=0.05):
        """Spin the watcher's executor for this many seconds, taking what arrives."""
        end = time.monotonic() + seconds
        while True:
            self.executor.spin_once(timeout_sec=min(0.02, max(0.0, end - time.monotonic())))
            if time.monotonic() >= end:
                return

    def spin_until(self, condition, timeout, procs=None, what=''):
        """Spin until condition(); fails (AssertionError with the world's log) on timeout or if a
        process of procs exits with an error meanwhile."""
        deadline = time.monotonic() + timeout
        while not condition():
            if procs:
                for name, p in procs.items():
                    if p.poll() not in (None, 0):
                        raise AssertionError(f'{name} exited with {p.returncode} while waiting for {what}:\n'
                                             f'{p.output()[-3000:]}')
            if time.monotonic() > deadline:
                world = procs.get('world') if procs else None
                raise AssertionError(f'no {what or condition} after {timeout} s'
                                     + (f'; world:\n{world.output()[-3000:]}' if world is not None else ''))
            self.spin(0.05)
        return True

    def first(self, kind, robot_id=None, after_step=-1):
        """(arrival time, Event) of the first event of that kind (and robot) after a step, or None."""
        for t, e in self.events:
            if e.kind == kind and (robot_id is None or e.robot_id == robot_id) and e.step > after_step:
                return t, e
        return None

    def close(self):
        """Stop the executor, destroy the node and shut the watcher's own context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def wait_exit(procs, timeout, spin=None):
    """Wait until every process of procs ({name: Popen}) exits; returns {name: returncode}."""
    deadline = time.monotonic() + timeout
    while any(p.poll() is None for p in procs.values()):
        if time.monotonic() > deadline:
            alive = [n for n, p in procs.items() if p.poll() is None]
            world = procs.get('world')
            raise AssertionError(f'{alive} still running after {timeout} s'
                                 + (f'; world:\n{world.output()[-3000:]}' if world is not None else ''))
        if spin is not None:
            spin()
        else:
            time.sleep(0.05)
    return {n: p.returncode for n, p in procs.items()}


def read_run(out_dir):
    out_dir = Path(out_dir)
    summary = json.loads((out_dir / 'summary.json').read_text())
    events = [json.loads(line) for line in (out_dir / 'events.jsonl').read_text().splitlines()]
    with np.load(out_dir / 'trajectories.npz') as z:
        positions = z['positions'].copy()
    return summary, events, positions


def kinds(events, kind, robot_id=None):
    return [e for e in events if e['kind'] == kind and (robot_id is None or e['robot_id'] == robot_id)]


def assert_same_radio(summary, s_in):
    """The distributed run's radio counters equal the in-process run's. Only rejected_stale may be
    higher, and only when the world asked a robot again (a step that waited more than 0.5 s on a
    loaded machine): the robot then re-sends its outbox of a step the radio has already routed."""
    ros_radio, in_radio = dict(summary['radio']), dict(s_in['radio'])
    stale = ros_radio.pop('rejected_stale'), in_radio.pop('rejected_stale')
    assert ros_radio == in_radio, (ros_radio, in_radio)
    assert stale[0] == stale[1] or summary.get('reasks', 0) > 0, (stale, summary.get('reasks'))


def radio_accounting(summary):
    """(copies routed, copies accounted for): every copy of every message sent to every other robot
    is delivered, lost, out of range, or still queued at the end (due after the last step)."""
    r = summary['radio']
    routed = r['sent'] * (summary['robots'] - 1)
    accounted = r['delivered'] + r['lost'] + r['out_of_range'] + r['expired'] + summary['radio_pending']
    return routed, accounted


# --------------------------------------------------------------------------- /proc

def _read(path, mode='rb'):
    try:
        with open(path, mode) as f:
            return f.read()
    except OSError:
        return None


def marked_processes(marker):
    """Pids of live (not zombie) processes whose environment contains the string marker."""
    needle = marker.encode()
    pids = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        env = _read(f'/proc/{entry}/environ')
        if env is None or needle not in env:
            continue
        stat = _read(f'/proc/{entry}/stat')
        if stat is None:
            continue
        state = stat[stat.rfind(b')') + 2:].split()[0]
        if state != b'Z':
            pids.append(int(entry))
    return pids


def cmdline(pid):
    raw = _read(f'/proc/{pid}/cmdline') or b''
    return ' '.join(a.decode(errors='replace') for a in raw.split(b'\0') if a)


def vm_kb(pid, key):
    """VmRSS, VmHWM, ... of a process in kB (None if it is gone)."""
    text = _read(f'/proc/{pid}/status', 'r')
    if text is None:
        return None
    for line in text.splitlines():
        if line.startswith(key + ':'):
            return int(line.split()[1])
    return None


def wait_no_marked(marker, timeout):
    """Wait until no process carries the marker; returns the survivors (pid, cmdline) if any."""
    deadline = time.monotonic() + timeout
    while True:
        left = marked_processes(marker)
        if not left or time.monotonic() > deadline:
            return [(p, cmdline(p)) for p in left]
        time.sleep(0.1)
