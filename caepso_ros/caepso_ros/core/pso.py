"""Basic PSO (SPEC 4.1; paper Eq. 1-5): the baseline that stagnates.

V(0) ~ U(-vmax, vmax) per axis (random_initial_velocity; with V(0) = 0 and p = g = x at the start
every term stays 0 until a perceived area beats the robot's own). V = w V + c1 r1 (p - x) + c2 r2 (g - x) with w by
Eq. 2, r1, r2 ~ U(0, 1) per dimension, clamped to vmax [C]; x(t + 1) = x(t) + V (the world moves
and clamps). The fitness of a position is its perceived (noisy) credit plus the credit-assignment
value of the step (SPEC 4.1, 4.2 c), and a robot evaluates every position it perceives: its own
(credit plus the step's whole value: a rescue here, a collision here) and the centre of each window
area (credit plus reward_positive where the credit is positive, what the robot would be paid
there). p is the best evaluated so far (Eq. 3): the robot's own position on ties (the credit is flat
over an area, and the first point of a plateau as p would pull the robot back to where it entered
it), a window area only when strictly better. So p climbs the credit landscape the robot sees,
moves the robot by Eq. 1, and stops where no perceived area beats where it stands: a local top of
the noisy credits, the stagnation the paper shows. g is the best p among itself and the personal
bests heard from peers, which the radio delivers only from robots within comm_range, within the last
share_period steps (Eq. 4). Ablations (pso_fitness): area, the robot's own position only (p follows
x, and a robot with no better peer in range stops within a pixel or two of its start, w being 0.2
then); reward, the first version, the step's value alone with the first position on ties (the same
almost everywhere, so p and g stay at the start). No area logic, no obstacle avoidance, no help: it
converges on the best position its neighbourhood has found and stagnates there, which is the
paper's finding [P].

Every share_period steps it broadcasts a KnowledgeShare with expertness (R - P)/(R + P + 1), its
personal best and fitness, and no cells.
"""
from caepso_common.grid import WINDOW_CENTER, WINDOW_OFFSETS
from caepso_common.protocol import EXPLOIT, EXPLORE, SURVIVOR, KnowledgeShare

from .base import Controller, PersonalBest
from .motion import inertia_weight, pso_velocity


class PSOController(Controller):
    """Basic PSO (SPEC 4.1), the baseline the paper shows stagnating: Eq. 1-5 with the perceived
    credit plus the credit-assignment reward of the positions it perceives as fitness, no area
    logic."""
    name = 'pso'

    def __init__(self, robot_id, params, seed, knowledge=None):
        super().__init__(robot_id, params, seed, knowledge)
        self.best = PersonalBest(params.share_period)
        self._started = False

    def step(self, obs, inbox):
        """One decision: the Eq. 1 velocity from the personal and the heard global best, clamped to
        vmax."""
        if obs.done:
            return self._hold(obs)
        p = self.params
        t = obs.step
        self.outbox.reset(t)
        found = bool(obs.rescued_ids)
        if not found:
            for d in obs.detections:
                if d.kind == SURVIVOR and d.survivor_type == obs.robot_type:
                    found = True
                    break
        here = obs.window_credit[WINDOW_CENTER]
        positive = here > 0.0
        reward = self.credit.update(len(obs.rescued_ids), positive, found, obs.collided)
        for msg in inbox:
            if isinstance(msg, KnowledgeShare):
                if self._share_ok(msg, t):
                    self.best.hear(msg)
            elif msg.sender_id == self.robot_id:
                self.rejected += 1
        b = self.best
        if p.pso_fitness == 'reward':
            b.update(obs.x, obs.y, reward)
        else:
            b.update(obs.x, obs.y, here + reward, newer_on_ties=True)
            if p.pso_fitness == 'window':
                self._evaluate_window(obs)
        gx, gy = b.social(t)
        w = inertia_weight(t, p.w1, p.w2, p.max_steps)
        v0x, v0y = obs.vx, obs.vy
        if not self._started:
            self._started = True
            if p.random_initial_velocity:
                # V(0) ~ U(-vmax, vmax)^2 from the robot's own stream, drawn before Eq. 1's
                # r1, r2 of the first step (SPEC 4.1)
                u = self.uniform4()
                v0x, v0y = (2.0 * u[0] - 1.0) * p.vmax, (2.0 * u[1] - 1.0) * p.vmax
        r1x, r1y, r2x, r2y = self.uniform4()
        vx, vy = pso_velocity(v0x, v0y, obs.x, obs.y, b.x, b.y, gx, gy, w, p.c1, p.c2,
                              r1x, r1y, r2x, r2y, p.vmax)
        if t % p.share_period == 0:
            self.outbox.share(self.expertness, b.x, b.y, b.fitness)
        return self._command(obs, vx, vy, EXPLOIT if positive else EXPLORE)

    def _evaluate_window(self, obs):
        """The perceived window areas as candidate personal bests, at their centres: credit plus
        what being there pays (reward_positive in a positive area); off-map areas (-1) are no
        position. Strictly better only, in WINDOW_OFFSETS order (the first of equal areas)."""
        a = self.params.area_size
        paid = self.params.reward_positive
        update = self.best.update
        row, col = obs.area_row, obs.area_col
        for k, c in enumerate(obs.window_credit):
            if k == WINDOW_CENTER or c < 0.0:
                continue
            dr, dc = WINDOW_OFFSETS[k]
            update((col + dc + 0.5) * a, (row + dr + 0.5) * a, c + paid if c > 0.0 else c)
