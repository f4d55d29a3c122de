"""Every file the tools read may be hostile, and a cached result is checked before it is reused.

The twelve cases of the attacks on the tools' files and the batch cache, each as an attacker tries
it: an edited cached summary, a code change under a cache, a YAML alias bomb, a zstd chunk that
inflates to a gigabyte, a forged schema, a symlinked storage file, a killed recorder, a
--scheduler that is not Dask, hostile sweep files, a grid of 10**6 points, a map too big for the
machine, and a full disk. Each must end in one clear line (or, for the killed recorder, a partial
report, exit 1) and never print or write a wrong figure. Where the fault was one of time or memory,
the command runs as a user runs it, in its own process, and its peak memory (its own rusage, from
its wrapper's RUSAGE_CHILDREN) and its wall time are bounded: generously, so that a loaded machine
never fails them (the faults were gigabytes and hours), and never as a claim of speed.
"""
import json
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

import helpers
from launch_scripts.batch import experiment, runs
from launch_scripts.knowledge_files import PAST_KNOWLEDGE, bundled_knowledge
from launch_scripts.swarm import SwarmSpec

pytestmark = pytest.mark.timeout(300)

KNOWLEDGE = Path(bundled_knowledge(PAST_KNOWLEDGE))
TEST_ARGS = ('test', '--knowledge', KNOWLEDGE, '--runs', '2', '--robots', '3', '--steps', '300', '--jobs', '1',
             '--methods', 'caepso+pk', '--out', 't2')
MB = 1 << 20
SLOW = 120      # seconds: the faults took minutes to hours; a check takes a second or two
BIG = 400 * MB  # bytes of peak memory: the faults took gigabytes; caepso itself some 60-150 MB


# The command runs under a small wrapper that reports its children's peak RSS: a child forked
# straight from pytest starts with pytest's resident pages in its high-water mark (hundreds of MB
# late in a full run), while the wrapper, a fresh interpreter, forks the command small.
_PEAK = ('import resource, subprocess, sys\n'
         'rc = subprocess.call(sys.argv[2:])\n'
         'open(sys.argv[1], "w").write(str(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss))\n'
         'sys.exit(rc if rc >= 0 else 128 - rc)\n')


def bounded(args, cwd, env=None, timeout=SLOW):
    """Run a command in its own process; (exit code, stdout, stderr, peak RSS bytes, seconds),
    the peak from the command's own rusage (its wrapper's RUSAGE_CHILDREN). A run past timeout is
    killed and fails."""
    out, err = tempfile.TemporaryFile(), tempfile.TemporaryFile()
    fd, peak_file = tempfile.mkstemp(prefix='peak-')
    os.close(fd)
    t0 = time.monotonic()
    p = subprocess.Popen([sys.executable, '-c', _PEAK, peak_file] + [str(a) for a in args], cwd=cwd,
                         env=env or helpers.ros_env(), stdout=out, stderr=err, start_new_session=True)
    try:
        p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        pytest.fail(f'{args[:3]} still running after {timeout} s')
    seconds = time.monotonic() - t0
    with open(peak_file) as f:
        text = f.read().strip()
    os.unlink(peak_file)
    out.seek(0)
    err.seek(0)
    return p.returncode, out.read().decode(), err.read().decode(), int(text or 0) * 1024, seconds


def caepso(*args, cwd, env=None, timeout=SLOW):
    return bounded([helpers.exe('launch_scripts', 'caepso'), *args], cwd, env, timeout)


def one_line(result, code=2, bounded_by=True):
    """The single stderr line of a command that must fail in one line, in bounded time and memory."""
    rc, out, err, peak, seconds = result
    assert rc == code, f'exit {rc}\nstdout:\n{out}\nstderr:\n{err}'
    lines = err.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in err, err
    if bounded_by:
        assert peak < BIG, f'peak memory {peak / MB:.0f} MB'
        assert seconds < SLOW
    return lines[0]


def progress_free(err):
    """stderr without the batch's progress lines (\\r-refreshed)."""
    return [x for x in re.split(r'[\r\n]', err) if x.strip() and not re.match(r'^testing: \d+/\d+ done', x)]


# ---- 1, 2: the batch cache ----------------------------------------------------------------------

def _first_summary(tmp_path):
    return sorted((tmp_path / 't2').rglob('summary.json'))[0]


EDITS = {
    # name: (edit of the summary dict, what the warning says)
    'rescued-999': (lambda s: s.update(rescued=999), 'exceed the survivors'),
    'survivors-0': (lambda s: s.update(survivors=0), 'at least one survivor'),
    'rescued-a-string': (lambda s: s.update(rescued='3'), 'is not a count'),
    'rescued-missing': (lambda s: s.pop('rescued'), 'is not a count'),
    'mapped-nan': (lambda s: s.update(mapped_fraction=float('nan')), 'mapped_fraction'),
    # well formed, but not what the run wrote: the digest finds it
    'rescued-plus-one': (lambda s: s.update(rescued=s['rescued'] + 1, rescue_steps=s['rescue_steps'] + [1]),
                         'does not match its digest'),
}


@pytest.mark.parametrize('name', sorted(EDITS))
def test_an_edited_cached_summary_is_run_again_never_counted(tmp_path, name):
    """Case 1: one seed's summary.json edited between two identical `caepso test` commands. Before,
    `rescued: 999` printed `rescued 3330.0 % ± 42311.0` and `survivors: 0` a ZeroDivisionError."""
    first = caepso(*TEST_ARGS, cwd=tmp_path)
    assert first[0] == 0, first
    path = _first_summary(tmp_path)
    s = json.loads(path.read_text())
    EDITS[name][0](s)
    path.write_text(json.dumps(s))
    again = caepso(*TEST_ARGS, cwd=tmp_path)
    assert again[0] == 0 and 'Traceback' not in again[2], again
    assert again[1] == first[1]            # the same figure: the edited run was run again
    warning = progress_free(again[2])
    assert len(warning) == 1 and 'warning' in warning[0] and EDITS[name][1] in warning[0], warning
    assert str(path.parent.relative_to(tmp_path)) in warning[0]
    assert json.loads(path.read_text())['digest'] == runs.seal_run(path.parent, json.loads(
        path.read_text()))['digest']   # rewritten and sealed


def test_report_of_an_edited_run_directory_is_one_line(tmp_path):
    """Case 1, `caepso report`: the same checks on what it reads."""
    assert caepso(*TEST_ARGS, cwd=tmp_path)[0] == 0
    path = _first_summary(tmp_path)
    assert caepso('report', path.parent, cwd=tmp_path)[0] == 0
    s = json.loads(path.read_text())
    s['rescued'] = 999
    path.write_text(json.dumps(s))
    line = one_line(caepso('report', path.parent, cwd=tmp_path))
    assert 'exceed the survivors' in line
    s['rescued'], s['rescue_steps'] = 0, []
    s['survivors'] = 16   # well formed, not the run's
    path.write_text(json.dumps(s))
    assert 'does not match its digest' in one_line(caepso('report', path.parent, cwd=tmp_path))


def test_the_summary_check_refuses_every_ill_formed_summary():
    good = {'rescued': 2, 'survivors': 15, 'eliminated': 1, 'alive': 12, 'steps_run': 300, 'mapped_fraction': 0.5,
            'rescue_steps': [10, 20], 'wall_s': 0.1, 'steps_per_s': 3000.0, 'event_counts': {'rescue': 2}}
    assert runs.summary_problem(good) is None
    bad = [dict(good, rescued=True), dict(good, rescued=-1), dict(good, rescued=14), dict(good, survivors=0),
           dict(good, steps_run=1.5), dict(good, mapped_fraction=1.5), dict(good, mapped_fraction=float('inf')),
           dict(good, rescue_steps=[10]), dict(good, rescue_steps=[10, 301]), dict(good, wall_s=float('nan')),
           dict(good, event_counts={'rescue': -1}), dict(good, event_counts=[]), dict(good, alive=16), [], 'x']
    for b in bad:
        assert runs.summary_problem(b), b


def test_a_code_change_invalidates_the_cache(tmp_path):
    """Case 2: the run key hashes the installed sources, not the version string: the same batch
    run by a caepso_common with one more comment line runs every run again."""
    assert caepso(*TEST_ARGS, cwd=tmp_path)[0] == 0
    keys = {p: json.loads(p.read_text())['config_key'] for p in (tmp_path / 't2').rglob('summary.json')}
    same = caepso(*TEST_ARGS, cwd=tmp_path)
    assert 'remaining' not in same[2]   # nothing run: the cache holds
    import caepso_common
    src = tmp_path / 'src'
    shutil.copytree(Path(caepso_common.__file__).parent, src / 'caepso_common',
                    ignore=shutil.ignore_patterns('__pycache__'))
    with open(src / 'caepso_common' / 'rng.py', 'a') as f:
        f.write('# a change of code\n')
    env = helpers.ros_env()
    env['PYTHONPATH'] = os.pathsep.join([str(src), env.get('PYTHONPATH', '')])
    changed = caepso(*TEST_ARGS, cwd=tmp_path, env=env)
    assert changed[0] == 0 and '2/2 done' in changed[2] and '0 remaining' in changed[2], changed
    for p, k in keys.items():
        assert json.loads(p.read_text())['config_key'] != k, p


def test_the_code_hash_covers_each_result_package(tmp_path):
    files = experiment._package_sources('world_sim')
    assert any(name == 'world_sim/core/world.py' for name, _ in files)
    a, b = tmp_path / 'a.py', tmp_path / 'b.py'
    a.write_text('x = 1\n')
    b.write_text('y = 2\n')
    h = experiment.sources_sha256([('p/a.py', a), ('p/b.py', b)])
    b.write_text('y = 3\n')
    assert experiment.sources_sha256([('p/a.py', a), ('p/b.py', b)]) != h
    assert experiment.run_config(SwarmSpec())['code_sha256'] == experiment.code_sha256()


# ---- 3: YAML alias bombs ------------------------------------------------------------------------

def alias_bomb(indent='  ', levels=9):
    """Anchors of 9 aliases each, `levels` deep: 9**(levels + 1) elements in a few hundred bytes."""
    return (f'{indent}b0: &b0 [1,1,1,1,1,1,1,1,1]\n'
            + ''.join(f'{indent}b{i}: &b{i} [' + ','.join([f'*b{i - 1}'] * 9) + ']\n' for i in range(1, levels + 1)))


def test_an_alias_bomb_in_a_knowledge_file_is_one_line(tmp_path):
    """Case 3: before, accepted at about 2 us an element: two hours of CPU in every robot process."""
    text = KNOWLEDGE.read_text()
    at = text.index('\n', text.index('provenance:')) + 1
    bomb = tmp_path / 'bomb.yaml'
    bomb.write_text(text[:at] + alias_bomb() + text[at:])
    line = one_line(caepso(*TEST_ARGS[:2], bomb, *TEST_ARGS[3:], cwd=tmp_path))
    assert str(bomb) in line and 'alias bomb' in line
    from caepso_ros.knowledge_io import KnowledgeError, load_knowledge   # what each robot node reads
    with pytest.raises(KnowledgeError, match='alias bomb'):
        load_knowledge(bomb)


def test_an_alias_bomb_in_a_sweep_file_or_params_file_is_one_line(tmp_path):
    sweep = tmp_path / 'bomb.yaml'
    sweep.write_text('methods: [aepso]\nseeds: 1\ntitle: x\nx-bomb:\n' + alias_bomb())
    line = one_line(caepso('sweep', sweep, '--out', tmp_path / 'out', cwd=tmp_path))
    assert 'alias bomb' in line and str(sweep) in line
    import yaml
    from launch_scripts.launch_args import params_file_values
    params = tmp_path / 'params.yaml'
    params.write_text('world:\n  ros__parameters:\n    seed: 1\n    junk:\n' + alias_bomb('      '))
    with pytest.raises(yaml.YAMLError, match='alias bomb'):
        params_file_values(params)


def test_the_yaml_bound_keeps_honest_anchors_and_refuses_recursion():
    import yaml
    from caepso_common.safe_yaml import MAX_ALIASES, safe_load
    assert safe_load('a: &a [1, 2]\nb: *a\nc: *a\n') == {'a': [1, 2], 'b': [1, 2], 'c': [1, 2]}
    with pytest.raises(yaml.YAMLError, match='its own anchor'):
        safe_load('a: &a [*a]\n')
    with pytest.raises(yaml.YAMLError, match=f'more than {MAX_ALIASES} YAML aliases'):
        safe_load('a: &a 1\nb: [' + ', '.join(['*a'] * (MAX_ALIASES + 1)) + ']\n')


# ---- 4-7: bags ----------------------------------------------------------------------------------

def small_bag(path, messages=200):
    """A std_msgs/String bag as caepso record writes it (tests/test_bags.py)."""
    from test_bags import small_bag as make
    return make(path, messages=messages)


def _mcap(bag):
    return next(Path(bag).glob('*.mcap'))


def _replace_first_chunk(path, compression, declared, payload):
    """Rewrite the MCAP file's first chunk record: this compression, this declared uncompressed
    size, this (compressed) payload."""
    data = Path(path).read_bytes()
    pos = 8
    while data[pos] != 0x06:
        pos += 9 + struct.unpack_from('<Q', data, pos + 1)[0]
    length = struct.unpack_from('<Q', data, pos + 1)[0]
    start_end = data[pos + 9:pos + 9 + 16]
    name = compression.encode()
    body = (start_end + struct.pack('<QI', declared, 0) + struct.pack('<I', len(name)) + name
            + struct.pack('<Q', len(payload)) + payload)
    Path(path).write_bytes(data[:pos] + b'\x06' + struct.pack('<Q', len(body)) + body + data[pos + 9 + length:])


def _zstd_of_zeros(n):
    from backports import zstd
    c = zstd.ZstdCompressor()
    block = bytes(64 * MB)
    parts = [c.compress(block) for _ in range(n // len(block))]
    return b''.join(parts) + c.flush()


@pytest.mark.parametrize('command', ['report', 'play'])
def test_a_zstd_chunk_that_inflates_to_a_gigabyte_is_one_line(tmp_path, command):
    """Case 4: a chunk of a few KB that inflates to 1 GiB (declared small, or declared 1 GiB).
    Before: 4.2 GB peak memory and 20 s for 2 GiB, the declared size never checked."""
    bomb = _zstd_of_zeros(1 << 30)
    assert len(bomb) < 200_000
    for declared, says in ((1000, 'instead of 1000'), (1 << 30, 'more than the')):
        bag = small_bag(tmp_path / f'bag-{declared}')
        _replace_first_chunk(_mcap(bag), 'zstd', declared, bomb)
        line = one_line(caepso(command, bag, cwd=tmp_path))
        assert str(bag) in line and 'damaged' in line and says in line, line


def _forged_bag(path):
    """A bag whose /world/status has the swarm's type name and another definition."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from launch_scripts.bags.writer import bag_writer
    forged = 'uint32 step\nuint8 state\n'
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(forged, 'caepso_msgs/msg/WorldStatus'))
    w = bag_writer(path)
    w.open()
    conn = w.add_connection('/world/status', 'caepso_msgs/msg/WorldStatus', msgdef=forged,
                            rihs01=store.hash_rihs01('caepso_msgs/msg/WorldStatus'), offered_qos_profiles=[])
    cls = store.types['caepso_msgs/msg/WorldStatus']
    for i in range(5):
        w.write(conn, 1_700_000_000_000_000_000 + i, store.serialize_cdr(cls(step=i, state=2),
                                                                         'caepso_msgs/msg/WorldStatus'))
    w.close()
    return path


def test_a_forged_schema_is_the_real_error_in_one_line(tmp_path):
    """Case 5: before, `AnyReaderError: AnyReader is not open` from Bag.close hid the real error."""
    bag = _forged_bag(tmp_path / 'forged')
    line = one_line(caepso('report', bag, cwd=tmp_path))
    assert str(bag) in line and '/world/status' in line and 'not the definition this workspace has' in line
    assert not (bag / 'report').exists()


def test_two_schemas_of_one_name_are_damage():
    from launch_scripts.bags.reader import _add_types
    types = {}
    _add_types(types, {'a/msg/B': ([('x', 1)], [])})
    with pytest.raises(ValueError, match='one is forged'):
        _add_types(types, {'a/msg/B': ([('y', 1)], [])})


@pytest.mark.parametrize('target', ['passwd', 'other-bag', 'metadata'])
def test_a_symlinked_bag_file_is_refused(tmp_path, target):
    """Case 6: a storage file that is a symlink (to /etc/passwd, to another bag's file) or a
    symlinked metadata.yaml. Before, followed: the other bag was reported."""
    bag = small_bag(tmp_path / 'bag')
    other = small_bag(tmp_path / 'other', messages=50)
    if target == 'metadata':
        meta = bag / 'metadata.yaml'
        shutil.copy(meta, tmp_path / 'elsewhere.yaml')
        meta.unlink()
        meta.symlink_to(tmp_path / 'elsewhere.yaml')
    else:
        f = _mcap(bag)
        f.unlink()
        f.symlink_to('/etc/passwd' if target == 'passwd' else _mcap(other))
    for command in ('report', 'play'):
        line = one_line(caepso(command, bag, cwd=tmp_path))
        assert str(bag) in line and 'symbolic link' in line, line


def test_the_scan_itself_refuses_a_symlink(tmp_path):
    """Past the metadata check (a link put there after it): O_NOFOLLOW."""
    from launch_scripts.bags.mcap import McapScan, Damaged
    bag = small_bag(tmp_path / 'bag')
    link = tmp_path / 'link.mcap'
    link.symlink_to(_mcap(bag))
    with pytest.raises(Damaged, match='symbolic link'):
        McapScan(str(link))


KILLED_WRITER = '''
import os, signal, sys, time
from caepso_msgs.msg import WorldStatus
from rclpy.serialization import serialize_message
from launch_scripts.bags.types import typestore
from launch_scripts.bags.writer import bag_writer
store = typestore()
w = bag_writer(sys.argv[1])
w.open()
msgdef, _ = store.generate_msgdef('caepso_msgs/msg/WorldStatus', ros_version=2)
conn = w.add_connection('/world/status', 'caepso_msgs/msg/WorldStatus', msgdef=msgdef,
                        rihs01=store.hash_rihs01('caepso_msgs/msg/WorldStatus'), offered_qos_profiles=[])
for step in range(65):   # 3 s, then 5 at once: those are in a chunk not yet flushed
    msg = WorldStatus(step=step, state=1, robots_joined=3, robots_expected=3, survivors=15, rescued=step // 20,
                      eliminated=0, alive=15 - step // 20)
    w.write(conn, time.time_ns(), serialize_message(msg))
    if step < 60:
        time.sleep(0.05)
print('written', flush=True)
os.kill(os.getpid(), signal.SIGKILL)   # as the launcher's SIGKILL ends a recorder: nothing closed
'''


def test_a_killed_recorders_bag_is_read_back_as_partial(tmp_path):
    """Case 7: the recorder's bag writer killed mid-recording (SIGKILL: no metadata.yaml, no MCAP
    footer). Before, `caepso report` said "not a run or paper directory": the recording was lost.
    The writer flushes a chunk every second, and report rebuilds the metadata from the MCAP."""
    bag = tmp_path / 'bag'
    done = subprocess.run([sys.executable, '-c', KILLED_WRITER, str(bag)], capture_output=True, text=True,
                          timeout=120, env=helpers.ros_env())
    assert done.returncode == -signal.SIGKILL and 'written' in done.stdout, done
    assert not (bag / 'metadata.yaml').exists()
    rc, out, err, peak, _ = caepso('report', bag, cwd=tmp_path)
    assert rc == 1 and 'Traceback' not in err, (out, err)
    assert out.startswith('partial: rescued ')
    assert 'metadata.yaml is missing' in err and 'rebuilt from bag.mcap' in err and 'its end, without a footer' in err
    s = json.loads((bag / 'report' / 'summary.json').read_text())
    # what was recorded up to the last flushed chunk (a second or more of the three), and only that
    from launch_scripts.bags.reader import open_bag
    with open_bag(bag) as b:
        steps = [b.deserialize(raw, t).step for _, t, _, raw in b.messages(['/world/status'])]
    assert steps == list(range(len(steps))) and 20 <= len(steps) < 65
    assert s['rescued'] == steps[-1] // 20 and s['steps_run'] == steps[-1] and s['survivors'] == 15


def test_a_killed_recording_of_a_real_run_reports_what_it_holds(recorded, tmp_path):
    """Case 7 on the recorded mission: metadata.yaml gone and the MCAP cut before its end, as a
    recorder killed mid-run leaves them: a partial report, exit 1."""
    bag = tmp_path / 'killed'
    shutil.copytree(recorded['bag'], bag, ignore=shutil.ignore_patterns('report'))
    (bag / 'metadata.yaml').unlink()
    f = _mcap(bag)
    with open(f, 'r+b') as fh:
        fh.truncate(f.stat().st_size * 2 // 3)
    rc, out, err, _, _ = caepso('report', bag, cwd=tmp_path)
    assert rc == 1 and out.startswith('partial: rescued ') and 'Traceback' not in err, (out, err)
    assert 'rebuilt from' in err
    s = json.loads((bag / 'report' / 'summary.json').read_text())
    assert 0 < s['steps_run'] <= recorded['summary']['steps_run']


def _recorder_of(pid):
    """The pid of the `caepso record` child of a `caepso run --record` process, or None."""
    for entry in filter(str.isdigit, os.listdir('/proc')):
        try:
            stat = Path(f'/proc/{entry}/stat').read_text()
            cmd = Path(f'/proc/{entry}/cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if int(stat[stat.rfind(')') + 2:].split()[1]) == pid and b'record' in cmd[2:3]:
            return int(entry)
    return None


@pytest.mark.timeout(240)
def test_the_recorder_of_a_run_killed_mid_run_leaves_a_bag_read_as_partial(tmp_path):
    """Case 7 as the issue tried it: SIGKILL of the recorder of `caepso run --engine ros --record`
    mid-run. Before, the bag had no metadata.yaml and `caepso report` said "not a run or paper
    directory"."""
    from test_bags import free_domain
    env = helpers.ros_env(ROS_DOMAIN_ID=str(free_domain()))
    bag = tmp_path / 'bag'
    run = subprocess.Popen([helpers.exe('launch_scripts', 'caepso'), 'run', '--engine', 'ros', '--robots', '2',
                            '--steps', '5000', '--record', bag, '--out', tmp_path / 'run'], cwd=tmp_path, env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 150
        while time.monotonic() < deadline and run.poll() is None:   # stepping, and a chunk or more on disk
            if (bag / 'bag.mcap').exists() and (bag / 'bag.mcap').stat().st_size > 200_000:
                break
            time.sleep(0.2)
        recorder = _recorder_of(run.pid)
        assert run.poll() is None and recorder is not None, run.communicate()
        os.kill(recorder, signal.SIGKILL)
        err = run.communicate(timeout=120)[1]
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait()
    assert 'the recorder exited with status -9' in err, err
    assert not (bag / 'metadata.yaml').exists()
    rc, out, err, _, _ = caepso('report', bag, cwd=tmp_path)
    assert rc == 1 and out.startswith('partial: rescued ') and 'Traceback' not in err, (out, err)
    # the kill may come between two records or inside one (the writer's buffered file flushes a chunk
    # in pieces): either way the scan stops at the last whole record and says where the file ends
    assert 'rebuilt from bag.mcap' in err, err
    assert re.search(r'bag\.mcap is truncated at byte \d+(, its end, without a footer| of \d+)', err), err
    s = json.loads((bag / 'report' / 'summary.json').read_text())
    assert 0 < s['steps_run'] < 5000 and 0 <= s['rescued'] <= s['survivors'] == 15


# ---- 8: --scheduler that is not Dask ------------------------------------------------------------

def _server(answer):
    """A TCP server on a free port that answers every connection with `answer` (None: silence)."""
    srv = socket.socket()
    srv.bind(('127.0.0.1', 0))
    srv.listen()
    conns = []

    def serve():
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            conns.append(c)
            if answer is not None:
                c.sendall(answer)
    threading.Thread(target=serve, daemon=True).start()
    return srv, f'tcp://127.0.0.1:{srv.getsockname()[1]}'


@pytest.mark.parametrize('answer', [b'HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n', None,
                                    struct.pack('<Q', 20) + b'not msgpack at all!!'])
def test_a_scheduler_that_is_not_dask_is_one_line(tmp_path, answer):
    """Case 8: before, a MemoryError allocating 3.07 EiB (the HTTP answer's bytes read as a length)."""
    srv, address = _server(answer)
    try:
        line = one_line(caepso(*TEST_ARGS[:-4], '--scheduler', address, '--methods', 'caepso+pk', '--out', 't',
                               cwd=tmp_path))
    finally:
        srv.close()
    assert address in line and 'not a Dask scheduler' in line, line
    assert not (tmp_path / 't').exists() or not list((tmp_path / 't').rglob('summary.json'))


# ---- 9, 10: sweep files -------------------------------------------------------------------------

SWEEPS = {
    'nested-method': ('methods: [[caepso]]\nseeds: 1\n', 'is not a method name'),
    'huge-seed-range': ('methods: [aepso]\nseeds: 0-100000000000\n', f'more than {experiment.MAX_SEEDS} seeds'),
    'huge-map': ('methods: [aepso]\nseeds: 1\nbase: {size: 1000000, area_size: 1}\n', 'at most size'),
    'nested-types': ('methods: [aepso]\nseeds: 1\nbase: {robots: 2}\ngrid: {robot_types: [[0, [1]]]}\n',
                     'must be a list of integers'),
    'mapping-as-seed': ('methods: [aepso]\nseeds: [1, {a: 2}]\n', 'a list of integers'),
    'million-points': ('methods: [aepso]\nseeds: 1\ngrid:\n' + ''.join(
        f'  {k}: [{", ".join(str(v) for v in range(1, 11))}]\n'
        for k in ('robots', 'survivors', 'obstacles', 'comm_range', 'max_steps', 'radio_delay')),
        'more than 10000 points'),
}


@pytest.mark.parametrize('name', sorted(SWEEPS))
def test_a_hostile_sweep_file_is_one_line(tmp_path, name):
    """Cases 9 and 10: before, a TypeError, a MemoryError, an array MemoryError at run time, and
    more than a minute of silence (well over 20 minutes) for 10**6 points."""
    f = tmp_path / 'sweep.yaml'
    f.write_text(SWEEPS[name][0])
    line = one_line(caepso('sweep', f, '--out', tmp_path / 'out', cwd=tmp_path))
    assert str(f) in line and SWEEPS[name][1] in line, line
    assert not list((tmp_path / 'out').rglob('summary.json')) if (tmp_path / 'out').exists() else True


def test_the_largest_grid_is_checked_in_bounded_time(tmp_path):
    """Case 10: the most points a sweep takes, checked at once (linear; a progress line on stderr
    while it takes more than a second), then a duplicate point refused in one line."""
    from launch_scripts.batch.sweep import MAX_POINTS, SweepError, sweep_from_mapping
    side = int(round(MAX_POINTS ** 0.5))
    grid = {'comm_range': [float(v) for v in range(1, side + 1)], 'radio_loss': [v / side for v in range(side)]}
    t0 = time.monotonic()
    s = sweep_from_mapping({'methods': ['aepso'], 'seeds': 1, 'grid': grid}, 'grid.yaml')
    assert len(s.points) == side * side <= MAX_POINTS and time.monotonic() - t0 < SLOW
    points = [{'robots': 2}] * 2
    with pytest.raises(SweepError, match='the point robots=2 is given twice'):
        sweep_from_mapping({'methods': ['aepso'], 'seeds': 1, 'points': points}, 'points.yaml')


# ---- 11: the map's upper bound ------------------------------------------------------------------

def test_a_map_too_big_for_the_machine_is_one_line_of_the_world_node(tmp_path):
    """Case 11: before, size:=100000 area_size:=1 passed validation, then allocated 9.3 GiB."""
    helpers.require_ros2_tools()
    r = bounded(['ros2', 'run', 'world_sim', 'world', '--ros-args', '-p', 'size:=100000', '-p', 'area_size:=1'],
                tmp_path)
    rc, out, err, peak, seconds = r
    assert rc == 2 and 'Traceback' not in err and peak < BIG and seconds < SLOW, r
    lines = [x for x in err.strip().splitlines() if not x.startswith('[ros2run]')]
    assert len(lines) == 1 and 'invalid parameter size=100000' in lines[0] and 'at most size' in lines[0], err


def test_the_map_bound_says_the_limit_and_why():
    from world_sim.core import capacity
    from world_sim.core.config import WorldConfig
    capacity.check_map(500, 20, 5, available=1024)
    with pytest.raises(ValueError) as e:
        capacity.check_map(20000, 1, 5, available=1024)
    limit = int(re.search(r'at most size (\d+)', str(e.value)).group(1))
    assert capacity.map_mb(limit, 1, 5) <= 0.8 * 1024 < capacity.map_mb(limit + 1, 1, 5)
    assert '1.0 GB available' in str(e.value)
    WorldConfig().validate()   # the paper's map fits anywhere


# ---- 12: a full disk ----------------------------------------------------------------------------

FULL_DISK = '''
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))   # events (1 KB) fit, trajectories do not
from launch_scripts.swarm import SwarmSpec
from launch_scripts.engines.inprocess import run_inprocess
try:
    run_inprocess(SwarmSpec(controller='random').with_world(max_steps=3000, end_when_done=False), out_dir=sys.argv[1])
except OSError as e:
    print('failed', e.errno, e.filename == sys.argv[1])
'''


def test_a_full_disk_leaves_no_partial_run(tmp_path):
    """Case 12: a write that fails (RLIMIT_FSIZE makes write() fail with EFBIG, as a full disk with
    ENOSPC) after events.jsonl was written: before, events.jsonl was left without its summary."""
    out = tmp_path / 'run'
    out.mkdir()
    (out / 'summary.json').write_text('{"ended": "done"}')   # an older run's summary: never beside new files
    r = subprocess.run([sys.executable, '-c', FULL_DISK, str(out)], capture_output=True, text=True, timeout=120,
                       env=helpers.ros_env())
    assert r.stdout.split() == ['failed', '27', 'True'], (r.stdout, r.stderr)
    assert sorted(p.name for p in out.iterdir()) == []
