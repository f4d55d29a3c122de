"""Noise modes of the area credits (SPEC 2.2-2.4). Pure: numpy only.

Robots never see true credits; they see `Noise.values`. Every mode is one class with `reset(true)`
(start of a run) and `step(true, changed)` (one iteration), registered in MODES by name, as the
controllers are in CONTROLLERS; make_noise builds the mode a WorldConfig names. Eq. 7 of the paper,
with N and S its two terms,

    N_i = a * (sum of the TRUE credits of the 8 near neighbours of i)       (i itself excluded)
    S_i = (b / 8) * (sum over the up to 8 packs around the pack of i of that pack's mean true credit)

is read in several ways (SPEC 2.3 says which and why):
  illusion                 the literal recurrence C(t+1) = C(t) + N + S, C(0) = T, warm-up steps
                           run before step 0
  relational               the same with N only
  illusion-recomputed      C = T + N + S, recomputed from the current truth
  illusion-sourced         C = T + k(t) (N + S)(T(t)), k(t) = warm-up + t: the noise is attributed to
                           the survivors that caused it and leaves with them
  illusion-uncertain       the default: the sourced illusion with per-run, per-area weights, the
                           share of a gone survivor fading instead of vanishing, and a fresh
                           multiplicative jitter every step (SPEC 2.3: what it adds and why)
  illusion-sourced-random  illusion-sourced plus the additive jitter of `random`
  random                   T plus the additive jitter; none: T

Packs are non-overlapping blocks of PACK x PACK areas; an off-map neighbour or pack counts 0 and
the divisor stays 8 (SPEC 1.3, 2.2). When the grid side is not a multiple of PACK, the last pack of
a row or column is partial and its mean is taken over the areas it has.

Cost: N + S depends only on the true credits, which change only when a survivor is rescued or
eliminated (at most once per survivor per run), so it is computed once per change and cached; a
step without change is a few in-place operations on grid x grid floats. The literal recurrence adds
the same cached float64 increment every step, so "C grows each step by exactly N + S" holds to
float64 rounding of the addition itself.
"""
import math

import numpy as np

from caepso_common import grid
from caepso_common.illusion import increment, near_sum, pack_means, pack_neighbour_sum  # noqa: F401  (Eq. 7)


class NoiseMode:
    """One noise mode. `values` is one (rows, cols) float64 buffer updated in place, so a read-only
    view taken once (World.noisy_credit) always shows the current step."""
    needs_rng = False

    def __init__(self, a=0.125, b=0.125, warmup=100, pack=grid.PACK, rng=None, **_ignored):
        self.a, self.b = float(a), float(b)
        self.warmup = int(warmup)
        self.pack = pack
        self._rng = rng
        self.values = None
        self.increment = None   # cached N + S where a mode uses it, else None

    def _recompute(self, true_credit, with_pack_term=True):
        self.increment = increment(true_credit, self.a, self.b, self.pack, with_pack_term)

    def reset(self, true_credit):
        """Start a run with these true credits; returns `values` (the step-0 perception)."""
        raise NotImplementedError

    def step(self, true_credit, changed):
        """One noise step with the current true credits; `changed` says whether they differ from
        the previous call (a survivor was rescued or eliminated), which is when a cached increment
        must be recomputed. Returns `values`."""
        raise NotImplementedError


class NoNoise(NoiseMode):
    """none: robots perceive the true credits."""

    def reset(self, true_credit):
        """Start a run with these true credits; returns the step-0 perception."""
        self.values = np.array(true_credit, dtype=np.float64)
        return self.values

    def step(self, true_credit, changed):
        """One iteration with the current true credits (changed: a survivor went)."""
        if changed:
            self.values[...] = true_credit
        return self.values


class LiteralIllusion(NoiseMode):
    """illusion: Eq. 7 as a recurrence, C(t+1) = C(t) + N + S, with the warm-up before step 0."""
    with_pack_term = True

    def reset(self, true_credit):
        """Start a run with these true credits; returns the step-0 perception."""
        t = np.asarray(true_credit, dtype=np.float64)
        self.values = t.copy()
        self._recompute(t, self.with_pack_term)
        # A loop, not values + warmup * inc: every step, warm-up included, is the same add.
        for _ in range(self.warmup):
            self.values += self.increment
        return self.values

    def step(self, true_credit, changed):
        """One iteration with the current true credits (changed: a survivor went)."""
        if changed:
            self._recompute(true_credit, self.with_pack_term)
        self.values += self.increment
        return self.values


class RelationalIllusion(LiteralIllusion):
    """relational: the recurrence with the near-neighbour term N only."""
    with_pack_term = False


class RecomputedIllusion(NoiseMode):
    """illusion-recomputed: C = T + N + S from the current truth (no memory, no warm-up)."""

    def reset(self, true_credit):
        """Start a run with these true credits; returns the step-0 perception."""
        t = np.asarray(true_credit, dtype=np.float64)
        self.values = t.copy()
        self._recompute(t)
        np.add(t, self.increment, out=self.values)
        return self.values

    def step(self, true_credit, changed):
        """One iteration with the current true credits (changed: a survivor went)."""
        if changed:
            self._recompute(true_credit)
            np.add(true_credit, self.increment, out=self.values)
        return self.values


class SourcedIllusion(NoiseMode):
    """illusion-sourced: C(t) = T(t) + k(t) (N + S)(T(t)), k(t) = warm-up + t.

    Eq. 7 is linear in the true credits, so the noise an area has received is a sum over the
    survivors that caused it; this mode removes a survivor's whole share when it is rescued or
    eliminated. While no survivor goes it equals the literal recurrence (up to float rounding)."""

    def reset(self, true_credit):
        """Start a run with these true credits; returns the step-0 perception."""
        t = np.asarray(true_credit, dtype=np.float64)
        self.values = t.copy()
        self._true = t.copy()
        self._k = self.warmup
        self._recompute(t)
        self._compose()
        return self.values

    def _compose(self):
        np.multiply(self.increment, float(self._k), out=self.values)
        self.values += self._true

    def step(self, true_credit, changed):
        """One iteration with the current true credits (changed: a survivor went)."""
        self._k += 1
        if changed:
            self._true = np.array(true_credit, dtype=np.float64)
            self._recompute(self._true)
        self._compose()
        return self.values


class UncertainIllusion(SourcedIllusion):
    """The sourced illusion with what robots cannot know: per-area weights drawn per run, and the
    share of a gone survivor fading with time constant fade_steps instead of vanishing at once.

        a_i = a * exp(sigma_w z_i - sigma_w^2 / 2), b_i likewise (z ~ N(0, 1), per area, per run:
              the weights' mean is the nominal a and b)
        C(t) = T(t) + k(t) (inc(T(t)) + R(t)),  inc with the weights a_i, b_i
        R    = the increments of the survivors gone so far, each times exp(-(t - t_gone) / fade)

    A robot that knows the family and the nominal a and b cannot invert the step-0 map exactly,
    and a survivor that goes changes its ring a little every step rather than at one step.
    The step's jitter (JitteredNoise) is applied on top by make_noise."""
    needs_rng = True

    def __init__(self, weight_sigma=0.5, fade_steps=200.0, **kw):
        super().__init__(**kw)
        self.weight_sigma = float(weight_sigma)
        self.fade = math.exp(-1.0 / float(fade_steps)) if fade_steps > 0 else 0.0

    def _weights(self, shape):
        s = self.weight_sigma
        z = self._rng.standard_normal(size=(2,) + shape)
        w = np.exp(s * z - 0.5 * s * s)
        return self.a * w[0], self.b * w[1]

    def _recompute(self, true_credit, with_pack_term=True):
        self.increment = increment(true_credit, self._a_i, self._b_i, self.pack, with_pack_term)

    def reset(self, true_credit):
        """Start a run with these true credits; returns the step-0 perception."""
        t = np.asarray(true_credit, dtype=np.float64)
        self._a_i, self._b_i = self._weights(t.shape)
        self._gone = np.zeros_like(t)      # R: the fading increments of gone survivors
        self._total = np.empty_like(t)
        return super().reset(t)

    def _compose(self):
        np.add(self.increment, self._gone, out=self._total)
        np.multiply(self._total, float(self._k), out=self.values)
        self.values += self._true

    def step(self, true_credit, changed):
        """One iteration with the current true credits (changed: a survivor went)."""
        self._gone *= self.fade
        if changed:
            before = self.increment
            self._true = np.array(true_credit, dtype=np.float64)
            self._recompute(self._true)
            self._gone += before - self.increment
        self._k += 1
        self._compose()
        return self.values


class JitteredNoise:
    """A mode with a fresh jitter on top of its credits every step; `values` is the jittered copy
    (the inner mode keeps its own buffer, so its memory never sees the jitter).

    additive:        C' = max(0, C + U(-s, s) * max(C))        (the `random` family)
    multiplicative:  C' = C * exp(s z - s^2 / 2), z ~ N(0, 1)  (mean C: the jitter has no bias)

    One draw per area per step, always the same count, so the stream position never depends on the
    credits."""

    def __init__(self, inner, rng, s, kind='additive'):
        if kind not in ('additive', 'multiplicative'):
            raise ValueError(f'unknown jitter kind {kind!r}')
        self.inner, self._rng, self.s, self.kind = inner, rng, float(s), kind
        self.values = None
        self._u = None

    @property
    def increment(self):
        """The inner mode's cached N + S."""
        return self.inner.increment

    def _jitter(self, clean):
        if self.values is None:
            self.values = np.empty_like(clean)
        s = self.s
        if self.kind == 'additive':
            u = self._rng.uniform(-s, s, size=clean.shape)
            np.multiply(u, float(clean.max()), out=u)
            np.add(u, clean, out=u)
            np.maximum(u, 0.0, out=self.values)
        else:
            z = self._rng.standard_normal(size=clean.shape)
            np.multiply(z, s, out=z)
            z -= 0.5 * s * s
            np.exp(z, out=z)
            np.multiply(clean, z, out=self.values)
        return self.values

    def reset(self, true_credit):
        """Start a run with these true credits; returns the step-0 perception."""
        return self._jitter(self.inner.reset(true_credit))

    def step(self, true_credit, changed):
        """One iteration with the current true credits (changed: a survivor went)."""
        return self._jitter(self.inner.step(true_credit, changed))


MODES = {'illusion-uncertain': UncertainIllusion, 'illusion-sourced': SourcedIllusion,
         'illusion': LiteralIllusion, 'illusion-recomputed': RecomputedIllusion,
         'relational': RelationalIllusion, 'random': NoNoise, 'none': NoNoise,
         'illusion-sourced-random': SourcedIllusion}
# modes whose credits get a fresh jitter every step: (kind, the WorldConfig field of its amplitude)
JITTER = {'random': ('additive', 'random_noise_s'), 'illusion-sourced-random': ('additive', 'random_noise_s'),
          'illusion-uncertain': ('multiplicative', 'noise_jitter_sigma')}


def _jittered(mode):
    return mode in JITTER


def Noise(mode, a=0.125, b=0.125, warmup=100, random_s=0.25, rng=None, pack=grid.PACK,
          weight_sigma=0.5, fade_steps=200.0, jitter_sigma=0.25):
    """The noise of one run: the mode's class, wrapped in its jitter where it has one."""
    if mode not in MODES:
        raise ValueError(f'invalid parameter noise={mode!r}: must be one of {", ".join(MODES)}')
    cls = MODES[mode]
    if (cls.needs_rng or _jittered(mode)) and rng is None:
        raise ValueError(f'noise mode {mode} needs a generator (rng)')
    inner = cls(a=a, b=b, warmup=warmup, pack=pack, rng=rng, weight_sigma=weight_sigma, fade_steps=fade_steps) \
        if cls is UncertainIllusion else cls(a=a, b=b, warmup=warmup, pack=pack, rng=rng)
    if not _jittered(mode):
        return inner
    kind, _field = JITTER[mode]
    return JitteredNoise(inner, rng, jitter_sigma if kind == 'multiplicative' else random_s, kind)


def make_noise(config, rng=None):
    """The noise of a WorldConfig; `rng` is the world's noise generator (the modes that draw)."""
    return Noise(config.noise, a=config.noise_a, b=config.noise_b, warmup=config.illusion_warmup,
                 random_s=config.random_noise_s, rng=rng, weight_sigma=config.noise_weight_sigma,
                 fade_steps=config.noise_fade_steps, jitter_sigma=config.noise_jitter_sigma)
