"""Small pure helpers for the controller tests: build Observations and peer messages directly, and
drive a controller in a real World laid out by the test, with a scripted credit map (ScriptedWorld).
"""
import math
from dataclasses import replace

from caepso_common import grid
from caepso_common.protocol import (HELP_ACK, HELP_REQUEST, OBSTACLE, SURVIVOR, AreaChoice, Command,
                                    Detection, Help, KnowledgeShare, MaskCell, Observation)

from world_sim.core.config import WorldConfig
from world_sim.core.radio import Radio
from world_sim.core.swarm_step import SwarmStep
from world_sim.core.world import World

G = grid.GRID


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
    # imported here: the world's own tests (world_sim/test) use this module without caepso_ros
    from caepso_ros.core.eliminations import KnownSurvivors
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


class ScriptedWorld:
    """A real World (World.from_layout) of one robot, whose credit map is scripted by the test.

    Motion, clamping, speed limit, obstacle blocking (the config's obstacle_clearance), detections,
    collisions, rescue and elimination are the World's. The only scripted part is the credit map
    the controller perceives (the test's input): each observation's credit window is cut from
    `self.map`, the step-0 initial map is `self.map` (or none, initial_map=False), and a survivor
    the World reports rescued lowers its area's scripted credit by 1 (not below 0). The obstacle
    share window is the World's own, from the real obstacles. The World's robot 0 stands for the
    controller: its observations carry the controller's robot_id.

    survivors: [(x, y, type)] or [(x, y, type, elimination_step)] (default 20000), ids in that
    order; obstacles: [(x, y)]; world: WorldConfig fields (noise 'none' and end_when_done False by
    default: the scripted map is what the robot perceives, and a test runs its number of steps).
    """

    def __init__(self, credit_map=None, start=(250.5, 250.5), robot_type=0, survivors=(),
                 obstacles=(), initial_map=True, **world):
        self.map = list(credit_map) if credit_map is not None else [0.0] * (G * G)
        config = WorldConfig(**{'robot_types': (robot_type,), 'noise': 'none', 'end_when_done': False,
                                **world})
        self.world = World.from_layout(config, robots=[start],
                                       survivors=[tuple(s) if len(s) == 4 else (*s, 20000) for s in survivors],
                                       obstacles=obstacles)
        # the step is the engines' own (SwarmStep.close: barrier, apply, recording)
        self.swarm = SwarmStep(self.world, Radio(self.world.config))
        self.send_map = initial_map
        self.collided = False
        self.events = []
        self.trace = []

    @property
    def step(self):
        """The World's step."""
        return self.world.step

    @property
    def x(self):
        """The robot's x (px)."""
        return self.world.positions()[0][0]

    @property
    def y(self):
        """The robot's y (px)."""
        return self.world.positions()[0][1]

    def observe(self, robot_id=0, inbox_count=0):
        """The World's Observation of the robot, with the credit window (and the step-0 initial
        map) of the scripted map, under the controller's robot_id."""
        o = self.world.observe(0, inbox_count)
        init = tuple(self.map) if (o.step == 0 and self.send_map) else ()
        return replace(o, robot_id=robot_id,
                       window_credit=window_from_map(self.map, o.area_row, o.area_col),
                       initial_map=init)

    def apply(self, cmd):
        """Close the step with this command (the engines' SwarmStep over the World); a rescue it
        reports lowers the scripted credit of the survivor's area."""
        # as the World's robot 0 (the controller's id may be another); its outbox goes nowhere:
        # the only robot has no peer
        assert self.swarm.add_command(0, replace(cmd, robot_id=0), 0) == 'taken', cmd
        events = self.swarm.close().events
        self.events.extend(events)
        self.collided = any(e.kind == 'collision' for e in events)
        for e in events:
            if e.kind == 'rescued':
                r, c = area_of(e.x, e.y)
                self.map[r * G + c] = max(0.0, self.map[r * G + c] - 1.0)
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


def seeded_random_commands(observations, gens):
    """Commands for these observations drawn from gens ({robot id: generator}): a velocity in
    [-1.2, 1.2]^2 (beyond vmax, so clamping is exercised) and, every 10 steps, an area choice;
    what the world-model tests drive a World with."""
    cmds = {}
    for o in observations:
        vx, vy = gens[o.robot_id].uniform(-1.2, 1.2, 2)
        choice = AreaChoice(o.area_row, o.area_col, 1 + o.step % 8, True) if o.step % 10 == 0 else None
        cmds[o.robot_id] = Command(o.step, o.robot_id, vx, vy, area_choice=choice)
    return cmds
