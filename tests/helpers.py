"""Helpers for tests that start ROS 2 processes: a per-run ROS environment and safe subprocesses.

Every pytest run gets its own ROS_DOMAIN_ID (so parallel runs and CI never hear each other) and
its own ROS_LOG_DIR / ROS_HOME in a temporary folder (conftest.py calls setup_session()).
Processes started with spawn() get that environment, run in their own process group, write their
output to a log file, and are ended by stop(): SIGINT, then SIGTERM, then SIGKILL, each to the
whole group, because an rclpy process may ignore a signal (EventsExecutor.spin) or livelock in
Fast DDS teardown. Whatever a test leaves running is stopped at the end of the session, and a
child whose pytest dies is killed by the kernel (PR_SET_PDEATHSIG), so no orphan survives.

    from helpers import spawn, stop, ros_env, wait_for_output

    proc = spawn([exe('world_sim', 'world'), '--ros-args', '-p', 'robots:=3'], name='world')
    wait_for_output(proc, 'ready', timeout=20)
    ...
    assert stop(proc) == 0          # the exit code (negative: killed by that signal)
    print(proc.output())            # stdout and stderr of the process
"""

from __future__ import annotations

import atexit
import ctypes
import fcntl
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Mapping, Optional, Sequence, Union

import pytest

ROOT = Path(__file__).resolve().parent.parent
INSTALL = ROOT / 'install'

# Domains handed out to test runs (0 is everybody's default; above 232 rclpy cannot start).
DOMAIN_RANGE = range(1, 102)
DOMAIN_ENV = 'CAEPSO_TEST_DOMAIN'

_session: dict = {}        # dir, env (the overrides), lock (fd of the domain lock)
_live: list = []           # every spawned Popen not yet stopped
_count = 0


# --------------------------------------------------------------------------- environment

def _lock_domain(domain: int):
    """Hold /tmp/caepso-ros-domain-<id>.lock for this run; None if another run holds it."""
    path = Path(tempfile.gettempdir()) / f'caepso-ros-domain-{domain}.lock'
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    os.ftruncate(fd, 0)
    os.write(fd, f'{os.getpid()}\n'.encode())
    return fd


def pick_domain() -> int:
    """The ROS_DOMAIN_ID of this run: $CAEPSO_TEST_DOMAIN, else a free one in 1..101.

    "Free" means that no other test run on this machine holds its lock file; the search starts at
    a place derived from the pid, so concurrent runs spread out.
    """
    wanted = os.environ.get(DOMAIN_ENV, '').strip()
    if wanted:
        domain = int(wanted)
        if not 0 <= domain <= 232:
            raise ValueError(f'{DOMAIN_ENV}={wanted}: a ROS_DOMAIN_ID is 0..232')
        _session['lock'] = _lock_domain(domain)   # taken if free; used anyway as asked
        return domain
    n = len(DOMAIN_RANGE)
    start = os.getpid() % n
    for i in range(n):
        domain = DOMAIN_RANGE[(start + i) % n]
        fd = _lock_domain(domain)
        if fd is not None:
            _session['lock'] = fd
            return domain
    return DOMAIN_RANGE[start]   # all held (101 concurrent runs?): share one


def setup_session() -> dict:
    """Make this process's ROS environment (once) and put it into os.environ; returns the overrides.

    In-process rclpy (rclpy.init in a test) reads os.environ, so it uses the same domain and log
    folder as the spawned processes.
    """
    if 'env' in _session:
        return dict(_session['env'])
    base = Path(tempfile.mkdtemp(prefix=f'caepso-test-{os.getpid()}-'))
    (base / 'ros_log').mkdir()
    (base / 'ros_home').mkdir()
    (base / 'procs').mkdir()
    env = {
        'ROS_DOMAIN_ID': str(pick_domain()),
        'ROS_LOG_DIR': str(base / 'ros_log'),
        'ROS_HOME': str(base / 'ros_home'),
        # only this machine's participants: no traffic to or from the network
        'ROS_AUTOMATIC_DISCOVERY_RANGE': os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                                        'LOCALHOST'),
        # children's output reaches their log file at once (wait_for_output), without colours
        'PYTHONUNBUFFERED': '1',
        'RCUTILS_COLORIZED_OUTPUT': '0',
    }
    _session['dir'] = base
    _session['env'] = env
    os.environ.update(env)
    atexit.register(stop_all)
    return dict(env)


def session_dir() -> Path:
    """Temporary folder of this run (ros_log/, ros_home/, procs/ with every process's log)."""
    setup_session()
    return _session['dir']


def ros_env(extra: Optional[Mapping[str, Optional[str]]] = None, **more: Optional[str]) -> dict:
    """A copy of os.environ with this run's ROS settings, then extra/more (a None value unsets)."""
    env = dict(os.environ)
    env.update(setup_session())
    for key, value in {**(extra or {}), **more}.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = str(value)
    return env


def exe(package: str, executable: str) -> str:
    """Path of an executable as `ros2 run package executable` finds it (install/<pkg>/lib/<pkg>/)."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) + [str(INSTALL / package)]:
        if prefix:
            path = Path(prefix) / 'lib' / package / executable
            if path.is_file():
                return str(path)
    raise FileNotFoundError(
        f'{executable!r} of package {package!r} is not installed (no lib/{package}/{executable} '
        f'under AMENT_PREFIX_PATH or {INSTALL / package}): run `make build`')


# --------------------------------------------------------------------------- processes

def _die_with_parent():
    """In the child before exec: the kernel sends SIGKILL if the spawning thread dies."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)   # PR_SET_PDEATHSIG
    except Exception:   # noqa: BLE001 - best effort, Linux only
        pass


def spawn(cmd: Union[str, Sequence[str]], env: Optional[Mapping[str, Optional[str]]] = None,
          name: Optional[str] = None, cwd: Union[str, Path, None] = None,
          stdin=subprocess.DEVNULL) -> subprocess.Popen:
    """Start cmd (a list, or a string split like a shell would) with ros_env(env).

    env adds to / overrides this run's ROS environment (a None value unsets). The process leads a
    new process group (stop() signals the whole group: a launcher's children too), its stdout and
    stderr go to session_dir()/procs/<name>-<n>.log (proc.log_path; proc.output() reads it), and
    it is tracked until stop(). Returns the Popen, with .name, .log_path and .output().
    """
    global _count
    argv = shlex.split(cmd) if isinstance(cmd, str) else [str(a) for a in cmd]
    if not argv:
        raise ValueError('empty command')
    _count += 1
    name = name or Path(argv[0]).name
    safe = re.sub(r'[^A-Za-z0-9_.-]+', '_', name)
    log_path = session_dir() / 'procs' / f'{safe}-{_count}.log'
    with open(log_path, 'wb') as log:
        proc = subprocess.Popen(
            argv, env=ros_env(env), cwd=cwd, stdin=stdin, stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True, preexec_fn=_die_with_parent)
    proc.name = name
    proc.log_path = log_path
    proc.output = lambda: output(proc)
    _live.append(proc)
    return proc


def spin_until(executor, cond, timeout: float = 10.0) -> bool:
    """Spin an rclpy executor (a test's own nodes) until cond() is true or timeout s passed;
    returns cond(). spin_until(executor, lambda: False, t) spins for t s."""
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return cond()


def output(proc: subprocess.Popen) -> str:
    """Everything the process wrote so far (stdout and stderr interleaved)."""
    return Path(proc.log_path).read_text(errors='replace')


def wait_for_output(proc: subprocess.Popen, pattern: str, timeout: float = 20.0,
                    regex: bool = False) -> str:
    """Wait until the process's output contains pattern (a substring, or a regex); returns it.

    Fails at once (RuntimeError with the output) if the process exits first, and on timeout.
    """
    deadline = time.monotonic() + timeout
    while True:
        text = output(proc)
        found = re.search(pattern, text) if regex else (pattern in text)
        if found:
            return found.group(0) if regex else pattern
        if proc.poll() is not None:
            raise RuntimeError(f'{proc.name} exited with {proc.returncode} before printing '
                               f'{pattern!r}; output:\n{text}')
        if time.monotonic() > deadline:
            raise RuntimeError(f'{proc.name} did not print {pattern!r} within {timeout} s; '
                               f'output:\n{text}')
        time.sleep(0.05)


def wait_subscribed(domain: int, topics: Sequence[str], procs: Sequence[subprocess.Popen],
                    timeout: float = 60.0) -> None:
    """Wait until every one of topics has a subscriber in ROS domain `domain`, as the graph shows it
    to a probe node there. For tools started before a run (`ros2 topic echo`): their CLI takes
    seconds to start under load, and a short run can be over before they listen. Fails if one of
    procs exits first, or on timeout."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(domain))
    try:
        node = rclpy.create_node('subscriber_probe', context=context)
        deadline = time.monotonic() + timeout
        while True:
            missing = [t for t in topics if node.count_subscribers(t) == 0]
            if not missing:
                break
            for p in procs:
                assert p.poll() is None, f'{p.name} exited ({p.returncode}):\n{output(p)[-2000:]}'
            assert time.monotonic() < deadline, f'no subscriber on {missing} within {timeout} s'
            time.sleep(0.1)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def _group_members(pgid: int) -> list:
    """Pids of the live (not zombie) processes of a process group, from /proc."""
    pids = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat', 'rb') as f:
                stat = f.read().decode(errors='replace')
        except OSError:
            continue
        fields = stat[stat.rfind(')') + 2:].split()   # after "pid (comm) "
        if len(fields) > 2 and fields[0] != 'Z' and int(fields[2]) == pgid:
            pids.append(int(entry))
    return pids


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _wait_group(proc: subprocess.Popen, pgid: int, timeout: float) -> bool:
    """Wait until the leader is reaped and no other member of its group is alive."""
    deadline = time.monotonic() + timeout
    while True:
        proc.poll()
        if proc.returncode is not None and not _group_members(pgid):
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.02)


def stop(proc: subprocess.Popen, grace: float = 3.0) -> int:
    """End proc and its whole process group: SIGINT, then SIGTERM, then SIGKILL.

    Each step waits up to grace seconds for every process of the group to exit. Returns the
    leader's exit code (as Popen.returncode: negative when a signal ended it). Safe to call twice
    and on a process that already exited (its group's leftovers are still ended).
    """
    pgid = proc.pid   # start_new_session: the leader's pid is the group id
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            if _wait_group(proc, pgid, 0):
                break
            _signal_group(pgid, sig)
            if _wait_group(proc, pgid, grace):
                break
        else:
            _signal_group(pgid, signal.SIGKILL)
            if not _wait_group(proc, pgid, 10.0):
                sys.stderr.write(f'helpers.stop: {getattr(proc, "name", proc.pid)} (group {pgid}) '
                                 f'survived SIGKILL: {_group_members(pgid)}\n')
        if proc.returncode is None:
            proc.wait(timeout=10.0)
    finally:
        if proc in _live:
            _live.remove(proc)
    return proc.returncode


def stop_all(grace: float = 3.0) -> list:
    """Stop every process spawned and not yet stopped (signals go out to all groups at once).

    Returns the names of those that were still running.
    """
    procs = list(_live)
    running = [p for p in procs if p.poll() is None or _group_members(p.pid)]
    for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, grace), (signal.SIGKILL, 10.0)):
        alive = [p for p in running if p.poll() is None or _group_members(p.pid)]
        if not alive:
            break
        for p in alive:
            _signal_group(p.pid, sig)
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline and any(
                p.poll() is None or _group_members(p.pid) for p in alive):
            time.sleep(0.02)
    for p in procs:
        stop(p, grace=0.5)   # reaps, and makes sure of anything left
    return [getattr(p, 'name', str(p.pid)) for p in running]


def live_processes() -> list:
    """The spawned processes not yet stopped."""
    return list(_live)


def session_daemons() -> list:
    """pids of the `ros2 daemon`s this session's commands started: a `ros2` command run without
    --no-daemon starts one in its domain, and it outlives the command and the tests. Each is found
    by its environment, which names this session's folder (ROS_LOG_DIR, ROS_HOME)."""
    base = _session.get('dir')
    return [] if base is None else daemons_naming(base)


def daemons_naming(path) -> list:
    """pids of the running `ros2 daemon`s whose environment names path."""
    mark = str(path).encode()
    pids = []
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            with open(f'/proc/{pid}/cmdline', 'rb') as f:
                if b'ros2cli.daemon.daemonize' not in f.read():
                    continue
            with open(f'/proc/{pid}/environ', 'rb') as f:
                if mark in f.read():
                    pids.append(int(pid))
        except OSError:        # it ended meanwhile, or is another user's
            continue
    return pids


def stop_session_daemons() -> list:
    """SIGTERM every daemon of session_daemons (what `ros2 daemon stop` does, for every domain the
    tests used at once); returns their pids."""
    pids = session_daemons()
    for pid in pids:
        try:
            os.kill(pid, signal.SIGTERM)
        except OSError:
            pass
    return pids


def end_session(keep_dir: bool) -> None:
    """Stop everything (the ros2 daemons the tools started too), release the domain lock, remove
    the temporary folder unless keep_dir."""
    stop_all()
    stop_session_daemons()
    fd = _session.pop('lock', None)
    if fd is not None:
        os.close(fd)
    base = _session.get('dir')
    if base is not None and not keep_dir:
        shutil.rmtree(base, ignore_errors=True)


__all__ = [
    'ROOT', 'INSTALL', 'setup_session', 'session_dir', 'pick_domain', 'ros_env', 'exe', 'spawn',
    'stop', 'stop_all', 'output', 'wait_for_output', 'live_processes', 'session_daemons',
    'daemons_naming', 'stop_session_daemons', 'end_session',
]


def caepso(*args, cwd, timeout: float = 120) -> subprocess.CompletedProcess:
    """The installed `caepso` command with these arguments, run in cwd, output captured."""
    return subprocess.run([exe('launch_scripts', 'caepso'), *map(str, args)], cwd=cwd, env=ros_env(),
                          capture_output=True, text=True, timeout=timeout)


def ok(r: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    """r, after checking it exited 0 without a traceback (the output is in the message if not)."""
    assert r.returncode == 0, f'exit {r.returncode}\nstdout:\n{r.stdout}\nstderr:\n{r.stderr}'
    assert 'Traceback' not in r.stderr
    return r


def missing_ros2_tools():
    """What is missing of the upstream ros2 command-line/launch tools, in one line (None: there)."""
    if shutil.which('ros2') is None:
        what = 'the ros2 command'
    else:
        try:
            import launch_ros  # noqa: F401
            import ros2cli  # noqa: F401
            import composition_interfaces  # noqa: F401
            return None
        except ImportError as e:
            what = f'a part of the ros2 tools ({e.name})'
    return (f'{what} is not installed: `make setup` installs the upstream ros2cli/launch tools from '
            f'../shared/ros2-upstream (or CAEPSO_ROS2_UPSTREAM=DIR), or use ROS 2 Jazzy from apt '
            f'(apt install ros-jazzy-ros2cli ros-jazzy-ros2launch), then `. ./activate`')


def require_ros2_tools():
    """Skip or fail the calling test when the upstream ros2 tools are missing.

    The one case where a test of this project may skip: a PyPI-wheels machine without
    ../shared/ros2-upstream cannot have `ros2 launch/topic/param`. The skip says in one line what
    is missing and how to get it. Under CI=true (.ci/run installs the tools, or fails itself) and
    wherever they should be, their absence is a failure, never a skip."""
    missing = missing_ros2_tools()
    if missing is None:
        return
    if os.environ.get('CI') == 'true':
        pytest.fail(f'CI: {missing}', pytrace=False)
    # where their sources are (the Makefile's UPSTREAM), `make setup` installs them: absent, they
    # are a broken set-up, not a machine without them
    upstream = os.environ.get('CAEPSO_ROS2_UPSTREAM') or str(ROOT.parent / 'shared' / 'ros2-upstream')
    if os.path.isdir(upstream):
        pytest.fail(f'{missing} (their sources are in {upstream}: run `make setup`)', pytrace=False)
    pytest.skip(missing)
