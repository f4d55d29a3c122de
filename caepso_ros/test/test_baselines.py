"""Baselines (SPEC 4.6): random walk with bounces, linear boustrophedon strips."""
import math

import pytest

from caepso_common.protocol import SWEEP

from caepso_ros.core.params import ControllerParams
from caepso_ros.core.registry import given_of_world, make_controller

from sim_helpers import ScriptedWorld, drive, norm, obs, obstacle, share, window
from world_sim.core.config import WorldConfig

P = ControllerParams()


# ------------------------------------------------------------------------------- random
def test_random_walk_keeps_a_heading_for_the_period_at_vmax():
    world = ScriptedWorld(None, start=(250.5, 250.5))
    ctrl = make_controller('random', 0, P, 3)
    cmds = drive(ctrl, world, 2 * P.random_heading_period + 1)
    h = [math.atan2(c.vy, c.vx) for c in cmds]
    assert all(norm(c.vx, c.vy) == pytest.approx(P.vmax) for c in cmds)
    period = P.random_heading_period
    assert len(set(round(a, 12) for a in h[:period])) == 1
    assert h[period] != pytest.approx(h[0])
    assert len(set(round(a, 12) for a in h[period:2 * period])) == 1
    assert all(c.outbox == [] for c in cmds)


def test_random_walk_bounces_at_the_walls():
    ctrl = make_controller('random', 0, P, 3)
    ctrl.step(obs(0, 250.5, 250.5), [])
    ctrl.heading = math.radians(180 + 30)          # towards the west wall, going up (y decreasing)
    cmd = ctrl.step(obs(1, 0.4, 0.3), [])
    assert cmd.vx > 0 and cmd.vy > 0               # reflected on both walls
    assert norm(cmd.vx, cmd.vy) == pytest.approx(P.vmax)
    cmd2 = ctrl.step(obs(2, 0.4 + cmd.vx, 0.3 + cmd.vy), [])
    assert (cmd2.vx, cmd2.vy) == pytest.approx((cmd.vx, cmd.vy))   # the reflected heading is kept
    # far from walls nothing is reflected
    ctrl.heading = math.radians(200)
    cmd3 = ctrl.step(obs(3, 250.5, 250.5), [])
    assert cmd3.vx < 0 and cmd3.vy < 0


def test_random_walk_ignores_credits_and_messages():
    a = make_controller('random', 0, P, 3)
    b = make_controller('random', 0, P, 3)
    for t in range(60):
        ca = a.step(obs(t, 250.5, 250.5, credit=window(0.0)), [])
        cb = b.step(obs(t, 250.5, 250.5, credit=window(9.0, default=9.0)),
                    [share(1, t, expertness=9.0, best=(1.0, 1.0), fitness=9.0)] if t else [])
        assert (ca.vx, ca.vy) == (cb.vx, cb.vy)
        assert ca.area_choice is None and ca.outbox == [] and cb.outbox == []


def test_random_walk_avoids_a_detected_obstacle():
    ctrl = make_controller('random', 0, P, 3)
    ctrl.step(obs(0, 250.5, 250.5), [])
    ctrl.heading = 0.0
    cmd = ctrl.step(obs(1, 250.5, 250.5, detections=(obstacle(0, 251.2, 250.5),)), [])
    assert not (cmd.vx > 0.9 and abs(cmd.vy) < 0.1)


# ------------------------------------------------------------------------------- linear
def test_linear_strips_and_lanes():
    for rid in range(P.swarm_size):
        ctrl = make_controller('linear', rid, P, 0)
        assert ctrl.lanes[0] == pytest.approx(rid * 100 + 5)
        assert len(ctrl.lanes) == 10
        assert all(b - a == pytest.approx(P.lane_spacing) for a, b in zip(ctrl.lanes, ctrl.lanes[1:]))
        assert ctrl.strip == (rid * 100, rid * 100 + 100)


def test_linear_starts_with_a_straight_trip_to_the_nearer_end_of_the_first_lane():
    ctrl = make_controller('linear', 1, P, 0)
    cmd = ctrl.step(obs(0, 250.5, 400.5), [])
    assert cmd.behaviour == SWEEP
    tx, ty = 105.0, 495.0
    d = math.hypot(tx - 250.5, ty - 400.5)
    assert (cmd.vx, cmd.vy) == pytest.approx(((tx - 250.5) / d, (ty - 400.5) / d), rel=1e-6)


def test_linear_sweeps_its_strip_boustrophedon():
    world = ScriptedWorld(None, start=(150.5, 10.5))
    ctrl = make_controller('linear', 1, P, 0)
    cmds = drive(ctrl, world, 1600)
    xs = [x for x, _ in world.trace]
    # after the first trip it stays on lanes 105, 115, 125 ... and in its strip
    start = next(i for i, x in enumerate(xs) if abs(x - 105.0) < 1e-6)
    lane_xs = sorted({round(x) for x in xs[start:] if abs(x - round(x)) < 1e-6 and round(x) % 10 == 5})
    assert lane_xs[:3] == [105, 115, 125]
    assert all(100 <= x <= 200 for x in xs[start:])
    # along a lane the robot moves vertically at vmax
    ys = [y for _, y in world.trace[start:start + 600]]
    assert max(ys) == pytest.approx(495.0) and min(ys) == pytest.approx(5.0)
    assert all(c.behaviour == SWEEP and c.outbox == [] for c in cmds)
    assert all(norm(c.vx, c.vy) <= P.vmax for c in cmds)


def test_linear_gets_around_an_obstacle_on_its_lane():
    world = ScriptedWorld(None, start=(105.0, 5.0), obstacles=[(105, 40)])
    ctrl = make_controller('linear', 1, P, 0)
    drive(ctrl, world, 600)
    assert max(y for _, y in world.trace) >= 490.0
    assert world.world.collisions == 0     # never blocked by it (the World's obstacle_clearance)


def test_only_the_oracle_is_given_the_noise_model_and_the_scenario_of_the_world():
    world = WorldConfig(noise='illusion-sourced', noise_a=0.2, illusion_warmup=30, survivors=9,
                        scenario='heterogeneous', robots=4)
    for name in ('random', 'linear', 'pso', 'aepso', 'caepso', 'no such controller'):
        assert given_of_world(name, world) == {}
    given = given_of_world('oracle', world)
    assert given == dict(oracle_noise='illusion-sourced', oracle_noise_a=0.2, oracle_noise_b=0.125,
                         oracle_warmup=30, oracle_survivors=9, oracle_type_count=2)
    ControllerParams(**given).validate()
