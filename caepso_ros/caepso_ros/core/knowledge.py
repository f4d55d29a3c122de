"""Past knowledge of the CAEPSO robots (SPEC 4.4, the paper's Table 1). Pure: no rclpy.

For each near direction d = 1..8 of an area (grid.NEAR_OFFSETS: 1 north-west, clockwise), counted
over the area choices of the training runs:
  a_d  times d was the best area to choose (largest TRUE credit among the 8, world-side);
  b_d  times d was chosen as a positive-credit area;
  c_d  times the chosen d was in fact the best.
c_d may exceed b_d: "positive" is the robot's perceived (noisy) credit, "best" the true one.
Tuples are indexed 0..7 for directions 1..8.

The counts are saved to a versioned YAML file with their provenance (caepso_ros.knowledge_io reads
and writes it); from_document validates the parsed file completely and reports any problem as a
one-line KnowledgeError("<path>: <what is wrong>").
"""
import math
import os
from dataclasses import dataclass, field
from operator import index as _as_index

FORMAT = 'caepso-past-knowledge'
VERSION = 1
N_DIRECTIONS = 8
# Largest count: 2**53, the last integer a float holds exactly. The score (c + 1) / (b + 2) is
# float arithmetic: a count past the float range (about 1.8e308) raised OverflowError mid-run, and
# one past 2**53 is not the count any more. A real training phase counts some 10**5 choices.
MAX_COUNT = 2 ** 53
# Numbers in the provenance are not used by any computation, but are bounded all the same (a
# file is refused, never half-trusted): integers within 64 bits, floats finite.
MAX_PROVENANCE_INT = 2 ** 64

_TOP_KEYS = ('format', 'version', 'directions', 'provenance')
_COUNT_KEYS = ('a', 'b', 'c')


class KnowledgeError(ValueError):
    """A past-knowledge file cannot be read or written; the message is one line: '<path>: <why>'."""


def _one_line(text, limit=200):
    text = ' '.join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + '...'


def _is_count(x):
    return isinstance(x, int) and not isinstance(x, bool) and 0 <= x <= MAX_COUNT


def _unbounded_number(value, where='provenance', depth=0):
    """The first number in value that is out of bounds, as 'where: value', else None."""
    if depth > 50:
        return f'{where}: nested too deeply'
    if isinstance(value, bool) or value is None:
        return None
    if isinstance(value, int):
        return None if abs(value) <= MAX_PROVENANCE_INT else f'{where}: integer {value!r:.40} beyond 64 bits'
    if isinstance(value, float):
        return None if math.isfinite(value) else f'{where}: non-finite number {value!r}'
    if isinstance(value, dict):
        for k, v in value.items():
            why = _unbounded_number(k, f'{where} key', depth + 1) or _unbounded_number(v, f'{where}.{k}', depth + 1)
            if why:
                return why
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            why = _unbounded_number(v, f'{where}[{i}]', depth + 1)
            if why:
                return why
    return None


def _counts(name, values):
    try:
        values = tuple(values)
    except TypeError:
        raise ValueError(f'PastKnowledge.{name} must be a sequence of {N_DIRECTIONS} ints, '
                         f'got {values!r}') from None
    if len(values) != N_DIRECTIONS:
        raise ValueError(f'PastKnowledge.{name} has {len(values)} counts, expected {N_DIRECTIONS}')
    out = []
    for d, v in enumerate(values, start=1):
        try:
            if isinstance(v, bool):
                raise TypeError
            v = _as_index(v)
        except TypeError:
            raise ValueError(f'PastKnowledge.{name} for direction {d} must be an int, '
                             f'got {v!r}') from None
        if v < 0:
            raise ValueError(f'PastKnowledge.{name} for direction {d} is negative: {v}')
        if v > MAX_COUNT:
            raise ValueError(f'PastKnowledge.{name} for direction {d} is {v}, above {MAX_COUNT} (2**53)')
        out.append(int(v))
    return tuple(out)


@dataclass(frozen=True)
class PastKnowledge:
    """a, b, c: 8 non-negative ints each, index 0 = direction 1 (north-west), clockwise."""
    a: tuple
    b: tuple
    c: tuple
    provenance: dict = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, 'a', _counts('a', self.a))
        object.__setattr__(self, 'b', _counts('b', self.b))
        object.__setattr__(self, 'c', _counts('c', self.c))
        prov = self.provenance
        if prov is None:
            prov = {}
        if not isinstance(prov, dict):
            try:
                prov = dict(prov)
            except (TypeError, ValueError):
                raise ValueError(f'PastKnowledge.provenance must be a mapping, '
                                 f'got {type(self.provenance).__name__}') from None
        object.__setattr__(self, 'provenance', dict(prov))

    @classmethod
    def empty(cls, provenance=None):
        """Past knowledge with every count 0: what training starts from, and knowledge that changes
        no score."""
        zeros = (0,) * N_DIRECTIONS
        return cls(zeros, zeros, zeros, dict(provenance or {}))


# -- aggregation ----------------------------------------------------------------------------------
def _field(event, name, default=None):
    if isinstance(event, dict):
        return event.get(name, default)
    return getattr(event, name, default)


def _direction(value):
    """1..8 or None."""
    if isinstance(value, bool):
        return None
    try:
        d = _as_index(value)
    except TypeError:
        return None
    return d if 1 <= d <= N_DIRECTIONS else None


def counts_from_events(events):
    """Counts of the 'area_choice' events (protocol.Event or their as_dict()); others are ignored.

    Per event (other_id = chosen direction, 0 = none): best in 1..8 -> a[best] += 1; chosen in
    1..8 and positive -> b[chosen] += 1; chosen in 1..8 and correct -> c[chosen] += 1.
    """
    a = [0] * N_DIRECTIONS
    b = [0] * N_DIRECTIONS
    c = [0] * N_DIRECTIONS
    for event in events:
        if _field(event, 'kind') != 'area_choice':
            continue
        best = _direction(_field(event, 'best_direction', 0))
        chosen = _direction(_field(event, 'other_id', 0))
        if best is not None:
            a[best - 1] += 1
        if chosen is not None:
            if _field(event, 'positive', False):
                b[chosen - 1] += 1
            if _field(event, 'correct', False):
                c[chosen - 1] += 1
    return PastKnowledge(tuple(a), tuple(b), tuple(c))


def merge_counts(k1, k2):
    """Sum of two PastKnowledge. Provenance: the non-empty one, or {'merged_from': [p1, p2]}."""
    if not k1.provenance:
        provenance = dict(k2.provenance)
    elif not k2.provenance:
        provenance = dict(k1.provenance)
    else:
        provenance = {'merged_from': [dict(k1.provenance), dict(k2.provenance)]}
    return PastKnowledge(tuple(x + y for x, y in zip(k1.a, k2.a)),
                         tuple(x + y for x, y in zip(k1.b, k2.b)),
                         tuple(x + y for x, y in zip(k1.c, k2.c)),
                         provenance)


# -- scoring and reports --------------------------------------------------------------------------
def direction_score(mask_value, direction, knowledge, beta):
    """Score of near direction d (1..8) when choosing an area (SPEC 4.4.2).

    knowledge None -> mask_value; else mask_value * (1 + beta * (c_d + 1) / (b_d + 2)).
    """
    if knowledge is None:
        return mask_value
    d = _direction(direction)
    if d is None:
        raise ValueError(f'direction must be 1..{N_DIRECTIONS}, got {direction!r}')
    b = knowledge.b[d - 1]
    c = knowledge.c[d - 1]
    return mask_value * (1.0 + beta * (c + 1) / (b + 2))


# Table 1 layout: direction numbers on a 3 x 3 grid, None = the current area.
TABLE_LAYOUT = ((1, 2, 3), (8, None, 4), (7, 6, 5))


def as_table(knowledge):
    """A 3 x 3 text table 'a / b / c' laid out like the paper's Table 1 (1 2 3 / 8 . 4 / 7 6 5)."""
    cells = []
    for row in TABLE_LAYOUT:
        line = []
        for d in row:
            if d is None:
                line.append('current area')
            else:
                i = d - 1
                line.append(f'{d}: {knowledge.a[i]} / {knowledge.b[i]} / {knowledge.c[i]}')
        cells.append(line)
    width = max(len(s) for line in cells for s in line)
    sep = '+' + '+'.join('-' * (width + 2) for _ in range(3)) + '+'
    out = ['a / b / c per near direction (a: best, b: chosen positive, c: chosen and best)', sep]
    for line in cells:
        out.append('| ' + ' | '.join(s.center(width) if s == 'current area' else s.ljust(width)
                                     for s in line) + ' |')
        out.append(sep)
    return '\n'.join(out)


# -- document (the parsed file) -------------------------------------------------------------------
def error(path, what):
    """The KnowledgeError of a problem with the file at path: one line, '<path>: <what>'."""
    return KnowledgeError(f'{os.fspath(path)}: {_one_line(what)}')


def from_document(path, doc):
    """The knowledge of a parsed file (a mapping): PastKnowledge or, by its format, LearnedKnowledge.

    Validates all of it; any problem -> KnowledgeError('<path>: <why>'). path only names the file
    in the message.
    """
    if not isinstance(doc, dict):
        found = 'nothing' if doc is None else type(doc).__name__
        raise error(path, f'expected a YAML mapping at the top level, found {found}')
    if 'format' not in doc:
        raise error(path, f"missing 'format' (expected {FORMAT!r}): not a past-knowledge file")
    from . import learned
    if doc['format'] == learned.FORMAT:     # the second kind of knowledge (SPEC 4.5)
        return learned.from_document(path, doc, error)
    if doc['format'] != FORMAT:
        raise error(path, f"format is {doc['format']!r}, expected {FORMAT!r} or {learned.FORMAT!r}: "
                          f"not a knowledge file")
    unknown = [k for k in doc if k not in _TOP_KEYS]
    if unknown:
        raise error(path, f'unknown top-level key(s) {", ".join(repr(k) for k in unknown)}; '
                          f'allowed: {", ".join(_TOP_KEYS)}')
    if 'version' not in doc:
        raise error(path, f"missing 'version' (this software reads version {VERSION})")
    version = doc['version']
    if not (isinstance(version, int) and not isinstance(version, bool)) or version != VERSION:
        raise error(path, f'unsupported version {version!r}: this software reads version '
                          f'{VERSION} only')
    if 'directions' not in doc:
        raise error(path, "missing 'directions' (a mapping of directions 1..8 to a, b, c)")
    directions = doc['directions']
    if not isinstance(directions, dict):
        raise error(path, f"'directions' must be a mapping of directions 1..8, found "
                          f"{type(directions).__name__}")
    expected = list(range(1, N_DIRECTIONS + 1))
    bad_keys = [k for k in directions
                if not (isinstance(k, int) and not isinstance(k, bool)) or k not in expected]
    if bad_keys:
        raise error(path, f"'directions' has unexpected key(s) "
                          f"{', '.join(repr(k) for k in bad_keys)}; expected the ints 1..8")
    missing = [d for d in expected if d not in directions]
    if missing:
        raise error(path, f"'directions' is missing direction(s) {', '.join(map(str, missing))}")
    counts = {k: [] for k in _COUNT_KEYS}
    for d in expected:
        entry = directions[d]
        if not isinstance(entry, dict):
            raise error(path, f'direction {d} must be a mapping with a, b, c, found '
                              f'{type(entry).__name__}')
        extra = [k for k in entry if k not in _COUNT_KEYS]
        if extra:
            raise error(path, f"direction {d} has unknown key(s) "
                              f"{', '.join(repr(k) for k in extra)}; expected a, b, c")
        for k in _COUNT_KEYS:
            if k not in entry:
                raise error(path, f'direction {d} is missing count {k!r}')
            v = entry[k]
            if not _is_count(v):
                shown = f'{v!r:.40}' + ('...' if len(repr(v)) > 40 else '')
                raise error(path, f'direction {d} count {k} must be an integer in 0..{MAX_COUNT} (2**53), '
                                  f'found {shown}')
            counts[k].append(v)
    provenance = doc.get('provenance', {})
    if provenance is None:
        provenance = {}
    if not isinstance(provenance, dict):
        raise error(path, f"'provenance' must be a mapping, found {type(provenance).__name__}")
    why = _unbounded_number(provenance)
    if why:
        raise error(path, why)
    return PastKnowledge(tuple(counts['a']), tuple(counts['b']), tuple(counts['c']), provenance)


__all__ = ['FORMAT', 'VERSION', 'KnowledgeError', 'PastKnowledge', 'counts_from_events',
           'merge_counts', 'from_document', 'error', 'direction_score', 'as_table', 'TABLE_LAYOUT']
