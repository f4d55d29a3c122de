"""How much of the truth a noise mode leaves recoverable (SPEC 2.3): the measurements that decided
the default noise.

1. The step-0 inverse: solve M T = C0 (caepso_common.illusion.invert) with the nominal constants
   a = b = 0.125, k = warm-up, and call an area a survivor area where T_hat >= 0.5; precision and
   recall against the true survivor areas, and the same for the top-K areas (K = survivors).
2. The elimination-timing probe: a robot standing still next to a survivor it never detects
   watches its 5 x 5 window; the probe names the step with the largest |second difference| of the
   window's summed credit within +-W steps of the elimination. Hits at the exact step, against the
   chance rate 1 / (2W + 1).

  python bench/noise_information.py --seeds 7001-7020 --modes illusion,illusion-sourced,illusion-uncertain
"""
import argparse
import json

import numpy as np

from caepso_common.illusion import invert
from world_sim.core.config import WorldConfig
from world_sim.core.placement import ELIMINATED
from world_sim.core.world import World

WINDOW = 40   # +- steps around an elimination the probe searches


def parse_seeds(text):
    """'A-B' or 'A' -> list of ints."""
    a, _, b = text.partition('-')
    return list(range(int(a), int(b or a) + 1))


def inverse_scores(world, config):
    """Precision and recall of the step-0 inverse of one world (and of its top-K areas)."""
    c0 = np.array(world.noisy_credit)
    t_hat = invert(c0, config.noise_a, config.noise_b, config.illusion_warmup)
    truth = np.array(world.true_credit) > 0
    rec = t_hat >= 0.5
    tp = int((rec & truth).sum())
    k = int(truth.sum())
    top = np.zeros(truth.size, bool)
    top[np.argsort(-t_hat.ravel(), kind='stable')[:k]] = True
    top = top.reshape(truth.shape)
    return {'precision': tp / max(int(rec.sum()), 1), 'recall': tp / max(k, 1),
            'topk_precision': int((top & truth).sum()) / max(k, 1)}


def timing_probe(config, steps):
    """(hits, trials) of the probe over the eliminations of one run with still robots."""
    w = World(config.with_(max_steps=steps, end_when_done=False))
    g = w.grid
    history = np.empty((steps + 1, g, g), np.float64)
    history[0] = w.noisy_credit
    for t in range(steps):
        w.apply({})
        history[t + 1] = w.noisy_credit
        if w.done:
            history = history[:t + 2]
            break
    hits = trials = 0
    for s in w.survivors:
        if s.state != ELIMINATED:
            continue
        te = s.end_step
        r, c = s.y // config.area_size, s.x // config.area_size
        # the window of a robot standing in a ring area, one area east of the survivor's
        rr, cc = r, min(c + 1, g - 1)
        win = history[:, max(rr - 2, 0):rr + 3, max(cc - 2, 0):cc + 3].sum(axis=(1, 2))
        lo, hi = te - WINDOW, te + WINDOW
        if lo < 2 or hi >= len(win) - 1:
            continue
        d2 = np.abs(win[lo + 1:hi + 2] - 2 * win[lo:hi + 1] + win[lo - 1:hi])
        named = lo + int(np.argmax(d2))
        trials += 1
        hits += int(abs(named - te) <= 1)
    return hits, trials


def main(argv=None):
    """Print both measurements for every mode asked, then one JSON line."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seeds', default='7001-7020')
    ap.add_argument('--modes', default='illusion,illusion-sourced,illusion-uncertain')
    ap.add_argument('--steps', type=int, default=20000, help='steps of the timing-probe runs')
    ap.add_argument('--probe-seeds', type=int, default=5, help='how many of the seeds run the probe')
    ap.add_argument('--set', action='append', default=[], help='a WorldConfig field as name=value')
    args = ap.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    extra = {}
    for item in args.set:
        name, _, value = item.partition('=')
        extra[name] = float(value)
    out = {}
    for mode in args.modes.split(','):
        scores = [inverse_scores(World(WorldConfig(seed=s, noise=mode, **extra)), WorldConfig(noise=mode, **extra))
                  for s in seeds]
        hits = trials = 0
        for s in seeds[:args.probe_seeds]:
            h, n = timing_probe(WorldConfig(seed=s, noise=mode, **extra), args.steps)
            hits, trials = hits + h, trials + n
        row = {k: float(np.mean([x[k] for x in scores])) for k in scores[0]}
        row.update(probe_hits=hits, probe_trials=trials, probe_rate=hits / max(trials, 1),
                   chance=3 / (2 * WINDOW + 1))
        out[mode] = row
        print(f'{mode:22s} inverse precision {row["precision"]:.3f} recall {row["recall"]:.3f} '
              f'top-K precision {row["topk_precision"]:.3f} | timing probe {hits}/{trials} = '
              f'{row["probe_rate"]:.3f} (chance {row["chance"]:.3f})', flush=True)
    print(json.dumps(out))


if __name__ == '__main__':
    main()
