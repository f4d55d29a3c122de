"""The oracle (SPEC 4.7): the reference method that knows the noise model, the ceiling every method
is reported against.

It is given what no other controller is: the noise mode and its nominal constants (a, b, the
warm-up), the scenario's robot types and the number of survivors. From the step-0 map alone it
scores every area, then each robot visits the best areas of its own vertical strip (one strip per
robot of its type, so that every type covers the map), nearest first, sweeping each area along two
lanes that bring every pixel within the detection radius, and afterwards the rest of its strip.
It sends no messages and ignores its window: all it uses is the map and the model.

Scores (oracle_decoder):
  inverse  T solved from M T = C0 with the nominal constants (caepso_common.illusion.invert): exact
           under the deterministic readings of Eq. 7, so there the oracle knows every survivor
           area; an area is a target where T >= 0.5
  ring     the sum of log(1 + C0) over each area's 8 near neighbours, a matched filter of the ring
           a survivor lights; the top `survivors` areas are targets. It does not invert anything
           and is robust to weights and jitter the inverse amplifies
"""
import math

import numpy as np

from caepso_common.illusion import invert, near_sum
from caepso_common.protocol import EXPLOIT, SWEEP

from .baselines import Baseline, detected_obstacles
from .motion import blocked, steer

DECODERS = ('inverse', 'ring')
STUCK_STEPS = 40     # steps without getting closer to a waypoint before it is given up


def noise_steps(mode, warmup):
    """k of the step-0 map C0 = T + k (N + S) for a noise mode (0: no illusion term)."""
    if mode in ('none', 'random'):
        return 0
    if mode == 'illusion-recomputed':
        return 1
    return warmup


def area_scores(initial_map, grid, decoder, mode, a, b, warmup):
    """(scores, targets): a score per area (row-major) and the boolean mask of target areas."""
    c0 = np.asarray(initial_map, dtype=np.float64).reshape(grid, grid)
    if decoder == 'ring':
        return near_sum(np.log1p(np.maximum(c0, 0.0))), None
    k = noise_steps(mode, warmup)
    t_hat = invert(c0, a, 0.0 if mode == 'relational' else b, k) if k else c0
    return t_hat, t_hat >= 0.5


class OracleController(Baseline):
    """The noise-model oracle (SPEC 4.7): step-0 map -> scored areas -> a strip per robot of its
    type, best areas first, nearest first."""
    name = 'oracle'

    @staticmethod
    def given_of_world(world):
        """The ControllerParams values taken from the world's configuration (a WorldConfig) beyond
        its geometry: what only the reference method is given, the noise model and the scenario."""
        return dict(oracle_noise=world.noise, oracle_noise_a=world.noise_a, oracle_noise_b=world.noise_b,
                    oracle_warmup=world.illusion_warmup, oracle_survivors=world.survivors,
                    oracle_type_count=max(world.types()) + 1)

    def __init__(self, robot_id, params, seed, knowledge=None):
        super().__init__(robot_id, params, seed, knowledge)
        self._clear2 = params.obstacle_clearance ** 2
        self.queue = None        # [(row, col)] areas still to visit, in visiting order
        self.route = []          # waypoints (x, y) of the area being swept
        self.target = None       # (row, col) of that area
        self._best_d2, self._since = math.inf, 0

    def _plan(self, obs):
        p = self.params
        g = p.grid
        # a robot that joins after step 0 has no map: every area scores alike and it sweeps its strip
        initial_map = obs.initial_map or (0.0,) * (g * g)
        scores, targets = area_scores(initial_map, g, p.oracle_decoder, p.oracle_noise, p.oracle_noise_a,
                                      p.oracle_noise_b, p.oracle_warmup)
        if targets is None:
            order = np.argsort(-scores.ravel(), kind='stable')[:p.oracle_survivors]
            targets = np.zeros(g * g, bool)
            targets[order] = True
            targets = targets.reshape(g, g)
        n_types = max(1, p.oracle_type_count)
        mates = [i for i in range(p.swarm_size) if i % n_types == obs.robot_type % n_types] or [self.robot_id]
        rank = mates.index(self.robot_id) if self.robot_id in mates else self.robot_id % len(mates)
        lo, hi = rank * g // len(mates), (rank + 1) * g // len(mates)
        first = [(r, c) for r in range(g) for c in range(lo, hi) if targets[r, c]]
        rest = [(r, c) for r in range(g) for c in range(lo, hi) if not targets[r, c]]
        self.queue = [first, rest]

    def _next_area(self, x, y):
        a = self.params.area_size
        for tier in self.queue:
            if tier:
                best = min(range(len(tier)), key=lambda i: (((tier[i][1] + 0.5) * a - x) ** 2
                                                            + ((tier[i][0] + 0.5) * a - y) ** 2, i))
                return tier.pop(best)
        return None

    def _sweep(self, area, x, y):
        """Two lanes a quarter of the area in from its sides, end to end: every pixel of the area
        within the detection radius when area_size <= 4 radius (the default: 20 px, 5 px)."""
        a, hi = self.params.area_size, self.params.size - 1e-6
        r, c = area
        x0, y0 = c * a, r * a
        xs = (min(x0 + a / 4.0, hi), min(x0 + 3.0 * a / 4.0, hi))
        ys = (float(y0), min(y0 + a, hi))
        if abs(y - ys[1]) < abs(y - ys[0]):
            ys = ys[::-1]
        return [(xs[0], ys[0]), (xs[0], ys[1]), (xs[1], ys[1]), (xs[1], ys[0])]

    def step(self, obs, inbox):
        """One decision: towards the current waypoint of the current area at vmax."""
        if obs.done:
            return self._hold(obs)
        self._book(obs, inbox)
        if self.queue is None:
            self._plan(obs)
        x, y = obs.x, obs.y
        obstacles = detected_obstacles(obs)
        for _ in range(6):
            if not self.route:
                self.target = self._next_area(x, y)
                if self.target is None:
                    return self._command(obs, 0.0, 0.0, SWEEP)
                self.route = self._sweep(self.target, x, y)
                self._best_d2, self._since = math.inf, 0
            tx, ty = self.route[0]
            d2 = (tx - x) ** 2 + (ty - y) ** 2
            if d2 < self._best_d2 - 1e-9:
                self._best_d2, self._since = d2, 0
            else:
                self._since += 1
            if d2 <= 1e-12 or self._since > STUCK_STEPS or (
                    d2 <= 1.0 and obstacles and blocked(x, y, tx - x, ty - y, obstacles, self._clear2)):
                self.route.pop(0)
                self._best_d2, self._since = math.inf, 0
                continue
            break
        else:
            return self._command(obs, 0.0, 0.0, SWEEP)
        vx, vy = steer(x, y, tx, ty, self.params.vmax, obstacles, self._clear2)
        r, c = self.target
        return self._command(obs, vx, vy, EXPLOIT, r, c)
