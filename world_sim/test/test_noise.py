"""Noise modes of SPEC 2 (world_sim.core.noise): Eq. 7 checked against hand arithmetic and against a
plain-loop reference, plus properties of every mode."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from caepso_common import grid
from world_sim.core.config import WorldConfig
from world_sim.core.noise import Noise, make_noise, increment, pack_means
from caepso_common.rng import WORLD, make_rng

NEAR = grid.NEAR_OFFSETS
PACK_NEIGHBOURS = NEAR     # the packs around a pack use the same 8 offsets, one level up


def ref_increment(true, a, b, pack=5, with_pack_term=True):
    """N + S of Eq. 7 written as plainly as possible, with loops, independent of noise.py."""
    rows, cols = len(true), len(true[0])
    pr, pc = -(-rows // pack), -(-cols // pack)
    mean = {}
    for P in range(pr):
        for Q in range(pc):
            cells = [true[r][c] for r in range(P * pack, min((P + 1) * pack, rows))
                     for c in range(Q * pack, min((Q + 1) * pack, cols))]
            mean[(P, Q)] = sum(cells) / len(cells)
    out = [[0.0] * cols for _ in range(rows)]
    for r in range(rows):
        for c in range(cols):
            n = 0.0
            for dr, dc in NEAR:                      # never (0, 0): own credit excluded
                if 0 <= r + dr < rows and 0 <= c + dc < cols:
                    n += true[r + dr][c + dc]
            s = 0.0
            P, Q = r // pack, c // pack
            for dp, dq in PACK_NEIGHBOURS:
                s += mean.get((P + dp, Q + dq), 0.0)  # a missing pack counts 0
            out[r][c] = a * n + ((b / 8.0) * s if with_pack_term else 0.0)
    return out


# A 15 x 15 grid = 3 x 3 packs, so there are corner, edge and centre packs.
def hand_grid():
    t = np.zeros((15, 15))
    t[0, 0] = 2      # pack (0, 0)
    t[1, 1] = 1      # pack (0, 0)
    t[7, 7] = 5      # pack (1, 1), the centre pack
    return t


# Pack means: pack (0,0) = (2 + 1) / 25 = 0.12; pack (1,1) = 5 / 25 = 0.2; the others 0.
HAND = {
    # (0,0): near (0,1)=0, (1,0)=0, (1,1)=1 -> N = 0.125 * 1 = 0.125 (its own 2 not counted).
    #        packs around (0,0): (0,1)=0, (1,0)=0, (1,1)=0.2, 5 off-map = 0 -> S = 0.125/8 * 0.2
    #        = 0.003125. Total 0.128125.
    (0, 0): 0.128125,
    # (1,1): near (0,0)=2, the rest 0 -> N = 0.25 (own 1 excluded); S as above 0.003125.
    (1, 1): 0.253125,
    # (6,6): near (7,7)=5 -> N = 0.625; packs around (1,1): only (0,0)=0.12 -> S = 0.125/8*0.12
    #        = 0.001875. Total 0.626875.
    (6, 6): 0.626875,
    # (7,7): all 8 near neighbours 0 (its own 5 never counts) -> N = 0; S = 0.001875.
    (7, 7): 0.001875,
    # (14,14): corner pack (2,2): packs around: (1,1)=0.2, (1,2)=0, (2,1)=0 -> S = 0.003125.
    (14, 14): 0.003125,
    # (0,5): edge pack (0,1): packs (0,0)=0.12, (0,2), (1,0), (1,1)=0.2, (1,2) -> 0.32
    #        -> S = 0.125/8 * 0.32 = 0.005; near all 0.
    (0, 5): 0.005,
    # (5,5): pack (1,1): near (4,4)..(6,6) all 0 -> N = 0; S = 0.001875.
    (5, 5): 0.001875,
    # (4,4): pack (0,0): near (5,5) etc. 0, and (3,3) 0 -> N = 0; S = 0.003125.
    (4, 4): 0.003125,
    # (2,2): near (1,1)=1 -> N = 0.125; S = 0.003125. Total 0.128125.
    (2, 2): 0.128125,
    # (10,0): pack (2,0): packs (1,0)=0, (1,1)=0.2, (2,1)=0 -> S = 0.003125.
    (10, 0): 0.003125,
}


def test_pack_means_by_hand():
    m = pack_means(hand_grid())
    assert m.shape == (3, 3)
    assert m[0, 0] == pytest.approx(0.12)
    assert m[1, 1] == pytest.approx(0.2)
    assert np.count_nonzero(m) == 2


def test_partial_pack_mean_is_over_existing_areas():
    # 7 x 7 grid: pack (0,1) holds columns 5..6 only, 5 x 2 = 10 areas.
    t = np.zeros((7, 7))
    t[0, 6] = 3
    assert pack_means(t)[0, 1] == pytest.approx(3 / 10)


def test_increment_matches_hand_arithmetic():
    inc = increment(hand_grid(), 0.125, 0.125)
    for (r, c), v in HAND.items():
        assert inc[r, c] == pytest.approx(v, abs=1e-12), (r, c)


def test_near_and_pack_terms_separately():
    t = hand_grid()
    # a = 1, b = 0: N alone = plain sum of the 8 neighbours: (1,1) sees 2, (0,0) sees 1.
    n_only = increment(t, 1.0, 0.0)
    assert n_only[1, 1] == 2.0 and n_only[0, 0] == 1.0 and n_only[7, 7] == 0.0
    # a = 0, b = 8: S alone = sum of the neighbouring packs' means: (0,5) -> 0.12 + 0.2.
    s_only = increment(t, 0.0, 8.0)
    assert s_only[0, 5] == pytest.approx(0.32)
    assert s_only[7, 7] == pytest.approx(0.12)      # own pack (1,1) = 0.2 not included
    # relational = the recurrence with N only
    rel = increment(t, 0.125, 0.125, with_pack_term=False)
    assert rel[1, 1] == 0.25 and rel[7, 7] == 0.0


def test_illusion_recurrence_by_hand():
    t = hand_grid()
    noise = Noise('illusion', warmup=3)
    noise.reset(t)
    # C(0) = true, then 3 warm-up steps: C = true + 3 * inc
    assert noise.values[0, 0] == pytest.approx(2 + 3 * 0.128125, abs=1e-12)
    assert noise.values[7, 7] == pytest.approx(5 + 3 * 0.001875, abs=1e-12)
    noise.step(t, changed=False)
    noise.step(t, changed=False)
    for (r, c), v in HAND.items():
        assert noise.values[r, c] == pytest.approx(t[r, c] + 5 * v, abs=1e-9), (r, c)
    # the illusion: (6,6) holds no survivor, yet after 5 steps it reads 5 * 0.626875 = 3.134375
    assert noise.values[6, 6] == pytest.approx(3.134375, abs=1e-12)


def test_illusion_does_not_decay_after_rescue_and_uses_new_increment():
    t = hand_grid()
    noise = Noise('illusion', warmup=0)
    noise.reset(t)
    before = noise.values.copy()
    t2 = t.copy()
    t2[7, 7] = 0     # the 5 survivors are rescued
    noise.step(t2, changed=True)
    grown = noise.values - before
    # (6,6) loses its N term: it now grows by S only = 0.125/8 * 0.12 (pack (0,0) mean)
    assert grown[6, 6] == pytest.approx(0.001875, abs=1e-12)
    # and keeps what it accumulated: never decreases
    assert np.all(noise.values >= before)
    # the rescued area itself keeps its corrupted credit (5), it never goes back to 0
    assert noise.values[7, 7] >= 5.0


def test_illusion_sourced_accumulates_like_the_recurrence_while_its_sources_persist():
    t = hand_grid()
    lit, src = Noise('illusion', warmup=3), Noise('illusion-sourced', warmup=3)
    lit.reset(t)
    src.reset(t)
    for _ in range(40):
        assert np.allclose(src.values, lit.values, rtol=0, atol=1e-9)
        lit.step(t, changed=False)
        src.step(t, changed=False)
    # (6,6) holds no survivor and still shines: the illusion is there
    assert src.values[6, 6] > 1.0 and t[6, 6] == 0


def test_illusion_sourced_removes_a_rescued_survivors_whole_influence():
    # the paper: mapping the most influential areas "results in eliminating their effects on
    # other areas"; under the literal recurrence (test above) nothing ever falls
    t = hand_grid()
    noise = Noise('illusion-sourced', warmup=10)
    noise.reset(t)
    for _ in range(20):
        noise.step(t, changed=False)
    t2 = t.copy()
    t2[7, 7] = 0                       # the 5 survivors of (7,7) are rescued
    before = noise.values.copy()
    noise.step(t2, changed=True)
    # the rescued area reads what the others still cause, far below its 5 survivors
    assert noise.values[7, 7] < 0.1 < 5.0 < before[7, 7]
    # its ring darkens: (6,6) keeps only what the remaining sources give it
    k = 10 + 21
    want = np.asarray(increment(t2, 0.125, 0.125)) * k + t2
    assert np.allclose(noise.values, want, rtol=0, atol=1e-12)
    assert noise.values[6, 6] < before[6, 6]
    # with every survivor gone the map is dark
    noise.step(np.zeros_like(t), changed=True)
    assert not noise.values.any()


def test_warmup_default_is_100_steps_in_the_world_config():
    t = hand_grid()
    noise = make_noise(WorldConfig(noise='illusion-sourced'))
    noise.reset(t)
    assert noise.values[1, 1] == pytest.approx(1 + 100 * 0.253125, abs=1e-9)


def test_random_mode_needs_a_generator_and_none_is_truth():
    with pytest.raises(ValueError):
        Noise('random')
    with pytest.raises(ValueError):
        Noise('bogus')
    t = hand_grid()
    n = Noise('none')
    n.reset(t)
    assert np.array_equal(n.values, t)
    t2 = t.copy()
    t2[0, 0] = 0
    n.step(t2, changed=True)
    assert np.array_equal(n.values, t2)


def test_random_mode_is_deterministic_for_a_generator():
    t = hand_grid()
    a = Noise('random', rng=make_rng(3, WORLD, 0))
    b = Noise('random', rng=make_rng(3, WORLD, 0))
    a.reset(t)
    b.reset(t)
    for _ in range(5):
        a.step(t, False)
        b.step(t, False)
    assert np.array_equal(a.values, b.values)
    c = Noise('random', rng=make_rng(4, WORLD, 0))
    c.reset(t)
    assert not np.array_equal(a.values, c.values)


# ---------------------------------------------------------------- properties

def credit_grids(rows=st.integers(3, 12), cols=st.integers(3, 12)):
    return st.tuples(rows, cols).flatmap(
        lambda rc: st.lists(st.lists(st.integers(0, 3), min_size=rc[1], max_size=rc[1]),
                            min_size=rc[0], max_size=rc[0]))


def removals(true, picks):
    """A sequence of true-credit grids, each one survivor fewer (rescue/elimination)."""
    t = np.array(true, dtype=np.float64)
    seq = [t.copy()]
    for p in picks:
        nz = np.flatnonzero(t)
        if len(nz):
            t.flat[nz[p % len(nz)]] -= 1
        seq.append(t.copy())
    return seq


@settings(max_examples=60, deadline=None)
@given(credit_grids(), st.lists(st.integers(0, 1000), max_size=6),
       st.integers(1, 4), st.integers(0, 5))
def test_illusion_grows_by_exactly_n_plus_s(true, picks, repeat, warmup):
    seq = removals(true, picks)
    noise = Noise('illusion', warmup=warmup)
    noise.reset(seq[0])
    for i, t in enumerate(seq):
        ref = np.array(ref_increment(t.tolist(), 0.125, 0.125))
        for k in range(repeat):
            before = noise.values.copy()
            noise.step(t, changed=(i > 0 and k == 0))   # the true credits changed just now
            assert np.all(noise.values >= before)                 # never decreases
            assert np.allclose(noise.values - before, ref, rtol=0, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(credit_grids(), st.lists(st.integers(0, 1000), max_size=4))
def test_illusion_recomputed_is_truth_plus_current_increment(true, picks):
    seq = removals(true, picks)
    noise = Noise('illusion-recomputed')
    noise.reset(seq[0])
    for i, t in enumerate(seq):
        if i:
            noise.step(t, changed=True)
        ref = ref_increment(t.tolist(), 0.125, 0.125)
        assert np.all(noise.values >= t)
        rows, cols = t.shape
        for r in range(rows):
            for c in range(cols):
                assert noise.values[r, c] == pytest.approx(t[r, c] + ref[r][c], abs=1e-9)
                near = any(0 <= r + dr < rows and 0 <= c + dc < cols and t[r + dr, c + dc] > 0
                           for dr, dc in NEAR)
                P, Q = r // 5, c // 5
                packs = any(t[max(0, (P + dp) * 5):max(0, (P + dp + 1) * 5),
                              max(0, (Q + dq) * 5):max(0, (Q + dq + 1) * 5)].sum() > 0
                            for dp, dq in NEAR if P + dp >= 0 and Q + dq >= 0)
                if not near and not packs:
                    assert noise.values[r, c] == t[r, c]


@settings(max_examples=40, deadline=None)
@given(credit_grids(), st.integers(0, 2 ** 31))
def test_relational_is_the_recurrence_without_pack_term(true, seed):
    t = np.array(true, dtype=np.float64)
    noise = Noise('relational', warmup=2)
    noise.reset(t)
    ref = np.array(ref_increment(true, 0.125, 0.125, with_pack_term=False))
    assert np.allclose(noise.values, t + 2 * ref, rtol=0, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(credit_grids(), st.integers(0, 2 ** 31), st.floats(0.0, 2.0))
def test_random_is_clipped_at_zero_and_bounded(true, seed, s):
    t = np.array(true, dtype=np.float64)
    noise = Noise('random', random_s=s, rng=make_rng(seed, WORLD, 0))
    noise.reset(t)
    for _ in range(3):
        noise.step(t, False)
        assert np.all(noise.values >= 0.0)
        assert np.all(np.abs(noise.values - t) <= s * t.max() + 1e-12)
        assert np.all(np.isfinite(noise.values))


@settings(max_examples=30, deadline=None)
@given(credit_grids(), st.lists(st.integers(0, 1000), max_size=4))
def test_none_equals_truth(true, picks):
    seq = removals(true, picks)
    noise = Noise('none')
    noise.reset(seq[0])
    for t in seq[1:]:
        noise.step(t, changed=True)
        assert np.array_equal(noise.values, t)


def test_reference_agrees_on_the_full_25x25_grid():
    g = np.random.default_rng(1)
    t = (g.random((grid.GRID, grid.GRID)) < 0.03).astype(float)
    ref = np.array(ref_increment(t.tolist(), 0.125, 0.125))
    assert np.allclose(increment(t, 0.125, 0.125), ref, rtol=0, atol=1e-12)
    assert not math.isclose(ref.max(), 0.0)
