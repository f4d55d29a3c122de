"""Small pure helpers for the controller tests: build Observations and peer messages directly, and
drive a controller in a tiny kinematic stand-in for the world (no world_sim.world needed).
"""
import math

from caepso_common import grid
from caepso_common.protocol import (HELP_ACK, HELP_REQUEST, OBSTACLE, SURVIVOR, Detection, Help,
                                    KnowledgeShare, MaskCell, Observation)

from caepso_ros.core.eliminations import KnownSurvivors
from caepso_ros.core.params import ControllerParams

G = grid.GRID
A = grid.AREA_SIZE


def area_of(x, y):
    return grid.area_of(x, y)


def window_from_map(credit_map, row, col, off=-1.0):
    """25 window values of area (row, col) from a 625-list (row-major); off-map = off."""
    out = []
    for dr, dc in grid.WINDOW_OFFSETS:
        r, c = row + dr, col + dc
        out.append(credit_map[r * G + c] if grid.on_map(r, c) else off)
    return tuple(out)


def window(center=0.0, near=None, far=None, default=0.0, row=12, col=12, off=-1.0):
    """A window: center value, {direction: value} for the near layer (1..8), {number: value} for
    the far layer (1..16), default elsewhere; cells off the map of area (row, col) are `off`."""
    vals = [default] * 25
    vals[grid.WINDOW_CENTER] = center
    for d, v in (near or {}).items():
        vals[grid.NEAR_WINDOW_INDEX[d - 1]] = v
    for f, v in (far or {}).items():
        vals[grid.FAR_WINDOW_INDEX[f - 1]] = v
    for i, (dr, dc) in enumerate(grid.WINDOW_OFFSETS):
        if not grid.on_map(row + dr, col + dc):
            vals[i] = off
    return tuple(vals)


def known(step=0, row=12, col=12, near=None, far=None, center=0, area_size=20):
    """A KnownSurvivors holding, for each window cell given (near direction / far number ->
    steps left), one detected survivor in that area with that elimination time."""
    k = KnownSurvivors(area_size, 25, 5.0)
    cells = [(grid.WINDOW_CENTER, center)] if center else []
    cells += [(grid.NEAR_WINDOW_INDEX[d - 1], v) for d, v in (near or {}).items()]
    cells += [(grid.FAR_WINDOW_INDEX[f - 1], v) for f, v in (far or {}).items()]
    for n, (i, left) in enumerate(cells):
        dr, dc = grid.WINDOW_OFFSETS[i]
        x, y = (col + dc + 0.5) * area_size, (row + dr + 0.5) * area_size
        k.known[1000 + n] = (x, y, (row + dr) * 25 + col + dc, step + left)
    return k


def survivor(id, x, y, type=0, elimination_step=20000):
    return Detection(SURVIVOR, id, float(x), float(y), type, elimination_step)


def obstacle(id, x, y):
    return Detection(OBSTACLE, id, float(x), float(y), -1, 0)


def obs(step=0, x=250.5, y=250.5, robot_id=0, robot_type=0, vx=0.0, vy=0.0, credit=None,
        detections=(), collided=False, rescued=(), inbox_count=0, initial_map=(), done=False):
    row, col = area_of(x, y)
    if credit is None:
        credit = window(0.0, row=row, col=col)
    share = tuple(0.0 if v >= 0 else -1.0 for v in credit)
    return Observation(step, robot_id, robot_type, float(x), float(y), float(vx), float(vy), row, col,
                       tuple(credit), share, tuple(detections), collided, tuple(rescued),
                       inbox_count, tuple(initial_map), done)


def share(sender, step, expertness=0.0, best=(250.0, 250.0), fitness=0.0, cells=(), seq=0):
    return KnowledgeShare(step, sender, seq, float(expertness), float(best[0]), float(best[1]),
                          float(fitness), tuple(cells), step + 1)


def cell(index, value, flag):
    return MaskCell(index, float(value), flag)


def request(origin, request_seq, sender=None, hops=0, step=0, target=(100.0, 100.0),
            survivor_type=0, deadline=1000, seq=0):
    sender = origin if sender is None else sender
    r, c = area_of(*target)
    return Help(step, HELP_REQUEST, sender, seq, origin, request_seq, -1, r, c, float(target[0]),
                float(target[1]), survivor_type, deadline, hops, step + 1)


def ack(origin, request_seq, helper, sender=None, hops=0, step=0, target=(100.0, 100.0),
        survivor_type=0, deadline=1000, seq=0):
    sender = helper if sender is None else sender
    r, c = area_of(*target)
    return Help(step, HELP_ACK, sender, seq, origin, request_seq, helper, r, c, float(target[0]),
                float(target[1]), survivor_type, deadline, hops, step + 1)


def norm(vx, vy):
    return math.hypot(vx, vy)


def angle_between(ax, ay, bx, by):
    """Unsigned angle (degrees) between two vectors."""
    d = math.atan2(ay, ax) - math.atan2(by, bx)
    d = (d + math.pi) % (2 * math.pi) - math.pi
    return abs(math.degrees(d))


class MiniWorld:
    """A tiny kinematic world: static credit map, static survivors/obstacles, rescue by type.

    Not the real world model: just enough to drive a controller for many steps in tests.
    """

    def __init__(self, credit_map=None, start=(250.5, 250.5), robot_type=0, survivors=(),
                 obstacles=(), radius=5.0, size=500, initial_map=True):
        self.map = list(credit_map) if credit_map is not None else [0.0] * (G * G)
        self.x, self.y = start
        self.vx = self.vy = 0.0
        self.type = robot_type
        self.survivors = [tuple(s) for s in survivors]   # (id, x, y, type)
        self.obstacles = [tuple(o) for o in obstacles]   # (id, x, y)
        self.r2 = radius * radius
        self.size = size
        self.step = 0
        self.rescued = ()
        self.collided = False
        self.send_map = initial_map
        self.trace = []

    def observe(self, robot_id=0, inbox_count=0):
        """The Observation of the robot's current state: its area, credit window, and the survivors
        and obstacles within the detection radius."""
        row, col = area_of(self.x, self.y)
        dets = [survivor(i, sx, sy, t) for i, sx, sy, t in self.survivors
                if (sx - self.x) ** 2 + (sy - self.y) ** 2 <= self.r2]
        dets += [obstacle(i, ox, oy) for i, ox, oy in self.obstacles
                 if (ox - self.x) ** 2 + (oy - self.y) ** 2 <= self.r2]
        credit = window_from_map(self.map, row, col)
        init = tuple(self.map) if (self.step == 0 and self.send_map) else ()
        return obs(self.step, self.x, self.y, robot_id, self.type, self.vx, self.vy, credit,
                   dets, self.collided, self.rescued, inbox_count, init)

    def apply(self, cmd):
        """Move the robot by the command's velocity, clamped to the map and blocked by obstacles
        (collided then set), and rescue the survivors of its type in range, as the world would."""
        vx, vy = cmd.vx, cmd.vy
        hi = self.size - 1e-9
        nx = min(max(self.x + vx, 0.0), hi)
        ny = min(max(self.y + vy, 0.0), hi)
        self.collided = False
        for _, ox, oy in self.obstacles:
            dx, dy = nx - self.x, ny - self.y
            l2 = dx * dx + dy * dy
            if l2 == 0:
                continue
            t = max(0.0, min(1.0, ((ox - self.x) * dx + (oy - self.y) * dy) / l2))
            if (self.x + t * dx - ox) ** 2 + (self.y + t * dy - oy) ** 2 < 0.25:
                self.collided = True
        if self.collided:
            nx, ny = self.x, self.y
        self.vx, self.vy = nx - self.x, ny - self.y
        self.x, self.y = nx, ny
        rescued = []
        for s in list(self.survivors):
            i, sx, sy, t = s
            if t == self.type and (sx - self.x) ** 2 + (sy - self.y) ** 2 <= self.r2:
                rescued.append(i)
                self.survivors.remove(s)
                r, c = area_of(sx, sy)
                self.map[r * G + c] = max(0.0, self.map[r * G + c] - 1.0)
        self.rescued = tuple(rescued)
        self.step += 1
        self.trace.append((self.x, self.y))


def drive(ctrl, world, steps, inbox_fn=None):
    """Run ctrl in world for `steps` steps; returns the commands."""
    cmds = []
    for _ in range(steps):
        inbox = inbox_fn(world.step) if inbox_fn else []
        cmd = ctrl.step(world.observe(ctrl.robot_id, len(inbox)), inbox)
        cmds.append(cmd)
        world.apply(cmd)
    return cmds


def params(**changes):
    return ControllerParams(**changes)
