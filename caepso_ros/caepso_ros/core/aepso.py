"""AEPSO (SPEC 4.2): Eq. 6 velocity, environment reduction, credit assignment, communication, help
requests, boundary condition and suspend factor. No memory of searched areas and no map: it acts on
the current perception window (giving it one makes the experiment trivial, SPEC 4.2).

One step, in order:
  1. credit assignment of the step (credit.py); the suspend counter counts steps without a find;
  2. area change: the coverage of the left area is forgotten (AEPSO has no memory of areas);
     the pixels seen from the current position are marked;
  3. inbox: personal bests heard (for g), help requests/acks (help.py);
  4. decision, first that applies:
     a. HELP: heading to a request it acknowledged (until within detection radius / deadline);
     b. BOUNDARY: a relocation in progress keeps its heading at vmax (boundary_steps steps);
     c. EXPLORE: travelling to a chosen area: head to its centre at vmax until inside it;
     then Algorithm 2 of the paper:
     d. EXPLORE: the current area's perceived credit is 0 (or this visit has searched it): choose
        the next area from the window (environment.py): near (an AreaChoice is recorded), else
        far; none: a random heading kept until the robot enters a new area; a free-heading robot
        closer than boundary_margin to the border relocates (BOUNDARY);
     e. (CAEPSO only) low performance -> exploration;
     f. BOUNDARY: suspend factor, t_suspend steps without a find -> punish_suspend and a
        relocation (heading within boundary_angle_deg of the map centre; uniformly random with
        suspend_relocation), counter reset; with
        boundary_free_only false, also an exploiting robot closer than boundary_margin to the
        border;
     g. EXPLOIT: Eq. 6 velocity (motion.py) with the sweep rule below;
  5. help triggers (a detected survivor of another type; an exploited area whose KNOWN elimination
     time, eliminations.KnownSurvivors, is shorter than the time needed to finish it), re-sends; a
     KnowledgeShare every share_period steps (expertness (R - P)/(R + P + 1), personal best, no
     cells).

Sweep rule [C]: the sweep heading (vmax towards the nearest unseen pixel of the current area)
replaces the fittest Eq. 6 candidate when that candidate stalls (speed < stagnation_speed), or when
it predicts no more reward than staying still and reveals fewer unseen pixels of the area than the
sweep heading would (or none). So exploitation searches the area instead of freezing, and a
candidate that finds a survivor or avoids a collision still wins. The nearest unseen pixel is
kept as the target while it is unseen; a new one is taken from the smallest ring around the robot
holding an unseen pixel, the one most in line with the current velocity (motion.Coverage).

Leaving a searched area [C]: AEPSO exploits an area while its perceived credit is > 0 and until
the current visit has seen observe_fraction of the area's free pixels; then it explores (chooses
the next area) as if the credit were 0. It forgets the area as soon as it leaves it, so it may
come back and search it again: it has no memory of searched areas.

Suspend counter: steps since the last find (detection of a rescuable survivor or rescue) or
relocation (SPEC 4.2 c, g); with suspend_per_area, only the exploiting steps in the current area
since entering it or the last find [C].

Obstacles [C]: every steered move (travel, relocation, sweep, help, random heading) that a detected
obstacle would block is rotated by +-45, +-90, +-135, 180 degrees, first free one wins.
"""
import math
from typing import NamedTuple, Optional

from caepso_common.grid import WINDOW_CENTER
from caepso_common.protocol import (BOUNDARY, EXPLOIT, EXPLORE, HELP, OBSTACLE, AreaChoice, Help,
                                    KnowledgeShare)

from . import environment as env
from .base import Controller, PersonalBest
from .eliminations import KnownSurvivors
from .help import HelpManager
from .motion import Coverage, Eq6Scorer, avoid, eq6_candidates, heading, inertia_weight, steer

TWO_PI = 2.0 * math.pi


class Move(NamedTuple):
    """What one decision rule of a step chose: the velocity, the behaviour, the target area
    (-1, -1: none) and the near-area choice the world scores (only a choice of Eq. 6's near
    areas carries one)."""

    vx: float
    vy: float
    behaviour: int
    target_row: int
    target_col: int
    choice: Optional[AreaChoice] = None


class AEPSOController(Controller):
    """AEPSO (SPEC 4.2): PSO with environment reduction, credit assignment, communication, help and
    the suspend factor and boundary condition; the steps of one decision are listed in this
    module's docstring."""
    name = 'aepso'
    remember_coverage = False

    def __init__(self, robot_id, params, seed, knowledge=None):
        super().__init__(robot_id, params, seed, knowledge)
        p = self.params
        self.grid = p.grid
        self.best = PersonalBest(p.share_period)
        self.cov = Coverage(p.size, p.area_size, p.coverage_radius, self.remember_coverage)
        self.scorer = Eq6Scorer(p, self.cov)
        self.help = HelpManager(self.robot_id, p)
        self.known = KnownSurvivors(p.area_size, self.grid, p.detection_radius)
        self._clear2 = p.obstacle_clearance * p.obstacle_clearance
        self._stall2 = p.stagnation_speed * p.stagnation_speed
        self._sweep_rate = 2.0 * p.coverage_radius * p.vmax      # px^2 a straight sweep sees / step
        self.area = (-1, -1)
        self.target = None            # (row, col) of the area it travels to
        self.heading = None           # random exploration heading (radians) while no target
        self.reloc_left = 0           # steps left of a boundary / suspend relocation
        self.reloc_heading = 0.0
        self.suspend = 0              # steps since the last find or relocation
        self.exploit_steps = 0        # steps spent exploiting the current area
        self.exploit_idle = 0         # exploiting steps since entering the area or the last find
        self.area_help_asked = False  # elimination-time help asked for the current area visit
        self.last_choice = None       # (kind, number) of the last area choice
        self.relocations = 0
        self.sweep_steps = 0
        self._swept = False           # this visit has seen observe_fraction of the area
        self._other_type_here = False  # this visit detected, in the area, a survivor it cannot rescue
        self._area_obstacles = {}     # area index -> ids of obstacles detected in it
        self._area_pixels = p.area_size * p.area_size
        self._draw = self.uniform if p.choice_ties_random else None
        self._suspend_per_area = p.suspend_per_area

    # ================================================================= hooks (CAEPSO overrides)
    def _on_enter(self, obs):
        """Entering a new area: AEPSO forgets what it saw of the area it left."""
        self._swept = False
        self._area_obstacles.clear()

    def _record_obstacles(self, obs):
        a, g = self.params.area_size, self.grid
        for d in obs.detections:
            if d.kind == OBSTACLE:
                k = (int(d.y) // a) * g + int(d.x) // a
                ids = self._area_obstacles.get(k)
                if ids is None:
                    ids = self._area_obstacles[k] = set()
                ids.add(d.id)

    def _swept_now(self):
        """The robot has seen observe_fraction of the current area's free pixels (area_size^2
        minus the obstacles it detected there)."""
        ids = self._area_obstacles.get(self.cov.index)
        free = self._area_pixels - (len(ids) if ids else 0)
        return self.cov.area_seen >= self.params.observe_fraction * free

    def _perceive(self, obs, obstacle_ids):
        """After marking coverage. AEPSO: has this visit swept the area?"""
        if obstacle_ids:
            self._record_obstacles(obs)
        if not self._swept and self._swept_now():
            self._swept = True

    def _exploitable(self, obs):
        return obs.window_credit[WINDOW_CENTER] > 0.0 and not self._swept

    def _target_valid(self):
        return True

    def _low_performance(self, obs):
        return False

    def _choose(self, obs):
        """(kind, number, (row, col)) of the next area, kind in near/far/map; (None, 0, None)."""
        kind, n = env.window_choice(obs.window_credit, self.known, obs.area_row, obs.area_col,
                                    obs.step, self.params.tie_tolerance, self._draw)
        r, c = obs.area_row, obs.area_col
        if kind == 'near':
            return kind, n, env.near_target(r, c, n)
        if kind == 'far':
            return kind, n, env.far_target(r, c, n)
        return None, 0, None

    def _on_exploit_step(self, obs):
        """Called once per exploiting step (CAEPSO: periodic leave force)."""

    def _merge(self, msg, step):
        """CAEPSO: merge mask cells."""

    def _share(self, obs):
        b = self.best
        self.outbox.share(self.expertness, b.x, b.y, b.fitness)

    def _on_sweep_done(self, obs):
        """The current area is fully seen while still exploited: no sweep target."""
        self._swept = True
        return None

    # ================================================================= step
    def step(self, obs, inbox):
        """One decision: the Command for this observation, and the outbox (shares, help) it sends
        with it."""
        if obs.done:
            return self._hold(obs)
        p = self.params
        t = obs.step
        x, y = obs.x, obs.y
        out = self.outbox
        out.reset(t)
        own_type = obs.robot_type
        surv = []
        obst = []
        others = []
        obstacle_ids = ()
        if obs.detections:
            ids = []
            for d in obs.detections:
                if d.kind == OBSTACLE:
                    obst.append((d.x, d.y))
                    ids.append(d.id)
                elif d.survivor_type == own_type:
                    surv.append((d.x, d.y))
                else:
                    others.append(d)
            obstacle_ids = ids
        found = bool(surv) or bool(obs.rescued_ids)
        if obs.detections or self.known.known:
            self.known.update(obs)
        self.credit.update(len(obs.rescued_ids), obs.window_credit[WINDOW_CENTER] > 0.0, found, obs.collided)
        if found:
            self.suspend = 0
            self.exploit_idle = 0
        elif not self._suspend_per_area:
            self.suspend += 1
        area = (obs.area_row, obs.area_col)
        entered = area != self.area
        if entered:
            self.area = area
            self.cov.set_area(obs.area_row, obs.area_col)
            self.exploit_steps = 0
            self.exploit_idle = 0
            self.area_help_asked = False
            if self._suspend_per_area:
                self.suspend = 0
            if self.heading is not None:
                self.heading = None        # a random heading is kept until a new area
            self._other_type_here = False
            self._on_enter(obs)
        if others and not self._other_type_here:
            a = p.area_size
            for d in others:
                if int(d.y) // a == obs.area_row and int(d.x) // a == obs.area_col:
                    self._other_type_here = True
        self.cov.mark(x, y)
        self._perceive(obs, obstacle_ids)
        if inbox:
            self._read_inbox(obs, inbox, bool(surv))
        self.best.update(x, y, self.credit.last)

        vx, vy, behaviour, target_row, target_col, choice = self._decide(obs, obst, surv)

        # help triggers and re-sends
        help_manager = self.help
        for d in (others if p.help_enabled else ()):
            row, col = int(d.y) // p.area_size, int(d.x) // p.area_size
            help_manager.ask_survivor(t, d.id, row, col, d.x, d.y, d.survivor_type,
                                      max(0, d.elimination_step - t), out)
        if behaviour == EXPLOIT and p.help_enabled and not self.area_help_asked:
            left = self.known.left(obs.area_row, obs.area_col, t)
            if left > 0:
                unseen = p.area_size * p.area_size - self.cov.area_seen
                if left < unseen / self._sweep_rate:
                    self.area_help_asked = True
                    cx, cy = env.area_center(obs.area_row, obs.area_col, p.area_size)
                    help_manager.ask(t, obs.area_row, obs.area_col, cx, cy, -1, left, out)
        help_manager.tick(t, out)
        if t % p.share_period == 0:
            self._share(obs)
        return self._command(obs, vx, vy, behaviour, target_row, target_col, choice)

    # ================================================================= inbox
    def _read_inbox(self, obs, inbox, busy):
        """busy: this step the robot detects a survivor of its own type (it is rescuing it)."""
        t = obs.step
        if self.params.help_ack_on_evidence:
            # [C] SPEC 4.2 e: acknowledge on what the robot knows (not busy with a survivor of its
            # own, the target reachable by the deadline), never on the area credit the illusion
            # inflates (the ablation help_ack_on_evidence=false: only when not exploiting)
            available, reach = not busy, (obs.x, obs.y, self.params.vmax)
        else:
            available, reach = self._behaviour != EXPLOIT, None
        for msg in inbox:
            if isinstance(msg, KnowledgeShare):
                if self._share_ok(msg, t):
                    self.best.hear(msg)
                    self._merge(msg, t)
            elif isinstance(msg, Help):
                if self._help_ok(msg, t):
                    self.help.receive(msg, t, obs.robot_type, available, self.outbox, reach)
            else:
                self.rejected += 1

    # ================================================================= decision
    def _decide(self, obs, obst, surv):
        p = self.params
        t = obs.step
        x, y = obs.x, obs.y
        vmax = p.vmax
        c2 = self._clear2
        # a. help
        ht = self.help.help_target(t, x, y)
        if ht is not None:
            self.target = None
            self.heading = None
            self.reloc_left = 0
            vx, vy = steer(x, y, ht[0], ht[1], vmax, obst, c2)
            a = p.area_size
            return Move(vx, vy, HELP, min(int(ht[1]) // a, self.grid - 1), min(int(ht[0]) // a, self.grid - 1))
        # b. relocation in progress
        if self.reloc_left > 0:
            return self._relocate_step(obs, obst)
        # c. travelling
        if self.target is not None:
            if (obs.area_row, obs.area_col) == self.target or not self._target_valid():
                self.target = None
            else:
                tx, ty = env.area_center(self.target[0], self.target[1], p.area_size)
                vx, vy = steer(x, y, tx, ty, vmax, obst, c2)
                return Move(vx, vy, EXPLORE, self.target[0], self.target[1])
        # Algorithm 2: a zero area -> choose a new one; low performance -> explore; suspend or
        # boundary -> relocation; else Eq. 6.
        if not self._exploitable(obs):
            return self._explore(obs, obst)
        if self._low_performance(obs):
            return self._explore(obs, obst)          # CAEPSO: the hook applied the leave force
        if self.suspend >= p.t_suspend:
            self.credit.punish(p.punish_suspend)
            return self._start_relocation(obs, obst, suspend=True)
        if not p.boundary_free_only and env.near_border(x, y, p.size, p.boundary_margin):
            return self._start_relocation(obs, obst)
        return self._exploit(obs, obst, surv)

    def _explore(self, obs, obst):
        p = self.params
        x, y = obs.x, obs.y
        kind, n, tgt = self._choose(obs)
        self.last_choice = (kind, n)
        choice = None
        if kind is not None:
            self.target = tgt
            self.heading = None
            if kind == 'near':
                idx = env.NEAR_WINDOW_INDEX[n - 1]
                choice = AreaChoice(obs.area_row, obs.area_col, n, obs.window_credit[idx] > 0.0)
            tx, ty = env.area_center(tgt[0], tgt[1], p.area_size)
            vx, vy = steer(x, y, tx, ty, p.vmax, obst, self._clear2)
            return Move(vx, vy, EXPLORE, tgt[0], tgt[1], choice)
        # no target: a free heading
        if env.near_border(x, y, p.size, p.boundary_margin):
            return self._start_relocation(obs, obst)
        if self.heading is None:
            self.heading = TWO_PI * self.uniform()
        vx, vy = heading(self.heading, p.vmax)
        vx, vy = avoid(x, y, vx, vy, obst, self._clear2)
        return Move(vx, vy, EXPLORE, -1, -1)

    def _start_relocation(self, obs, obst, suspend=False):
        """Boundary condition (near the border: a heading towards the middle) or suspend factor (no
        find for t_suspend steps): by suspend_relocation, a suspended robot near the border heads
        for the middle and an interior one takes a random heading (text), or every suspend heads
        for the middle (centre) or takes a random heading (random) [C]."""
        p = self.params
        self.suspend = 0
        self.target = None
        self.heading = None
        self.relocations += 1
        u = self.uniform()     # one draw either way: the ablation keeps the random stream aligned
        rule = p.suspend_relocation
        if suspend and (rule == 'random' or (rule == 'text' and not env.near_border(
                obs.x, obs.y, p.size, p.boundary_margin))):
            self.reloc_heading = env.random_heading(u)
        else:
            self.reloc_heading = env.relocation_heading(obs.x, obs.y, p.size, p.boundary_angle_deg, u)
        self.reloc_left = p.boundary_steps
        return self._relocate_step(obs, obst)

    def _relocate_step(self, obs, obst):
        self.reloc_left -= 1
        vx, vy = heading(self.reloc_heading, self.params.vmax)
        vx, vy = avoid(obs.x, obs.y, vx, vy, obst, self._clear2)
        return Move(vx, vy, BOUNDARY, -1, -1)

    def _exploit(self, obs, obst, surv):
        p = self.params
        t = obs.step
        x, y = obs.x, obs.y
        self.exploit_steps += 1
        if self.credit.idle:
            self.exploit_idle += 1
            if self._suspend_per_area:
                self.suspend += 1
        self._on_exploit_step(obs)
        b = self.best
        gx, gy = b.social(t)
        w = inertia_weight(t, p.w1, p.w2, p.max_steps)
        r1x, r1y, r2x, r2y = self.uniform4()
        cands = eq6_candidates(obs.vx, obs.vy, x, y, b.x, b.y, gx, gy, w, p.c1, p.c2,
                               r1x, r1y, r2x, r2y, p.vmax)
        sc = self.scorer
        sc.x, sc.y = x, y
        sc.area_row, sc.area_col = obs.area_row, obs.area_col
        sc.window = obs.window_credit
        sc.survivors = surv
        sc.obstacles = obst
        k, vx, vy, prim, rev = sc.best(cands)
        stall = vx * vx + vy * vy < self._stall2
        if stall or prim <= sc.stay_fitness:
            tgt = self.cov.nearest_unseen(x, y, obs.vx, obs.vy)
            if tgt is None:
                tgt = self._on_sweep_done(obs)
            if tgt is not None:
                svx, svy = steer(x, y, tgt[0], tgt[1], p.vmax, obst, self._clear2)
                if stall or rev <= 0 or self.cov.reveal(x + svx, y + svy) > rev:
                    self.sweep_steps += 1
                    vx, vy = svx, svy
        return Move(vx, vy, EXPLOIT, obs.area_row, obs.area_col)
