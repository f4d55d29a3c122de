"""Unit and property tests of the CAEPSO mask (SPEC 4.3) - pure, no ROS."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from caepso_ros.core.mask import Mask, validate_cell
from caepso_common import grid
from caepso_common.protocol import (INITIAL, NEIGHBOR_OBSERVATION, NEIGHBOR_SPECULATION,
                                    OBSERVATION_FLAGS, SELF_OBSERVATION, SELF_SPECULATION,
                                    SPECULATION_FLAGS, MaskCell)

N = 625
ALL_FLAGS = (INITIAL, SELF_OBSERVATION, SELF_SPECULATION, NEIGHBOR_OBSERVATION, NEIGHBOR_SPECULATION)


def idx(row, col):
    return row * 25 + col


def window_for(row, col, fn):
    """25 perceived values: fn(r, c) on the map, -1.0 off it."""
    out = []
    for dr, dc in grid.WINDOW_OFFSETS:
        r, c = row + dr, col + dc
        out.append(fn(r, c) if grid.on_map(r, c) else -1.0)
    return out


# -- construction ---------------------------------------------------------------------------------
def test_default_all_zero_initial():
    m = Mask()
    assert len(m.values) == N and len(m.flags) == N
    assert all(v == 0.0 for v in m.values)
    assert all(f == INITIAL for f in m.flags)
    assert m.rejected_cells == 0


def test_initial_map_copied_as_floats():
    src = [float(i % 7) for i in range(N)]
    m = Mask(src)
    assert m.values == src
    assert all(isinstance(v, float) for v in m.values)
    src[0] = 99.0
    assert m.value(0) == 0.0
    assert Mask(np.arange(N, dtype=float).reshape(25, 25)).value(26) == 26.0


@pytest.mark.parametrize('bad', [-1.0, float('nan'), float('inf')])
def test_initial_map_bad_value(bad):
    src = [1.0] * N
    src[30] = bad
    with pytest.raises(ValueError) as exc:
        Mask(src)
    assert '\n' not in str(exc.value) and '30' in str(exc.value)


def test_initial_map_wrong_length():
    with pytest.raises(ValueError) as exc:
        Mask([1.0] * 624)
    assert '\n' not in str(exc.value)


def test_other_grid_size():
    m = Mask([2.0] * 9, grid=3)
    assert m.speculate(1, 1, [1.0] * 25) == 9
    assert m.as_arrays()[0].shape == (3, 3)


# -- speculation ----------------------------------------------------------------------------------
def test_speculate_lowers_and_flags():
    m = Mask([5.0] * N)
    w = window_for(10, 10, lambda r, c: 3.0 if (r, c) != (10, 11) else 7.0)
    assert m.speculate(10, 10, w) == 24
    assert m.value(idx(10, 10)) == 3.0 and m.flag(idx(10, 10)) == SELF_SPECULATION
    assert m.value(idx(10, 11)) == 5.0 and m.flag(idx(10, 11)) == INITIAL   # would rise: kept
    assert m.value(idx(8, 8)) == 3.0 and m.value(idx(12, 12)) == 3.0
    assert m.value(idx(7, 10)) == 5.0   # outside the window


def test_speculate_equal_value_does_not_fall():
    m = Mask([4.0] * N)
    assert m.speculate(5, 5, [4.0] * 25) == 0
    assert all(f == INITIAL for f in m.flags)


def test_speculate_off_map_skipped_at_corner():
    m = Mask([5.0] * N)
    # corner (0, 0): only the 3 x 3 cells with d_row, d_col >= 0 are on the map
    w = window_for(0, 0, lambda r, c: 1.0)
    assert w.count(-1.0) == 16
    assert m.speculate(0, 0, w) == 9
    # a window that (wrongly) holds real values at off-map positions cannot touch other cells
    m2 = Mask([5.0] * N)
    assert m2.speculate(0, 0, [0.5] * 25) == 9
    changed = [i for i in range(N) if m2.value(i) != 5.0]
    assert sorted(changed) == sorted(idx(r, c) for r in range(3) for c in range(3))
    # the opposite corner: no wrap-around to row 0 or column 0
    m3 = Mask([5.0] * N)
    assert m3.speculate(24, 24, [0.5] * 25) == 9
    assert all(m3.value(idx(r, c)) == 5.0 for r in range(3) for c in range(25))
    assert all(m3.value(idx(r, c)) == 5.0 for r in range(25) for c in range(3))


def test_speculate_skips_observations():
    m = Mask([5.0] * N)
    m.observe(idx(10, 10))
    m.merge([MaskCell(idx(10, 11), 0.0, SELF_OBSERVATION)], False)
    assert m.flag(idx(10, 11)) == NEIGHBOR_OBSERVATION
    assert m.speculate(10, 10, [0.0] * 25) == 23
    assert m.flag(idx(10, 10)) == SELF_OBSERVATION
    assert m.flag(idx(10, 11)) == NEIGHBOR_OBSERVATION


def test_speculate_ignores_nan_and_negative():
    m = Mask([5.0] * N)
    assert m.speculate(10, 10, [float('nan')] * 12 + [-3.0] + [-1.0] * 12) == 0
    assert all(v == 5.0 for v in m.values)


def test_speculate_bad_arguments():
    m = Mask()
    with pytest.raises(ValueError):
        m.speculate(25, 0, [0.0] * 25)
    with pytest.raises(ValueError):
        m.speculate(0, 0, [0.0] * 24)


window_value = st.one_of(st.just(-1.0), st.floats(min_value=0.0, max_value=1e6),
                         st.floats(allow_nan=True, allow_infinity=True))


credit = st.floats(min_value=0.0, max_value=1e6)


@settings(max_examples=200, deadline=None)
@given(credit, st.integers(0, 24), st.integers(0, 24),
       st.lists(credit, min_size=25, max_size=25),
       st.lists(window_value, min_size=25, max_size=25),
       st.lists(st.integers(0, 24), max_size=8))
def test_speculation_never_raises_a_value(base, row, col, own_window, window, observed_pos):
    initial = [base] * N
    for pos, (dr, dc) in enumerate(grid.WINDOW_OFFSETS):   # random mask values under the window
        if grid.on_map(row + dr, col + dc):
            initial[idx(row + dr, col + dc)] = own_window[pos]
    observed = [idx(row + grid.WINDOW_OFFSETS[p][0], col + grid.WINDOW_OFFSETS[p][1])
                for p in observed_pos
                if grid.on_map(row + grid.WINDOW_OFFSETS[p][0], col + grid.WINDOW_OFFSETS[p][1])]
    m = Mask(initial)
    for i in observed:
        m.observe(i)
    before_v, before_f = list(m.values), list(m.flags)
    fell = m.speculate(row, col, window)
    in_window = {idx(row + dr, col + dc) for dr, dc in grid.WINDOW_OFFSETS
                 if grid.on_map(row + dr, col + dc)}
    n_fell = 0
    for i in range(N):
        assert m.values[i] <= before_v[i]
        if i not in in_window or before_f[i] in OBSERVATION_FLAGS:
            assert m.values[i] == before_v[i] and m.flags[i] == before_f[i]
        if m.values[i] < before_v[i]:
            n_fell += 1
            assert m.flags[i] == SELF_SPECULATION
        else:
            assert m.flags[i] == before_f[i]
    assert fell == n_fell


# -- observation and leave force ------------------------------------------------------------------
def test_observe_sets_zero_always():
    m = Mask([3.0] * N)
    m.leave_force(7, 0.1)
    m.observe(7)
    assert m.value(7) == 0.0 and m.flag(7) == SELF_OBSERVATION
    m.merge([MaskCell(8, 0.0, SELF_OBSERVATION)], False)
    m.observe(8)   # a neighbour's observation becomes our own
    assert m.flag(8) == SELF_OBSERVATION
    assert m.self_observations() == 2 and m.observations() == 2
    with pytest.raises(ValueError):
        m.observe(625)
    with pytest.raises(ValueError):
        m.observe(-1)


def test_leave_force_cuts_ten_percent():
    m = Mask([10.0] * N)
    m.leave_force(3, 0.1)
    assert m.value(3) == 9.0 and m.flag(3) == SELF_SPECULATION
    m.leave_force(3, 0.1)
    assert m.value(3) == pytest.approx(8.1)


def test_leave_force_not_on_observations():
    m = Mask([10.0] * N)
    m.observe(3)
    m.merge([MaskCell(4, 0.0, NEIGHBOR_OBSERVATION)], False)
    m.leave_force(3, 0.1)
    m.leave_force(4, 0.1)
    assert (m.value(3), m.flag(3)) == (0.0, SELF_OBSERVATION)
    assert (m.value(4), m.flag(4)) == (0.0, NEIGHBOR_OBSERVATION)


@pytest.mark.parametrize('cut', [0.0, 1.0, -0.1, 1.5, float('nan'), 'x'])
def test_leave_force_bad_cut(cut):
    m = Mask([10.0] * N)
    with pytest.raises(ValueError):
        m.leave_force(3, cut)
    assert m.value(3) == 10.0


# -- sharing --------------------------------------------------------------------------------------
def make_mixed():
    m = Mask([6.0] * N)
    m.observe(50)                                            # SELF_OBSERVATION
    m.merge([MaskCell(10, 0.0, SELF_OBSERVATION)], False)    # NEIGHBOR_OBSERVATION
    m.leave_force(30, 0.5)                                   # SELF_SPECULATION
    m.merge([MaskCell(20, 1.0, SELF_SPECULATION)], True)     # NEIGHBOR_SPECULATION
    return m


def test_cells_to_share_without_speculation():
    cells = make_mixed().cells_to_share(False)
    assert [c.index for c in cells] == [10, 50]
    assert all(c.flag in OBSERVATION_FLAGS for c in cells)
    assert not any(c.flag in SPECULATION_FLAGS or c.flag == INITIAL for c in cells)
    assert isinstance(cells, tuple) and all(isinstance(c, MaskCell) for c in cells)


def test_cells_to_share_with_speculation_sorted():
    cells = make_mixed().cells_to_share(True)
    assert [(c.index, c.value, c.flag) for c in cells] == [
        (10, 0.0, NEIGHBOR_OBSERVATION), (20, 1.0, NEIGHBOR_SPECULATION),
        (30, 3.0, SELF_SPECULATION), (50, 0.0, SELF_OBSERVATION)]
    assert Mask([1.0] * N).cells_to_share(True) == ()


# -- merge ----------------------------------------------------------------------------------------
def test_merge_observation_zeroes():
    m = Mask([6.0] * N)
    m.leave_force(2, 0.1)
    n = m.merge([MaskCell(1, 0.0, SELF_OBSERVATION), MaskCell(2, 4.0, NEIGHBOR_OBSERVATION)], False)
    assert n == 2
    for i in (1, 2):
        assert (m.value(i), m.flag(i)) == (0.0, NEIGHBOR_OBSERVATION)
    assert m.self_observations() == 0 and m.observations() == 2


def test_merge_observation_keeps_own_observation_flags():
    m = Mask([6.0] * N)
    m.observe(1)
    m.merge([MaskCell(2, 0.0, SELF_OBSERVATION)], False)
    assert m.merge([MaskCell(1, 0.0, SELF_OBSERVATION), MaskCell(2, 0.0, SELF_OBSERVATION)], True) == 0
    assert m.flag(1) == SELF_OBSERVATION and m.flag(2) == NEIGHBOR_OBSERVATION


def test_merge_speculation_ignored_from_less_or_equal_expert():
    m = Mask([6.0] * N)
    assert m.merge([MaskCell(5, 1.0, SELF_SPECULATION), MaskCell(6, 2.0, NEIGHBOR_SPECULATION)],
                   False) == 0
    assert m.value(5) == 6.0 and m.flag(5) == INITIAL
    assert m.value(6) == 6.0 and m.flag(6) == INITIAL
    assert m.rejected_cells == 0   # ignored, not hostile


def test_merge_speculation_accepted_min_from_more_expert():
    m = Mask([6.0] * N)
    m.observe(7)
    n = m.merge([MaskCell(5, 1.0, SELF_SPECULATION), MaskCell(6, 9.0, NEIGHBOR_SPECULATION),
                 MaskCell(7, 3.0, SELF_SPECULATION)], True)
    assert n == 1
    assert (m.value(5), m.flag(5)) == (1.0, NEIGHBOR_SPECULATION)
    assert (m.value(6), m.flag(6)) == (6.0, INITIAL)        # would rise: kept
    assert (m.value(7), m.flag(7)) == (0.0, SELF_OBSERVATION)


@pytest.mark.parametrize('cell', [
    MaskCell(625, 0.0, SELF_OBSERVATION), MaskCell(-1, 0.0, SELF_OBSERVATION),
    MaskCell(3, float('nan'), SELF_SPECULATION), MaskCell(3, float('inf'), SELF_OBSERVATION),
    MaskCell(3, -1.0, SELF_SPECULATION), MaskCell(3, 1.0, INITIAL), MaskCell(3, 1.0, 5),
    MaskCell(3, 1.0, -1), MaskCell(3.0, 1.0, SELF_SPECULATION), MaskCell(True, 1.0, SELF_OBSERVATION),
    MaskCell(3, '1.0', SELF_SPECULATION), MaskCell(3, None, SELF_OBSERVATION),
    MaskCell(3, 10 ** 400, SELF_SPECULATION), None, 'cell', 42, (3, 1.0, SELF_OBSERVATION)])
def test_merge_rejects_bad_cell(cell):
    m = Mask([6.0] * N)
    assert m.merge([cell], True) == 0
    assert m.rejected_cells == 1
    assert all(v == 6.0 for v in m.values) and all(f == INITIAL for f in m.flags)
    assert validate_cell(cell, N) is None


def test_merge_accepts_numpy_numbers():
    m = Mask([6.0] * N)
    assert m.merge([MaskCell(np.int64(4), np.float64(2.0), np.uint8(SELF_SPECULATION))], True) == 1
    assert m.value(4) == 2.0 and isinstance(m.value(4), float)


def test_merge_hostile_containers_never_raise():
    m = Mask([6.0] * N)
    assert m.merge(None, True) == 0
    assert m.merge(12, True) == 0

    def exploding():
        yield MaskCell(1, 0.0, SELF_OBSERVATION)
        raise RuntimeError('boom')
    assert m.merge(exploding(), True) == 1
    assert m.value(1) == 0.0


class Weird:
    """A cell whose attributes raise."""
    @property
    def index(self):
        """Raises: a merge must survive a hostile cell whose attributes fail."""
        raise RuntimeError('no')
    value = 0.0
    flag = SELF_OBSERVATION


def test_merge_weird_object():
    m = Mask([6.0] * N)
    assert m.merge([Weird(), MaskCell(2, 0.0, SELF_OBSERVATION)], True) == 1
    assert m.rejected_cells == 1


hostile_index = st.one_of(st.integers(0, 40), st.integers(-10 ** 6, 10 ** 6),
                          st.integers(0, N - 1), st.floats(allow_nan=True), st.just(True))
hostile_value = st.one_of(st.floats(min_value=0.0, max_value=20.0),
                          st.floats(allow_nan=True, allow_infinity=True),
                          st.floats(min_value=0.0, max_value=1e308),
                          st.integers(-10 ** 400, 10 ** 400), st.just(None))
hostile_flag = st.one_of(st.sampled_from(ALL_FLAGS), st.integers(-300, 300))
hostile_cell = st.builds(MaskCell, hostile_index, hostile_value, hostile_flag)


def expected_valid(cell):
    return validate_cell(cell, N) is not None


@settings(max_examples=300, deadline=None)
@given(st.floats(min_value=0.0, max_value=1e6),
       st.lists(st.tuples(st.integers(0, 40), credit), max_size=40),
       st.lists(st.tuples(st.integers(0, 40), st.sampled_from(ALL_FLAGS)), max_size=30),
       st.lists(hostile_cell, max_size=60), st.booleans())
def test_merge_never_raises_never_rises(base, overrides, own_flags, cells, more_expert):
    initial = [base] * N
    for i, v in overrides:
        initial[i] = v
    m = Mask(initial)
    for i, f in own_flags:   # put the mask in a mixed state
        if f == SELF_OBSERVATION:
            m.observe(i)
        elif f == SELF_SPECULATION:
            m.leave_force(i, 0.1)
        elif f in (NEIGHBOR_OBSERVATION, NEIGHBOR_SPECULATION):
            m.merge([MaskCell(i, 0.0, f)], True)
    before_v, before_f = list(m.values), list(m.flags)
    rejected0 = m.rejected_cells
    changed = m.merge(cells, more_expert)
    n_bad = sum(1 for c in cells if not expected_valid(c))
    assert m.rejected_cells - rejected0 == n_bad
    n_changed = 0
    for i in range(N):
        assert m.values[i] <= before_v[i]
        assert math.isfinite(m.values[i]) and m.values[i] >= 0.0
        if before_f[i] in OBSERVATION_FLAGS:
            assert m.flags[i] == before_f[i] and m.values[i] == before_v[i]
        if not more_expert:
            assert m.flags[i] != NEIGHBOR_SPECULATION or before_f[i] == NEIGHBOR_SPECULATION
        if (m.values[i], m.flags[i]) != (before_v[i], before_f[i]):
            n_changed += 1
    # several cells may hit the same index: changes counted per cell >= distinct cells changed
    assert changed >= n_changed
    assert changed <= len(cells) - n_bad


# -- summaries ------------------------------------------------------------------------------------
def test_as_arrays():
    m = make_mixed()
    values, flags = m.as_arrays()
    assert values.shape == (25, 25) and values.dtype == np.float64
    assert flags.shape == (25, 25) and flags.dtype == np.uint8
    assert flags[2, 0] == SELF_OBSERVATION and values[2, 0] == 0.0   # index 50
    assert flags[0, 10] == NEIGHBOR_OBSERVATION and values[1, 5] == 3.0   # index 10, 30
    values[0, 0] = -5.0
    assert m.value(0) == 6.0   # a copy


def test_expertness_counts_self_observations_once_and_adds_the_reward_part():
    m = Mask([2.0] * N)
    assert m.expertness(0.0) == 0.0
    m.observe(3)
    m.observe(3)                      # the same area again: still one
    m.merge([MaskCell(index=4, value=0.0, flag=SELF_OBSERVATION)], True)   # a peer's: not own
    m.observe(7)
    assert m.self_observations() == 2 == m.flags.count(SELF_OBSERVATION)
    assert m.expertness(10 / 11) == pytest.approx(2 + 10 / 11)
    assert m.expertness(-0.5) == 1.5
