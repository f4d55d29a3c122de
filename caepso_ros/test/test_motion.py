"""Eq. 1, 2 and 6, the Eq. 6 fitness, coverage and steering (caepso_ros.core.motion)."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from caepso_ros.core import motion
from caepso_ros.core.motion import Coverage, Eq6Scorer
from caepso_ros.core.params import ControllerParams

from sim_helpers import window

P = ControllerParams()


# ------------------------------------------------------------------------------- Eq. 2
def test_inertia_weight_as_printed_rises_from_w1_to_w2():
    assert motion.inertia_weight(0, 0.2, 1.0, 20000) == pytest.approx(0.2)
    assert motion.inertia_weight(10000, 0.2, 1.0, 20000) == pytest.approx(0.6)
    assert motion.inertia_weight(20000, 0.2, 1.0, 20000) == pytest.approx(1.0)
    # clamped outside [0, maxiter]
    assert motion.inertia_weight(30000, 0.2, 1.0, 20000) == pytest.approx(1.0)
    assert motion.inertia_weight(-5, 0.2, 1.0, 20000) == pytest.approx(0.2)
    # parameterised: swapping w1, w2 gives the classic decreasing weight
    assert motion.inertia_weight(0, 0.9, 0.4, 100) == pytest.approx(0.9)
    assert motion.inertia_weight(100, 0.9, 0.4, 100) == pytest.approx(0.4)


# ------------------------------------------------------------------------------- Eq. 1
def test_pso_velocity_formula_with_known_random_numbers():
    # w V + c1 r1 (p - x) + c2 r2 (g - x), per dimension, vmax large enough not to clamp
    vx, vy = motion.pso_velocity(0.5, -0.5, 10.0, 20.0, 12.0, 16.0, 4.0, 30.0, w=0.4, c1=0.5, c2=2.5,
                                 r1x=0.2, r1y=0.8, r2x=0.1, r2y=0.3, vmax=100.0)
    assert vx == pytest.approx(0.4 * 0.5 + 0.5 * 0.2 * 2.0 + 2.5 * 0.1 * -6.0)
    assert vy == pytest.approx(0.4 * -0.5 + 0.5 * 0.8 * -4.0 + 2.5 * 0.3 * 10.0)


def test_pso_velocity_is_clamped_to_vmax_keeping_direction():
    vx, vy = motion.pso_velocity(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 300.0, 400.0, 0.2, 0.5, 2.5,
                                 0.5, 0.5, 1.0, 1.0, 1.0)
    assert math.hypot(vx, vy) <= 1.0
    assert math.hypot(vx, vy) == pytest.approx(1.0)
    assert vy / vx == pytest.approx(400.0 / 300.0)


# ------------------------------------------------------------------------------- Eq. 6
def test_eq6_candidates_are_the_seven_combinations():
    args = dict(vx=0.2, vy=0.1, x=10.0, y=10.0, px=10.2, py=10.4, gx=10.6, gy=9.8, w=0.5,
                c1=0.5, c2=2.5, r1x=0.5, r1y=0.25, r2x=0.1, r2y=0.2, vmax=100.0)
    c = motion.eq6_candidates(**args)
    social = (2.5 * 0.1 * 0.6, 2.5 * 0.2 * -0.2)
    cognitive = (0.5 * 0.5 * 0.2, 0.5 * 0.25 * 0.4)
    inertia = (0.5 * 0.2, 0.5 * 0.1)

    def add(*vs):
        return (sum(v[0] for v in vs), sum(v[1] for v in vs))

    expected = [social, cognitive, inertia, add(social, cognitive), add(social, inertia),
                add(cognitive, inertia), add(social, cognitive, inertia)]
    assert len(c) == 7
    for got, want in zip(c, expected):
        assert got == pytest.approx(want)


def test_eq6_candidates_are_each_clamped_and_share_the_random_numbers():
    c = motion.eq6_candidates(1.0, 0.0, 0.0, 0.0, 0.0, 100.0, 100.0, 0.0, 1.0, 0.5, 2.5,
                              1.0, 1.0, 1.0, 1.0, 1.0)
    for vx, vy in c:
        assert math.hypot(vx, vy) <= 1.0
    # social points at g (+x), cognitive at p (+y): shared r, so 4 = 1 + 2 before clamping
    assert c[0] == pytest.approx((1.0, 0.0))
    assert c[1] == pytest.approx((0.0, 1.0))
    assert c[3][0] == pytest.approx(c[3][1] * (250.0 / 50.0))


def scorer(x=250.5, y=250.5, credit=None, survivors=(), obstacles=(), remember=True):
    cov = Coverage(500, 20, P.coverage_radius, remember)
    r, c = int(y) // 20, int(x) // 20
    cov.set_area(r, c)
    cov.mark(x, y)
    sc = Eq6Scorer(P, cov)
    sc.x, sc.y = x, y
    sc.area_row, sc.area_col = r, c
    sc.window = credit if credit is not None else window(1.0)
    sc.survivors = list(survivors)
    sc.obstacles = list(obstacles)
    return sc


def test_eq6_picks_the_candidate_that_reaches_a_rescuable_survivor():
    # survivor 5.5 px to the east of the robot: only a move east gets within the detection radius
    sc = scorer(x=245.5, y=250.5, survivors=[(251.0, 250.5)])
    cands = [(0.0, 1.0), (0.0, -1.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 0.5), (0.3, 0.3), (0.1, 0.0)]
    k, vx, vy, prim, rev = sc.best(cands)
    assert k == 3 and (vx, vy) == (1.0, 0.0)
    assert prim == pytest.approx(P.reward_positive + P.reward_rescue)


def test_eq6_never_picks_a_move_blocked_by_a_detected_obstacle():
    # candidate 1 would reveal the most but an obstacle sits right in front of it
    sc = scorer(x=250.5, y=250.5, obstacles=[(251.3, 250.5)])
    cands = [(1.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)]
    k, vx, vy, prim, rev = sc.best(cands)
    assert k == 2 and (vx, vy) == (0.0, 0.0)
    assert prim == pytest.approx(P.reward_positive)
    # without the obstacle candidate 1 wins (it reveals unseen pixels)
    sc.obstacles = []
    assert sc.best(cands)[0] == 1


def test_eq6_prefers_staying_in_a_positive_area():
    # robot at the west border of area (12, 12); the area to the west is not positive
    credit = window(1.0, near={8: 0.0})
    sc = scorer(x=240.2, y=250.5, credit=credit)
    cands = [(-1.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)]
    k, vx, vy, prim, rev = sc.best(cands)
    assert k == 2 and prim == pytest.approx(P.reward_positive)


def test_eq6_ties_go_to_most_revealed_pixels_then_lowest_number():
    sc = scorer(x=250.5, y=250.5)
    east, west = (1.0, 0.0), (-1.0, 0.0)
    cov = sc.coverage
    for x in range(241, 251):            # the robot came from the west: that side is seen
        cov.mark(x + 0.0, 250.0)
    cov.mark(250.5, 250.5)
    assert cov.reveal(251.5, 250.5) > cov.reveal(249.5, 250.5)
    assert sc.best([west, east, west, west, west, west, west])[0] == 2
    # equal fitness and reveal: the lowest candidate number
    k = sc.best([(0.0, 0.0), east, east, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)])[0]
    assert k == 2


def test_a_move_out_of_the_area_reveals_nothing_of_it():
    sc = scorer(x=259.4, y=250.5)
    assert sc.coverage.reveal(260.4, 250.5) == 0
    assert sc.coverage.reveal(258.4, 250.5) == 9     # the same unit move, inside: its crescent


# ------------------------------------------------------------------------------- coverage
def test_coverage_marks_the_disc_and_counts_the_area():
    cov = Coverage(500, 20, 4.25, remember=True)
    cov.set_area(12, 12)
    cov.mark(250.4, 250.4)     # rounded centre (250, 250)
    # the integer disc of radius 4.25 (dx^2 + dy^2 <= 18): 61 pixels, all inside area (12, 12)
    assert cov.area_seen == cov.disc_pixels == 61
    assert cov.seen(250, 246) and cov.seen(254, 250) and cov.seen(253, 253)
    assert not cov.seen(255, 250) and not cov.seen(254, 252)
    before = cov.area_seen
    assert cov.reveal(251.4, 250.4) == 9    # a unit move east reveals the 9-pixel crescent
    assert cov.reveal(250.3, 250.2) == 0    # same rounded position: nothing new
    cov.mark(251.4, 250.4)
    assert cov.area_seen == before + 9


def test_coverage_of_a_neighbouring_area_seen_from_outside_is_kept_by_caepso_only():
    for remember, expected in ((True, True), (False, False)):
        cov = Coverage(500, 20, 4.25, remember)
        cov.set_area(12, 12)
        cov.mark(258.5, 250.5)              # 2 px from the east border: sees pixels of (12, 13)
        cov.set_area(12, 13)
        assert (cov.area_seen > 0) is expected


def test_aepso_coverage_forgets_an_area_when_it_leaves_it():
    cov = Coverage(500, 20, 4.25, remember=False)
    cov.set_area(12, 12)
    for x in range(242, 258):
        cov.mark(x + 0.5, 250.5)
    seen = cov.area_seen
    assert seen > 150
    cov.set_area(12, 13)
    cov.set_area(12, 12)
    assert cov.area_seen == 0


def test_nearest_unseen_pixel_is_unseen_and_near():
    cov = Coverage(500, 20, 4.25, remember=True)
    cov.set_area(12, 12)
    cov.mark(245.5, 245.5)
    px, py = cov.nearest_unseen(245.5, 245.5)
    assert not cov.seen(px, py)
    assert 240 <= px < 260 and 240 <= py < 260
    d = math.hypot(px - 246, py - 246)
    # the nearest unseen pixel is just outside the coverage disc
    assert 4.25 < d <= 5.5
    # fully seen area -> None
    for x in range(240, 261, 3):
        for y in range(240, 261, 3):
            cov.mark(x, y)
    for x in range(240, 260):
        for y in range(240, 260):
            cov.mark(x, y)
    assert cov.area_seen == 400
    assert cov.nearest_unseen(250.0, 250.0) is None


def test_nearest_unseen_scans_beyond_the_ring_search():
    cov = Coverage(500, 20, 4.25, remember=True)
    cov.set_area(0, 0)
    for x in range(0, 20):
        for y in range(0, 20):
            if (x, y) != (19, 19):
                cov.mark(x, y)
    # the one pixel left may already be covered by a neighbouring disc; force one unseen
    cov.areas[cov.index] &= ~(1 << ((19 + 8) * cov.w + 19 + 8))
    cov.unseen = cov.area_bits & ~cov.areas[cov.index]
    cov._target = -1
    assert cov.nearest_unseen(0.5, 0.5) == (19, 19)


# ------------------------------------------------------------------------------- steering
def test_blocked_and_avoid():
    assert motion.blocked(10.0, 10.0, 1.0, 0.0, [(10.8, 10.2)], 0.25)
    assert not motion.blocked(10.0, 10.0, -1.0, 0.0, [(10.8, 10.2)], 0.25)
    vx, vy = motion.avoid(10.0, 10.0, 1.0, 0.0, [(10.8, 10.0)], 0.25)
    assert not motion.blocked(10.0, 10.0, vx, vy, [(10.8, 10.0)], 0.25)
    assert math.hypot(vx, vy) == pytest.approx(1.0)


def test_steer_heads_to_target_at_speed_and_lands_exactly_when_close():
    vx, vy = motion.steer(0.0, 0.0, 30.0, 40.0, 1.0)
    assert math.hypot(vx, vy) == pytest.approx(1.0) and vy / vx == pytest.approx(4 / 3)
    assert motion.steer(5.0, 5.0, 5.3, 5.4, 1.0) == pytest.approx((0.3, 0.4))


finite = st.floats(-1e6, 1e6, allow_nan=False)
unit = st.floats(0.0, 1.0)


@settings(max_examples=300, deadline=None)
@given(finite, finite, finite, finite, finite, finite, finite, finite,
       st.floats(0.0, 1.5), unit, unit, unit, unit, st.floats(0.01, 5.0))
def test_velocities_never_exceed_vmax(vx, vy, x, y, px, py, gx, gy, w, r1x, r1y, r2x, r2y, vmax):
    for cvx, cvy in motion.eq6_candidates(vx, vy, x, y, px, py, gx, gy, w, 0.5, 2.5,
                                          r1x, r1y, r2x, r2y, vmax):
        assert math.hypot(cvx, cvy) <= vmax
    v = motion.pso_velocity(vx, vy, x, y, px, py, gx, gy, w, 0.5, 2.5, r1x, r1y, r2x, r2y, vmax)
    assert math.hypot(*v) <= vmax
    assert math.hypot(*motion.steer(x, y, gx, gy, vmax)) <= vmax
