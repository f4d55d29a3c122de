"""The knowledge files on disk: reading, validating and writing both kinds as YAML.

The pure core (core/knowledge.py, core/learned.py) holds the data and turns a parsed document into
PastKnowledge or LearnedKnowledge and back; this module is the file around it: the size and
encoding checks, the YAML parser and its error messages, the text with its header, and the atomic
write. Any problem is a one-line KnowledgeError("<path>: <what is wrong>"), the previous file, if
any, left untouched.
"""
import datetime
import os

import yaml

from caepso_common import safe_yaml
from caepso_common.files import write_text_atomic

from .core import learned
from .core.knowledge import (FORMAT, N_DIRECTIONS, VERSION, KnowledgeError, PastKnowledge, error,
                             from_document)

MAX_FILE_BYTES = 1 << 20  # a knowledge file is a few hundred bytes; refuse anything absurd


def _yaml_problem(exc):
    problem = getattr(exc, 'problem', None) or getattr(exc, 'context', None) or str(exc)
    mark = getattr(exc, 'problem_mark', None) or getattr(exc, 'context_mark', None)
    where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark is not None else ''
    return f'invalid YAML{where}: {problem}'


def load_knowledge(path):
    """Read and validate a knowledge file, either kind (PastKnowledge or LearnedKnowledge, by its
    format); any problem -> KnowledgeError('<path>: <why>')."""
    try:
        with open(path, 'rb') as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise error(path, f'cannot read: {exc.strerror or exc}') from None
    if len(raw) > MAX_FILE_BYTES:
        raise error(path, f'file larger than {MAX_FILE_BYTES} bytes, not a past-knowledge file')
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise error(path, f'not UTF-8 text (byte {exc.start}): not a past-knowledge file') from None
    if not text.strip():
        raise error(path, 'empty file, expected a past-knowledge YAML mapping')
    try:
        doc = safe_yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(path, _yaml_problem(exc)) from None
    except RecursionError:
        raise error(path, 'invalid YAML: nested too deeply') from None
    except (ValueError, TypeError) as exc:
        raise error(path, f'invalid YAML: {exc}') from None
    return from_document(path, doc)


def _plain(value, where='provenance'):
    """value as plain YAML-safe data (dict/list/str/int/float/bool/None); else KnowledgeError text."""
    if value is None or isinstance(value, (str, bool, int, float, datetime.date)):
        return value
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not (k is None or isinstance(k, (str, bool, int, float))):
                if hasattr(k, 'item') and callable(k.item):
                    k = k.item()
                else:
                    raise TypeError(f'{where} key {k!r} of type {type(k).__name__} cannot be saved')
            out[k] = _plain(v, f'{where}.{k}')
        return out
    if isinstance(value, (list, tuple)):
        return [_plain(v, f'{where}[{i}]') for i, v in enumerate(value)]
    if hasattr(value, 'tolist') and callable(value.tolist):   # numpy array or scalar
        return _plain(value.tolist(), where)
    raise TypeError(f'{where} value of type {type(value).__name__} cannot be saved')


_HEADER = f"""\
# caepso-ros2 past knowledge (SPEC 4.4; the paper's Table 1: {FORMAT}, version {VERSION}).
# For each near direction d of an area, numbered 1..8 clockwise from north-west
#   1 2 3
#   8 . 4
#   7 6 5
# counted over the area choices of the training runs:
#   a = times d was the best area to choose (largest true credit among the 8)
#   b = times d was chosen as a positive-credit area
#   c = times the chosen d was in fact the best (may exceed b: positive is the perceived credit)
# Written by caepso_ros.knowledge_io.save_knowledge, read (and validated) by load_knowledge.
"""

LEARNED_HEADER = f"""\
# caepso-ros2 learned knowledge ({learned.FORMAT}, version {learned.VERSION}; SPEC 4.5).
# A ridge regression from the 5 x 5 window of perceived credits around an area to "the area holds a
# survivor", fitted on the training runs' worlds. weights: 25 for the window's credits divided by
# their maximum (window order of grid.WINDOW_OFFSETS, row by row), 25 for its off-map cells, 1
# constant. threshold: the score from which an area is worth exploiting (chosen on held-out maps).
# Written by caepso_ros.knowledge_io.save_learned, read (and validated) by caepso_ros.knowledge_io.load_knowledge.
"""


def dumps_knowledge(knowledge):
    """The YAML text save_knowledge writes (raises TypeError if provenance is not plain data)."""
    if not isinstance(knowledge, PastKnowledge):
        raise TypeError(f'expected PastKnowledge, got {type(knowledge).__name__}')
    lines = [_HEADER.rstrip('\n'), f'format: {FORMAT}', f'version: {VERSION}', 'directions:']
    for i in range(N_DIRECTIONS):
        lines.append(f'  {i + 1}: {{a: {knowledge.a[i]}, b: {knowledge.b[i]}, c: {knowledge.c[i]}}}')
    provenance = _plain(knowledge.provenance)
    if provenance:
        body = yaml.safe_dump({'provenance': provenance}, default_flow_style=False,
                              sort_keys=True, allow_unicode=True)
        lines.append(body.rstrip('\n'))
    else:
        lines.append('provenance: {}')
    return '\n'.join(lines) + '\n'


def save_knowledge(path, knowledge):
    """Write knowledge to path atomically (temp file in the same directory, fsync, os.replace).

    Any problem -> KnowledgeError('<path>: <why>'); the previous file, if any, is left untouched.
    """
    path = os.fspath(path)
    try:
        text = dumps_knowledge(knowledge)
    except (TypeError, ValueError, yaml.YAMLError, RecursionError) as exc:
        raise error(path, f'cannot save: {exc}') from None
    # Self-check: what we write must load back as the same counts.
    try:
        check = from_document(path, safe_yaml.safe_load(text))
    except (KnowledgeError, yaml.YAMLError) as exc:
        raise error(path, f'cannot save: internal check failed: {exc}') from None
    if (check.a, check.b, check.c) != (knowledge.a, knowledge.b, knowledge.c):
        raise error(path, 'cannot save: internal check failed: counts do not round-trip')
    _write_text_atomic(path, text)


def _write_text_atomic(path, text):
    """text to path atomically (caepso_common.files.write_text_atomic); KnowledgeError."""
    try:
        write_text_atomic(path, text)
    except OSError as exc:
        raise error(path, f'cannot write: {exc.strerror or exc}') from None


def save_learned(path, knowledge):
    """Write a LearnedKnowledge atomically; it must load back as the same weights (KnowledgeError)."""
    path = os.fspath(path)
    try:
        body = yaml.safe_dump(_plain(learned.to_document(knowledge)), default_flow_style=None,
                              sort_keys=False, allow_unicode=True, width=100)
    except (TypeError, ValueError, yaml.YAMLError) as exc:
        raise error(path, f'cannot save: {exc}') from None
    text = LEARNED_HEADER + body
    check = from_document(path, safe_yaml.safe_load(text))
    if check.weights != knowledge.weights or check.threshold != knowledge.threshold:
        raise error(path, 'cannot save: internal check failed: weights do not round-trip')
    _write_text_atomic(path, text)


__all__ = ['KnowledgeError', 'MAX_FILE_BYTES', 'load_knowledge', 'save_knowledge', 'save_learned',
           'dumps_knowledge', 'LEARNED_HEADER']
