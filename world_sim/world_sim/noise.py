"""Noise modes of the area credits (SPEC 2.2-2.4). Pure: numpy only.

Robots never see true credits; they see `Noise.values`. The default mode, `illusion`, is Eq. 7 of
the paper read literally as a recurrence,

    C_i(t+1) = C_i(t) + N_i(t) + S_i(t)
    N_i = a * (sum of the TRUE credits of the 8 near neighbours of i)       (i itself excluded)
    S_i = (b / 8) * (sum over the up to 8 packs around the pack of i of that pack's mean true credit)

with C_i(0) = true credit and `illusion_warmup` steps run before step 0. Packs are non-overlapping
blocks of PACK x PACK areas; an off-map neighbour or pack counts 0 and the divisor stays 8
(SPEC 1.3, 2.2). When the grid side is not a multiple of PACK, the last pack of a row or column is
partial and its mean is taken over the areas it has.

Mode `illusion-sourced` keeps what both of the paper's statements about the illusion say: it
accumulates while its sources persist, and "identifying and mapping such areas results in
eliminating their effects on other areas". Eq. 7 is linear in the true credits, so the noise an
area has received is a sum over the survivors that caused it; this mode attributes it to them and
removes a survivor's whole share when the survivor is rescued or eliminated:

    C(t) = T(t) + k(t) * (N + S)(T(t)),   k(t) = illusion_warmup + t

While no survivor goes it equals the literal recurrence (up to float rounding); after a rescue the
areas around it darken at once, so speculation (min(mask, perceived)) can fire.

Mode `illusion-sourced-random` is `illusion-sourced` with the additive noise of `random` on top:
every step each perceived credit gets U(-s, s) * (largest sourced credit of the map), clipped at 0,
drawn afresh (it does not accumulate). It exists to test knowledge under a noise it was not
trained on (SPEC 4.5, the protocol's shift sets).

Cost: the increment N + S depends only on the true credits, which change only when a survivor is
rescued or eliminated (at most once per survivor per run). So it is computed once per change and
cached; a step without change is one in-place add of grid x grid floats. The recurrence adds the same
cached float64 increment every step, so "C grows each step by exactly N + S" holds to float64
rounding of the addition itself.
"""
import numpy as np

from caepso_common import grid

MODES = ('illusion', 'illusion-sourced', 'illusion-recomputed', 'relational', 'random', 'none',
         'illusion-sourced-random')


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
    """N + S of Eq. 7 for every area (N only when with_pack_term is False: `relational`)."""
    inc = a * near_sum(true_credit)
    if with_pack_term:
        inc += (b / 8.0) * pack_neighbour_sum(true_credit, pack)
    return inc


class Noise:
    """Noisy credits of one run. `values` is one (rows, cols) float64 buffer updated in place, so
    a read-only view taken once (World.noisy_credit) always shows the current step."""

    def __init__(self, mode, a=0.125, b=0.125, warmup=100, random_s=0.25, rng=None,
                 pack=grid.PACK):
        if mode not in MODES:
            raise ValueError(f'invalid parameter noise={mode!r}: must be one of {", ".join(MODES)}')
        if mode in ('random', 'illusion-sourced-random') and rng is None:
            raise ValueError('noise mode random needs a generator (rng)')
        self.mode = mode
        self.a, self.b = float(a), float(b)
        self.warmup = int(warmup)
        self.random_s = float(random_s)
        self.pack = pack
        self._rng = rng
        self.values = None
        self.increment = None   # cached N + S (recurrence and recomputed modes), else None
        self._k = 0             # illusion-sourced: noise steps so far, warm-up included
        self._true = None       # illusion-sourced: the true credits of the last change
        self._clean = None      # illusion-sourced-random: the sourced credits before the jitter

    def _recompute(self, true_credit):
        self.increment = increment(true_credit, self.a, self.b, self.pack,
                                   with_pack_term=(self.mode != 'relational'))

    def _draw_random(self, true_credit):
        # One uniform draw per area per step, always the same count, so the stream position does
        # not depend on the credits.
        u = self._rng.uniform(-self.random_s, self.random_s, size=true_credit.shape)
        np.multiply(u, float(true_credit.max()), out=u)
        np.add(u, true_credit, out=u)
        np.maximum(u, 0.0, out=self.values)

    def reset(self, true_credit):
        """Start a run: C(0) = true credit, then the warm-up (recurrence modes only; the other
        modes have no memory, so a warm-up would change nothing but the random stream)."""
        t = np.asarray(true_credit, dtype=np.float64)
        self.values = t.copy()
        if self.mode in ('illusion', 'relational'):
            self._recompute(t)
            # A loop, not values + warmup * inc: every step, warm-up included, is the same add.
            for _ in range(self.warmup):
                self.values += self.increment
        elif self.mode == 'illusion-recomputed':
            self._recompute(t)
            np.add(t, self.increment, out=self.values)
        elif self.mode in ('illusion-sourced', 'illusion-sourced-random'):
            self._recompute(t)
            self._true = t.copy()
            self._k = self.warmup
            self._sourced()
        elif self.mode == 'random':
            self._draw_random(t)
        return self.values

    def _sourced(self):
        if self.mode == 'illusion-sourced-random':
            # the sourced credits in their own buffer, the jitter on top into `values` (a view of
            # `values` is what the world reads, so it stays the same array)
            if self._clean is None:
                self._clean = np.empty_like(self.values)
            np.multiply(self.increment, float(self._k), out=self._clean)
            self._clean += self._true
            u = self._rng.uniform(-self.random_s, self.random_s, size=self._clean.shape)
            np.multiply(u, float(self._clean.max()), out=u)
            np.add(u, self._clean, out=u)
            np.maximum(u, 0.0, out=self.values)
            return
        np.multiply(self.increment, float(self._k), out=self.values)
        self.values += self._true

    def step(self, true_credit, changed):
        """One noise step with the current true credits; `changed` says whether they differ from
        the previous call (a survivor was rescued or eliminated), which is when the cached
        increment must be recomputed."""
        if self.mode in ('illusion', 'relational'):
            if changed:
                self._recompute(true_credit)
            self.values += self.increment
        elif self.mode == 'illusion-recomputed':
            if changed:
                self._recompute(true_credit)
                np.add(true_credit, self.increment, out=self.values)
        elif self.mode in ('illusion-sourced', 'illusion-sourced-random'):
            self._k += 1
            if changed:
                self._true = np.array(true_credit, dtype=np.float64)
                self._recompute(self._true)
            self._sourced()
        elif self.mode == 'random':
            self._draw_random(np.asarray(true_credit, dtype=np.float64))
        elif changed:   # none
            self.values[...] = true_credit
        return self.values


def make_noise(config, rng=None):
    """The Noise of a WorldConfig; `rng` is the world's noise generator (used by `random` only)."""
    return Noise(config.noise, a=config.noise_a, b=config.noise_b, warmup=config.illusion_warmup,
                 random_s=config.random_noise_s, rng=rng)
