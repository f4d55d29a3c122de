"""Damaged, foreign and cut bags through `caepso report` and `caepso play`: one line and exit 2; a
bag cut at the end reports what it holds and says so (exit 1). The recorded bag is test_bags.py's
mission (the session fixture `recorded`), cut or corrupted here; the small ones are written with
test_bags.small_bag.
"""
import json
import shutil
import subprocess
from pathlib import Path

import pytest

from test_bags import caepso, cli, read_events, small_bag


def _mcap(bag):
    return next(Path(bag).glob('*.mcap'))


def _edit_metadata(bag, edit):
    meta = Path(bag) / 'metadata.yaml'
    meta.write_text(edit(meta.read_text()))


def _cut(bag, size):
    with open(_mcap(bag), 'r+b') as f:
        f.truncate(size)


def _chunk_data_spans(path):
    """(start, end) byte offsets of each chunk's records in an MCAP file (MCAP spec: magic, then
    records of opcode u8, length u64; a chunk (0x06) is start/end time u64, size u64, crc u32,
    compression string, records bytes)."""
    import struct
    data, spans, pos = Path(path).read_bytes(), [], 8
    while pos + 9 <= len(data):
        op, length = data[pos], struct.unpack_from('<Q', data, pos + 1)[0]
        body = pos + 9
        if op == 0x06:
            k = body + 8 + 8 + 8 + 4
            k += 4 + struct.unpack_from('<I', data, k)[0]          # the compression name
            n = struct.unpack_from('<Q', data, k)[0]
            spans.append((k + 8, k + 8 + n))
        if op == 0x02:   # the footer
            break
        pos = body + length
    return spans


def _corrupt_middle(bag):
    """64 bytes overwritten in the middle of the middle chunk's records: always inside data that a
    CRC covers (the middle of the file could land in the summary section, which has none: CI saw
    such a copy read as sound)."""
    path = _mcap(bag)
    spans = _chunk_data_spans(path)
    start, end = spans[len(spans) // 2]
    with open(path, 'r+b') as f:
        f.seek(max(start, (start + end) // 2 - 32))
        f.write(b'\xa5' * min(64, end - start))


DAMAGES = {
    # name: (how, what the one line must say)
    'mcap-100-bytes': (lambda b: _cut(b, 100), 'truncated to 100 bytes'),
    'mcap-corrupted-mid-file': (_corrupt_middle, 'damaged'),
    'mcap-missing': (lambda b: _mcap(b).unlink(), 'which is missing'),
    'mcap-not-mcap': (lambda b: _mcap(b).write_bytes(b'hello' * 100), 'not an MCAP file'),
    'metadata-truncated': (lambda b: _edit_metadata(b, lambda t: t[:len(t) // 3]), 'metadata.yaml'),
    'metadata-empty': (lambda b: _edit_metadata(b, lambda t: ''), 'metadata.yaml is empty'),
    'metadata-unparseable': (lambda b: _edit_metadata(b, lambda t: t.replace('version: 9', 'version: [9')),
                             'not valid YAML'),
    'metadata-version-99': (lambda b: _edit_metadata(b, lambda t: t.replace('version: 9', 'version: 99')),
                            'version 99'),
    'metadata-other-storage': (lambda b: _edit_metadata(b, lambda t: t.replace('storage_identifier: mcap',
                                                                               'storage_identifier: sqlite3')),
                               "stored as 'sqlite3'"),
    'metadata-names-a-missing-file': (lambda b: _edit_metadata(b, lambda t: t.replace(_mcap(b).name, 'other.mcap')),
                                      'other.mcap, which is missing'),
    'metadata-names-a-file-outside': (lambda b: _edit_metadata(b, lambda t: t.replace(_mcap(b).name,
                                                                                      '../elsewhere.mcap')),
                                      'not a file inside the bag'),
}


def _damaged_copy(recorded, tmp_path, name):
    bag = tmp_path / name
    shutil.copytree(recorded['bag'], bag, ignore=shutil.ignore_patterns('report'))
    DAMAGES[name][0](bag)
    return bag


@pytest.mark.parametrize('name', sorted(DAMAGES))
def test_a_damaged_bag_is_one_line_and_exit_2(recorded, tmp_path, capsys, name):
    bag = _damaged_copy(recorded, tmp_path, name)
    for command in ('report', 'play'):
        code, out, err = cli(capsys, command, str(bag))
        lines = err.strip().splitlines()
        assert code == 2, (command, code, out, err)
        assert len(lines) == 1 and DAMAGES[name][1] in lines[0], (command, err)
        assert str(bag) in lines[0] and 'Traceback' not in err
    assert not (bag / 'report').exists()   # nothing written from a bag that cannot be read


def test_a_file_of_another_bag_is_refused(recorded, tmp_path, capsys):
    bag = tmp_path / 'mixed'
    shutil.copytree(recorded['bag'], bag, ignore=shutil.ignore_patterns('report'))
    other = small_bag(tmp_path / 'other')
    shutil.copy(_mcap(other), _mcap(bag))   # the right name, another recording's contents
    code, _, err = cli(capsys, 'report', str(bag))
    assert code == 2 and len(err.strip().splitlines()) == 1 and "is not this bag's" in err, err


def test_a_missing_bag_is_one_line(tmp_path, capsys):
    code, _, err = cli(capsys, 'play', str(tmp_path / 'nothing'))
    assert code == 2 and err.strip().splitlines() == [f'caepso: {tmp_path / "nothing"}: no such bag '
                                                      f'(a bag is a directory with metadata.yaml)']
    code, _, err = cli(capsys, 'report', str(tmp_path / 'nothing'))
    assert code == 2 and len(err.strip().splitlines()) == 1


def test_a_damaged_bag_through_the_real_command(recorded, tmp_path):
    """The same, as a user runs it: a separate process, no traceback."""
    bag = _damaged_copy(recorded, tmp_path, 'mcap-corrupted-mid-file')
    done = subprocess.run(caepso('report', str(bag)), capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert 'damaged' in done.stderr and 'Traceback' not in done.stderr


def test_a_bag_cut_in_half_reports_what_it_holds_and_says_so(recorded, tmp_path, capsys):
    bag = tmp_path / 'half'
    shutil.copytree(recorded['bag'], bag, ignore=shutil.ignore_patterns('report'))
    size = _mcap(bag).stat().st_size
    _cut(bag, size // 2)
    code, out, err = cli(capsys, 'report', str(bag), '--out', str(tmp_path / 'half-report'))
    assert code == 1, (out, err)   # what it holds, but no result: the run does not finish in it
    assert out.startswith('partial: rescued ')
    assert 'is truncated at byte' in err and f'of {size // 2}' in err and 'does not finish in this bag' in err
    with open(tmp_path / 'half-report' / 'summary.json') as f:
        got = json.load(f)
    want = recorded['summary']
    # a prefix of the run: some steps, never more than the run's, the same seed and swarm
    assert 0 < got['steps_run'] < want['steps_run']
    assert got['rescued'] <= want['rescued'] and got['eliminated'] <= want['eliminated']
    assert (got['seed'], got['robots'], got['scenario']) == (want['seed'], want['robots'], want['scenario'])
    events = read_events(tmp_path / 'half-report' / 'events.jsonl')
    assert events == read_events(recorded['run'] / 'events.jsonl')[:len(events)] and events


def test_a_small_bag_cut_at_any_point_is_partial_or_one_line(tmp_path):
    """Every cut of a bag opens as truncated (with the whole records before the cut) or fails in
    one BagError; never another exception."""
    from launch_scripts.bags.mcap import BagError
    from launch_scripts.bags.reader import open_bag
    whole = small_bag(tmp_path / 'whole', messages=4000)
    size = _mcap(whole).stat().st_size
    with open_bag(whole) as b:
        assert not b.truncated and sum(1 for _ in b.messages()) == 4000
    seen = []
    for k, cut in enumerate(list(range(0, 200, 7)) + [size // 3, size // 2, size - 40, size - 8, size - 1]):
        bag = tmp_path / f'cut{k}'
        shutil.copytree(whole, bag)
        _cut(bag, cut)
        try:
            with open_bag(bag) as b:
                msgs = [b.deserialize(raw, t).data for _, t, _, raw in b.messages()]
            assert b.truncated and 'truncated at byte' in b.truncated
            assert msgs == [f'{i} ' + 'x' * 500 for i in range(len(msgs))]   # whole messages, in order
            seen.append(len(msgs))
        except BagError as e:
            assert str(e).count('\n') == 0 and str(bag) in str(e)
    assert seen and max(seen) == 4000 and min(seen) < 4000   # a cut in the index loses nothing


def test_a_flipped_byte_in_the_summary_section_is_one_bag_error(tmp_path):
    """The summary section (schemas and channels again, after the chunks) has no CRC: a topic name
    that is no longer UTF-8 is damage, one BagError naming the bag, never a UnicodeDecodeError."""
    from launch_scripts.bags.mcap import BagError
    from launch_scripts.bags.reader import open_bag
    whole = small_bag(tmp_path / 'whole', messages=50)
    data = bytearray(_mcap(whole).read_bytes())
    at = data.rfind(b'/chatter')
    assert at > len(data) // 2   # the summary section's channel record
    bag = tmp_path / 'flipped'
    shutil.copytree(whole, bag)
    data[at + 1] = 0xff
    _mcap(bag).write_bytes(bytes(data))
    with pytest.raises(BagError, match='is damaged: a string is not UTF-8') as e:
        open_bag(bag)
    assert str(bag) in str(e.value) and '\n' not in str(e.value)


def test_a_bag_without_swarm_topics_yields_nothing_for_them(tmp_path, capsys):
    """messages(topics) of topics the bag does not hold yields nothing (rosbags takes an empty
    connection list for every message): `caepso report` of a foreign bag says it is no swarm's."""
    from launch_scripts.bags.reader import open_bag
    bag = small_bag(tmp_path / 'chatter', messages=20)
    with open_bag(bag) as b:
        assert list(b.messages([])) == [] and list(b.messages(['/world/status'])) == []
        assert len(list(b.messages(['/chatter']))) == 20 and len(list(b.messages())) == 20
    code, _, err = cli(capsys, 'report', str(bag))
    assert code == 2 and len(err.strip().splitlines()) == 1 and 'not a bag of a swarm' in err, err
