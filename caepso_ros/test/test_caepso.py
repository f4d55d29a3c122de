"""CAEPSO (SPEC 4.3, 4.4): mask, speculation, observation, leave force, low performance, area
choice with past knowledge, expertness-gated knowledge sharing, hostile cells."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from caepso_common.protocol import (EXPLOIT, EXPLORE, INITIAL, NEIGHBOR_OBSERVATION,
                                    NEIGHBOR_SPECULATION, OBSERVATION_FLAGS, SELF_OBSERVATION,
                                    SELF_SPECULATION, SPECULATION_FLAGS, KnowledgeShare, MaskCell)

from caepso_ros.core.caepso import NO_MAP_VALUE
from caepso_ros.core.knowledge import PastKnowledge
from caepso_ros.core.params import ControllerParams
from caepso_ros.core.registry import make_controller

from sim_helpers import G, ScriptedWorld, cell, drive, obs, share, window, window_from_map

P = ControllerParams()
HERE = 12 * G + 12


def flat(value=1.0):
    return [value] * (G * G)


def shares_of(cmd):
    return [m for m in cmd.outbox if isinstance(m, KnowledgeShare)]


def mask_values(ctrl):
    """The controller's mask values, one per area in row-major order (area row * G + column)."""
    return ctrl.mask()[0].ravel().tolist()


def mask_flags(ctrl):
    """The controller's mask flags, in the order of mask_values."""
    return ctrl.mask()[1].ravel().tolist()


def test_mask_starts_from_the_initial_map():
    m = [float(i % 7) for i in range(G * G)]
    m[HERE] = 3.0
    ctrl = make_controller('caepso', 0, P, 1)
    assert ctrl.mask()[0].shape == (25, 25)
    ctrl.step(obs(0, 250.5, 250.5, credit=window_from_map([10.0] * 625, 12, 12), initial_map=m), [])
    values, flags = ctrl.mask()
    assert values.shape == (25, 25) and flags.shape == (25, 25)
    assert values[0, 1] == 1.0 and flags[0, 1] == INITIAL
    assert values[12, 12] == pytest.approx(3.0 * (1 - P.leave_cut))   # leave force on entry
    assert flags[12, 12] == SELF_SPECULATION


def test_without_an_initial_map_unknown_areas_start_high_and_speculation_lowers_them():
    ctrl = make_controller('caepso', 0, P, 1)
    ctrl.step(obs(3, 250.5, 250.5, credit=window(2.0, default=0.5)), [])
    v = mask_values(ctrl)
    assert v[0] == NO_MAP_VALUE
    assert v[HERE] == pytest.approx(2.0)
    assert v[11 * G + 11] == 0.5 and mask_flags(ctrl)[11 * G + 11] == SELF_SPECULATION


def test_speculation_every_step_takes_the_lower_perceived_value():
    ctrl = make_controller('caepso', 0, P, 1)
    ctrl.step(obs(0, 250.5, 250.5, credit=window(5.0, default=5.0), initial_map=flat(4.0)), [])
    assert mask_values(ctrl)[11 * G + 13] == 4.0          # perceived higher: kept
    ctrl.step(obs(1, 250.5, 250.5, credit=window(5.0, near={3: 1.5}, default=5.0)), [])
    assert mask_values(ctrl)[11 * G + 13] == 1.5
    assert mask_flags(ctrl)[11 * G + 13] == SELF_SPECULATION


def test_leave_force_on_entering_every_area():
    ctrl = make_controller('caepso', 0, P, 1)
    big = window_from_map([10.0] * 625, 12, 12)
    ctrl.step(obs(0, 250.5, 250.5, credit=big, initial_map=flat(2.0)), [])
    assert mask_values(ctrl)[HERE] == pytest.approx(1.8)
    assert mask_values(ctrl)[12 * G + 13] == 2.0
    ctrl.step(obs(1, 260.5, 250.5, credit=window_from_map([10.0] * 625, 12, 13)), [])
    assert mask_values(ctrl)[12 * G + 13] == pytest.approx(1.8)
    ctrl.step(obs(2, 259.5, 250.5, credit=big), [])             # back: cut again
    assert mask_values(ctrl)[HERE] == pytest.approx(1.8 * 0.9)


def test_leave_force_every_t_leave_exploiting_steps():
    p = P.with_(t_leave=30, t_idle=10 ** 5, t_suspend=10 ** 5, observe_fraction=1.0)
    ctrl = make_controller('caepso', 0, p, 1)
    credit = window_from_map([10.0] * 625, 12, 12)
    x = y = 250.5
    values = []
    for t in range(61):
        cmd = ctrl.step(obs(t, x, y, credit=credit, initial_map=flat(2.0) if t == 0 else ()), [])
        assert cmd.behaviour == EXPLOIT
        values.append(mask_values(ctrl)[HERE])
    assert values[0] == values[28] == pytest.approx(1.8)
    assert values[29] == values[58] == pytest.approx(1.8 * 0.9)       # 30th exploiting step
    assert values[59] == pytest.approx(1.8 * 0.81)


def single_area_world(value=2.0, extra=(), survivors=()):
    m = [0.0] * (G * G)
    m[HERE] = value
    for r, c, v in extra:
        m[r * G + c] = v
    return ScriptedWorld(m, start=(250.5, 250.5), survivors=survivors)


def test_observation_when_the_area_is_mapped_then_it_leaves_for_good():
    world = single_area_world(extra=[(12, 13, 1.0)])
    ctrl = make_controller('caepso', 0, P, 2)
    cmds = drive(ctrl, world, 400)
    assert mask_flags(ctrl)[HERE] == SELF_OBSERVATION and mask_values(ctrl)[HERE] == 0.0
    assert ctrl.observations >= 1 and ctrl.expertness >= 1.0
    k = next(i for i, c in enumerate(cmds) if c.behaviour != EXPLOIT)
    assert k < 150
    assert cmds[k].area_choice is not None and cmds[k].area_choice.direction == 4
    # it never exploits the observed area again
    assert not [c for c in cmds[k:] if c.behaviour == EXPLOIT and (c.target_row, c.target_col) == (12, 12)]


def test_low_performance_switches_to_exploration_with_leave_force():
    p = P.with_(t_idle=20, t_suspend=10 ** 5)
    ctrl = make_controller('caepso', 0, p, 2)
    credit = window_from_map([10.0] * 625, 12, 12)
    x = y = 250.5
    cmds = []
    for t in range(25):
        cmd = ctrl.step(obs(t, x, y, credit=credit, initial_map=flat(2.0) if t == 0 else ()), [])
        cmds.append(cmd)
    assert [c.behaviour for c in cmds[:20]] == [EXPLOIT] * 20
    assert cmds[20].behaviour == EXPLORE and cmds[20].area_choice is not None
    assert ctrl.low_performance_switches == 1
    assert mask_values(ctrl)[HERE] == pytest.approx(1.8 * 0.9)
    assert mask_values(ctrl)[HERE] > 0        # left although the area is still positive


def test_exploits_by_the_mask_not_by_the_perceived_credit():
    # a peer observed this area: mask 0 although it is perceived positive -> explore
    inbox = [share(1, 0, expertness=0.0, cells=[cell(HERE, 0.0, SELF_OBSERVATION)])]
    ctrl = make_controller('caepso', 0, P, 1)
    ctrl.step(obs(0, 250.5, 250.5, credit=window(0.0), initial_map=flat(2.0)), [])
    cmd = ctrl.step(obs(1, 250.5, 250.5, credit=window(5.0, default=5.0)), inbox)
    assert mask_flags(ctrl)[HERE] == NEIGHBOR_OBSERVATION
    assert cmd.behaviour == EXPLORE
    aepso = make_controller('aepso', 0, P, 1)
    assert aepso.step(obs(1, 250.5, 250.5, credit=window(5.0, default=5.0)), []).behaviour == EXPLOIT


def choice_with(m, knowledge=None, p=P, credit=None):
    ctrl = make_controller('caepso', 0, p, 1, knowledge=knowledge)
    m = list(m)
    m[HERE] = 0.0
    credit = credit or window(0.0, default=9.0)
    return ctrl.step(obs(0, 250.5, 250.5, credit=credit, initial_map=m), [])


def test_area_choice_uses_the_mask():
    m = [0.0] * 625
    m[12 * G + 13] = 3.0        # direction 4
    m[13 * G + 12] = 5.0        # direction 6
    cmd = choice_with(m, credit=window(0.0, near={4: 9.0, 6: 4.0}))
    assert cmd.area_choice.direction == 6
    assert cmd.area_choice.positive


def test_past_knowledge_changes_the_choice_between_equal_mask_values():
    m = [0.0] * 625
    m[12 * G + 13] = 3.0        # direction 4
    m[13 * G + 12] = 3.0        # direction 6
    assert choice_with(m).area_choice.direction == 4              # tie: lowest direction
    favour6 = PastKnowledge(a=(0,) * 8, b=(10, 10, 10, 10, 10, 1, 10, 10),
                            c=(0, 0, 0, 0, 0, 9, 0, 0))
    assert choice_with(m, favour6).area_choice.direction == 6
    assert choice_with(m, favour6, P.with_(use_knowledge=False)).area_choice.direction == 4
    # a large knowledge weight cannot make a zero-mask area positive
    m2 = [0.0] * 625
    m2[12 * G + 13] = 1.0
    assert choice_with(m2, favour6).area_choice.direction == 4


def test_far_layer_then_whole_map_fallbacks_by_mask():
    m = [0.0] * 625
    m[10 * G + 14] = 2.0        # far layer number 5 (-2, +2)
    cmd = choice_with(m)
    assert cmd.area_choice is None and (cmd.target_row, cmd.target_col) == (10, 14)
    m = [0.0] * 625
    m[2 * G + 2] = 4.0
    m[20 * G + 20] = 4.0        # equal values: the nearest; (20, 20) is nearer to (12, 12)
    m[0] = 1.0
    cmd = choice_with(m)
    assert (cmd.target_row, cmd.target_col) == (20, 20) and cmd.behaviour == EXPLORE


def test_travel_is_abandoned_when_the_target_is_observed_by_a_peer():
    m = [0.0] * 625
    m[12 * G + 14] = 2.0        # far target (12, 14)
    m[12 * G + 10] = 1.0        # the other candidate, far west
    ctrl = make_controller('caepso', 0, P, 1)
    m[HERE] = 0.0
    cmd = ctrl.step(obs(0, 250.5, 250.5, credit=window(0.0, default=9.0), initial_map=m), [])
    assert (cmd.target_row, cmd.target_col) == (12, 14)
    cmd = ctrl.step(obs(1, 251.5, 250.5, credit=window(0.0, default=9.0)), [])
    assert (cmd.target_row, cmd.target_col) == (12, 14)
    seen = share(1, 1, cells=[cell(12 * G + 14, 0.0, NEIGHBOR_OBSERVATION)])
    cmd = ctrl.step(obs(2, 252.5, 250.5, credit=window(0.0, default=9.0)), [seen])
    assert (cmd.target_row, cmd.target_col) == (12, 10)


# ------------------------------------------------------------------------------- sharing
def sharing_robot(peer_expertness):
    """A CAEPSO robot with observation and speculation cells; returns its step-10 share."""
    ctrl = make_controller('caepso', 0, P, 1)
    credit = window_from_map([10.0] * 625, 12, 12)
    obs_cell = [cell(0, 0.0, SELF_OBSERVATION)]
    cmd = None
    for t in range(P.share_period + 1):
        inbox = []
        if t == 1 and peer_expertness is not None:
            inbox = [share(1, 0, expertness=0.0, cells=obs_cell)]
        elif t == 1:
            ctrl._observe(0)                  # no peer at all: an own observation instead
        if t == P.share_period and peer_expertness is not None:
            e = peer_expertness(ctrl) if callable(peer_expertness) else peer_expertness
            inbox = [share(2, t - 1, expertness=e)]
        cmd = ctrl.step(obs(t, 250.5, 250.5, credit=credit, initial_map=flat(2.0) if t == 0 else ()),
                        inbox)
    (m,) = shares_of(cmd)
    return ctrl, m


def own_expertness_at_share(ctrl):
    # R, P after this step's credit update: one more positive-area reward
    r, p = ctrl.credit.total_reward + 1.0, ctrl.credit.total_punishment
    return ctrl._mask.self_observations() + (r - p) / (r + p + 1)


def test_a_non_expert_never_sends_speculation_cells():
    ctrl, m = sharing_robot(100.0)
    assert m.cells and all(c.flag in OBSERVATION_FLAGS for c in m.cells)
    assert any(f in SPECULATION_FLAGS for f in mask_flags(ctrl))   # it has some


def test_a_tie_in_expertness_sends_observations_only():
    ctrl, m = sharing_robot(own_expertness_at_share)
    assert all(c.flag in OBSERVATION_FLAGS for c in m.cells)


def test_nobody_heard_sends_observations_only():
    ctrl, m = sharing_robot(None)
    assert m.cells and all(c.flag in OBSERVATION_FLAGS for c in m.cells)
    assert any(f in SPECULATION_FLAGS for f in mask_flags(ctrl))


def test_the_strictly_more_expert_also_sends_speculations():
    ctrl, m = sharing_robot(-0.5)
    flags = {c.flag for c in m.cells}
    assert SELF_SPECULATION in flags and (SELF_OBSERVATION in flags or NEIGHBOR_OBSERVATION in flags)
    # exactly what Mask.cells_to_share(True) gives
    assert m.cells == ctrl._mask.cells_to_share(True)
    e = m.expertness
    assert e == pytest.approx(ctrl._mask.self_observations() + ctrl.credit.ratio())


def test_speculation_cells_are_merged_only_from_a_strictly_more_expert_sender():
    ctrl = make_controller('caepso', 0, P, 1)
    ctrl.step(obs(0, 250.5, 250.5, credit=window(0.0), initial_map=flat(2.0)), [])
    mine = ctrl.expertness
    spec = [cell(5, 0.5, SELF_SPECULATION)]
    ctrl.step(obs(1, 250.5, 250.5, credit=window(0.0)), [share(1, 0, expertness=mine, cells=spec)])
    assert mask_values(ctrl)[5] == 2.0
    ctrl.step(obs(2, 250.5, 250.5, credit=window(0.0)),
              [share(1, 1, expertness=ctrl.expertness + 1.0, cells=spec)])
    assert mask_values(ctrl)[5] == 0.5 and mask_flags(ctrl)[5] == NEIGHBOR_SPECULATION


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 624), st.floats(0.0, 1e300), st.sampled_from(
    OBSERVATION_FLAGS + SPECULATION_FLAGS)), max_size=40, unique_by=lambda c: c[0]),
    st.floats(-1e300, 1e300))
def test_hostile_shares_never_raise_a_mask_value(cells, expertness):
    ctrl = make_controller('caepso', 0, P, 1)
    ctrl.step(obs(0, 250.5, 250.5, credit=window(3.0, default=3.0),
                  initial_map=[float(i % 5) for i in range(625)]), [])
    before = list(mask_values(ctrl))
    msg = share(1, 0, expertness=expertness, best=(499.0, 0.0), fitness=1e300,
                cells=[cell(i, v, f) for i, v, f in cells])
    cmd = ctrl.step(obs(1, 250.5, 250.5, credit=window(3.0, default=3.0)), [msg])
    after = mask_values(ctrl)
    assert all(a <= b for a, b in zip(after, before))
    assert math.hypot(cmd.vx, cmd.vy) <= P.vmax


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 624), st.floats(0.0, 10.0), st.sampled_from(
    OBSERVATION_FLAGS + SPECULATION_FLAGS)), max_size=80, unique_by=lambda c: c[0]),
    st.floats(-5.0, 1000.0), st.integers(0, 4))
def test_a_share_read_from_bytes_merges_as_its_cells(cells, expertness, seen):
    """The ros engine hands a robot the cells of a share as arrays (PackedCells, read from the
    bytes); the mask it merges into ends as it ends with the same cells as MaskCell objects (the
    in-process engine's), values and flags, from a more and a less expert sender."""
    from caepso_common.packed_cells import PackedCells
    masks = []
    for packed in (False, True):
        ctrl = make_controller('caepso', 0, P, 1)
        ctrl.step(obs(0, 250.5, 250.5, credit=window(3.0, default=3.0),
                      initial_map=[float(i % 5) for i in range(625)]), [])
        for j in range(seen):      # some own observations and speculations the share meets
            ctrl._mask.observe(j * 97)
            ctrl._mask.lower(j * 31 + 3, 0.5)
        objects = tuple(cell(i, v, f) for i, v, f in cells)
        got = PackedCells(*zip(*cells)) if packed and cells else objects
        ctrl.step(obs(1, 250.5, 250.5, credit=window(3.0, default=3.0)),
                  [KnowledgeShare(0, 1, 0, float(expertness), 250.0, 250.0, 0.0, got, 1)])
        masks.append((mask_values(ctrl), mask_flags(ctrl), ctrl.rejected))
    assert masks[0] == masks[1]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(['spec', 'obs', 'leave', 'merge']),
                          st.integers(0, 624), st.floats(0.0, 5.0),
                          st.sampled_from(OBSERVATION_FLAGS + SPECULATION_FLAGS)), max_size=30))
def test_share_cache_equals_the_cells_of_the_mask(ops):
    """The cached cells_to_share, rebuilt only at the cells the mask's methods changed, equal the
    cells built afresh from its values and flags; its self-observation count equals the flags'."""
    ctrl = make_controller('caepso', 0, P, 1)
    ctrl.step(obs(0, 250.5, 250.5, credit=window(4.0, default=4.0), initial_map=flat(4.0)), [])
    m = ctrl._mask

    def fresh(include_speculation):
        wanted = OBSERVATION_FLAGS + (SPECULATION_FLAGS if include_speculation else ())
        return tuple(MaskCell(i, m.values[i], f) for i, f in enumerate(m.flags) if f in wanted)
    for op, i, v, f in ops:
        if op == 'obs':
            ctrl._observe(i)
        elif op == 'leave':
            ctrl._leave_force(i)
        elif op == 'merge':
            ctrl._merge(share(1 + i % 3, 0, expertness=1e9, cells=[cell(i, v, f)]), 0)
        else:
            r, c = divmod(i, G)
            w = window_from_map([v] * 625, r, c)
            ctrl._perceive(obs(0, c * 20 + 10.5, r * 20 + 10.5, credit=w), ())
        for spec in (False, True):
            assert m.cells_to_share(spec) == fresh(spec)
        assert m.self_observations() == m.flags.count(SELF_OBSERVATION)
        assert (m.arrays()[0].ravel().tolist(), m.arrays()[1].ravel().tolist()) == (m.values, m.flags)


def test_an_area_holding_a_survivor_it_cannot_rescue_is_not_observed():
    for other, observed in ((True, False), (False, True)):
        # a type-1 survivor the type-0 robot cannot rescue, or none
        world = single_area_world(survivors=[(253, 251, 1)] if other else ())
        ctrl = make_controller('caepso', 0, P.with_(t_idle=10 ** 4, t_suspend=10 ** 4), 2)
        drive(ctrl, world, 200)
        assert (mask_flags(ctrl)[HERE] == SELF_OBSERVATION) is observed
        if other:
            assert mask_values(ctrl)[HERE] > 0.0


def test_mask_arrays_follow_every_change():
    ctrl = make_controller('caepso', 0, P, 1)
    ctrl.step(obs(0, 250.5, 250.5, credit=window(9.0, default=9.0), initial_map=flat(2.0)), [])
    v1, f1 = ctrl.mask()
    assert ctrl.mask()[0] is v1                      # unchanged: the same read-only arrays
    with pytest.raises(ValueError):
        v1[0, 0] = 5.0
    ctrl.step(obs(1, 250.5, 250.5, credit=window(9.0, default=9.0)),
              [share(1, 0, cells=[cell(7, 0.0, SELF_OBSERVATION)])])
    v2, f2 = ctrl.mask()
    assert v2[0, 7] == 0.0 and f2[0, 7] == NEIGHBOR_OBSERVATION and v1[0, 7] == 2.0
