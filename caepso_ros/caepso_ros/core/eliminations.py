"""Elimination times a robot knows: those of the survivors it has detected itself (SPEC 2.6).

The world tells a robot nothing about an area's survivors beyond the noisy credit; a survivor's
elimination step is perceived only when the robot detects it (Detection.elimination_step). The
area-choice tie-break (environment.best_of) and the help triggers (aepso.py, help.py) read
elimination times from here, so they use only what the robot has perceived.

A known survivor is forgotten when its elimination step has passed, when this robot rescued it,
or when the robot is within detection range of its position and no longer detects it (someone
else rescued it).
"""
from caepso_common.protocol import SURVIVOR

from . import environment as env


class KnownSurvivors:
    """survivor id -> (x, y, area index, elimination_step) of the survivors detected and not yet
    known to be gone. Few entries (a robot detects a handful per run), so plain loops."""

    def __init__(self, area_size, grid, detection_radius):
        self.area_size = int(area_size)
        self.grid = int(grid)
        self._r2 = float(detection_radius) ** 2
        self.known = {}

    def update(self, obs):
        """Record this step's survivor detections and drop the survivors known to be gone."""
        t = obs.step
        seen = set()
        for d in obs.detections:
            if d.kind == SURVIVOR and d.elimination_step > t:
                a = int(d.y) // self.area_size * self.grid + int(d.x) // self.area_size
                self.known[d.id] = (d.x, d.y, a, d.elimination_step)
                seen.add(d.id)
        if not self.known:
            return
        for sid in obs.rescued_ids:
            self.known.pop(sid, None)
        x, y, r2 = obs.x, obs.y, self._r2
        gone = [sid for sid, (sx, sy, _, e) in self.known.items()
                if e <= t or (sid not in seen and (sx - x) ** 2 + (sy - y) ** 2 <= r2)]
        for sid in gone:
            del self.known[sid]

    def left(self, row, col, step):
        """Steps left before the last known survivor of area (row, col) is eliminated, 0 if none
        is known (the definition of SPEC 2.1's area elimination time, on what is known)."""
        if not self.known:
            return 0
        a = row * self.grid + col
        last = 0
        for _, _, b, e in self.known.values():
            if b == a and e > last:
                last = e
        return last - step if last > step else 0

    def window(self, row, col, step, indices):
        """Known elimination times (steps left, 0 none) of the window cells at these indices of
        grid.WINDOW_OFFSETS around (row, col), for environment.best_of's tie-break."""
        if not self.known:
            return _ZEROS[len(indices)]
        g = self.grid
        out = []
        for i in indices:
            dr, dc = env.WINDOW_OFFSETS[i]
            r, c = row + dr, col + dc
            out.append(self.left(r, c, step) if 0 <= r < g and 0 <= c < g else 0)
        return out


_ZEROS = {n: (0,) * n for n in (8, 16, 25)}
