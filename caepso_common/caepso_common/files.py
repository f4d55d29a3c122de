"""Atomic file writes: a reader sees the old file or the whole new one, never a partial one.

Every file the project writes for another process or a later run to read (a run's summary and
events, a batch's reports, a knowledge file) goes through here. The data goes to a temporary file
in the same folder, which is then renamed over the target; a write that fails (a full disk) or is
interrupted (Ctrl-C, SIGTERM turned into an exception) removes its temporary file.

  write_atomic(path, data, mode)   fsynced, temporary file named path.tmp-PID
  write_text_atomic(path, text)    a knowledge file: a hidden temporary file (mkstemp), the old
                                   file's permissions kept (0644 for a new one), the folder fsynced
                                   too, so the rename itself outlives a crash of the machine
  replace_from_tmp(tmp, path, write)  the rename and the clean-up both are made of
"""
import os
import tempfile


def write_atomic(path, data, mode='w'):
    """Write data to path through a temporary file and a rename (fsynced): readers see the old file
    or the whole new one, never a partial one."""
    tmp = f'{path}.tmp-{os.getpid()}'
    replace_from_tmp(tmp, path, lambda: _write(tmp, data, mode))


def _write(tmp, data, mode):
    with open(tmp, mode) as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def replace_from_tmp(tmp, path, write):
    """write() the temporary file, then rename it to path; whatever stops it, no tmp is left."""
    try:
        write()
        os.replace(tmp, path)
    except BaseException:   # OSError (ENOSPC, EFBIG), KeyboardInterrupt, SystemExit: clean up, re-raise
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_text_atomic(path, text):
    """text (UTF-8) to path atomically: a hidden temporary file in the same folder, fsynced, given
    the old file's permissions (0644 for a new file), renamed over path, then the folder fsynced
    (best effort: not every file system allows it). OSError if the file cannot be written."""
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix='.' + os.path.basename(path) + '.', suffix='.tmp', dir=directory)

    def write():
        with os.fdopen(fd, 'w', encoding='utf-8') as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        try:
            mode = os.stat(path).st_mode & 0o777
        except OSError:
            mode = 0o644
        os.chmod(tmp, mode)

    replace_from_tmp(tmp, path, write)
    try:  # make the rename durable; best effort (not every file system allows it)
        dfd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass
