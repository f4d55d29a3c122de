"""Where the runs of a batch run: a local pool (`--jobs N`) or a dask.distributed cluster (`--scheduler`).

Every batch (train, test, paper, sweep) goes through experiment.run_batch, which hands the runs
still to do to an executor and takes back, one at a time as they end, either a finished run or a
failure line. The executor never decides what counts: run_batch counts a run only if it ended
`done` with the configuration asked for (runs.run_task), whichever executor ran it.

  LocalExecutor(jobs)       runs in this process (jobs 1) or in a pool of `jobs` spawned processes
                            (what `--jobs N` always did)
  DaskExecutor(address)     runs on a dask.distributed cluster: address 'tcp://HOST:8786' (a
                            scheduler started with `dask scheduler`, workers with `dask worker`
                            or dask-jobqueue), or 'local' for a LocalCluster of `jobs` worker
                            processes on this machine

A Dask worker runs a mission in a directory of its own (its dask local directory) and sends the
run's files back with the result; the client writes them into the batch directory, summary.json
last. So workers need only the installed workspace (no shared filesystem), and a worker killed
mid-run leaves nothing half-written in the batch: Dask gives the mission to another worker (up to
`distributed.scheduler.allowed-failures` times, 3 by default), which runs it again from the start.

dask is imported only here, and only when a DaskExecutor is made: `caepso --help`, `--jobs` batches
and the nodes never load it.
"""
import multiprocessing
import os
import shutil
import signal
import tempfile
import threading

# a run that ended otherwise than `done` (runs.RunNotFinished) or whose distributed
# processes failed (engines.ros.RunFailed): a failed run of the batch, not the batch's end


def _failures():
    from ..engines.ros import RunFailed
    from .runs import RunNotFinished
    return (RunNotFinished, RunFailed)


def attempt(args):
    """runs.run_task, with a run's failure returned as a line: (key, summary, cached, None)
    or (key, None, False, why). Any other exception (a bug, a full disk) ends the batch."""
    from .runs import run_task
    task, root = args
    try:
        return run_task((task, root)) + (None,)
    except _failures() as e:
        return task.key, None, False, str(e)


# the signals that stop a batch (Ctrl-C, and SIGTERM: cli turns it into an exception)
_STOPS = (signal.SIGINT, signal.SIGTERM)


def _ignore_sigint():
    # pool workers: Ctrl-C reaches the whole foreground group; the parent alone decides (terminate)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _spawn_pool(ctx, n):
    """A pool of n started workers; Ctrl-C or SIGTERM meanwhile acts once every worker has started.

    A spawned worker reads its start-up data from a pipe that its parent writes just after creating
    it. A signal whose handler raised in the parent in between (the user's Ctrl-C, or SIGTERM while
    a batch's next pool started) left that pipe unwritten, and the worker printed an EOFError
    traceback under the parent's clean "interrupted" line (CI saw it). So while the pool starts,
    the handlers only note the signal; then the pool is terminated and the signal raised again for
    the handler it was meant for. Only the Python handlers change: the signal mask, which the
    workers would inherit, does not, so terminate() still ends a worker at any point."""
    if threading.current_thread() is not threading.main_thread():
        return ctx.Pool(n, initializer=_ignore_sigint)   # signal handlers run in the main thread only
    held = []
    previous = {s: signal.signal(s, lambda signum, frame: held.append(signum)) for s in _STOPS}
    try:
        pool = ctx.Pool(n, initializer=_ignore_sigint)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if held:
        pool.terminate()
        pool.join()
        signal.raise_signal(held[0])
    return pool


class LocalExecutor:
    """Runs on this machine: in this process (jobs 1) or in a pool of `jobs` spawned processes."""

    def __init__(self, jobs=1):
        self.jobs = max(1, int(jobs))

    def describe(self):
        """Where the runs go, for the progress line ('2 local jobs')."""
        return f'{self.jobs} local job{"s" if self.jobs > 1 else ""}'

    def run(self, tasks, root):
        """Yields attempt()'s tuple for each task, in the order they end."""
        if self.jobs <= 1 or len(tasks) <= 1:
            for t in tasks:
                yield attempt((t, root))
            return
        pool = None
        try:
            pool = _spawn_pool(multiprocessing.get_context('spawn'), min(self.jobs, len(tasks)))
            for res in pool.imap_unordered(attempt, [(t, root) for t in tasks]):
                yield res
            pool.close()
        except BaseException:   # Ctrl-C, or the consumer stopped: the running missions go
            if pool is not None:
                pool.terminate()
            raise
        finally:
            if pool is not None:
                pool.join()

    def close(self):
        """Nothing to release (the pool ends with each batch); here so that both executors are used
        alike."""
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _pack(directory):
    """{relative path: bytes} of every file under directory (symlinks and sockets left out)."""
    files = {}
    for dirpath, _, names in os.walk(directory):
        for n in names:
            path = os.path.join(dirpath, n)
            if os.path.isfile(path) and not os.path.islink(path):
                with open(path, 'rb') as f:
                    files[os.path.relpath(path, directory)] = f.read()
    return files


def _unpack(files, out):
    """Write a run's files into out: an older summary.json goes first and the new one is written
    last, so a client stopped while writing leaves a run that is run again, never half a result."""
    from caepso_common.files import write_atomic
    os.makedirs(out, exist_ok=True)
    try:
        os.remove(os.path.join(out, 'summary.json'))
    except FileNotFoundError:
        pass
    for rel in sorted(files, key=lambda r: r == 'summary.json'):
        path = os.path.normpath(os.path.join(out, rel))
        if not path.startswith(os.path.join(os.path.normpath(out), '')):
            raise ValueError(f'a worker sent a file outside its run directory: {rel!r}')
        os.makedirs(os.path.dirname(path), exist_ok=True)
        if rel == 'summary.json':
            write_atomic(path, files[rel], mode='wb')
        else:
            _write(path, files[rel])


def _write(path, data):
    with open(path, 'wb') as f:
        f.write(data)


def remote_attempt(task, knowledge=None):
    """On a Dask worker: the run in a directory of the worker's own, and its files to send back.
    knowledge: the content of the task's knowledge file, which the worker's machine may not hold
    at that path (the run's config key is of the content, not the path). Returns (key, summary or
    None, why or None, files)."""
    try:
        from distributed import get_worker
        base = get_worker().local_directory
    except (ImportError, ValueError):
        base = None
    tmp = tempfile.mkdtemp(prefix='caepso-run-', dir=base)
    try:
        if knowledge is not None:
            from dataclasses import replace
            path = os.path.join(tmp, 'knowledge.yaml')   # beside the run's folder, not sent back
            _write(path, knowledge)
            task = replace(task, spec=replace(task.spec, knowledge_file=path), knowledge_file=path)
        key, summary, _, why = attempt((task, tmp))
        out = os.path.join(tmp, task.key)
        if why is not None:
            why = why.replace(out, '{out}')   # the client's directory, filled in there
        return key, summary, why, _pack(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


HANDSHAKE_SECONDS = 10        # a scheduler sends its handshake at once on accepting a connection
HANDSHAKE_MAX_BYTES = 1 << 16  # it is some 60 bytes; a length past this is not Dask speaking


def check_dask_handshake(address, timeout=HANDSHAKE_SECONDS):
    """ValueError (one line) unless a Dask scheduler speaks at a tcp:// address: it must send, within
    timeout, the handshake every Dask comm starts with (an 8-byte length, then msgpack frames of a
    mapping with the peer's pickle protocol). Dask's client reads that length and allocates it
    unchecked: a server of another protocol (an HTTP server's first bytes read as a length) ended in
    a MemoryError of exabytes. Addresses of other schemes (tls://, ...) are left to Dask."""
    import socket
    import struct
    import time
    scheme, _, rest = address.rpartition('://')
    if scheme not in ('', 'tcp'):
        return
    host, _, port = rest.rpartition(':')
    host = host.strip('[]')
    try:
        port = int(port)
    except ValueError:
        raise ValueError(f'--scheduler {address}: not tcp://HOST:PORT') from None

    def refuse(why):
        return ValueError(f"--scheduler {address}: not a Dask scheduler ({why})")
    deadline = time.monotonic() + timeout
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            def read(n):
                data = b''
                while len(data) < n:
                    sock.settimeout(max(0.01, deadline - time.monotonic()))
                    part = sock.recv(n - len(data))
                    if not part:
                        raise refuse(f'it closed the connection after {len(data)} bytes of a handshake')
                    data += part
                return data
            try:
                (n,) = struct.unpack('<Q', read(8))
                if not 0 < n <= HANDSHAKE_MAX_BYTES:
                    raise refuse(f'its first bytes are no Dask handshake length ({n})')
                body = read(n)
            except socket.timeout:
                raise refuse(f'no Dask handshake within {timeout:g} s') from None
    except ValueError:
        raise
    except OSError as e:
        raise ValueError(f'--scheduler {address}: no Dask scheduler answers there ({e.strerror or e})') from None
    try:
        from distributed.protocol import loads
        from distributed.protocol.utils import unpack_frames
        frames, more = unpack_frames(body, partial=True)
        info = loads(frames, deserialize=False) if not more else None
    except Exception:
        info = None
    if not isinstance(info, dict) or 'pickle-protocol' not in info:
        raise refuse('its handshake does not decode')


class DaskExecutor:
    """Runs on a dask.distributed cluster: `address` tcp://HOST:PORT of a running scheduler, or
    'local' for a LocalCluster of `jobs` worker processes (one thread each: a mission is pure
    Python, threads would only share one core) on this machine."""

    def __init__(self, address, jobs=1, timeout=30):
        try:
            from distributed import Client, LocalCluster
        except ImportError as e:   # a workspace set up before dask was a requirement
            raise ValueError(f'--scheduler needs dask.distributed ({e}): run `make setup`') from None
        self.address, self.cluster = address, None
        if address == 'local':
            import logging
            self.cluster = LocalCluster(n_workers=max(1, int(jobs)), threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
        else:
            check_dask_handshake(address, min(timeout, HANDSHAKE_SECONDS))
            try:
                self.client = Client(address, timeout=timeout)
            except (OSError, TimeoutError) as e:
                raise ValueError(f'--scheduler {address}: no Dask scheduler answers there ({e})') from None

    def describe(self):
        """Where the runs go, for the progress line (the cluster and its worker count now)."""
        workers = len(self.client.scheduler_info().get('workers', {}))
        where = 'a local Dask cluster' if self.cluster else f'the Dask cluster at {self.address}'
        return f'{where} ({workers} worker{"s" if workers != 1 else ""} now)'

    def run(self, tasks, root):
        """Yields attempt()'s tuple for each task, in the order they end, run on the cluster;
        knowledge files travel with their tasks."""
        from distributed import as_completed
        from distributed.scheduler import KilledWorker
        contents = {}

        def knowledge(t):
            path = t.spec.knowledge_file
            if not path:
                return None
            if path not in contents:
                with open(path, 'rb') as f:
                    contents[path] = f.read()
            return contents[path]
        futures = {self.client.submit(remote_attempt, t, knowledge(t), pure=False,
                                      key=f'caepso-run-{t.config_key[:12]}-{i}'): t
                   for i, t in enumerate(tasks)}
        try:
            for fut in as_completed(futures):
                t = futures[fut]
                try:
                    key, summary, why, files = fut.result()
                except KilledWorker as e:
                    # the mission's workers died each time it ran (allowed-failures): it never counts
                    yield t.key, None, False, f'{t.key}: every worker that ran it died ({e})'
                    continue
                finally:
                    fut.release()
                out = os.path.join(root, t.key)
                _unpack(files, out)
                yield key, summary, False, None if why is None else why.replace('{out}', out)
        finally:
            # Ctrl-C, or the consumer stopped: what has not started never will; a mission running
            # on a worker runs to its end there, and its result is dropped
            pending = [f for f in futures if not f.done()]
            if pending:
                self.client.cancel(pending)

    def close(self):
        """Close the client, and the LocalCluster if this executor started one."""
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def make_executor(jobs=1, scheduler=None):
    """The executor of the CLI options: --scheduler ADDRESS|local (with --jobs workers), else --jobs."""
    if scheduler:
        return DaskExecutor(scheduler, jobs)
    return LocalExecutor(jobs)


def as_executor(jobs):
    """run_batch's `jobs`: an executor, or an int (a LocalExecutor of that many jobs)."""
    return jobs if hasattr(jobs, 'run') else LocalExecutor(jobs)
