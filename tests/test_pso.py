"""Basic PSO (SPEC 4.1): Eq. 1 with Eq. 2, personal best by reward, g from peers, sharing."""
import math

import pytest

from caepso_common import rng as rng_mod
from caepso_common.protocol import KnowledgeShare

from caepso_ros.core.motion import clamp, inertia_weight
from caepso_ros.core.params import ControllerParams
from caepso_ros.core.registry import make_controller

from sim_helpers import ScriptedWorld, drive, obs, share, window

P = ControllerParams()


def draws(seed, robot_id, n):
    return make_draws(seed, robot_id)[:n]


def make_draws(seed, robot_id):
    return rng_mod.make_rng(seed, rng_mod.CONTROLLER, robot_id).random(512).tolist()


def expected_velocity(v, x, p, g, t, r):
    w = inertia_weight(t, P.w1, P.w2, P.max_steps)
    return clamp(w * v[0] + P.c1 * r[0] * (p[0] - x[0]) + P.c2 * r[2] * (g[0] - x[0]),
                 w * v[1] + P.c1 * r[1] * (p[1] - x[1]) + P.c2 * r[3] * (g[1] - x[1]), P.vmax)


def test_velocity_is_eq1_with_the_controller_random_stream():
    seed, rid = 11, 2
    r = make_draws(seed, rid)
    ctrl = make_controller('pso', rid, P, seed)
    a = (250.5, 250.5)
    ctrl.step(obs(0, *a, robot_id=rid, credit=window(1.0)), [])          # reward 1 at a: p = a
    b = (250.8, 250.6)
    peer = share(0, 0, best=(300.0, 200.0), fitness=10.0)
    cmd = ctrl.step(obs(1, *b, robot_id=rid, vx=0.3, vy=0.1, credit=window(0.0)), [peer])
    # step 0 drew V(0) (4 draws, 2 used) and its r1, r2 (4): step 1 uses draws 8..11
    want = expected_velocity((0.3, 0.1), b, a, (300.0, 200.0), 1, r[8:12])
    assert (cmd.vx, cmd.vy) == pytest.approx(want)
    assert math.hypot(cmd.vx, cmd.vy) <= P.vmax


def test_the_first_velocity_is_a_random_v0_within_vmax_seeded_per_robot():
    # SPEC 4.1: V(0) ~ U(-vmax, vmax) per axis; at step 0 p = g = x, so Eq. 1 gives w V(0)
    for rid in (0, 3):
        r = make_draws(5, rid)
        cmd = make_controller('pso', rid, P, 5).step(obs(0, 250.5, 250.5, robot_id=rid), [])
        v0 = ((2 * r[0] - 1) * P.vmax, (2 * r[1] - 1) * P.vmax)
        w = inertia_weight(0, P.w1, P.w2, P.max_steps)
        assert (cmd.vx, cmd.vy) == pytest.approx(clamp(w * v0[0], w * v0[1], P.vmax))
        assert (cmd.vx, cmd.vy) != (0.0, 0.0)
    # the ablation: V(0) = 0 and the swarm never moves
    frozen = ControllerParams(random_initial_velocity=False)
    world = ScriptedWorld([0.0] * 625, start=(250.5, 250.5))
    drive(make_controller('pso', 0, frozen, 1), world, 200)
    assert set(world.trace) == {(250.5, 250.5)}
    # with V(0) it moves, and is pulled back to p = g = its start: the paper's stagnation
    world = ScriptedWorld([0.0] * 625, start=(250.5, 250.5))
    drive(make_controller('pso', 0, P, 1), world, 200)
    assert max(math.hypot(x - 250.5, y - 250.5) for x, y in world.trace) > 0.1


def test_personal_best_is_the_position_of_the_best_reward():
    ctrl = make_controller('pso', 0, P, 1)
    ctrl.step(obs(0, 100.5, 100.5, credit=window(0.0)), [])
    ctrl.step(obs(1, 101.5, 100.5, credit=window(1.0)), [])
    ctrl.step(obs(2, 102.5, 100.5, credit=window(1.0)), [])             # a tie keeps the first
    ctrl.step(obs(3, 103.5, 100.5, credit=window(0.0)), [])
    assert (ctrl.best.x, ctrl.best.y, ctrl.best.fitness) == (101.5, 100.5, 1.0)
    ctrl.step(obs(4, 104.5, 100.5, credit=window(1.0), rescued=(3,)), [])
    assert (ctrl.best.x, ctrl.best.fitness) == (104.5, 11.0)


def test_peer_bests_older_than_share_period_are_forgotten():
    seed = 5
    r = make_draws(seed, 0)
    ctrl = make_controller('pso', 0, P, seed)
    ctrl.step(obs(0, 250.5, 250.5, credit=window(1.0)), [share(1, 0, best=(10.0, 10.0), fitness=50.0)])
    for t in range(1, P.share_period + 2):
        cmd = ctrl.step(obs(t, 250.5, 250.5, credit=window(0.0)), [])
    t = P.share_period + 1
    # the share of step 0 is now older than share_period: g = p = x, V = w V = 0
    assert (cmd.vx, cmd.vy) == pytest.approx(expected_velocity((0, 0), (250.5, 250.5),
                                                               (250.5, 250.5), (250.5, 250.5), t,
                                                               r[4 * t:4 * t + 4]))
    assert (cmd.vx, cmd.vy) == pytest.approx((0.0, 0.0))


def test_hostile_or_own_id_shares_are_refused():
    ctrl = make_controller('pso', 0, P, 1)
    bad = [share(0, 0, best=(1.0, 1.0), fitness=1e9),                 # our own id
           share(1, 0, best=(-1e9, 1e9), fitness=1e9),                # off the map
           share(2, 0, best=(1.0, 1.0), fitness=float('nan'))]
    ctrl.step(obs(1, 250.5, 250.5, credit=window(0.0)), bad)
    assert ctrl.rejected == 3
    assert ctrl.best.social(1) == (250.5, 250.5)


def test_shares_every_share_period_with_ratio_expertness_and_no_cells():
    world = ScriptedWorld([1.0] * 625, start=(250.5, 250.5))
    ctrl = make_controller('pso', 3, P, 1)
    cmds = drive(ctrl, world, 3 * P.share_period + 1)
    for t, c in enumerate(cmds):
        shares = [m for m in c.outbox if isinstance(m, KnowledgeShare)]
        assert len(shares) == (1 if t % P.share_period == 0 else 0)
        assert len(c.outbox) == len(shares)
        for m in shares:
            assert (m.step, m.sender_id, m.seq, m.cells) == (t, 3, 0, ())
            r, p = c.total_reward, c.total_punishment
            assert m.expertness == pytest.approx((r - p) / (r + p + 1))
        assert c.area_choice is None


def test_pso_stagnates():
    # the paper's finding: with w rising from 0.2 and p = g = its start, it barely moves
    world = ScriptedWorld([0.0] * 625, start=(250.5, 250.5))
    ctrl = make_controller('pso', 0, P, 1)
    drive(ctrl, world, 500)
    assert math.hypot(world.x - 250.5, world.y - 250.5) < 5.0
