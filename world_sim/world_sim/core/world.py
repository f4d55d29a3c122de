"""The world model of one run (SPEC 1-3): motion, detection, rescue, elimination, true and noisy
area credits, the per-robot Observation, over the placement of placement.py (the seed's draws or a
caller's layout). Pure: numpy only, no ROS.

Both engines (in-process and ROS) drive the same World, so a run's result depends only on its
config (seed included), never on the transport. The contract is docs/DESIGN.md, "Pure core APIs".

Conventions this module fixes, beyond DESIGN.md:
- Positions are clamped to [0, size - 1e-9] on both axes: a robot can touch every pixel of the last
  row/column and grid.area_of never needs its far-border special case.
- Obstacles are points at their integer coordinates. A move is blocked when its segment passes
  closer than obstacle_clearance to one (strictly: 0.4 px blocks, 0.5 px does not). A robot already
  closer than that (only possible after set_pose) may move iff it ends farther from the obstacle
  than it started, so it can never be trapped.
- Observation.vx/vy is the displacement actually applied in the last step: 0 after a blocked move
  or a hold, shorter than commanded at a wall.
- Events returned by apply() at step t carry step t, the step whose commands were applied, like
  the radio events of route(t) and the node's robot_late/robot_lost events of that step, so a
  step's batch (WorldEvents.step) and the event log share one step number. Survivor.end_step is
  t + 1, the first step at which the survivor is gone: for an elimination it equals its
  elimination_step (alive in Observation(e - 1), gone in Observation(e)); rescue_steps lists
  end_steps, i.e. the number of iterations it took.
- Coverage (mapped_fraction) is exact: free pixels (integer coordinates) within detection_radius
  of a position any robot has occupied. Positions are queued and stamped lazily, in one vectorised
  pass, when mapped_fraction is read, so a step costs one list append per moving robot.
"""
import math

import numpy as np

from caepso_common import grid, protocol
from caepso_common import rng as rng_mod
from . import placement
from .noise import make_noise
from .placement import ALIVE, ELIMINATED, RESCUED, NearIndex, Survivor

_EPS = 1e-9                                    # positions are clamped to [0, size - _EPS]


class World:
    """One run of the world. See the module docstring and docs/DESIGN.md for the contract.

    World(config) places everything from the seed; World.from_layout(config, robots, survivors,
    obstacles) places it where the caller says and runs it the same way.
    """

    def __init__(self, config):
        self._build(config.validate(), None)

    @classmethod
    def from_layout(cls, config, robots, survivors=(), obstacles=()):
        """A World whose robots, survivors and obstacles stand where the caller says: a scripted
        scenario (a test, a demonstration, a case a researcher wants to replay), run by the same
        motion, detection, rescue, elimination and noise code as a seeded World.

        robots: [(x, y)] in px, one per robot, ids in that order (types from config.robot_types or
        the scenario); survivors: [(x, y, type, elimination_step)] with integer pixel coordinates,
        ids in that order; obstacles: [(x, y)] integer pixels. Survivors and obstacles occupy
        distinct pixels, as a seeded placement's do; a robot may start anywhere on the map. The
        config's robots, survivors, obstacles and robot_start are replaced by the layout's (so
        description() and as_params() tell the run as it is); its other fields apply as given.
        No survivor at all is allowed here (a motion or coverage scenario), unlike a seeded
        World: with end_when_done such a run is over at step 0. Raises ValueError (one line)
        for a layout off the map or inconsistent, as validate() does for a config.
        """
        c, layout = placement.check_layout(config, robots, survivors, obstacles)
        world = cls.__new__(cls)
        world._build(c, layout)
        return world

    def _build(self, c, layout):
        """Set up the run of config c (validated): placed from the seed, or from layout
        (survivors, obstacles; the robots are c.robot_start) when from_layout() gives one."""
        self.config = c
        self.size = c.size
        self.area_size = c.area_size
        self.grid = c.grid
        self._hi = c.size - _EPS
        self._r2 = c.detection_radius * c.detection_radius
        self._vmax2 = c.vmax * c.vmax
        self._clear2 = c.obstacle_clearance * c.obstacle_clearance
        self.step = 0
        self.truth_version = 0
        self.collisions = 0
        self.robot_ids = tuple(range(c.robots))
        self.robot_types = tuple(c.types())
        self._place(layout)
        self._init_credits()
        # Two world generators: the random noise mode draws grid x grid numbers a step, and best-direction
        # ties must not depend on whether it does.
        self._noise = make_noise(c, rng_mod.make_rng(c.seed, rng_mod.WORLD, 0))
        self._tie_rng = rng_mod.make_rng(c.seed, rng_mod.WORLD, 1)
        self.initial_events = self._eliminate_due(0)   # survivors with elimination_step <= 0
        self._noise.reset(self._true)
        self._noisy_view = self._noise.values.view()
        self._noisy_view.flags.writeable = False
        self._true_view = self._true.view()
        self._true_view.flags.writeable = False
        self._init_windows()
        self._fresh_step = -1
        self._initial_map = None

    # ---------------------------------------------------------------- placement
    def _place(self, layout=None):
        c = self.config
        nr, ns = c.robots, c.survivors
        xs, ys, stypes, elim = placement.draw(c, self.robot_types, layout)
        self._x = [float(v) for v in xs[:nr]]
        self._y = [float(v) for v in ys[:nr]]
        starts = tuple(getattr(c, 'robot_start', ()))
        if starts:
            # Explicit starts replace only the robots: the same draws place survivors and
            # obstacles as for the seed alone. A start may sit on one (no check): it is the
            # caller's explicit choice, and the obstacle rule lets a robot move off.
            self._x = [min(float(v), self.size - _EPS) for v in starts[0::2]]
            self._y = [min(float(v), self.size - _EPS) for v in starts[1::2]]
        self.start_positions = tuple(zip(self._x, self._y))
        self._vx = [0.0] * nr
        self._vy = [0.0] * nr
        self._collided = [False] * nr
        self._rescued_last = [()] * nr
        self._lost = set()
        self.survivors = [Survivor(i, xs[nr + i], ys[nr + i], stypes[i], elim[i])
                          for i in range(ns)]
        self.obstacles = np.array(list(zip(xs[nr + ns:], ys[nr + ns:])),
                                  dtype=np.int64).reshape(-1, 2)
        self._obs_list = [tuple(p) for p in self.obstacles.tolist()]
        r = c.detection_radius
        self._surv_index = NearIndex([(s.x, s.y) for s in self.survivors], r, c.size)
        self._obs_index = NearIndex(self.obstacles, r, c.size)
        # A segment of length <= vmax starting in a cell can only pass near these obstacles.
        self._clear_index = NearIndex(self.obstacles, c.vmax + c.obstacle_clearance, c.size)
        # A detected survivor's elimination step is part of what the robot perceives of it (the
        # information boundary, SPEC 2.6): it is told nowhere else.
        self._surv_det = [protocol.Detection(protocol.SURVIVOR, s.id, float(s.x), float(s.y), s.type,
                                             s.elimination_step) for s in self.survivors]
        self._obs_det = [protocol.Detection(protocol.OBSTACLE, i, float(x), float(y), -1, 0)
                         for i, (x, y) in enumerate(self._obs_list)]
        self._elim_order = sorted(range(ns), key=lambda i: (elim[i], i))
        self._elim_next = 0
        self.rescue_steps = []
        # coverage
        self._seen = np.zeros((c.size, c.size), dtype=bool)
        self._free = np.ones((c.size, c.size), dtype=bool)
        if len(self.obstacles):
            self._free[self.obstacles[:, 1], self.obstacles[:, 0]] = False
        self._free_count = int(self._free.sum())
        self._cov_pending = list(self.start_positions)
        self._mapped = 0.0

    def _area(self, x, y):
        # x, y are clamped to [0, size), so int() is floor and the index is on the map
        a = self.area_size
        return int(y) // a * self.grid + int(x) // a

    # ---------------------------------------------------------------- credits
    def _init_credits(self):
        g = self.grid
        self._true = np.zeros((g, g), dtype=np.float64)
        self._area_alive = {}
        for s in self.survivors:
            a = self._area(s.x, s.y)
            self._area_alive.setdefault(a, []).append(s.id)
            self._true.flat[a] += 1.0
        self.alive = len(self.survivors)

    def _remove_survivor(self, s, state, by):
        s.state = state
        s.rescued_by = by
        s.end_step = self.step
        a = self._area(s.x, s.y)
        self._area_alive[a].remove(s.id)
        self._true.flat[a] -= 1.0
        self.alive -= 1
        self.truth_version += 1
        self._set_area_elimination(a)

    def _eliminate_due(self, event_step):
        """Eliminate the alive survivors whose elimination_step <= self.step."""
        events = []
        order, sv, step = self._elim_order, self.survivors, self.step
        while self._elim_next < len(order) and sv[order[self._elim_next]].elimination_step <= step:
            s = sv[order[self._elim_next]]
            self._elim_next += 1
            if s.state == ALIVE:
                self._remove_survivor(s, ELIMINATED, -1)
                events.append(protocol.Event(event_step, 'eliminated', -1, s.id,
                                             float(s.x), float(s.y)))
        return events

    # ---------------------------------------------------------------- perception windows
    def _init_windows(self):
        g, w = self.grid, self.grid + 4
        self._pw = w
        inner = np.arange(g * g)
        rows, cols = inner // g, inner % g
        offs = np.array(grid.WINDOW_OFFSETS)
        # flat index into a (g+4) x (g+4) array padded by 2, for every area x window cell
        self._win_idx = ((rows[:, None] + 2 + offs[None, :, 0]) * w
                         + (cols[:, None] + 2 + offs[None, :, 1]))
        self._center_pad = ((rows + 2) * w + cols + 2).tolist()
        self._credit_pad = np.full(w * w, -1.0)
        self._credit_inner = self._credit_pad.reshape(w, w)[2:-2, 2:-2]
        # elimination: max elimination_step of the area's alive survivors; no survivor -> base 0
        self._elim_pad = np.zeros(w * w, dtype=np.int64)
        self._elim_none = np.ones(w * w, dtype=bool)
        # alive survivors' latest elimination_step per area, for elimination_left() (monitors and
        # the ground-truth topic; never a robot's observation: SPEC 2.6)
        for a in self._area_alive:
            self._set_area_elimination(a)
        share = np.full(w * w, -1.0)
        counts = np.zeros(g * g)
        for x, y in self._obs_list:
            counts[self._area(x, y)] += 1
        share.reshape(w, w)[2:-2, 2:-2] = (counts / float(self.area_size ** 2)).reshape(g, g)
        # static: one tuple per area, built once
        self._share_win = [tuple(v) for v in share[self._win_idx].tolist()]
        self._robot_area = [-1] * len(self.robot_ids)
        self._areas_key = None   # robot areas the window take index was built for
        self._areas = []
        self._take_idx = None
        self._win_cache = {}

    def _set_area_elimination(self, a):
        if not hasattr(self, '_elim_pad'):
            return    # called during placement, before the windows exist
        ids = self._area_alive.get(a, ())
        p = self._center_pad[a]
        if ids:
            e = max(self.survivors[i].elimination_step for i in ids)
            self._elim_pad[p] = e
            self._elim_none[p] = False
        else:
            self._elim_pad[p] = 0
            self._elim_none[p] = True

    def _refresh(self):
        """Per-step credit windows of every robot's area, built on the first observe() of a step.

        Why it is cheap: of the two windows only the credits change every step (one vectorised
        take for all the robots' areas, whose take index changes only when a robot changes area);
        the obstacle shares are static."""
        self._credit_inner[...] = self._noise.values
        a_sz, g = self.area_size, self.grid
        ra = self._robot_area
        xs, ys = self._x, self._y
        for rid in self.robot_ids:
            # x, y are clamped to [0, size), so int() is floor and the index is on the map
            ra[rid] = int(ys[rid]) // a_sz * g + int(xs[rid]) // a_sz
        key = tuple(ra)
        if key != self._areas_key:
            self._areas_key = key
            self._areas = list(dict.fromkeys(key))
            self._take_idx = self._win_idx[self._areas]
        credits = self._credit_pad.take(self._take_idx).tolist()
        share = self._share_win
        self._win_cache = {a: (tuple(c), share[a]) for a, c in zip(self._areas, credits)}
        self._fresh_step = self.step

    def _windows(self, a):
        win = self._win_cache.get(a)
        if win is None:     # not a robot's area (the cache holds those): built on its own
            credit = tuple(self._credit_pad.take(self._win_idx[a]).tolist())
            win = self._win_cache[a] = (credit, self._share_win[a])
        return win

    # ---------------------------------------------------------------- public API
    @property
    def true_credit(self):
        """(grid, grid) float64, read-only view: alive unrescued survivors per area."""
        return self._true_view

    @property
    def noisy_credit(self):
        """(grid, grid) float64, read-only view of the noise buffer: what robots perceive."""
        return self._noisy_view

    def elimination_left(self):
        """(grid, grid) int64: steps left before the last alive survivor of each area is
        eliminated, 0 where none (the area message field, for monitors)."""
        w = self._pw
        e = self._elim_pad.reshape(w, w)[2:-2, 2:-2] - self.step
        e[self._elim_none.reshape(w, w)[2:-2, 2:-2]] = 0
        return e

    @property
    def lost(self):
        """Ids of the robots declared lost (mark_lost): they stay where they are and their commands
        are ignored for the rest of the run."""
        return frozenset(self._lost)

    @property
    def done(self):
        """Whether the run is over: max_steps reached, or with end_when_done no survivor left
        alive."""
        return self.step >= self.config.max_steps or (self.config.end_when_done and self.alive == 0)

    def positions(self):
        """{robot_id: (x, y)} at the current step."""
        return {rid: (self._x[rid], self._y[rid]) for rid in self.robot_ids}

    def observe(self, robot_id, inbox_count=0):
        """Observation(step) of one robot. Cheap: the windows of an area are built once a step."""
        if self._fresh_step != self.step:
            self._refresh()
        x, y = self._x[robot_id], self._y[robot_id]
        a = self._robot_area[robot_id]
        credit, share = self._windows(a)
        dets = ()
        cell = int(y) * self.size + int(x)
        near_s = self._surv_index.cells
        near_s = self._surv_index.all if near_s is None else near_s.get(cell)
        near_o = self._obs_index.cells
        near_o = self._obs_index.all if near_o is None else near_o.get(cell)
        if near_s or near_o:
            dets = []
            r2 = self._r2
            if near_s:
                sv = self.survivors
                for i in near_s:
                    s = sv[i]
                    if s.state == ALIVE and (s.x - x) ** 2 + (s.y - y) ** 2 <= r2:
                        dets.append(self._surv_det[i])
            if near_o:
                ol = self._obs_list
                for i in near_o:
                    ox, oy = ol[i]
                    if (ox - x) ** 2 + (oy - y) ** 2 <= r2:
                        dets.append(self._obs_det[i])
            dets = tuple(dets)
        initial = ()
        if self.step == 0:
            if self._initial_map is None:
                self._initial_map = tuple(self._noise.values.ravel().tolist())
            initial = self._initial_map
        g = self.grid
        return protocol.Observation(
            self.step, robot_id, self.robot_types[robot_id], x, y,
            self._vx[robot_id], self._vy[robot_id], a // g, a % g,
            credit, share, dets, self._collided[robot_id],
            self._rescued_last[robot_id], inbox_count, initial, self.done)

    def apply(self, commands):
        """Move every robot at once (commands: {robot_id: Command or None}; missing or None =
        hold still, commands of lost robots are ignored) after scoring area choices, then rescue,
        step += 1, elimination and one noise step. Returns the events, stamped with the step the
        commands were for."""
        if self.done:
            raise RuntimeError(f'the run is over at step {self.step}: apply() is not allowed')
        n = len(self.robot_ids)
        for rid in commands:
            if not (type(rid) is int and 0 <= rid < n):
                self._check_id(rid)
        version = self.truth_version
        t = self.step
        events = []
        xs, ys, vxs, vys = self._x, self._y, self._vx, self._vy
        lost = self._lost
        collided = self._collided
        # Area choices are scored first, against the true credits of step t: those that existed when
        # the robot decided, not those left after this step's rescues.
        for rid in self.robot_ids:
            cmd = commands.get(rid)
            if cmd is not None and cmd.area_choice is not None and rid not in lost:
                events.append(self._score_area_choice(t, rid, cmd.area_choice, (xs[rid], ys[rid])))
        hi, vmax2 = self._hi, self._vmax2
        self._rescued_last = [()] * n
        pending = self._cov_pending
        for rid in self.robot_ids:
            collided[rid] = False
            cmd = commands.get(rid)
            if cmd is None or rid in lost:
                vxs[rid] = vys[rid] = 0.0
                continue
            vx, vy = float(cmd.vx), float(cmd.vy)
            if not (math.isfinite(vx) and math.isfinite(vy)):
                vx = vy = 0.0
            n2 = vx * vx + vy * vy
            if n2 > vmax2:
                k = self.config.vmax / math.sqrt(n2)
                vx *= k
                vy *= k
            x, y = xs[rid], ys[rid]
            # clamp to [0, hi]: the same comparisons as min(max(v, 0.0), hi), without the calls
            nx = x + vx
            if nx < 0.0:
                nx = 0.0
            elif nx > hi:
                nx = hi
            ny = y + vy
            if ny < 0.0:
                ny = 0.0
            elif ny > hi:
                ny = hi
            if nx == x and ny == y:
                vxs[rid] = vys[rid] = 0.0
                continue
            hit = self._blocking_obstacle(x, y, nx, ny)
            if hit >= 0:
                vxs[rid] = vys[rid] = 0.0
                collided[rid] = True
                self.collisions += 1
                events.append(protocol.Event(t, 'collision', rid, hit, x, y))
                continue
            vxs[rid], vys[rid] = nx - x, ny - y
            xs[rid], ys[rid] = nx, ny
            pending.append((nx, ny))
        self.step = t + 1         # from here on, survivors that go are gone at step t + 1
        events.extend(self._rescue(t))
        events.extend(self._eliminate_due(t))
        self._noise.step(self._true, self.truth_version != version)
        return events

    def _blocking_obstacle(self, x0, y0, x1, y1):
        """Id of the first obstacle (by id) the segment passes closer than the clearance to, -1."""
        index = self._clear_index
        cand = index.all if index.cells is None else index.cells.get(int(y0) * self.size + int(x0))
        if not cand:
            return -1
        dx, dy = x1 - x0, y1 - y0
        l2 = dx * dx + dy * dy
        c2 = self._clear2
        ol = self._obs_list
        for i in cand:
            ox, oy = ol[i]
            t = ((ox - x0) * dx + (oy - y0) * dy) / l2
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            px, py = x0 + t * dx - ox, y0 + t * dy - oy
            if px * px + py * py < c2:
                d0 = (x0 - ox) ** 2 + (y0 - oy) ** 2
                if d0 < c2 and (x1 - ox) ** 2 + (y1 - oy) ** 2 > d0:
                    continue      # already too close (set_pose): moving away is allowed
                return i
        return -1

    def _rescue(self, t):
        """Every alive survivor with a robot of its type within the detection radius is rescued
        by the nearest such robot (ties: lowest id)."""
        best = {}
        r2, sv = self._r2, self.survivors
        index = self._surv_index
        cells, size = index.cells, self.size
        xs, ys, types = self._x, self._y, self.robot_types
        for rid in self.robot_ids:
            x, y, kind = xs[rid], ys[rid], types[rid]
            near = index.all if cells is None else cells.get(int(y) * size + int(x))
            if not near:
                continue
            for i in near:
                s = sv[i]
                if s.state != ALIVE or s.type != kind:
                    continue
                d2 = (s.x - x) ** 2 + (s.y - y) ** 2
                if d2 <= r2 and (i not in best or d2 < best[i][0]):
                    best[i] = (d2, rid)     # robots in id order: '<' keeps the lowest id on ties
        events = []
        if not best:
            return events
        by_robot = {}
        for i in sorted(best):
            rid = best[i][1]
            s = sv[i]
            self._remove_survivor(s, RESCUED, rid)
            self.rescue_steps.append(self.step)
            by_robot.setdefault(rid, []).append(i)
            events.append(protocol.Event(t, 'rescued', rid, i, float(s.x), float(s.y)))
        for rid, ids in by_robot.items():
            self._rescued_last[rid] = tuple(ids)
        return events

    def _score_area_choice(self, t, rid, choice, pos):
        """Compare a robot's area choice with the best near direction by TRUE credit."""
        r0, c0 = int(choice.from_row), int(choice.from_col)
        if not grid.on_map(r0, c0, self.grid):
            raise ValueError(f'area_choice of robot {rid} from off-map area ({r0}, {c0})')
        vals = []
        for dr, dc in grid.NEAR_OFFSETS:
            r, c = r0 + dr, c0 + dc
            vals.append(self._true[r, c] if grid.on_map(r, c, self.grid) else 0.0)
        top = max(vals)
        best_dir = 0
        if top > 0:
            ties = [d + 1 for d, v in enumerate(vals) if v == top]
            # ties drawn, never by index (SPEC 4.4.1); a draw only when there is a tie
            best_dir = ties[0] if len(ties) == 1 else int(ties[self._tie_rng.integers(len(ties))])
        d = int(choice.direction)
        return protocol.Event(t, 'area_choice', rid, d, pos[0], pos[1], best_dir,
                              bool(choice.positive), d != 0 and d == best_dir)

    def mark_lost(self, robot_id):
        """The robot stays where it is for the rest of the run; its commands are ignored and its
        observations can still be computed."""
        self._check_id(robot_id)
        self._lost.add(robot_id)
        self._vx[robot_id] = self._vy[robot_id] = 0.0

    def set_pose(self, robot_id, x, y):
        """Put a robot at (x, y) (clamped to the map), e.g. a robot that rejoins; it is no longer
        lost. No collision check: it is a placement, not a move."""
        self._check_id(robot_id)
        x = min(max(float(x), 0.0), self._hi)
        y = min(max(float(y), 0.0), self._hi)
        self._lost.discard(robot_id)
        self._x[robot_id], self._y[robot_id] = x, y
        self._vx[robot_id] = self._vy[robot_id] = 0.0
        self._collided[robot_id] = False
        self._cov_pending.append((x, y))
        self._fresh_step = -1

    def _check_id(self, robot_id):
        if not 0 <= robot_id < len(self.robot_ids):
            raise ValueError(f'unknown robot id {robot_id}')

    # ---------------------------------------------------------------- coverage
    @property
    def mapped_fraction(self):
        """Fraction of the free pixels within detection_radius of a position a robot occupied."""
        if self._cov_pending:
            self._stamp(np.array(self._cov_pending, dtype=np.float64))
            self._cov_pending = []
            self._mapped = float((self._seen & self._free).sum()) / max(self._free_count, 1)
        return self._mapped

    def _stamp(self, pos, chunk=4096):
        """Mark the pixels within detection_radius of every queued position (vectorised)."""
        r = self.config.detection_radius
        reach = int(math.ceil(r))
        offs = np.arange(-reach, reach + 2)     # pixels of [floor(p) - r, floor(p) + 1 + r]
        size = self.size
        seen = self._seen.reshape(-1)
        for k in range(0, len(pos), chunk):
            p = pos[k:k + chunk]
            f = np.floor(p).astype(np.int64)
            X = f[:, :1] + offs[None, :]
            Y = f[:, 1:] + offs[None, :]
            ok = ((Y - p[:, 1:]) ** 2)[:, :, None] + ((X - p[:, :1]) ** 2)[:, None, :] <= r * r
            ok &= ((Y >= 0) & (Y < size))[:, :, None] & ((X >= 0) & (X < size))[:, None, :]
            seen[(Y[:, :, None] * size + X[:, None, :])[ok]] = True

    # ---------------------------------------------------------------- reports
    def summary(self):
        """The run's figures as a dict (survivors rescued, eliminated and alive, steps, mapped
        fraction, collisions, rescue steps): the core of summary.json."""
        counts = [0, 0, 0]
        for s in self.survivors:
            counts[s.state] += 1
        return {'survivors': len(self.survivors), 'rescued': counts[RESCUED],
                'eliminated': counts[ELIMINATED], 'alive': counts[ALIVE],
                'steps_run': self.step, 'mapped_fraction': self.mapped_fraction,
                'collisions': self.collisions, 'rescue_steps': list(self.rescue_steps)}

    def description(self):
        """Static description of the run (WorldDescription)."""
        c = self.config
        return {'seed': c.seed, 'size': c.size, 'area_size': c.area_size,
                'grid': self.grid, 'noise': c.noise, 'scenario': c.scenario,
                'max_steps': c.max_steps, 'comm_range': c.comm_range,
                'detection_radius': c.detection_radius,
                'robot_ids': list(self.robot_ids), 'robot_types': list(self.robot_types),
                'robot_start': [list(p) for p in self.start_positions],
                'obstacles': [list(p) for p in self._obs_list],
                'params': c.as_params()}
