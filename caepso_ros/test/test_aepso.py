"""AEPSO (SPEC 4.2): exploit/explore on the perceived window, Eq. 6 with the sweep rule, no area
memory, sharing, determinism, speed limit."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from caepso_common.protocol import EXPLOIT, EXPLORE, KnowledgeShare

from caepso_ros.core.params import ControllerParams
from caepso_ros.core.registry import CONTROLLERS, make_controller

from sim_helpers import (G, ScriptedWorld, drive, norm, obs, obstacle, request, share, survivor,
                         window)

P = ControllerParams()


def one_area_map(*areas, value=2.0):
    m = [0.0] * (G * G)
    for r, c in areas:
        m[r * G + c] = value
    return m


def area(x, y):
    return int(y) // 20, int(x) // 20


def test_exploits_a_positive_area_and_a_stall_still_moves():
    # p = g = x and V = 0: every Eq. 6 candidate is 0; the sweep heading moves it at vmax
    ctrl = make_controller('aepso', 0, P, 1)
    cmd = ctrl.step(obs(0, 250.5, 250.5, credit=window(1.0)), [])
    assert cmd.behaviour == EXPLOIT and (cmd.target_row, cmd.target_col) == (12, 12)
    assert norm(cmd.vx, cmd.vy) == pytest.approx(P.vmax)
    assert ctrl.sweep_steps == 1


def test_exploitation_sweeps_the_area_without_leaving_it_then_explores():
    world = ScriptedWorld(one_area_map((12, 12)), start=(250.5, 250.5))
    ctrl = make_controller('aepso', 0, P, 3)
    cmds = drive(ctrl, world, 250)
    k = next(i for i, c in enumerate(cmds) if c.behaviour != EXPLOIT)
    assert 30 < k < 150                                  # a sweep, not a stall
    assert all(area(*world.trace[i]) == (12, 12) for i in range(k - 1))
    # it saw (nearly) all of the area before leaving
    positions = [(250.5, 250.5)] + world.trace[:k]
    seen = set()
    for x, y in positions:
        cx, cy = int(x + 0.5), int(y + 0.5)
        for px in range(cx - 4, cx + 5):
            for py in range(cy - 4, cy + 5):
                if (px - cx) ** 2 + (py - cy) ** 2 <= 18 and 240 <= px < 260 and 240 <= py < 260:
                    seen.add((px, py))
    assert len(seen) >= P.observe_fraction * 400


def test_no_memory_of_areas_an_area_is_searched_again_on_every_visit():
    # two positive areas side by side and nothing else: AEPSO goes back and forth, searching
    # each again every time (it cannot remember it searched it)
    world = ScriptedWorld(one_area_map((12, 12), (12, 13)), start=(250.5, 250.5))
    ctrl = make_controller('aepso', 0, P.with_(t_suspend=10 ** 6), 3)
    cmds = drive(ctrl, world, 1200)
    visits = []
    for i, c in enumerate(cmds):
        if c.behaviour == EXPLOIT:
            a = (c.target_row, c.target_col)
            if not visits or visits[-1] != a:
                visits.append(a)
    assert visits[:4] == [(12, 12), (12, 13), (12, 12), (12, 13)]
    # on re-entry the coverage of the area starts from scratch
    ctrl2 = make_controller('aepso', 0, P, 3)
    ctrl2.step(obs(0, 250.5, 250.5, credit=window(1.0)), [])
    ctrl2.step(obs(1, 270.5, 250.5, credit=window(1.0, row=12, col=13)), [])
    ctrl2.step(obs(2, 250.5, 250.5, credit=window(1.0)), [])
    assert ctrl2.cov.area_seen == ctrl2.cov.disc_pixels


def test_an_area_with_zero_perceived_credit_is_not_exploited():
    ctrl = make_controller('aepso', 0, P, 1)
    cmd = ctrl.step(obs(0, 250.5, 250.5, credit=window(0.0)), [])
    assert cmd.behaviour == EXPLORE


def test_eq6_keeps_away_from_obstacles_while_exploiting():
    o = obstacle(1, 251.5, 250.5)
    ctrl = make_controller('aepso', 0, P, 1)
    x, y = 250.5, 250.5
    for t in range(40):
        cmd = ctrl.step(obs(t, x, y, credit=window(1.0), detections=(o,) if abs(x - 251.5) < 5 else ()),
                        [])
        # the segment never passes within the clearance of the obstacle
        dx, dy = cmd.vx, cmd.vy
        l2 = dx * dx + dy * dy
        if l2:
            s = max(0.0, min(1.0, ((251.5 - x) * dx + (250.5 - y) * dy) / l2))
            assert (x + s * dx - 251.5) ** 2 + (y + s * dy - 250.5) ** 2 > 0.25
        x, y = x + cmd.vx, y + cmd.vy


def test_shares_personal_best_every_share_period_without_cells():
    ctrl = make_controller('aepso', 2, P, 1)
    for t in range(2 * P.share_period + 1):
        cmd = ctrl.step(obs(t, 250.5, 250.5, robot_id=2, credit=window(1.0)), [])
        shares = [m for m in cmd.outbox if isinstance(m, KnowledgeShare)]
        if t % P.share_period == 0:
            (m,) = shares
            assert m.cells == () and m.sender_id == 2 and m.step == t
            r, p = cmd.total_reward, cmd.total_punishment
            assert m.expertness == pytest.approx((r - p) / (r + p + 1))
            assert (m.best_x, m.best_y) == (250.5, 250.5)
        else:
            assert shares == []


def test_outbox_seq_numbers_are_0_1_2_in_order():
    ctrl = make_controller('aepso', 1, P, 1)
    inbox = [request(0, 0, step=0, target=(100.0, 100.0)), request(2, 0, step=0, target=(90.0, 90.0))]
    cmd = ctrl.step(obs(0, 250.5, 250.5, robot_id=1, credit=window(1.0),
                        detections=(survivor(5, 252.0, 250.0, type=1),)), inbox)
    assert [m.seq for m in cmd.outbox] == list(range(len(cmd.outbox)))
    assert len(cmd.outbox) >= 3
    assert all(m.step == 0 and m.sender_id == 1 for m in cmd.outbox)


def world_for_determinism(robot_id):
    m = [((r * 7 + c * 3) % 5) * 0.3 for r in range(G) for c in range(G)]
    return ScriptedWorld(m, start=(120.5 + robot_id, 300.5), survivors=[(130, 305, 0), (180, 260, 1)],
                         obstacles=[(125, 301), (140, 310)])


def trace(name, robot_id, seed, steps=500):
    ctrl = make_controller(name, robot_id, P, seed)
    world = world_for_determinism(0)

    def inbox(t):
        if t % 37 == 5:
            return [share((robot_id + 1) % 5, t - 1, expertness=0.5, best=(200.0, 200.0), fitness=3.0)]
        return []

    cmds = drive(ctrl, world, steps, inbox)
    return [(c.vx, c.vy, c.behaviour, c.target_row, c.target_col, c.area_choice, c.reward,
             tuple(repr(m) for m in c.outbox)) for c in cmds]


@pytest.mark.parametrize('name', sorted(CONTROLLERS))
def test_same_seed_same_inputs_same_commands(name):
    a = trace(name, 1, 7)
    b = trace(name, 1, 7)
    assert a == b
    if name not in ('linear', 'oracle'):   # deterministic by design (no draws); their strips differ
        c = trace(name, 1, 8)
        assert [x[:2] for x in a] != [x[:2] for x in c]
    d = trace(name, 2, 7)
    assert [x[:2] for x in a] != [x[:2] for x in d]


coord = st.floats(0.0, 499.999, allow_nan=False)
credit = st.one_of(st.just(0.0), st.floats(0.0, 1e6, allow_nan=False))


@st.composite
def observations(draw):
    x, y = draw(coord), draw(coord)
    dets = []
    for i in range(draw(st.integers(0, 3))):
        a = draw(st.floats(0, 2 * math.pi))
        d = draw(st.floats(0.6, 5.0))
        sx = min(max(round(x + d * math.cos(a)), 0), 499)
        sy = min(max(round(y + d * math.sin(a)), 0), 499)
        if draw(st.booleans()):
            dets.append(obstacle(i, sx, sy))
        else:
            dets.append(survivor(i, sx, sy, type=draw(st.integers(0, 1))))
    row, col = int(y) // 20, int(x) // 20
    vals = draw(st.lists(credit, min_size=25, max_size=25))
    w = window(vals[12], row=row, col=col)
    w = tuple(-1.0 if w[i] < 0 else vals[i] for i in range(25))
    vx, vy = draw(st.floats(-1, 1)), draw(st.floats(-1, 1))
    return x, y, vx, vy, w, tuple(dets)


@pytest.mark.parametrize('name', sorted(CONTROLLERS))
@settings(max_examples=60, deadline=None)
@given(steps=st.lists(observations(), min_size=1, max_size=6),
       peers=st.lists(st.tuples(st.integers(1, 4), coord, coord, st.floats(-1e9, 1e9),
                                st.floats(-1e9, 1e9)), max_size=3))
def test_velocity_never_exceeds_vmax(name, steps, peers):
    ctrl = make_controller(name, 0, P, 1)
    for t, (x, y, vx, vy, w, dets) in enumerate(steps):
        inbox = [share(s, t - 1 if t else 0, expertness=e, best=(bx, by), fitness=f)
                 for s, bx, by, e, f in peers] if t else []
        cmd = ctrl.step(obs(t, x, y, vx=vx, vy=vy, credit=w, detections=dets,
                            initial_map=[1.0] * 625 if t == 0 else ()), inbox)
        assert math.isfinite(cmd.vx) and math.isfinite(cmd.vy)
        assert math.hypot(cmd.vx, cmd.vy) <= P.vmax


def test_unknown_controller_name():
    with pytest.raises(ValueError, match='invalid controller'):
        make_controller('nope', 0, P, 1)


def test_invalid_parameter_is_named():
    with pytest.raises(ValueError, match=r'invalid parameter t_idle=0: must be >= 1'):
        make_controller('aepso', 0, P.with_(t_idle=0), 1)
    with pytest.raises(ValueError, match=r'invalid parameter leave_cut=1.5'):
        ControllerParams(leave_cut=1.5).validate()
