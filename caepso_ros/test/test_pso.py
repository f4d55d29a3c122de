"""Basic PSO (SPEC 4.1): Eq. 1 with Eq. 2, personal best by perceived credit plus reward over the
positions it perceives (its own area only, or the step reward alone, in the ablations), g from the
peers the radio delivers, sharing."""
import math

import pytest

from caepso_common import grid
from caepso_common import rng as rng_mod
from caepso_common.protocol import KnowledgeShare
from world_sim.core.config import WorldConfig
from world_sim.core.peer_gate import PeerAdmission
from world_sim.core.radio import Radio
from world_sim.core.swarm_step import SwarmStep
from world_sim.core.world import World

from caepso_ros.core.motion import clamp, inertia_weight
from caepso_ros.core.params import ControllerParams
from caepso_ros.core.registry import make_controller
from launch_scripts.engines.inprocess import answer_step

from sim_helpers import ScriptedWorld, drive, obs, share, window

P = ControllerParams()
REWARD_ONLY = ControllerParams(pso_fitness='reward')     # the ablation: the first fitness
AREA_ONLY = ControllerParams(pso_fitness='area')         # the ablation: its own area only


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
    # the ablation: V(0) = 0 on a map of equal credits (no perceived area beats its own) never moves
    frozen = ControllerParams(random_initial_velocity=False)
    world = ScriptedWorld([0.0] * 625, start=(250.5, 250.5))
    drive(make_controller('pso', 0, frozen, 1), world, 200)
    assert set(world.trace) == {(250.5, 250.5)}
    # with V(0) it moves, and is pulled back to p = g = its start: the paper's stagnation
    world = ScriptedWorld([0.0] * 625, start=(250.5, 250.5))
    drive(make_controller('pso', 0, P, 1), world, 200)
    assert max(math.hypot(x - 250.5, y - 250.5) for x, y in world.trace) > 0.1


def test_personal_best_is_the_position_of_the_best_credit_plus_reward_newer_on_ties():
    ctrl = make_controller('pso', 0, P, 1)
    ctrl.step(obs(0, 100.5, 100.5, credit=window(0.5)), [])             # 0.5 + 1 (positive area)
    ctrl.step(obs(1, 101.5, 100.5, credit=window(3.0)), [])             # 3 + 1
    assert (ctrl.best.x, ctrl.best.fitness) == (101.5, 4.0)
    ctrl.step(obs(2, 102.5, 100.5, credit=window(3.0)), [])             # a tie: the newer wins
    ctrl.step(obs(3, 103.5, 100.5, credit=window(2.0)), [])             # positive, but lower credit
    assert (ctrl.best.x, ctrl.best.y, ctrl.best.fitness) == (102.5, 100.5, 4.0)
    ctrl.step(obs(4, 104.5, 100.5, credit=window(0.0), collided=True), [])
    assert ctrl.best.x == 102.5                                          # -5 at a collision
    ctrl.step(obs(5, 105.5, 100.5, credit=window(1.0), rescued=(3,)), [])
    assert (ctrl.best.x, ctrl.best.fitness) == (105.5, 12.0)            # 1 + 1 + 10


def test_a_perceived_window_area_better_than_where_the_robot_stands_becomes_p_at_its_centre():
    ctrl = make_controller('pso', 0, P, 1)
    # at area (5, 5); near direction 1's area has credit 3 (fitness 3 + 1), the robot's own 0.5 + 1
    ctrl.step(obs(0, 100.5, 100.5, credit=window(0.5, near={1: 3.0}, row=5, col=5)), [])
    k = grid.NEAR_WINDOW_INDEX[0]
    dr, dc = grid.WINDOW_OFFSETS[k]
    a = P.area_size
    assert (ctrl.best.x, ctrl.best.y, ctrl.best.fitness) == ((5 + dc + 0.5) * a, (5 + dr + 0.5) * a, 4.0)
    # an equal area elsewhere does not take p from it (strictly better only); the robot's own
    # position does, on a tie: it stands on the plateau
    ctrl.step(obs(1, 100.5, 100.5, credit=window(0.5, near={5: 3.0}, row=5, col=5)), [])
    assert ctrl.best.fitness == 4.0 and (ctrl.best.x, ctrl.best.y) == ((5 + dc + 0.5) * a, (5 + dr + 0.5) * a)
    ctrl.step(obs(2, 101.5, 100.5, credit=window(3.0, row=5, col=5)), [])
    assert (ctrl.best.x, ctrl.best.y) == (101.5, 100.5)


def test_off_map_window_areas_are_no_position():
    ctrl = make_controller('pso', 0, P, 1)
    # at the corner area (0, 0): 16 of the 25 are off the map (-1), the rest 0; the own area wins
    ctrl.step(obs(0, 10.5, 10.5, credit=window(0.0, row=0, col=0)), [])
    assert (ctrl.best.x, ctrl.best.y) == (10.5, 10.5)


def test_it_climbs_the_perceived_credits_to_a_local_top_and_stagnates_there():
    # a ramp of credits rising towards area (10, 16), zero beyond: the robot starts in (10, 10)
    credit = [0.0] * 625
    for c in range(10, 17):
        credit[10 * 25 + c] = 0.5 * (c - 9)
    world = ScriptedWorld(credit, start=(10 * 20 + 10.5, 10 * 20 + 10.5))
    drive(make_controller('pso', 0, P, 1), world, 3000)
    top = (16 * 20 + 10.0, 10 * 20 + 10.0)
    end = world.trace[-1]
    assert grid.area_of(*end) == (10, 16), end            # it reached the top area ...
    late = world.trace[-500:]                              # ... and stays near it
    assert max(math.hypot(x - top[0], y - top[1]) for x, y in late) < 20
    # the ablation that evaluates only its own position never leaves its start area
    world = ScriptedWorld(credit, start=(10 * 20 + 10.5, 10 * 20 + 10.5))
    drive(make_controller('pso', 0, AREA_ONLY, 1), world, 3000)
    assert {grid.area_of(x, y) for x, y in world.trace} == {(10, 10)}


def test_ablation_personal_best_is_the_position_of_the_best_reward():
    # pso_fitness=reward: the first version's rule, the step reward alone and the first on ties
    ctrl = make_controller('pso', 0, REWARD_ONLY, 1)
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


# -- the swarm: real World, radio and gate (the in-process engine's step) -----------------------
A, B, C = (100.5, 100.5), (175.5, 100.5), (400.5, 400.5)   # A and B 75 px apart, C beyond comm_range


def layout_swarm(params, steps, robots=(A, B, C)):
    """Robots at `robots` in a World laid out with one survivor in A's area, three in B's and five
    in C's, none within detection range of a start; noise 'none', so the perceived credit of an
    area is its survivor count (every one of these areas is positive: the reward alone is the same
    in all three). Returns (controllers, trace[step][robot] = (x, y), delivered[robot] = [(delivery
    step, message)], positions of the senders at each step)."""
    surv = [(115, 115)] + [(175, 115), (178, 112), (172, 118)] + [(410 + i, 415) for i in range(5)]
    config = WorldConfig(noise='none', end_when_done=False, max_steps=steps)
    world = World.from_layout(config, robots=list(robots), survivors=[(x, y, 0, 20000) for x, y in surv])
    radio = Radio(world.config)
    swarm = SwarmStep(world, radio)
    admission = PeerAdmission(len(robots), config.size, config.grid)
    ctrls = {i: make_controller('pso', i, params.with_(swarm_size=len(robots)), 7) for i in world.robot_ids}
    delivered = {i: [] for i in ctrls}
    checks = []

    def deciding(i, ctrl):
        def decide(o, inbox):
            delivered[i].extend((o.step, m) for m in inbox)
            cmd = ctrl.step(o, inbox)
            checks.append((i, o.step, ctrl.best.social(o.step), (ctrl.best.x, ctrl.best.y)))
            return cmd
        return decide

    steppers = {i: deciding(i, c) for i, c in ctrls.items()}
    trace = [world.positions()]
    for _ in range(steps):
        assert answer_step(swarm, steppers, admission.admit) is None
        swarm.close()
        trace.append(world.positions())
    return ctrls, trace, delivered, checks


def farthest(trace, i):
    x0, y0 = trace[0][i]
    return max(math.hypot(p[i][0] - x0, p[i][1] - y0) for p in trace)


def test_p_and_g_move_over_the_credit_landscape_and_the_robot_leaves_its_start_disc():
    ctrls, trace, _, _ = layout_swarm(P, 300)
    a = ctrls[0]
    # A heard B's better personal best (3 + 1 against its own 1 + 1) and went there: it left the
    # disc it could see from its start, and its p moved into B's area on the way
    assert farthest(trace, 0) > 50.0
    assert (int(a.best.x) // 20, int(a.best.y) // 20) == (8, 5)
    assert a.best.fitness == pytest.approx(4.0)
    # it stays between its p and g, both in B's area: the swarm has converged there
    assert all((int(x) // 20, int(y) // 20) == (8, 5) for x, y in (p[0] for p in trace[-50:]))
    # and stagnated there: B, the best of its neighbourhood, and C, alone, barely moved
    assert farthest(trace, 1) < P.detection_radius
    assert farthest(trace, 2) < P.detection_radius


def test_ablation_reward_fitness_keeps_p_and_g_at_the_start():
    # the first version's behaviour: every area here is positive, so the reward is +1 everywhere,
    # p stays at the first position and A never goes to B
    ctrls, trace, _, _ = layout_swarm(REWARD_ONLY, 300)
    for i in ctrls:
        assert farthest(trace, i) < P.detection_radius
        assert (ctrls[i].best.x, ctrls[i].best.y) == trace[0][i]


def test_g_is_only_a_peer_best_that_the_radio_delivered_from_within_range():
    steps = 300
    ctrls, trace, delivered, checks = layout_swarm(P, steps)
    comm = WorldConfig().comm_range
    memory = P.share_period
    # C has the best personal best of all (5 + 1) but is beyond comm_range of A and B: nobody
    # heard it, and A's g was never C's
    for i in (0, 1):
        assert all(m.sender_id in (0, 1) for _, m in delivered[i])
    for i in ctrls:
        for t_del, m in delivered[i]:
            # every copy came from a sender within comm_range at its send step (positions before
            # that step's move)
            sx, sy = trace[m.step][m.sender_id]
            rx, ry = trace[m.step][i]
            assert math.hypot(sx - rx, sy - ry) <= comm
            assert t_del == m.step + 1
    moved = 0
    for i, t, g, own in checks:
        if g != own:
            # g is a peer's best, carried by a share the robot was delivered in the last
            # share_period steps
            heard = {(m.best_x, m.best_y) for d, m in delivered[i] if m.step >= t - memory and d <= t}
            assert g in heard
            moved += 1
    assert moved > 0
    # out of range of everyone, A does not move at all: nothing the radio does not deliver pulls it
    ctrls, trace, delivered, _ = layout_swarm(P, steps, robots=(A, C))
    assert delivered[0] == [] and delivered[1] == []
    assert farthest(trace, 0) < P.detection_radius
