"""Learned knowledge (SPEC 4.5): a model of what the illusion does to a window of credits, fitted
in the training phase and used by CAEPSO in testing. Pure: numpy for the fit only, no rclpy.

What it learns. Under Eq. 7 the credit a robot perceives for an area is its true credit plus a
weighted sum of its neighbours' (the ring around a survivor outshines the survivor's own area).
The model maps the 5 x 5 window of perceived credits around an area, the same window a robot
perceives around itself (grid.WINDOW_OFFSETS order), to the probability that the area holds a
survivor. It is a ridge regression on 51 features:
  - the 25 perceived credits divided by the largest of them (0 where off the map). Dividing by the
    window's own maximum makes the features independent of how long the illusion has accumulated
    (k(t) of illusion-sourced grows every step) and of the overall noise weight: only the shape of
    the window counts, which is what differs between a survivor's area and its ring;
  - 25 indicators of off-map cells (an area on the border sees fewer neighbours);
  - 1 constant.
Labels: "the area holds a survivor" at step 0 of the training runs' worlds (training is simulation
and may use the ground truth; testing uses nothing but this file and what a robot perceives).

Why a linear model: the noise is linear in the true credits, a ridge fit is closed-form and
deterministic (the same training seeds give the same weights, bit for bit), small (51 numbers a
reader can look at as two 5 x 5 images) and scored in pure Python by the robot, identically in
both engines.

The file (format caepso-learned-knowledge, version 1) holds the weights, the feature definition,
the map it was fitted for, the decision threshold chosen on held-out maps, the fit's quality on
them and the provenance; from_document validates all of it (KnowledgeError, one line), and
caepso_ros.knowledge_io reads and writes the YAML file.
"""
import math

from caepso_common import grid as _grid

FORMAT = 'caepso-learned-knowledge'
VERSION = 1
FEATURES = 'window5-max-normalised+offmap+bias'
N_WINDOW = len(_grid.WINDOW_OFFSETS)     # 25
N_WEIGHTS = 2 * N_WINDOW + 1             # 51
RIDGE_LAMBDA = 1.0                       # [C] ridge penalty: a well-posed fit, no free tuning
_TOP_KEYS = ('format', 'version', 'features', 'grid', 'weights', 'threshold', 'quality', 'provenance')


def features(window):
    """The 51 features of a perceived window (25 credits; a negative value marks an off-map cell,
    as in Observation.window_credit)."""
    vals = [v if v >= 0.0 else 0.0 for v in window]
    top = max(vals)
    if top > 0.0:
        vals = [v / top for v in vals]
    return vals + [1.0 if v < 0.0 else 0.0 for v in window] + [1.0]


def score_window(weights, window):
    """The model's output for one window: a plain-Python sum in a fixed order (the robot's and the
    fit's evaluation give the same float in both engines)."""
    s = 0.0
    for w, f in zip(weights, features(window)):
        s += w * f
    return s


def map_windows(values, grid):
    """The 5 x 5 window of every area of a full map (grid * grid values, row-major), off-map -1."""
    out = []
    for row in range(grid):
        for col in range(grid):
            win = []
            for dr, dc in _grid.WINDOW_OFFSETS:
                r, c = row + dr, col + dc
                win.append(float(values[r * grid + c]) if 0 <= r < grid and 0 <= c < grid else -1.0)
            out.append(win)
    return out


class LearnedKnowledge:
    """Weights of the window model, for one grid size, with the decision threshold and provenance."""

    def __init__(self, weights, grid, threshold, quality=None, provenance=None, features_name=FEATURES):
        weights = tuple(float(w) for w in weights)
        if len(weights) != N_WEIGHTS or not all(math.isfinite(w) for w in weights):
            raise ValueError(f'learned knowledge needs {N_WEIGHTS} finite weights, got {len(weights)}')
        if features_name != FEATURES:
            raise ValueError(f'learned knowledge features {features_name!r}: this software computes {FEATURES!r}')
        self.weights = weights
        self.grid = int(grid)
        self.threshold = float(threshold)
        self.quality = dict(quality or {})
        self.provenance = dict(provenance or {})

    def score(self, window):
        """The model's score of one perception window (score_window with these weights)."""
        return score_window(self.weights, window)

    def score_map(self, values):
        """Scores of every area of a full perceived map (the initial map of step 0)."""
        return [score_window(self.weights, w) for w in map_windows(values, self.grid)]

    def value(self, score):
        """The mask value of a score: the score itself at or above the threshold, else 0 (the area
        is not worth exploiting; SPEC 4.5)."""
        return score if score >= self.threshold else 0.0


# -- fitting (training phase) -----------------------------------------------------------------
def design(maps, grid):
    """Feature matrix (n_areas * n_maps, 51) of perceived maps (numpy)."""
    import numpy as np
    rows = [features(w) for values in maps for w in map_windows(values, grid)]
    return np.array(rows, dtype=np.float64)


def fit_weights(maps, labels, grid, lam=RIDGE_LAMBDA):
    """Ridge regression of labels (1 = the area holds a survivor) on the window features."""
    import numpy as np
    x = design(maps, grid)
    y = np.concatenate([np.asarray(lab, dtype=np.float64).ravel() for lab in labels])
    a = x.T @ x + lam * np.eye(x.shape[1])
    return [float(w) for w in np.linalg.solve(a, x.T @ y)]


def ranking_quality(weights, maps, labels, grid, threshold=None):
    """How well the scores rank survivor areas on maps: precision of the top K (K = the number of
    survivor areas of the map), and, at the threshold, precision and recall; means over maps."""
    prec_k, prec_t, rec_t = [], [], []
    for values, lab in zip(maps, labels):
        lab = [bool(v) for v in list(_flat(lab))]
        s = [score_window(weights, w) for w in map_windows(values, grid)]
        k = sum(lab)
        if k == 0:
            continue
        order = sorted(range(len(s)), key=lambda i: (-s[i], i))
        prec_k.append(sum(lab[i] for i in order[:k]) / k)
        if threshold is not None:
            chosen = [i for i in range(len(s)) if s[i] >= threshold]
            hits = sum(lab[i] for i in chosen)
            prec_t.append(hits / len(chosen) if chosen else 0.0)
            rec_t.append(hits / k)
    out = {'precision_at_k': _mean(prec_k), 'maps': len(prec_k)}
    if threshold is not None:
        out.update(precision=_mean(prec_t), recall=_mean(rec_t))
    return out


def choose_threshold(weights, maps, labels, grid):
    """The threshold of highest F1 (survivor areas found vs areas to exploit) on held-out maps,
    over the scores themselves as candidates: chosen by the data, not by hand."""
    scored = []
    for values, lab in zip(maps, labels):
        s = [score_window(weights, w) for w in map_windows(values, grid)]
        scored += list(zip(s, [bool(v) for v in _flat(lab)]))
    total = sum(1 for _, y in scored if y)
    scored.sort(key=lambda p: -p[0])
    best, best_f1, hits = scored[0][0] if scored else 0.5, -1.0, 0
    for n, (s, y) in enumerate(scored, 1):
        hits += y
        f1 = 2.0 * hits / (n + total) if total else 0.0
        if f1 > best_f1 and (n == len(scored) or scored[n][0] < s):
            best, best_f1 = s, f1
    return best


def _flat(lab):
    try:
        return [v for row in lab for v in row]
    except TypeError:
        return list(lab)


def _mean(xs):
    return sum(xs) / len(xs) if xs else 0.0


# -- file format ------------------------------------------------------------------------------
def to_document(k):
    """The YAML document of learned knowledge (format, version, features, weights, threshold,
    quality, provenance), what from_document reads back."""
    return {'format': FORMAT, 'version': VERSION, 'features': FEATURES, 'grid': k.grid,
            'weights': list(k.weights), 'threshold': k.threshold, 'quality': dict(k.quality),
            'provenance': dict(k.provenance)}


def from_document(path, doc, err):
    """LearnedKnowledge of a parsed YAML document; any problem -> err(path, why) raised."""
    unknown = [k for k in doc if k not in _TOP_KEYS]
    if unknown:
        raise err(path, f'unknown top-level key(s) {", ".join(repr(k) for k in unknown)}; '
                        f'allowed: {", ".join(_TOP_KEYS)}')
    version = doc.get('version')
    if not (isinstance(version, int) and not isinstance(version, bool)) or version != VERSION:
        raise err(path, f'unsupported version {version!r}: this software reads {FORMAT} version {VERSION} only')
    for key in ('features', 'grid', 'weights', 'threshold'):
        if key not in doc:
            raise err(path, f'missing {key!r}')
    if doc['features'] != FEATURES:
        raise err(path, f"features {doc['features']!r}: this software computes {FEATURES!r}")
    g = doc['grid']
    if not (isinstance(g, int) and not isinstance(g, bool)) or not 1 <= g <= 10000:
        raise err(path, f'grid must be an integer 1..10000 (areas per side), found {g!r:.40}')
    weights = doc['weights']
    if not isinstance(weights, list) or len(weights) != N_WEIGHTS:
        n = len(weights) if isinstance(weights, list) else type(weights).__name__
        raise err(path, f'weights must be a list of {N_WEIGHTS} numbers, found {n}')
    for i, w in enumerate(weights):
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or abs(w) > 1e6:
            raise err(path, f'weight {i} must be a finite number within +-1e6, found {w!r:.40}')
    t = doc['threshold']
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
        raise err(path, f'threshold must be a finite number, found {t!r:.40}')
    for key in ('quality', 'provenance'):
        if not isinstance(doc.get(key, {}) or {}, dict):
            raise err(path, f'{key!r} must be a mapping, found {type(doc[key]).__name__}')
    return LearnedKnowledge(weights, g, t, doc.get('quality') or {}, doc.get('provenance') or {})
