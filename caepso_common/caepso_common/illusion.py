"""Eq. 7's illusion operator (SPEC 2.2) and its exact inverse. Pure: numpy only.

One home for the operator: the world's noise modes (world_sim.core.noise) build the credits robots
perceive from it, and the oracle reference method (caepso_ros.core.oracle) inverts it. The inverse
is what makes the literal and the sourced readings of Eq. 7 no uncertainty at all: their step-0 map
is C = M T with M = I + k (a A + (b / 8) P) well conditioned, so knowing a, b and k gives T back
to float rounding (SPEC 2.3).
"""
import numpy as np

from . import grid


def near_sum(true_credit):
    """Sum of the true credits of the 8 near neighbours of every area (off-map counts 0)."""
    t = np.asarray(true_credit, dtype=np.float64)
    rows, cols = t.shape
    p = np.zeros((rows + 2, cols + 2))
    p[1:-1, 1:-1] = t
    out = np.zeros_like(t)
    # Summed in grid.NEAR_OFFSETS order so the rounding is the same whichever caller asks.
    for dr, dc in grid.NEAR_OFFSETS:
        out += p[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]
    return out


def pack_means(true_credit, pack=grid.PACK):
    """Mean true credit of every pack, shape (ceil(rows/pack), ceil(cols/pack))."""
    t = np.asarray(true_credit, dtype=np.float64)
    rows, cols = t.shape
    pr, pc = -(-rows // pack), -(-cols // pack)
    padded = np.zeros((pr * pack, pc * pack))
    padded[:rows, :cols] = t
    counts = np.zeros_like(padded)
    counts[:rows, :cols] = 1.0
    sums = padded.reshape(pr, pack, pc, pack).sum(axis=(1, 3))
    n = counts.reshape(pr, pack, pc, pack).sum(axis=(1, 3))
    return sums / n


def pack_neighbour_sum(true_credit, pack=grid.PACK):
    """For every area, the sum of the mean credits of the up to 8 packs around its own pack."""
    t = np.asarray(true_credit, dtype=np.float64)
    rows, cols = t.shape
    per_pack = near_sum(pack_means(t, pack))   # same 8-neighbour rule, one level up
    return np.repeat(np.repeat(per_pack, pack, axis=0), pack, axis=1)[:rows, :cols]


def increment(true_credit, a, b, pack=grid.PACK, with_pack_term=True):
    """N + S of Eq. 7 for every area (N only when with_pack_term is False: `relational`). a and b
    are numbers or per-area arrays of weights."""
    inc = a * near_sum(true_credit)
    if with_pack_term:
        inc += (b / 8.0) * pack_neighbour_sum(true_credit, pack)
    return inc


def operator(rows, cols, a, b, k, pack=grid.PACK):
    """The matrix M of C = M T (T and C row-major, rows * cols long): the step-0 map of the sourced
    and literal readings after k noise steps, M = I + k (a A + (b / 8) P)."""
    n = rows * cols
    m = np.empty((n, n))
    unit = np.zeros((rows, cols))
    for j in range(n):       # column j: the map of one survivor in area j (Eq. 7 is linear)
        unit.flat[j] = 1.0
        m[:, j] = (k * increment(unit, a, b, pack)).ravel()
        unit.flat[j] = 0.0
    m[np.diag_indices(n)] += 1.0
    return m


def invert(credit_map, a, b, k, pack=grid.PACK):
    """T estimated from a step-0 map (rows, cols) by solving M T = C with these constants: exact
    for the deterministic readings, an estimate where the map has noise of its own."""
    c = np.asarray(credit_map, dtype=np.float64)
    rows, cols = c.shape
    return np.linalg.solve(operator(rows, cols, a, b, k, pack), c.ravel()).reshape(rows, cols)
