"""Starting and stopping node processes safely, and giving each run its own ROS domain.

Fast DDS can livelock in teardown (ROS2_JAZZY_ON_PIP.md), so stopping is SIGINT, then SIGTERM,
then SIGKILL after grace periods, each to the child's whole process group. Every child is
started in its own session so that a signal to the launcher does not race the orderly stop, and
gets PR_SET_PDEATHSIG so that the kernel kills it if the launcher dies without stopping it. A
launcher turns SIGTERM into an exception (sigterm_as_interrupt) so that it stops its children the
same orderly way as on Ctrl-C: the world then writes its output (ended=interrupted).
"""
import contextlib
import ctypes
import fcntl
import os
import signal
import subprocess
import tempfile
import threading
import time

from ament_index_python.packages import PackageNotFoundError, get_package_prefix

DOMAIN_MIN, DOMAIN_MAX = 1, 101   # DDS domains usable with the default port mapping (< 233)


def executable_path(package, executable):
    """The file `ros2 run <package> <executable>` runs: <prefix>/lib/<package>/<executable>."""
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise FileNotFoundError(f'package {package!r} is not installed: run `make setup` and `. ./activate`')
    path = os.path.join(prefix, 'lib', package, executable)
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'{path} is missing: run `make setup`')
    return path


def command_line(proc):
    """The command line of one swarm process: its installed executable and its --ros-args."""
    return [executable_path(proc.package, proc.executable)] + proc.ros_args()


class DomainLease:
    """Holds an exclusive lock on one ROS_DOMAIN_ID for the life of a run (parallel runs differ)."""

    def __init__(self, preferred=None):
        # the same lock files as tests/helpers.py, so a launcher never takes the domain of a test run
        lock_dir = tempfile.gettempdir()
        ids = list(range(DOMAIN_MIN, DOMAIN_MAX + 1))
        start = (preferred - DOMAIN_MIN if preferred is not None else os.getpid()) % len(ids)
        self.domain_id, self._fd = None, None
        for k in range(len(ids)):
            did = ids[(start + k) % len(ids)]
            fd = os.open(os.path.join(lock_dir, f'caepso-ros-domain-{did}.lock'), os.O_CREAT | os.O_RDWR, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            self.domain_id, self._fd = did, fd
            break
        if self.domain_id is None:
            raise RuntimeError(f'no free ROS domain id in {DOMAIN_MIN}..{DOMAIN_MAX}')

    def release(self):
        """Give the domain back (close the lock file); releasing twice is harmless."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that every `finally` (stopping the swarm) runs."""


def _raise_terminated(signum, frame):
    raise Terminated()


@contextlib.contextmanager
def sigterm_as_interrupt():
    """Within the block, SIGTERM raises Terminated (a KeyboardInterrupt) in the main thread, as
    Ctrl-C does: a launcher killed with SIGTERM then stops its children (stop_all in a finally)
    instead of dying at once. Outside the main thread (signals cannot be set there) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class StopBetweenSteps:
    """Within the block, the first SIGINT or SIGTERM only sets a flag (the in-process run ends after
    the step under way and writes its output, ended=interrupted); a second one raises at once.
    Called, the object says whether to stop (run_inprocess's should_stop)."""

    def __init__(self):
        self.signum = None

    def __call__(self):
        """Whether a signal asked the run to stop (the in-process engine's should_stop)."""
        return self.signum is not None

    def _handler(self, signum, frame):
        if self.signum is not None:
            raise self.signal_as_exception()
        self.signum = signum

    def signal_as_exception(self):
        """The exception the signal received stands for: Terminated for SIGTERM, KeyboardInterrupt
        for SIGINT (exit 143 or 130)."""
        return Terminated() if self.signum == signal.SIGTERM else KeyboardInterrupt()

    def __enter__(self):
        self._old = None
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc):
        for s, h in (self._old or {}).items():
            signal.signal(s, h)
        return False


def _die_with_parent():
    """In the child: the kernel SIGKILLs it when the launcher dies, so no node outlives it."""
    try:
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:  # Linux only; best effort
        pass


def start(cmd, env, log_path=None):
    """Start a swarm process in its own session, output to log_path, ended with its parent (never
    an orphan)."""
    out = open(log_path, 'wb') if log_path else subprocess.DEVNULL
    try:
        return subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True,
                                preexec_fn=_die_with_parent)
    finally:
        if log_path:
            out.close()


def _signal_group(proc, sig):
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def stop_all(procs, grace=3.0):
    """Stop processes: SIGINT, then SIGTERM, then SIGKILL, waiting `grace` seconds between."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        alive = [p for p in procs if p.poll() is None]
        if not alive:
            break
        for p in alive:
            _signal_group(p, sig)
        end = time.monotonic() + grace
        while time.monotonic() < end and any(p.poll() is None for p in alive):
            time.sleep(0.05)
    for p in procs:
        # the group may hold grandchildren even after the leader ended
        _signal_group(p, signal.SIGKILL)
        try:
            p.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            pass
