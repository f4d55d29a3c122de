"""CAEPSO (SPEC 4.3, 4.4): AEPSO plus a mask (memory of area credits), speculation, observation,
leave force, knowledge sharing by expertness, and area choice with past knowledge.

Additions to AEPSO (aepso.py), in the order of a step:
  - mask: initialised from obs.initial_map at the first step (SPEC 4.3 a). Without an initial map
    (a robot that joins late) every cell starts at NO_MAP_VALUE, "unknown, worth a visit", and
    speculation lowers it to what the robot perceives [C];
  - speculation every step on the 5 x 5 window (Mask.speculate, SPEC 4.3 c);
  - observation (SPEC 4.3 b): when the robot's own coverage of its current area reaches
    observe_fraction of the area's free pixels (area_size^2 minus the obstacles it detected there),
    Mask.observe; coverage of every area is kept (unlike AEPSO) [C]. Not while the robot has, in
    this visit, detected there a survivor it cannot rescue: the paper observes an area once its
    survivors are located and rescued, and a 0 would hide the survivor from the robots that can
    rescue it [C]. A self-observation counts as progress for the suspend factor when
    suspend_on_observation [C];
  - leave force (SPEC 4.3 d): on entering an area (every entry, also when passing through) and every
    t_leave steps spent exploiting it, Mask.leave_force(cut = leave_cut);
  - low performance: t_idle exploiting steps in the area without a find -> leave force and
    exploration (a new area is chosen although the current value is still positive) [P rule,
    C counter: it starts when the robot enters the area];
  - exploit while the MASK value of the current area is > 0 (not the perceived value);
  - area choice (SPEC 4.3 f, 4.4.2) when the current mask value is 0 or exploration is forced: near
    direction d scores mask(d) * (1 + beta (c_d + 1)/(b_d + 2)) with past knowledge
    (knowledge.direction_score), mask(d) without; the best positive score wins (ties: earliest
    known elimination time, eliminations.KnownSurvivors, then lowest direction); else the far layer
    by mask value; else the area with the highest mask value of the whole map other than the
    current one (nearest first, then lowest index); else a random heading as AEPSO. A travel is
    abandoned when the target's mask value falls to 0 (a peer observed it) [C];
  - knowledge sharing (DESIGN.md): every share_period steps a KnowledgeShare with expertness
    E = self-observations + (R - P)/(R + P + 1), personal best and mask cells: observations
    always, speculations only when E is strictly greater than that of every peer heard since the
    previous share round (and at least one was heard). Received cells go through Mask.merge with
    sender_more_expert = sender's E > own E (strictly): ties make both non-experts.
"""
import math
import operator

from caepso_common.packed_cells import PackedCells
from caepso_common.protocol import NEIGHBOR_OBSERVATION, SELF_OBSERVATION, MaskCell

from .aepso import AEPSOController
from .knowledge import direction_score
from .learned import LearnedKnowledge
from .mask import Mask
from . import environment as env

NO_MAP_VALUE = 1.0e6   # [C] mask value of every area when no initial map was received


class CAEPSOController(AEPSOController):
    """CAEPSO (SPEC 4.3): AEPSO deciding by an area mask shared between robots (observation,
    speculation, leave force) and weighed by past knowledge; the rules are in this module's
    docstring."""
    name = 'caepso'
    remember_coverage = True

    def __init__(self, robot_id, params, seed, knowledge=None):
        super().__init__(robot_id, params, seed, knowledge)
        self._mask = Mask(None, grid=self.grid)
        self._mask_ready = False
        use = self.params.use_knowledge and knowledge is not None
        # two kinds of knowledge (SPEC 4.4, 4.5): the paper's direction counts weigh the area
        # choice; a learned window model replaces the credits the mask holds by its scores
        self._learned = knowledge if use and isinstance(knowledge, LearnedKnowledge) else None
        self._past = knowledge if use and self._learned is None else None
        if self._learned is not None and self._learned.grid != self.grid:
            raise ValueError(f'learned knowledge is for a {self._learned.grid} x {self._learned.grid} grid, '
                             f'this map has {self.grid} x {self.grid} areas')
        self._scored_window = None     # learned: the last window scored (skipped when unchanged)
        self._peer_e = {}              # sender id -> (step, expertness) of its last share
        self._merged = {}              # sender id -> (cells object, sender_more_expert) merged
        self._map_empty = False        # every mask value is 0 (it stays so: values only fall)
        self._spec_area = -1           # area and window of the last speculation
        self._spec_window = ()
        self.observations = 0
        self.leave_forces = 0
        self.low_performance_switches = 0

    # ---------------------------------------------------------------- API
    def step(self, obs, inbox):
        """One decision as AEPSO's, on mask values; the first call builds the mask from the initial
        map (scored by learned knowledge when given) or, without one, from NO_MAP_VALUE."""
        if not self._mask_ready:
            self._mask_ready = True
            if obs.initial_map and self._learned is not None:
                k = self._learned
                self._mask = Mask([k.value(v) for v in k.score_map(obs.initial_map)], grid=self.grid)
            elif obs.initial_map:
                self._mask = Mask(obs.initial_map, grid=self.grid)
            else:
                self._mask = Mask([NO_MAP_VALUE] * (self.grid * self.grid), grid=self.grid)
        return super().step(obs, inbox)

    def mask(self):
        """(values (25, 25) float64, flags (25, 25) uint8), read-only, rebuilt only after a change
        (the robot node asks every step)."""
        return self._mask.arrays()

    @property
    def expertness(self):
        """Expertness E (SPEC 4.3 e, Mask.expertness): a robot that mapped more areas ranks higher
        when peers decide whose speculations to take."""
        return self._mask.expertness(self.credit.ratio())

    # ---------------------------------------------------------------- hooks
    def _index(self, obs):
        return obs.area_row * self.grid + obs.area_col

    def _leave_force(self, index):
        if not self.params.leave_force:
            return
        if self._mask.leave_force(index, self.params.leave_cut):
            self.leave_forces += 1

    def _on_enter(self, obs):
        self._leave_force(self._index(obs))

    def _perceive(self, obs, obstacle_ids):
        m = self._mask
        idx = self._index(obs)
        w = obs.window_credit
        if self._learned is not None:
            self._perceive_learned(obs, idx, obstacle_ids)
            return
        # Speculation is min(mask, perceived) and mask values only fall, so after one call the
        # window's cells are <= what was perceived; if nothing perceived has dropped since (same
        # area), another call cannot change anything: skip it (the literal illusion only grows).
        if self.params.speculation and (idx != self._spec_area
                                        or not all(map(operator.ge, w, self._spec_window))):
            m.speculate(obs.area_row, obs.area_col, w)
        self._spec_area, self._spec_window = idx, w
        if obstacle_ids:
            self._record_obstacles(obs)
        if m.flags[idx] != SELF_OBSERVATION and not self._other_type_here and self._swept_now():
            self._observe(idx)

    def _perceive_learned(self, obs, idx, obstacle_ids):
        """With learned knowledge the mask holds scores, not credits: speculation compares the
        score of the current area, from the window perceived now (its exact feature window), with
        the mask and keeps the lower (SPEC 4.5). The raw credits are on another scale and are not
        compared with it. A window equal to the last one scored gives the same score: skipped."""
        m = self._mask
        w = obs.window_credit
        if self.params.speculation and w != self._scored_window:
            self._scored_window = w
            m.lower(idx, self._learned.value(self._learned.score(w)))
        if obstacle_ids:
            self._record_obstacles(obs)
        if m.flags[idx] != SELF_OBSERVATION and not self._other_type_here and self._swept_now():
            self._observe(idx)

    def _observe(self, idx):
        self._mask.observe(idx)
        self.observations += 1
        if self.params.suspend_on_observation:
            self.suspend = 0

    def _exploitable(self, obs):
        return self._mask.values[self._index(obs)] > 0.0

    def _target_valid(self):
        r, c = self.target
        return self._mask.values[r * self.grid + c] > 0.0

    def _low_performance(self, obs):
        if self.exploit_idle >= self.params.t_idle:
            self._leave_force(self._index(obs))
            self.exploit_idle = 0
            self.low_performance_switches += 1
            return True
        return False

    def _on_exploit_step(self, obs):
        if self.exploit_steps % self.params.t_leave == 0:
            self._leave_force(self._index(obs))

    def _on_sweep_done(self, obs):
        idx = self._index(obs)
        if self._mask.flags[idx] != SELF_OBSERVATION and not self._other_type_here:
            self._observe(idx)
        return None

    def _choose(self, obs):
        if self._map_empty:
            return None, 0, None
        p = self.params
        g = self.grid
        values = self._mask.values
        r, c = obs.area_row, obs.area_col
        tol = p.tie_tolerance
        past, beta = self._past, p.beta
        scores = []
        for d, (dr, dc) in enumerate(env.NEAR_OFFSETS, 1):
            rr, cc = r + dr, c + dc
            if 0 <= rr < g and 0 <= cc < g:
                v = values[rr * g + cc]
                scores.append(direction_score(v, d, past, beta) if v > 0.0 else 0.0)
            else:
                scores.append(-1.0)
        t, known = obs.step, self.known
        d = env.best_of(scores, known.window(r, c, t, env.NEAR_WINDOW_INDEX), tol, self._draw)
        if d:
            return 'near', d, env.near_target(r, c, d)
        scores = []
        for dr, dc in env.FAR_OFFSETS:
            rr, cc = r + dr, c + dc
            scores.append(values[rr * g + cc] if 0 <= rr < g and 0 <= cc < g else -1.0)
        f = env.best_of(scores, known.window(r, c, t, env.FAR_WINDOW_INDEX), tol, self._draw)
        if f:
            return 'far', f, env.far_target(r, c, f)
        here = r * g + c
        top = 0.0
        for i, v in enumerate(values):
            if v > top and i != here:
                top = v
        if top <= 0.0:
            if values[here] <= 0.0:
                self._map_empty = True   # values only fall: nothing will ever be positive again
            return None, 0, None
        best, bd = -1, math.inf
        floor = top - tol
        for i, v in enumerate(values):
            if v >= floor and v > 0.0 and i != here:
                dd = (i // g - r) ** 2 + (i % g - c) ** 2
                if dd < bd:
                    best, bd = i, dd
        return 'map', 0, (best // g, best % g)

    def _merge(self, msg, step):
        self._peer_e[msg.sender_id] = (msg.step, msg.expertness)
        cells = msg.cells
        if not cells:
            return
        expert = msg.expertness > self.expertness
        last = self._merged.get(msg.sender_id)
        if last is not None and last[0] is cells and (last[1] or not expert):
            return      # the same cells merged before: a no-op (values only fall, flags settle)
        self._merged[msg.sender_id] = (cells, expert)
        m = self._mask
        flags, values = m.flags, m.values
        # only the cells that can change something go through Mask.merge (which validates them)
        try:
            todo = (_packed_todo if type(cells) is PackedCells else _todo)(cells, flags, values, expert)
        except Exception:  # noqa: BLE001 - a malformed cell: let Mask.merge judge every cell
            todo = list(cells)
        if not todo:
            return
        before = m.rejected_cells
        m.merge(todo, expert)
        if m.rejected_cells != before:
            self.rejected += 1

    def _share(self, obs):
        t = obs.step
        e = self.expertness
        oldest = t - self.params.share_period
        heard = [pe for s, pe in sorted(self._peer_e.items()) if pe[0] >= oldest]
        expert = bool(heard) and all(e > pe[1] for pe in heard)
        b = self.best
        self.outbox.share(e, b.x, b.y, b.fitness, self._mask.cells_to_share(expert))


def _todo(cells, flags, values, expert):
    """The cells of a share that can change something in a mask of these flags and values: a
    received observation where the own cell is none, a lower speculation from a more expert
    sender."""
    todo = []
    for c in cells:
        own = flags[c.index]
        if own == SELF_OBSERVATION or own == NEIGHBOR_OBSERVATION:
            continue
        f = c.flag
        if f == SELF_OBSERVATION or f == NEIGHBOR_OBSERVATION:
            todo.append(c)
        elif expert and c.value < values[c.index]:
            todo.append(c)
    return todo


def _packed_todo(cells, flags, values, expert):
    """_todo for cells read from bytes (PackedCells, the ros engine): the same rule over the
    arrays' columns, with a MaskCell made only for a chosen cell (a share of 400 cells used to
    cost a robot 400 objects)."""
    todo = []
    for i, v, f in zip(cells.index.tolist(), cells.value.tolist(), cells.flag.tolist()):
        own = flags[i]
        if own == SELF_OBSERVATION or own == NEIGHBOR_OBSERVATION:
            continue
        if f == SELF_OBSERVATION or f == NEIGHBOR_OBSERVATION or (expert and v < values[i]):
            todo.append(MaskCell(i, v, f))
    return todo
