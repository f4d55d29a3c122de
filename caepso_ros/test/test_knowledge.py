"""Tests of past knowledge (SPEC 4.4): counting, file format, atomic save, score, table."""
import os

import pytest
import yaml

from caepso_ros import knowledge_io as kio
from caepso_ros.core import knowledge as kn
from caepso_ros.core.knowledge import (FORMAT, VERSION, KnowledgeError, PastKnowledge, as_table,
                                       counts_from_events, direction_score, merge_counts)
from caepso_ros.knowledge_io import load_knowledge, save_knowledge
from caepso_common.protocol import Event

K = PastKnowledge((1, 2, 3, 4, 5, 6, 7, 8), (0, 1, 0, 1, 0, 1, 0, 1), (8, 7, 6, 5, 4, 3, 2, 1),
                  {'seeds': [1, 2, 3], 'parameters': {'beta': 1.0, 'noise': 'illusion'},
                   'software': 'caepso-ros2 0.1.0'})


def good_doc():
    return {'format': FORMAT, 'version': VERSION,
            'directions': {d: {'a': d, 'b': 0, 'c': 1} for d in range(1, 9)},
            'provenance': {'seeds': [0]}}


def write(path, doc_or_text):
    if isinstance(doc_or_text, (bytes, bytearray)):
        path.write_bytes(doc_or_text)
    elif isinstance(doc_or_text, str):
        path.write_text(doc_or_text)
    else:
        path.write_text(yaml.safe_dump(doc_or_text))
    return path


# -- PastKnowledge ---------------------------------------------------------------------------------
def test_past_knowledge_validates():
    assert PastKnowledge.empty().a == (0,) * 8
    assert PastKnowledge([1] * 8, [0] * 8, [0] * 8).a == (1,) * 8   # lists become tuples
    for bad in ([0] * 7, [-1] + [0] * 7, [0.5] + [0] * 7, [True] + [0] * 7):
        with pytest.raises(ValueError):
            PastKnowledge(bad, [0] * 8, [0] * 8)


# -- counting --------------------------------------------------------------------------------------
def test_counts_from_events_by_hand():
    events = [
        # chosen 2, best 2, positive: a2 b2 c2
        Event(step=1, kind='area_choice', other_id=2, best_direction=2, positive=True, correct=True),
        # chosen 3 (positive), best 5: a5 b3
        Event(step=2, kind='area_choice', other_id=3, best_direction=5, positive=True, correct=False),
        # chosen 8, not positive, but it was the best: a8 c8 (c may exceed b)
        {'kind': 'area_choice', 'other_id': 8, 'best_direction': 8, 'positive': False,
         'correct': True},
        # no best (all 0), chosen 1 positive: b1
        {'kind': 'area_choice', 'other_id': 1, 'best_direction': 0, 'positive': True,
         'correct': False},
        # no choice (0), best 4: a4 only
        Event(step=5, kind='area_choice', other_id=0, best_direction=4, positive=False,
              correct=False),
        # other kinds are ignored
        Event(step=6, kind='rescued', other_id=2, best_direction=2, positive=True, correct=True),
        {'kind': 'collision', 'other_id': 3},
    ]
    k = counts_from_events(events)
    assert k.a == (0, 1, 0, 1, 1, 0, 0, 1)
    assert k.b == (1, 1, 1, 0, 0, 0, 0, 0)
    assert k.c == (0, 1, 0, 0, 0, 0, 0, 1)
    assert counts_from_events([]) == PastKnowledge.empty()
    # as_dict() round trip of the event log gives the same counts
    assert counts_from_events(e.as_dict() if isinstance(e, Event) else e for e in events) == k


def test_counts_ignore_out_of_range_directions():
    k = counts_from_events([{'kind': 'area_choice', 'other_id': 9, 'best_direction': -1,
                             'positive': True, 'correct': True}])
    assert k == PastKnowledge.empty()


def test_merge_counts():
    k2 = PastKnowledge((1,) * 8, (2,) * 8, (3,) * 8)
    m = merge_counts(K, k2)
    assert m.a == (2, 3, 4, 5, 6, 7, 8, 9)
    assert m.b == (2, 3, 2, 3, 2, 3, 2, 3)
    assert m.c == (11, 10, 9, 8, 7, 6, 5, 4)
    assert m.provenance == K.provenance
    both = merge_counts(K, PastKnowledge((0,) * 8, (0,) * 8, (0,) * 8, {'seeds': [9]}))
    assert both.provenance == {'merged_from': [K.provenance, {'seeds': [9]}]}


# -- files -----------------------------------------------------------------------------------------
def test_round_trip(tmp_path):
    p = tmp_path / 'past.yaml'
    save_knowledge(p, K)
    assert load_knowledge(p) == K
    assert load_knowledge(str(p)) == K
    text = p.read_text()
    assert text.startswith('#') and 'SPEC 4.4' in text.splitlines()[0]
    doc = yaml.safe_load(text)
    assert doc['format'] == FORMAT and doc['version'] == VERSION
    assert doc['directions'][3] == {'a': 3, 'b': 0, 'c': 6}
    assert not [f for f in os.listdir(tmp_path) if f != 'past.yaml']   # no temp file left


def test_round_trip_empty_provenance_and_tuples(tmp_path):
    p = tmp_path / 'k.yaml'
    save_knowledge(p, PastKnowledge.empty())
    assert load_knowledge(p) == PastKnowledge.empty()
    k = PastKnowledge((0,) * 8, (0,) * 8, (0,) * 8, {'seeds': (1, 2)})
    save_knowledge(p, k)
    assert load_knowledge(p).provenance == {'seeds': [1, 2]}


def test_good_handwritten_file(tmp_path):
    p = write(tmp_path / 'k.yaml', good_doc())
    k = load_knowledge(p)
    assert k.a == tuple(range(1, 9)) and k.b == (0,) * 8 and k.c == (1,) * 8
    doc = good_doc()
    del doc['provenance']
    assert load_knowledge(write(tmp_path / 'k2.yaml', doc)).provenance == {}


def _mutate(fn):
    doc = good_doc()
    fn(doc)
    return doc


BAD_FILES = {
    'truncated_yaml': 'format: caepso-past-knowledge\nversion: 1\ndirections:\n  1: {a: 1, b: 2',
    'wrong_version': _mutate(lambda d: d.update(version=2)),
    'version_string': _mutate(lambda d: d.update(version='1')),
    'missing_version': _mutate(lambda d: d.pop('version')),
    'wrong_format': _mutate(lambda d: d.update(format='something-else')),
    'missing_format': _mutate(lambda d: d.pop('format')),
    'negative_count': _mutate(lambda d: d['directions'][4].update(b=-1)),
    'float_count': _mutate(lambda d: d['directions'][4].update(a=1.5)),
    'string_count': _mutate(lambda d: d['directions'][2].update(c='three')),
    'bool_count': _mutate(lambda d: d['directions'][2].update(c=True)),
    'missing_count': _mutate(lambda d: d['directions'][2].pop('c')),
    'extra_count_key': _mutate(lambda d: d['directions'][2].update(d=1)),
    'missing_direction': _mutate(lambda d: d['directions'].pop(5)),
    'extra_direction_9': _mutate(lambda d: d['directions'].update({9: {'a': 0, 'b': 0, 'c': 0}})),
    'direction_0': _mutate(lambda d: d['directions'].update({0: {'a': 0, 'b': 0, 'c': 0}})),
    'string_direction_keys': _mutate(lambda d: d.update(
        directions={str(k): v for k, v in d['directions'].items()})),
    'direction_not_mapping': _mutate(lambda d: d['directions'].update({3: [1, 2, 3]})),
    'directions_list': _mutate(lambda d: d.update(directions=[1, 2, 3])),
    'missing_directions': _mutate(lambda d: d.pop('directions')),
    'provenance_list': _mutate(lambda d: d.update(provenance=[1, 2])),
    'unknown_top_key': _mutate(lambda d: d.update(extra=1)),
    'top_level_list': '- 1\n- 2\n',
    'top_level_scalar': 'just a string\n',
    'empty_file': '',
    'only_comments': '# nothing here\n',
    'binary_garbage': bytes(range(256)) * 4,
    'control_chars': 'format: \x00\x01\x02\n',
    'python_tag': '!!python/object/apply:os.system ["true"]\n',
    'deep_nesting': '[' * 100000 + ']' * 100000,
    'tabs': 'format:\tcaepso-past-knowledge\n\tversion: 1\n',
    # counts past the float range must be refused at load, not raise OverflowError mid-run
    'count_beyond_float_range': _mutate(lambda d: d['directions'][3].update(b=10 ** 400)),
    'count_beyond_2_53': _mutate(lambda d: d['directions'][6].update(c=2 ** 53 + 1)),
    'provenance_int_beyond_64_bits': _mutate(lambda d: d['provenance'].update(seeds=[10 ** 30])),
    'provenance_infinite': _mutate(lambda d: d['provenance'].update(x=float('inf'))),
    'provenance_nan_nested': _mutate(lambda d: d['provenance'].update(x={'y': [1, float('nan')]})),
}


@pytest.mark.parametrize('case', sorted(BAD_FILES))
def test_bad_file_gives_one_line_error(tmp_path, case):
    p = write(tmp_path / f'{case}.yaml', BAD_FILES[case])
    with pytest.raises(KnowledgeError) as exc:
        load_knowledge(p)
    msg = str(exc.value)
    assert msg.startswith(f'{p}: ')
    assert '\n' not in msg
    assert len(msg) < 400
    # no chained yaml/OSError traceback behind it
    assert exc.value.__cause__ is None
    assert exc.value.__context__ is None or exc.value.__suppress_context__


def test_wrong_version_message_says_found_and_supported(tmp_path):
    p = write(tmp_path / 'v.yaml', _mutate(lambda d: d.update(version=7)))
    with pytest.raises(KnowledgeError, match=r'version 7.*version 1'):
        load_knowledge(p)


def test_missing_and_unreadable(tmp_path):
    p = tmp_path / 'nope.yaml'
    with pytest.raises(KnowledgeError) as exc:
        load_knowledge(p)
    assert str(exc.value).startswith(f'{p}: ') and '\n' not in str(exc.value)
    with pytest.raises(KnowledgeError) as exc:
        load_knowledge(tmp_path)   # a directory
    assert str(exc.value).startswith(f'{tmp_path}: ')


def test_huge_file_refused(tmp_path):
    p = write(tmp_path / 'big.yaml', '#' * (kio.MAX_FILE_BYTES + 10))
    with pytest.raises(KnowledgeError, match='larger'):
        load_knowledge(p)


def test_counts_up_to_the_bound_load_and_score_finitely(tmp_path):
    p = write(tmp_path / 'max.yaml', _mutate(lambda d: d['directions'][3].update(b=kn.MAX_COUNT, c=kn.MAX_COUNT)))
    k = load_knowledge(p)
    assert k.b[2] == kn.MAX_COUNT
    import math
    assert math.isfinite(direction_score(1.0, 3, k, 1.0))
    with pytest.raises(ValueError, match='2\\*\\*53'):
        PastKnowledge((0,) * 8, (kn.MAX_COUNT + 1,) + (0,) * 7, (0,) * 8)


def test_knowledge_error_is_value_error():
    assert issubclass(KnowledgeError, ValueError)


# -- atomic save -----------------------------------------------------------------------------------
def test_save_unserialisable_keeps_old_file(tmp_path):
    p = tmp_path / 'past.yaml'
    save_knowledge(p, K)
    good = p.read_bytes()
    bad = PastKnowledge(K.a, K.b, K.c, {'thing': object()})
    with pytest.raises(KnowledgeError) as exc:
        save_knowledge(p, bad)
    assert str(exc.value).startswith(f'{p}: ') and '\n' not in str(exc.value)
    assert p.read_bytes() == good
    assert os.listdir(tmp_path) == ['past.yaml']


def test_save_failing_replace_keeps_old_file(tmp_path, monkeypatch):
    p = tmp_path / 'past.yaml'
    save_knowledge(p, K)
    good = p.read_bytes()

    def broken_replace(src, dst):
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr(kio.os, 'replace', broken_replace)
    with pytest.raises(KnowledgeError) as exc:
        save_knowledge(p, PastKnowledge.empty())
    assert 'No space left' in str(exc.value) and '\n' not in str(exc.value)
    assert p.read_bytes() == good
    assert os.listdir(tmp_path) == ['past.yaml']   # temp file cleaned up
    monkeypatch.undo()
    assert load_knowledge(p) == K


def test_save_failing_write_keeps_old_file(tmp_path, monkeypatch):
    p = tmp_path / 'past.yaml'
    save_knowledge(p, K)
    good = p.read_bytes()

    def broken_fsync(fd):
        raise OSError(5, 'Input/output error')
    monkeypatch.setattr(kio.os, 'fsync', broken_fsync)
    with pytest.raises(KnowledgeError):
        save_knowledge(p, PastKnowledge.empty())
    assert p.read_bytes() == good
    assert os.listdir(tmp_path) == ['past.yaml']


def test_save_into_missing_directory(tmp_path):
    p = tmp_path / 'no' / 'such' / 'dir.yaml'
    with pytest.raises(KnowledgeError) as exc:
        save_knowledge(p, K)
    assert str(exc.value).startswith(f'{p}: ')


def test_save_keeps_mode_of_existing_file(tmp_path):
    p = tmp_path / 'past.yaml'
    save_knowledge(p, K)
    assert os.stat(p).st_mode & 0o777 == 0o644
    os.chmod(p, 0o640)
    save_knowledge(p, K)
    assert os.stat(p).st_mode & 0o777 == 0o640


# -- score and table -------------------------------------------------------------------------------
def test_direction_score_by_hand():
    assert direction_score(2.5, 3, None, 1.0) == 2.5
    # direction 1: b = 0, c = 8 -> 1 + (8 + 1) / (0 + 2) = 5.5
    assert direction_score(2.0, 1, K, 1.0) == pytest.approx(11.0)
    # direction 2: b = 1, c = 7 -> 1 + 0.5 * 8 / 3
    assert direction_score(3.0, 2, K, 0.5) == pytest.approx(3.0 * (1 + 0.5 * 8 / 3))
    # direction 8: b = 1, c = 1 -> 1 + 2 / 3
    assert direction_score(1.0, 8, K, 1.0) == pytest.approx(5 / 3)
    # empty knowledge: every direction gets the same factor 1 + beta / 2
    assert direction_score(4.0, 5, PastKnowledge.empty(), 1.0) == pytest.approx(6.0)
    assert direction_score(0.0, 5, K, 1.0) == 0.0
    assert direction_score(4.0, 5, K, 0.0) == 4.0
    for bad in (0, 9, -1):
        with pytest.raises(ValueError):
            direction_score(1.0, bad, K, 1.0)


def test_as_table_layout():
    k = PastKnowledge((11, 12, 13, 14, 15, 16, 17, 18), (21, 22, 23, 24, 25, 26, 27, 28),
                      (31, 32, 33, 34, 35, 36, 37, 38))
    lines = as_table(k).splitlines()
    rows = [ln for ln in lines if ln.startswith('|')]
    assert len(rows) == 3
    cells = [[c.strip() for c in r.strip('|').split('|')] for r in rows]
    assert cells[0] == ['1: 11 / 21 / 31', '2: 12 / 22 / 32', '3: 13 / 23 / 33']
    assert cells[1] == ['8: 18 / 28 / 38', 'current area', '4: 14 / 24 / 34']
    assert cells[2] == ['7: 17 / 27 / 37', '6: 16 / 26 / 36', '5: 15 / 25 / 35']
    assert len({len(ln) for ln in lines[1:]}) == 1   # aligned
    assert 'a / b / c' in lines[0]
