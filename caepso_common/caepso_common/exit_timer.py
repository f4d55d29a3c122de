"""A timer that ends the process with a chosen status and one line, even while the GIL is held.

spin.close() needs it: Fast DDS's teardown can deadlock inside rcl_publisher_fini, which rclpy
calls holding the GIL, so no Python thread (threading.Timer) could ever run to end the process,
and faulthandler's watchdog ends it with status 1 only. Here two POSIX timers (timer_create with
SIGEV_THREAD) have glibc's own timer thread call C functions directly: warnx(line) prints the
line on stderr, then _exit(status) ends the process. No Python code runs when they fire.

Where timer_create is missing (not glibc), arm() falls back to faulthandler: the stack of every
thread, then status 1.
"""
import ctypes
import faulthandler

CLOCK_MONOTONIC = 1
SIGEV_THREAD = 2
_LINE_BEFORE_EXIT_S = 0.2   # the line is written before the process ends


class _Sigval(ctypes.Union):
    _fields_ = [('sival_int', ctypes.c_int), ('sival_ptr', ctypes.c_void_p)]


class _Sigevent(ctypes.Structure):
    # struct sigevent of Linux: value, signo, notify, then the 48-byte union whose SIGEV_THREAD
    # member is (function, attributes)
    _fields_ = [('sigev_value', _Sigval), ('sigev_signo', ctypes.c_int), ('sigev_notify', ctypes.c_int),
                ('sigev_notify_function', ctypes.c_void_p), ('sigev_notify_attributes', ctypes.c_void_p),
                ('_pad', ctypes.c_byte * 32)]


class _Timespec(ctypes.Structure):
    _fields_ = [('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [('it_interval', _Timespec), ('it_value', _Timespec)]


class ExitTimer:
    """Armed by arm(); cancel() before the time has come disarms it."""

    def __init__(self, libc, timers, keep):
        self._libc, self._timers, self._keep = libc, timers, keep

    def cancel(self):
        """Disarm: nothing is written and the process goes on."""
        if self._libc is None:
            faulthandler.cancel_dump_traceback_later()
            return
        for timer in self._timers:
            self._libc.timer_delete(timer)
        self._timers = []


def _libc():
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        for name in ('timer_create', 'timer_settime', 'timer_delete', 'warnx', '_exit'):
            getattr(libc, name)
        return libc
    except (OSError, AttributeError):
        return None


def _start(libc, seconds, function, value):
    event = _Sigevent()
    event.sigev_notify = SIGEV_THREAD
    event.sigev_notify_function = ctypes.cast(function, ctypes.c_void_p).value
    event.sigev_value = value
    timer = ctypes.c_void_p()
    if libc.timer_create(CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(timer)) != 0:
        raise OSError(ctypes.get_errno(), 'timer_create failed')
    spec = _Itimerspec()
    spec.it_value.tv_sec = int(seconds)
    spec.it_value.tv_nsec = int(round((seconds - int(seconds)) * 1e9))
    if libc.timer_settime(timer, 0, ctypes.byref(spec), None) != 0:
        libc.timer_delete(timer)
        raise OSError(ctypes.get_errno(), 'timer_settime failed')
    return timer


def arm(seconds, status, line):
    """After `seconds`, write `line` on stderr (warnx: prefixed by the program's name) and end
    the process with `status`, whatever the process is doing then."""
    libc = _libc()
    if libc is not None:
        # the buffer must live as long as the timer: warnx reads it when it fires
        text = ctypes.create_string_buffer(line.replace('%', '%%').encode(errors='replace'))
        timers = []
        try:
            timers.append(_start(libc, seconds, libc.warnx,
                                 _Sigval(sival_ptr=ctypes.cast(text, ctypes.c_void_p).value)))
            timers.append(_start(libc, seconds + _LINE_BEFORE_EXIT_S, libc._exit, _Sigval(sival_int=status)))
            return ExitTimer(libc, timers, text)
        except OSError:
            ExitTimer(libc, timers, text).cancel()
    faulthandler.dump_traceback_later(seconds, exit=True)
    return ExitTimer(None, [], None)
