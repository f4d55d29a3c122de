"""The pure world model (world_sim.core.world): placement, motion, blocking, detection, rescue,
elimination, end of run, windows, noise wiring, determinism, coverage."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from caepso_common import grid, protocol
from caepso_common.conversions import ground_truth_to_msg
from world_sim.core.config import WorldConfig
from world_sim.core.noise import increment
from caepso_common.rng import CONTROLLER, make_rng
from world_sim.core.placement import ALIVE, ELIMINATED, RESCUED
from world_sim.core.world import World

from sim_helpers import seeded_random_commands


def cmd(rid, vx, vy, choice=None, step=0):
    return protocol.Command(step, rid, vx, vy, area_choice=choice)


def dist(ax, ay, bx, by):
    return math.hypot(ax - bx, ay - by)


def quiet_spot(w, obstacle_gap=8.0, survivor_gap=12.0, border=10):
    """A pixel far from every obstacle and survivor, so a test robot there meets nothing."""
    for y in range(border, w.size - border, 7):
        for x in range(border, w.size - border, 7):
            if all(dist(x, y, ox, oy) > obstacle_gap for ox, oy in w.obstacles.tolist()) and \
               all(dist(x, y, s.x, s.y) > survivor_gap for s in w.survivors):
                return float(x), float(y)
    raise AssertionError('no quiet spot')


def park(w, rids):
    """Put robots where they can neither rescue nor collide: together at a quiet spot (robots may
    overlap, SPEC 3.2)."""
    x, y = quiet_spot(w)
    for rid in rids:
        w.set_pose(rid, x, y)


def isolated_obstacle(w, gap=4.0):
    for i, (ox, oy) in enumerate(w.obstacles.tolist()):
        if 3 <= ox < w.size - 3 and 3 <= oy < w.size - 3 and \
           all(dist(ox, oy, px, py) > gap for j, (px, py) in enumerate(w.obstacles.tolist()) if j != i) and \
           all(dist(ox, oy, s.x, s.y) > 8 for s in w.survivors):
            return i, float(ox), float(oy)
    raise AssertionError('no isolated obstacle')


def edge_survivor(w):
    """A survivor with room 6 px to its left and no other survivor within 12 px."""
    for s in w.survivors:
        if s.x >= 7 and all(dist(s.x, s.y, o.x, o.y) > 12 for o in w.survivors if o is not s) and \
           all(dist(s.x, s.y, ox, oy) > 7 for ox, oy in w.obstacles.tolist()):
            return s
    raise AssertionError('no usable survivor')


# ---------------------------------------------------------------- placement

@pytest.mark.parametrize('seed', [0, 1, 7, 123])
def test_placement_counts_distinct_pixels_and_ranges(seed):
    c = WorldConfig(seed=seed)
    w = World(c)
    robots = [(int(x), int(y)) for x, y in w.start_positions]
    assert all(float(x) == xf and float(y) == yf
               for (x, y), (xf, yf) in zip(robots, w.start_positions))      # on integer pixels
    surv = [(s.x, s.y) for s in w.survivors]
    obst = [tuple(p) for p in w.obstacles.tolist()]
    assert (len(robots), len(surv), len(obst)) == (5, 15, 50)
    every = robots + surv + obst
    assert len(set(every)) == len(every)                                  # distinct pixels
    assert all(0 <= x < c.size and 0 <= y < c.size for x, y in every)
    assert all(c.elimination_min <= s.elimination_step <= c.elimination_max for s in w.survivors)
    assert all(s.type == 0 and s.state == ALIVE for s in w.survivors)
    assert w.robot_types == (0,) * 5
    assert w.true_credit.sum() == 15
    assert w.positions() == {i: w.start_positions[i] for i in range(5)}


def test_heterogeneous_survivor_types_are_drawn_from_both_types():
    w = World(WorldConfig(seed=3, scenario='heterogeneous', survivors=60))
    types = {s.type for s in w.survivors}
    assert types == {0, 1}
    assert w.robot_types == (0, 1, 0, 1, 0)


def test_explicit_robot_start_keeps_the_rest_of_the_placement():
    a = World(WorldConfig(seed=5))
    b = World(WorldConfig(seed=5, robot_start=(1, 2, 3, 4, 5, 6, 7, 8, 9.5, 10)))
    assert b.positions()[4] == (9.5, 10.0)
    assert [(s.x, s.y) for s in a.survivors] == [(s.x, s.y) for s in b.survivors]
    assert np.array_equal(a.obstacles, b.obstacles)


def test_different_seeds_place_differently():
    a, b = World(WorldConfig(seed=1)), World(WorldConfig(seed=2))
    assert a.start_positions != b.start_positions
    assert [(s.x, s.y) for s in a.survivors] != [(s.x, s.y) for s in b.survivors]


# ---------------------------------------------------------------- motion

def test_vmax_clamp_and_reported_velocity():
    w = World(WorldConfig(seed=0))
    x, y = quiet_spot(w)
    w.set_pose(0, x, y)
    park(w, [1, 2, 3, 4])
    w.apply({0: cmd(0, 3.0, 4.0)})                     # |V| = 5 -> clamped to 1: (0.6, 0.8)
    o = w.observe(0)
    assert (o.x, o.y) == pytest.approx((x + 0.6, y + 0.8), abs=1e-12)
    assert (o.vx, o.vy) == pytest.approx((0.6, 0.8), abs=1e-12)
    w.apply({0: cmd(0, 0.3, -0.4)})                    # below vmax: unchanged
    o = w.observe(0)
    assert (o.vx, o.vy) == pytest.approx((0.3, -0.4), abs=1e-12)
    w.apply({0: None})                                 # hold still
    o2 = w.observe(0)
    assert (o2.x, o2.y) == (o.x, o.y) and (o2.vx, o2.vy) == (0.0, 0.0)


def test_positions_are_clamped_to_the_map():
    w = World(WorldConfig(seed=0, obstacles=0, survivors=1))
    s = w.survivors[0]
    lo_y = 250.0 if abs(s.y - 250) > 20 else 100.0
    w.set_pose(0, 0.5, lo_y)
    w.set_pose(1, 499.7, lo_y)
    w.set_pose(2, 250.0 if abs(s.x - 250) > 20 else 100.0, 0.2)
    w.apply({0: cmd(0, -1, 0), 1: cmd(1, 1, 0), 2: cmd(2, 0, -1)})
    p = w.positions()
    assert p[0] == (0.0, lo_y)
    assert p[1][0] == pytest.approx(500 - 1e-9, abs=1e-12) and p[1][0] < 500
    assert p[2][1] == 0.0
    assert w.observe(0).vx == pytest.approx(-0.5)
    assert w.observe(1).area_col == 24
    assert grid.area_of(*p[1]) == (w.observe(1).area_row, 24)


def test_blocking_by_an_obstacle_point():
    w = World(WorldConfig(seed=11))
    oid, ox, oy = isolated_obstacle(w)
    park(w, [1, 2, 3, 4])
    # segment passes 0.4 px from the obstacle: blocked, robot stays, collided, event
    w.set_pose(0, ox - 1.0, oy + 0.4)
    events = w.apply({0: cmd(0, 1.0, 0.0)})
    assert w.positions()[0] == (ox - 1.0, oy + 0.4)
    o = w.observe(0)
    assert o.collided and (o.vx, o.vy) == (0.0, 0.0)
    col = [e for e in events if e.kind == 'collision']
    assert len(col) == 1 and col[0].robot_id == 0 and col[0].other_id == oid and col[0].step == 0
    assert w.summary()['collisions'] == 1
    # the next step, without a collision, clears the flag
    w.apply({0: None})
    assert not w.observe(0).collided
    # 0.6 px: passes
    w.set_pose(0, ox - 1.0, oy + 0.6)
    events = w.apply({0: cmd(0, 1.0, 0.0)})
    assert w.positions()[0] == pytest.approx((ox, oy + 0.6))
    assert not w.observe(0).collided and not [e for e in events if e.kind == 'collision']
    # stopping 0.3 px short of it is also blocked (the end of the segment is too close)
    w.set_pose(0, ox - 1.3, oy)
    w.apply({0: cmd(0, 1.0, 0.0)})
    assert w.positions()[0] == (ox - 1.3, oy) and w.observe(0).collided
    # a diagonal that crosses it is blocked
    w.set_pose(0, ox - 0.6, oy - 0.6)
    w.apply({0: cmd(0, 0.7, 0.7)})
    assert w.positions()[0] == (ox - 0.6, oy - 0.6)


def test_robot_placed_too_close_can_only_move_away():
    w = World(WorldConfig(seed=11))
    _, ox, oy = isolated_obstacle(w)
    park(w, [1, 2, 3, 4])
    w.set_pose(0, ox - 0.3, oy)
    w.apply({0: cmd(0, 0.2, 0.0)})                 # closer: blocked
    assert w.positions()[0] == (ox - 0.3, oy)
    w.apply({0: cmd(0, -1.0, 0.0)})                # away: allowed
    assert w.positions()[0] == pytest.approx((ox - 1.3, oy))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 50), st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)),
                                    min_size=5, max_size=40))
def test_motion_invariants(seed, vels):
    w = World(WorldConfig(seed=seed, obstacles=400))
    obst = w.obstacles.astype(float)
    for k, (vx, vy) in enumerate(vels):
        before = w.positions()
        w.apply({i: cmd(i, vx if i % 2 else vy, vy if i % 2 else -vx) for i in w.robot_ids})
        for i, (x, y) in w.positions().items():
            assert 0.0 <= x < w.size and 0.0 <= y < w.size
            assert dist(x, y, *before[i]) <= 1.0 + 1e-9
            # accepted moves never end closer than the clearance to an obstacle
            assert np.min(np.hypot(obst[:, 0] - x, obst[:, 1] - y)) >= 0.5
        if w.done:
            break


# ---------------------------------------------------------------- rescue, detection

def test_rescue_at_exactly_the_detection_radius_not_beyond():
    w = World(WorldConfig(seed=4))
    s = edge_survivor(w)
    park(w, [1, 2, 3, 4])
    w.set_pose(0, s.x - 5.01, s.y)
    w.apply({})
    assert s.state == ALIVE
    assert all(d.id != s.id or d.kind != protocol.SURVIVOR for d in w.observe(0).detections)
    version = w.truth_version
    w.set_pose(0, s.x - 5.0, s.y)
    assert any(d.kind == protocol.SURVIVOR and d.id == s.id for d in w.observe(0).detections)
    events = w.apply({})
    assert s.state == RESCUED and s.rescued_by == 0 and s.end_step == 2
    assert [(e.kind, e.robot_id, e.other_id, e.step) for e in events] == [('rescued', 0, s.id, 1)]
    assert w.observe(0).rescued_ids == (s.id,)
    assert w.truth_version == version + 1
    r, c = grid.area_of(s.x, s.y)
    assert w.true_credit[r, c] == sum(1 for o in w.survivors
                                      if o.state == ALIVE and grid.area_of(o.x, o.y) == (r, c))
    sm = w.summary()
    assert sm['rescued'] == 1 and sm['alive'] == 14 and sm['rescue_steps'] == [2]
    # the rescued survivor is no longer detected
    assert all(d.id != s.id or d.kind != protocol.SURVIVOR for d in w.observe(0).detections)
    w.apply({})
    assert w.observe(0).rescued_ids == ()


def test_rescue_after_the_move_by_the_nearest_robot_lowest_id_on_ties():
    w = World(WorldConfig(seed=4))
    s = edge_survivor(w)
    park(w, [2, 3, 4])
    w.set_pose(0, s.x - 6.0, s.y)             # moves to 5.0 this step
    w.set_pose(1, s.x, s.y + 8.0)             # stays at 8: too far
    w.apply({0: cmd(0, 1.0, 0.0)})
    assert s.state == RESCUED and s.rescued_by == 0
    w2 = World(WorldConfig(seed=4))
    s2 = w2.survivors[s.id]
    park(w2, [0, 3, 4])
    w2.set_pose(2, s2.x - 3.0, s2.y)
    w2.set_pose(1, s2.x, s2.y - 3.0 if s2.y >= 3 else s2.y + 3.0)   # same distance, lower id
    w2.apply({})
    assert s2.rescued_by == 1
    w3 = World(WorldConfig(seed=4))
    s3 = w3.survivors[s.id]
    park(w3, [0, 1, 4])
    w3.set_pose(3, s3.x - 2.0, s3.y)          # nearer, higher id: wins
    w3.set_pose(2, s3.x - 4.0, s3.y)
    w3.apply({})
    assert s3.rescued_by == 3


def test_wrong_type_robot_detects_but_does_not_rescue():
    w = World(WorldConfig(seed=9, scenario='heterogeneous'))
    s = edge_survivor(w)
    wrong = next(i for i in w.robot_ids if w.robot_types[i] != s.type)
    right = next(i for i in w.robot_ids if w.robot_types[i] == s.type)
    park(w, [i for i in w.robot_ids if i != wrong])
    w.set_pose(wrong, s.x - 2.0, s.y)
    w.apply({})
    assert s.state == ALIVE
    det = [d for d in w.observe(wrong).detections if d.kind == protocol.SURVIVOR]
    assert [(d.id, d.survivor_type) for d in det] == [(s.id, s.type)]
    w.set_pose(right, s.x - 4.0, s.y)
    w.apply({})
    assert s.state == RESCUED and s.rescued_by == right


def test_detections_match_brute_force_in_id_order():
    w = World(WorldConfig(seed=21, survivors=80, obstacles=300, max_steps=300))
    g = make_rng(21, CONTROLLER, 0)
    r = w.config.detection_radius
    seen_any = 0
    for _ in range(300):
        for i in w.robot_ids:
            o = w.observe(i)
            want = [(protocol.SURVIVOR, s.id) for s in w.survivors
                    if s.state == ALIVE and dist(s.x, s.y, o.x, o.y) <= r]
            want += [(protocol.OBSTACLE, k) for k, (ox, oy) in enumerate(w.obstacles.tolist())
                     if dist(ox, oy, o.x, o.y) <= r]
            assert [(d.kind, d.id) for d in o.detections] == want
            seen_any += len(want)
        if w.done:
            break
        w.apply({i: cmd(i, *g.uniform(-1, 1, 2)) for i in w.robot_ids})
    assert seen_any > 0


# ---------------------------------------------------------------- elimination and end of run

def test_elimination_at_its_step_not_one_earlier_and_early_end():
    w = World(WorldConfig(seed=2, survivors=3, elimination_min=10, elimination_max=10))
    park(w, list(w.robot_ids))
    for _ in range(9):
        assert not w.apply({})
    assert w.step == 9 and all(s.state == ALIVE for s in w.survivors) and not w.done
    # the area's elimination time (ground truth, for monitors) counts down to 1 at step 9; a robot
    # learns it only by detecting the survivor (SPEC 2.6)
    s = w.survivors[0]
    r, c = grid.area_of(s.x, s.y)
    assert w.elimination_left()[r, c] == 1
    w.set_pose(0, s.x + 3.0 if s.x < 490 else s.x - 3.0, s.y)
    dets = [d for d in w.observe(0).detections if d.kind == protocol.SURVIVOR and d.id == s.id]
    assert dets and dets[0].elimination_step == 10
    w.set_pose(0, *quiet_spot(w))
    events = w.apply({})
    assert w.step == 10
    assert sorted(e.other_id for e in events if e.kind == 'eliminated') == [0, 1, 2]
    assert all(e.step == 9 for e in events)
    assert all(s.state == ELIMINATED and s.end_step == 10 for s in w.survivors)
    assert w.done and w.observe(0).done
    assert w.true_credit.sum() == 0 and w.elimination_left().max() == 0
    assert w.summary()['eliminated'] == 3 and w.summary()['steps_run'] == 10
    with pytest.raises(RuntimeError):
        w.apply({})


def test_no_early_end_when_disabled_and_max_steps_end():
    w = World(WorldConfig(seed=2, survivors=2, elimination_min=3, elimination_max=3,
                          end_when_done=False, max_steps=6))
    park(w, list(w.robot_ids))
    for k in range(6):
        assert not w.done
        w.apply({})
    assert w.step == 6 and w.done and w.summary()['eliminated'] == 2
    w2 = World(WorldConfig(seed=2, max_steps=5))
    for _ in range(5):
        w2.apply({})
    assert w2.done and w2.summary()['steps_run'] == 5 and w2.summary()['alive'] > 0


# ---------------------------------------------------------------- windows and noise

def test_windows_off_map_centre_and_static_fields():
    w = World(WorldConfig(seed=6))
    w.set_pose(0, 0.5, 0.5)
    w.set_pose(1, 10.0, 10.0)             # same area (0,0)
    o = w.observe(0)
    assert (o.area_row, o.area_col) == (0, 0)
    for k, (dr, dc) in enumerate(grid.WINDOW_OFFSETS):
        if dr < 0 or dc < 0:
            assert (o.window_credit[k], o.window_obstacle_share[k]) == (-1.0, -1.0)
        else:
            assert o.window_credit[k] == w.noisy_credit[dr, dc]
            n_obs = sum(1 for x, y in w.obstacles.tolist() if grid.area_of(x, y) == (dr, dc))
            assert o.window_obstacle_share[k] == pytest.approx(n_obs / 400)
    assert len(o.window_credit) == len(o.window_obstacle_share) == 25
    assert all(isinstance(v, float) for v in o.window_credit)


def test_windows_everywhere_match_the_maps():
    w = World(WorldConfig(seed=8, survivors=60))
    g = make_rng(8, CONTROLLER, 1)
    for step in range(30):
        for i in w.robot_ids:
            o = w.observe(i)
            for k, (dr, dc) in enumerate(grid.WINDOW_OFFSETS):
                r, c = o.area_row + dr, o.area_col + dc
                if grid.on_map(r, c):
                    assert o.window_credit[k] == w.noisy_credit[r, c]
        w.apply({i: cmd(i, *g.uniform(-1, 1, 2)) for i in w.robot_ids})
        for i in w.robot_ids:       # big jumps so the robots visit many areas
            w.set_pose(i, *g.uniform(0, 499, 2))


def test_initial_map_at_step_0_only():
    w = World(WorldConfig(seed=1))
    o = w.observe(2)
    assert len(o.initial_map) == 625
    assert o.initial_map == tuple(w.noisy_credit.ravel().tolist())
    w.apply({})
    assert w.observe(2).initial_map == ()


def test_world_noise_warmup_and_increment_cache_follows_rescues():
    w = World(WorldConfig(seed=4, noise='illusion'))     # the literal recurrence (SPEC 2.3)
    true0 = w.true_credit.copy()
    inc0 = increment(true0, 0.125, 0.125)
    assert np.allclose(w.noisy_credit, true0 + 100 * inc0, rtol=0, atol=1e-9)   # warm-up
    before = w.noisy_credit.copy()
    park(w, list(w.robot_ids))
    w.apply({})
    assert np.allclose(w.noisy_credit - before, inc0, rtol=0, atol=1e-9)
    s = edge_survivor(w)
    w.set_pose(0, s.x - 1.0, s.y)
    before = w.noisy_credit.copy()
    w.apply({})
    assert s.state == RESCUED
    inc1 = increment(w.true_credit, 0.125, 0.125)
    assert not np.allclose(inc1, inc0)
    assert np.allclose(w.noisy_credit - before, inc1, rtol=0, atol=1e-9)
    with pytest.raises(ValueError):
        w.noisy_credit[0, 0] = 1.0              # read-only view


@pytest.mark.parametrize('mode', ['none', 'illusion-recomputed', 'relational', 'random'])
def test_world_noise_modes(mode):
    w = World(WorldConfig(seed=4, noise=mode))
    park(w, list(w.robot_ids))
    for _ in range(3):
        w.apply({})
        if mode == 'none':
            assert np.array_equal(w.noisy_credit, w.true_credit)
        elif mode == 'illusion-recomputed':
            assert np.all(w.noisy_credit >= w.true_credit)
        elif mode == 'random':
            assert np.all(w.noisy_credit >= 0)
    if mode == 'relational':
        t = w.true_credit
        assert np.allclose(w.noisy_credit, t + 103 * increment(t, 0.125, 0.0), atol=1e-9)


# ---------------------------------------------------------------- area choice

def tie_area(w):
    """An area whose near layer has >= 2 directions tied at the best positive true credit."""
    t = w.true_credit
    for r in range(w.grid):
        for c in range(w.grid):
            vals = [t[r + dr, c + dc] if grid.on_map(r + dr, c + dc) else 0
                    for dr, dc in grid.NEAR_OFFSETS]
            best = max(vals)
            if best > 0 and vals.count(best) >= 2:
                return r, c, [d + 1 for d, v in enumerate(vals) if v == best]
    raise AssertionError('no tie')


def test_area_choice_scored_by_true_credit_ties_drawn_not_by_index():
    results = {}
    for mode in ('none', 'random'):
        w = World(WorldConfig(seed=13, survivors=150, noise=mode, elimination_min=20000))
        r, c, tied = tie_area(w)
        park(w, list(w.robot_ids))
        got = []
        for _ in range(60):
            ev = w.apply({0: cmd(0, 0, 0, protocol.AreaChoice(r, c, tied[-1], True))})
            (e,) = [e for e in ev if e.kind == 'area_choice']
            assert e.best_direction in tied and e.other_id == tied[-1] and e.positive
            assert e.correct == (e.best_direction == tied[-1])
            got.append(e.best_direction)
        assert len(set(got)) > 1            # a tie is not settled by index
        results[mode] = got
    # ties come from their own generator: the random noise mode's draws do not shift them
    assert results['none'] == results['random']


def test_area_choice_unique_best_and_none():
    w = World(WorldConfig(seed=13))
    t = w.true_credit
    # an area next to a survivor whose near layer has a single best direction
    for s in w.survivors:
        r, c = grid.area_of(s.x, s.y)
        fr, fc = (r, c - 1) if c > 0 else (r, c + 1)
        vals = [t[fr + dr, fc + dc] if grid.on_map(fr + dr, fc + dc) else 0
                for dr, dc in grid.NEAR_OFFSETS]
        if vals.count(max(vals)) == 1:
            break
    best = max(range(8), key=lambda d: vals[d]) + 1
    assert vals[best - 1] > 0 and vals.count(max(vals)) == 1
    ev = w.apply({1: cmd(1, 0, 0, protocol.AreaChoice(fr, fc, best, True)),
                  2: cmd(2, 0, 0, protocol.AreaChoice(fr, fc, best % 8 + 1, False))})
    e1, e2 = [e for e in ev if e.kind == 'area_choice']
    assert (e1.robot_id, e1.best_direction, e1.correct) == (1, best, True)
    assert (e2.robot_id, e2.best_direction, e2.correct, e2.positive) == (2, best, False, False)
    # an empty neighbourhood has no best direction, and no choice is correct there
    er, ec = next((rr, cc) for rr in range(25) for cc in range(25)
                  if all(not grid.on_map(rr + dr, cc + dc) or w.true_credit[rr + dr, cc + dc] == 0
                         for dr, dc in grid.NEAR_OFFSETS))
    ev = w.apply({0: cmd(0, 0, 0, protocol.AreaChoice(er, ec, 3, True))})
    (e,) = [e for e in ev if e.kind == 'area_choice']
    assert e.best_direction == 0 and not e.correct


# ---------------------------------------------------------------- lost, rejoin, commands

def test_mark_lost_and_set_pose_rejoin():
    w = World(WorldConfig(seed=3))
    x, y = quiet_spot(w)
    w.set_pose(0, x, y)
    w.mark_lost(0)
    w.apply({0: cmd(0, 1, 0)})
    assert w.positions()[0] == (x, y) and w.lost == frozenset({0})
    assert w.observe(0).x == x
    w.set_pose(0, x, y)
    w.apply({0: cmd(0, 1, 0)})
    assert w.positions()[0] == (x + 1, y) and w.lost == frozenset()
    with pytest.raises(ValueError):
        w.apply({9: cmd(9, 1, 0)})
    w.apply({1: cmd(1, float('nan'), 0)})        # a non-finite command holds still
    assert w.positions()[1] == w.start_positions[1]


# ---------------------------------------------------------------- determinism

def run(seed, steps=200):
    w = World(WorldConfig(seed=seed))
    gens = {i: make_rng(seed, CONTROLLER, i) for i in w.robot_ids}
    trace = []
    for _ in range(steps):
        obs = [w.observe(i) for i in w.robot_ids]
        cmds = seeded_random_commands(obs, gens)
        ev = w.apply(cmds)
        trace.append((tuple(obs), tuple(ev), tuple(sorted(w.positions().items()))))
    return w, trace


def test_same_seed_same_trajectory_different_seed_different():
    w1, t1 = run(17)
    w2, t2 = run(17)
    assert t1 == t2
    assert w1.summary() == w2.summary()
    assert np.array_equal(w1.noisy_credit, w2.noisy_credit)
    _, t3 = run(18)
    assert [p for _, _, p in t1] != [p for _, _, p in t3]


# ---------------------------------------------------------------- coverage

def brute_coverage(w, visited):
    r = w.config.detection_radius
    obst = {tuple(p) for p in w.obstacles.tolist()}
    seen = set()
    for x, y in visited:
        for py in range(int(y - r) - 1, int(y + r) + 2):
            for px in range(int(x - r) - 1, int(x + r) + 2):
                if 0 <= px < w.size and 0 <= py < w.size and (px, py) not in obst and \
                   (px - x) ** 2 + (py - y) ** 2 <= r * r:
                    seen.add((px, py))
    return len(seen) / (w.size * w.size - len(obst))


def test_mapped_fraction_exact_against_brute_force():
    w = World(WorldConfig(seed=5, size=100, robots=3, survivors=2, obstacles=30))
    visited = list(w.positions().values())
    # at step 0 each robot sees the 81 integer pixels within 5 px of its own pixel (minus obstacles)
    assert w.mapped_fraction == pytest.approx(brute_coverage(w, visited), abs=1e-15)
    g = make_rng(5, CONTROLLER, 0)
    for k in range(120):
        w.apply({i: cmd(i, *g.uniform(-1, 1, 2)) for i in w.robot_ids})
        visited += list(w.positions().values())
        if k % 40 == 0:
            assert w.mapped_fraction == pytest.approx(brute_coverage(w, visited), abs=1e-15)
        if w.done:
            break
    assert w.summary()['mapped_fraction'] == pytest.approx(brute_coverage(w, visited), abs=1e-15)
    assert w.mapped_fraction > 3 * 81 / (100 * 100)


def test_description_and_ground_truth():
    w = World(WorldConfig(seed=2))
    d = w.description()
    assert d['seed'] == 2 and d['grid'] == 25 and len(d['obstacles']) == 50
    assert d['robot_start'] == [list(p) for p in w.start_positions]
    assert f'noise={WorldConfig().noise}' in d['params']
    gt = ground_truth_to_msg(w, step_ns=100_000_000)     # what /world/ground_truth carries
    assert len(gt.true_credit) == 625 and sum(gt.true_credit) == 15
    assert [s.elimination_step for s in gt.survivors] == [s.elimination_step for s in w.survivors]
    assert {s.state for s in gt.survivors} == {ALIVE}
