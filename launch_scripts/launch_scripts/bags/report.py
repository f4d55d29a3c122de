"""`caepso report BAG`: a bag read offline into a run's files (summary.json, events.jsonl,
trajectories.npz and .png); the package's docstring (launch_scripts.bags) says what each holds."""
import json
import os
import re
import sys

import numpy as np

from .. import summary_from_messages as from_messages
from .mcap import BagError
from .reader import one_line, open_bag
from .types import typestore


OBSERVATION = re.compile(r'^/robot_([0-9]+)/observation$')
PATH = re.compile(r'^/robot_([0-9]+)/path$')
ROBOT_STEP_NS = 100_000_000   # the robot node stamps its messages with step * 0.1 s (robot_node.step_ns)


def read_bag(bag):
    """(RunSummary, {robot_id: {step: (x, y)}}, Bag) of a bag, read offline (open_bag; BagError if damaged)."""
    run = from_messages.RunSummary()
    feed = {'/world/description': (run.add_description, from_messages.description_dict),
            '/world/ground_truth': (run.add_ground_truth, from_messages.truth_dict),
            '/world/events': (run.add_events, from_messages.events_dict),
            '/world/status': (run.add_status, from_messages.status_dict),
            '/radio/stats': (run.add_radio, from_messages.radio_dict)}
    positions, sampled = {}, {}
    with open_bag(bag) as b:
        topics = [t for t in b.topics if t in feed or OBSERVATION.match(t) or PATH.match(t)]
        _check_schemas(b, topics)
        for topic, msgtype, _, raw in b.messages(topics):
            msg = b.deserialize(raw, msgtype)
            try:
                if topic in feed:
                    add, convert = feed[topic]
                    add(convert(msg))
                elif PATH.match(topic):
                    poses = sampled.setdefault(int(PATH.match(topic).group(1)), {})
                    for pose in msg.poses:
                        t = pose.header.stamp
                        poses[round((t.sec * 1_000_000_000 + t.nanosec) / ROBOT_STEP_NS)] = (
                            float(pose.pose.position.x), float(pose.pose.position.y))
                else:
                    positions.setdefault(int(msg.robot_id), {})[int(msg.step)] = (float(msg.position.x),
                                                                                  float(msg.position.y))
            except (AttributeError, TypeError) as e:
                raise BagError(f'{bag}: {topic} does not hold {msgtype} as the swarm sends it ({e})') from None
            except ValueError:
                run.refused += 1   # a message the world would not send (an unknown event kind): not believed
    # a step whose observation is not in the bag: the robot's path has a pose every path_period steps
    for rid, poses in sampled.items():
        own = positions.setdefault(rid, {})
        for step, xy in poses.items():
            own.setdefault(step, xy)
    return run, positions, b


def _check_schemas(b, topics):
    """Each of these topics' types defined in the bag as this workspace defines it (the same RIHS01
    hash of the whole definition): a schema forged under a swarm type's name would have its bytes
    read as other fields. BagError naming the topic otherwise."""
    installed = typestore()
    for topic in topics:
        msgtype = b.topics[topic].type
        if msgtype not in installed.fielddefs:
            continue   # not a type of ours: its messages are not read
        try:
            ours, theirs = installed.hash_rihs01(msgtype), b._typestore().hash_rihs01(msgtype)
        except BagError:
            raise
        except Exception as e:
            raise BagError(f'{b.path}: {topic}: its schema {msgtype} is incomplete ({one_line(e)})') from None
        if ours != theirs:
            raise BagError(f'{b.path}: {topic}: its schema {msgtype} is not the definition this workspace has '
                           '(forged, or another version of the message)')


def trajectories(run, positions):
    """The arrays of a run's trajectories.npz, from what a bag holds."""
    d = run.description_msg or {}
    ids = list(d.get('robot_ids') or sorted(positions))
    steps = max([run.summary().get('steps_run', 0)] + [max(p) for p in positions.values() if p])
    pos = np.full((steps + 1, len(ids), 2), np.nan)
    for k, rid in enumerate(ids):
        for step, xy in positions.get(rid, {}).items():
            pos[step, k] = xy
    truth = run.truth['survivors'] if run.truth else []
    survivors = np.array([[s['x'], s['y'], s['type'], s['elimination_step'], s['state'], s['rescued_by'],
                           s['end_step']] for s in truth], dtype=np.float64).reshape(-1, 7)
    obstacles = np.asarray(d.get('obstacles', []), dtype=np.float64).reshape(-1, 2).astype(np.int64)
    return dict(positions=pos, robot_ids=np.asarray(ids), robot_types=np.asarray(d.get('robot_types', [])),
                obstacles=obstacles, survivors=survivors)


def interpolated(positions):
    """positions with the NaN steps between two known ones filled linearly (for drawing only)."""
    out = positions.copy()
    steps = np.arange(len(positions))
    for k in range(positions.shape[1]):
        known = ~np.isnan(positions[:, k, 0])
        if known.sum() < 2:
            continue
        inside = (steps >= steps[known][0]) & (steps <= steps[known][-1])
        for c in (0, 1):
            out[inside, k, c] = np.interp(steps[inside], steps[known], positions[known, k, c])
    return out


def report(bag, out_dir=None):
    """Write summary.json, events.jsonl, trajectories.npz/.png of a bag into out_dir.

    Returns (summary, out_dir, problems): problems lists why the bag holds no finished run (the
    bag is truncated, the run does not finish in it, a FINISHED status is not confirmed); empty
    for a complete run.
    """
    from caepso_common.files import write_atomic
    out_dir = out_dir or os.path.join(bag, 'report')
    run, positions, b = read_bag(bag)
    d = run.description_msg or {}
    if not run.description_msg and not run.status and not run.truth:
        raise BagError(f'{bag}: holds none of /world/description, /world/status, /world/ground_truth: '
                       'not a bag of a swarm')
    # positions of steps the run cannot have (anyone may publish an observation) are not drawn:
    # an observation of step 10**9 would otherwise size the trajectory array
    limit = d['max_steps'] if d else run.summary().get('steps_run', 0)
    positions = {rid: {k: xy for k, xy in p.items() if 0 <= k <= limit} for rid, p in positions.items()}
    os.makedirs(out_dir, exist_ok=True)
    summary = run.summary()
    write_atomic(os.path.join(out_dir, 'events.jsonl'),
                 ''.join(json.dumps(e, sort_keys=True) + '\n' for e in run.events()))
    traj = trajectories(run, positions)
    np.savez_compressed(os.path.join(out_dir, 'trajectories.npz'), **traj)
    import warnings
    from ..plots import save_trajectories
    with warnings.catch_warnings():   # a bag without positions draws no line, and matplotlib says so
        warnings.simplefilter('ignore', UserWarning)
        save_trajectories(dict(traj, positions=interpolated(traj['positions'])),
                          os.path.join(out_dir, 'trajectories.png'),
                          title=f'bag {os.path.basename(os.path.abspath(bag))}, seed {d.get("seed", "?")}')
    write_atomic(os.path.join(out_dir, 'summary.json'), json.dumps(summary, indent=2, sort_keys=True) + '\n')
    problems = []
    if b.rebuilt:
        problems.append(b.rebuilt + (f'; {b.truncated}' if b.truncated else ''))
    elif b.truncated:
        problems.append(b.truncated)
    for claim, why in run.claims():
        problems.append(f'a FINISHED status of step {claim["step"]} is not believed: {why}')
    if not run.finished:
        problems.append('the run does not finish in this bag; the summary covers what it holds')
    return summary, out_dir, problems if not run.finished or b.truncated or b.rebuilt else []


def report_command(a):
    """`caepso report BAG [--out DIR]`: exit 0 for a finished run, 1 for what a partial bag holds."""
    s, out, problems = report(a.dir, getattr(a, 'out', None))
    print(f'{"partial: " if problems else ""}rescued {s.get("rescued")}/{s.get("survivors")}, '
          f'eliminated {s.get("eliminated")}, steps {s.get("steps_run")}, collisions {s.get("collisions")}')
    print(f'output: {out}/summary.json, events.jsonl, trajectories.npz, trajectories.png')
    for p in problems:
        print(f'caepso report: {a.dir}: {p}', file=sys.stderr)
    return 1 if problems else 0
