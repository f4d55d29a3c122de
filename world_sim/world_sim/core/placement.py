"""Where a run's robots, survivors and obstacles stand at step 0, pure (numpy only, no ROS): the
seeded placement's draws, the checks of a caller's layout (World.from_layout), the survivors, and
the index of which fixed points can lie near a position (detection, rescue and obstacle clearance
look a position's candidates up in it). The World runs what these place.
"""
import math
from dataclasses import dataclass

import numpy as np

from caepso_common import rng as rng_mod
from .config import STEP_MAX

ALIVE, RESCUED, ELIMINATED = 0, 1, 2           # SurvivorState constants (launch_scripts/test/test_msg_constants.py)

_EPS = 1e-9
_CELL_INDEX_MAX_ENTRIES = 2_000_000            # above this a near-point index scans all points


@dataclass
class Survivor:
    """One survivor of the map: where, which robot type can rescue it, when it is eliminated unless
    rescued, and how it ended (state, by whom, at which step)."""
    id: int
    x: int
    y: int
    type: int
    elimination_step: int
    state: int = ALIVE
    rescued_by: int = -1
    end_step: int = 0


class NearIndex:
    """Which of a fixed set of integer points can lie within `radius` of a position.

    Keyed by the unit cell (floor x, floor y) of the position, so a query is one dict lookup; the
    caller still checks the exact distance. A cell holds a point when the point's distance to the
    closed cell square is <= radius. Huge radii (which the default world never has) fall back to
    returning every point.
    """

    def __init__(self, points, radius, size):
        self.size = size
        pts = np.asarray(points, dtype=np.int64).reshape(-1, 2)
        self.all = tuple(range(len(pts)))
        reach = int(math.ceil(radius)) + 1
        if len(pts) * (2 * reach + 1) ** 2 > _CELL_INDEX_MAX_ENTRIES:
            self.cells = None
            return
        offs = np.arange(-reach, reach + 1)
        cells = {}
        for i, (px, py) in enumerate(pts.tolist()):
            cx = px + offs
            cy = py + offs
            # distance from the point to the square [c, c + 1]: 0 inside, else to the nearer edge
            ddx = np.maximum(np.maximum(cx - px, 0), px - (cx + 1)).astype(np.float64)
            ddy = np.maximum(np.maximum(cy - py, 0), py - (cy + 1)).astype(np.float64)
            ok = (ddy[:, None] ** 2 + ddx[None, :] ** 2) <= radius * radius + _EPS
            ok &= ((cy >= 0) & (cy < size))[:, None] & ((cx >= 0) & (cx < size))[None, :]
            for iy, ix in zip(*np.nonzero(ok)):
                cells.setdefault(int(cy[iy]) * size + int(cx[ix]), []).append(i)
        self.cells = {k: tuple(v) for k, v in cells.items()}

    def get(self, x, y):
        """Ids of the points that can lie within the radius of (x, y) (a position on the map)."""
        if self.cells is None:
            return self.all
        return self.cells.get(int(y) * self.size + int(x), ())


def check_layout(config, robots, survivors=(), obstacles=()):
    """(config, (survivors, obstacles)) of a caller's layout (World.from_layout's arguments, rules
    in its docstring): the config with the layout's counts and robot_start, validated, and the
    survivors as (x, y, type, elimination_step) and obstacles as (x, y) in integer pixels. Raises
    ValueError (one line) for a layout off the map or inconsistent."""
    def whole(v):
        # numpy integers are fine; floats and bools are not pixels, types or steps
        return int(v) if isinstance(v, (int, np.integer)) and not isinstance(v, bool) else None

    robots = [tuple(p) for p in robots]
    if any(len(p) != 2 for p in robots):
        raise ValueError('invalid layout: every robot must be (x, y)')
    robots = [(float(x), float(y)) for x, y in robots]
    c = config.with_(robots=len(robots), survivors=len(survivors), obstacles=len(obstacles),
                     robot_start=tuple(v for p in robots for v in p))
    # validate() asks a seeded run for a survivor; the rest of its checks hold for a layout
    c.with_(survivors=max(1, len(survivors))).validate()
    size, taken = c.size, set()

    def pixel(what, i, x, y):
        px, py = whole(x), whole(y)
        if px is None or py is None or not (0 <= px < size and 0 <= py < size):
            raise ValueError(f'invalid layout: {what} {i} at ({x!r}, {y!r}) is not an integer '
                             f'pixel of the {size} px map')
        if (px, py) in taken:
            raise ValueError(f'invalid layout: {what} {i} at ({px}, {py}) shares its pixel '
                             'with another survivor or obstacle')
        taken.add((px, py))
        return px, py

    placed_survivors, placed_obstacles = [], []
    for i, s in enumerate(survivors):
        if len(s) != 4:
            raise ValueError(f'invalid layout: survivor {i} must be (x, y, type, elimination_step)')
        kind, elimination = whole(s[2]), whole(s[3])
        if kind is None or kind < 0 or elimination is None or not 0 <= elimination <= STEP_MAX:
            raise ValueError(f'invalid layout: survivor {i} needs an integer type >= 0 and '
                             f'an integer elimination_step in [0, {STEP_MAX}]')
        placed_survivors.append((*pixel('survivor', i, s[0], s[1]), kind, elimination))
    for i, o in enumerate(obstacles):
        if len(o) != 2:
            raise ValueError(f'invalid layout: obstacle {i} must be (x, y)')
        placed_obstacles.append(pixel('obstacle', i, o[0], o[1]))
    return c, (placed_survivors, placed_obstacles)


def draw(c, robot_types, layout=None):
    """(xs, ys, survivor types, elimination steps) of config c's placement: pixel lists of the
    robots, then the survivors, then the obstacles, drawn from the seed, or taken from layout
    (check_layout's (survivors, obstacles); the robots' entries are then 0, their starts being
    c.robot_start)."""
    nr, ns = c.robots, c.survivors
    if layout is None:
        g = rng_mod.make_rng(c.seed, rng_mod.PLACEMENT)
        n = c.robots + c.survivors + c.obstacles
        pix = g.choice(c.size * c.size, size=n, replace=False)
        xs, ys = (pix % c.size).tolist(), (pix // c.size).tolist()
        elim = g.integers(c.elimination_min, c.elimination_max + 1, size=ns).tolist()
        if c.scenario == 'heterogeneous':
            # Uniform over the robot types present ({0, 1} by default), so every survivor has a
            # possible rescuer even with explicit robot_types.
            kinds = sorted(set(robot_types))
            stypes = [kinds[k] for k in g.integers(0, len(kinds), size=ns).tolist()]
        else:
            stypes = [0] * ns
    else:
        # The same lists a seeded placement draws (robots, then survivors, then obstacles), so
        # World._place takes both alike; robot positions come from robot_start.
        survivors, obstacles = layout
        xs = [0] * nr + [s[0] for s in survivors] + [o[0] for o in obstacles]
        ys = [0] * nr + [s[1] for s in survivors] + [o[1] for o in obstacles]
        stypes = [s[2] for s in survivors]
        elim = [s[3] for s in survivors]
    return xs, ys, stypes, elim
