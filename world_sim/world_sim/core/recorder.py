"""Records a run (events and trajectories) and writes its output directory.

Used by the world node and by the in-process engine alike, so both write the same files:
  events.jsonl       one event per line, in the order produced
  trajectories.npz   positions[step, robot, 2] (float64), robot_ids, obstacles, survivors
  summary.json       the figures of the run (written last: its presence means the run is complete)
Files are written to a temporary name and renamed, so an interrupted write never leaves a
truncated file and a good file is never replaced by a partial one; a write that fails (a full
disk) or is interrupted (Ctrl-C, SIGTERM turned into an exception) removes its temporary file.
"""
import json
import os
from array import array

import numpy as np

from caepso_common.files import replace_from_tmp, write_atomic


def write_progress(path, text):
    """progress.json: written to a temporary name and renamed (a reader never sees half a file),
    without write_atomic's fsync: it is rewritten every status_period steps, and a sync costs
    several ms of the step under way (measured 7.8 ms on a loaded machine), while a progress line
    lost to a crash of the machine loses nothing of the run."""
    tmp = f'{path}.tmp-{os.getpid()}'

    def write():
        with open(tmp, 'w') as f:
            f.write(text)

    replace_from_tmp(tmp, path, write)


class RunRecorder:
    """What a run leaves behind (events, trajectories, summary), fed step by step by whichever
    engine runs the world; see this module's docstring for the files."""

    def __init__(self, world):
        self.world = world
        self.events = []
        # positions as packed float64 (x, y per robot per step): 16 bytes a robot a step, where
        # lists of (x, y) tuples took some 120, the larger part of a long run's memory growth
        self._xy = array('d')
        self._steps = 0
        self.record_positions()

    def record_positions(self):
        """Append every robot's current position (robot-id order) as the next row of the
        trajectory."""
        pos = self.world.positions()
        xy = self._xy
        for i in self.world.robot_ids:
            xy.extend(pos[i])
        self._steps += 1

    @property
    def positions(self):
        """positions[step, robot] = (x, y): a (steps + 1, robots, 2) float64 array (a copy)."""
        return np.frombuffer(self._xy, dtype=np.float64).reshape(self._steps, len(self.world.robot_ids), 2).copy()

    def add_step(self, events):
        """Call after each world.apply with that step's events (world's, then radio's)."""
        self.events.extend(events)
        self.record_positions()

    def event_dicts(self):
        """The events as plain dicts, the lines of events.jsonl."""
        return [e.as_dict() for e in self.events]

    def summary(self, **extra):
        """The figures of summary.json: the world's summary, the count of every event kind, and the
        engine's extra fields (wall time, ended ...)."""
        s = dict(self.world.summary())
        counts = {}
        for e in self.events:
            counts[e.kind] = counts.get(e.kind, 0) + 1
        s['event_counts'] = dict(sorted(counts.items()))
        s.update(extra)
        return s

    def write(self, out_dir, **summary_extra):
        """Write events.jsonl, trajectories.npz and, last, summary.json into out_dir (each
        atomically), so that a summary.json there means a complete run.

        An older summary.json goes first (it must never stand beside another run's files), and a
        write that fails (a full disk) or is interrupted removes the files this call wrote: the
        directory holds a whole run or none, never an events.jsonl without its summary."""
        os.makedirs(out_dir, exist_ok=True)
        names = ('events.jsonl', 'trajectories.npz', 'summary.json')
        paths = [os.path.join(out_dir, n) for n in names]
        _remove(paths[2])
        written = []
        try:
            write_atomic(paths[0], ''.join(json.dumps(d, sort_keys=True) + '\n' for d in self.event_dicts()))
            written.append(paths[0])
            w = self.world
            survivors = np.array([[s.x, s.y, s.type, s.elimination_step, s.state, s.rescued_by, s.end_step]
                                  for s in w.survivors], dtype=np.float64)
            tmp = os.path.join(out_dir, f'.trajectories-{os.getpid()}.npz')
            replace_from_tmp(tmp, paths[1], lambda: np.savez_compressed(
                tmp, positions=self.positions, robot_ids=np.asarray(w.robot_ids),
                robot_types=np.asarray(w.robot_types), obstacles=np.asarray(w.obstacles), survivors=survivors))
            written.append(paths[1])
            summary = self.summary(**summary_extra)
            write_atomic(paths[2], json.dumps(summary, indent=2, sort_keys=True) + '\n')
        except OSError as e:
            for path in written:
                _remove(path)
            if e.filename is None:   # numpy's zip writer says which error, not which file
                raise OSError(e.errno, e.strerror, out_dir) from None
            raise
        except BaseException:
            for path in written:
                _remove(path)
            raise
        return summary


def _remove(path):
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass
