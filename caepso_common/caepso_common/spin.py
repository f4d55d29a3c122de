"""Spinning an executable's nodes until it should end, and closing them: one loop for every node.

spin_once in a loop, never executor.spin(): EventsExecutor.spin() does not return on SIGINT or
SIGTERM in this rclpy, while rclpy's signal handler shuts the context down, which ends the loop
(/work/shared/ROS2_JAZZY_ON_PIP.md, "EventsExecutor and signals"). A process that outlives its
parent keeps spinning and hangs CI, so every executable spins through here.

handle_signals() is the SIGINT/SIGTERM handler of the node executables (entry.init_or_exit
installs it before rclpy.init): during the set-up it raises KeyboardInterrupt, which ends the
set-up in one line; once set_up_done() it only notes the signal, and spin_until ends at the next
turn of its loop. A handler that raised there would raise inside whatever callback runs, which the
executor logs as FATAL, and the context would be gone before the node says how it ended.
"""
import os
import signal
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException

from . import exit_timer

_RECEIVED = []                   # signals handle_signals() took
_STATE = {'setting_up': True}


def _on_signal(signum, frame):
    _RECEIVED.append(signum)
    if _STATE['setting_up']:
        raise KeyboardInterrupt


def handle_signals():
    """SIGINT and SIGTERM: KeyboardInterrupt during the set-up, then a note spin_until ends on."""
    _STATE['setting_up'] = True
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_signal)


def set_up_done():
    """From now on a signal ends spin_until instead of raising."""
    _STATE['setting_up'] = False


def signalled():
    """Whether handle_signals() took a signal."""
    return bool(_RECEIVED)


def spin_until(executor, done=lambda: False, period=0.1, context=None):
    """Spin until done() is true, rclpy shuts down, a signal (handle_signals) or Ctrl-C; True when done()
    ended it.

    done() is asked before each spin_once (after rclpy.ok()), so it may also do the caller's work
    between two spins. KeyboardInterrupt and ExternalShutdownException are the end, not errors.
    context: the executor's rclpy context (None: the default one, which init_or_exit starts)."""
    try:
        while rclpy.ok(context=context) and not _RECEIVED:
            if done():
                return True
            try:
                executor.spin_once(timeout_sec=period)
            except RuntimeError:
                # a signal can shut the context down while the EventsExecutor is inside a callback
                # of rclpy's C++ layer, which then raises a bare RuntimeError: that is the shutdown,
                # which may complete a moment after the error (rclpy shuts down from its signal
                # handler's thread): give it that moment before taking the error for a real one
                end = time.monotonic() + 1.0
                while rclpy.ok(context=context) and time.monotonic() < end:
                    time.sleep(0.01)
                if rclpy.ok(context=context):
                    raise
                return False
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return False


def spin_for(executor, seconds, period=0.05, context=None):
    """Spin for `seconds` (or until shutdown): lets the last messages reach their subscribers
    before the publishers go (a reliable publisher that exits at once loses what was not
    acknowledged yet)."""
    end = time.monotonic() + seconds
    spin_until(executor, lambda: time.monotonic() >= end, period, context)


def ignore_signals():
    """From here on SIGINT and SIGTERM do nothing: the teardown (last lines, output, closing) is not
    cut short by the launcher's signal into a traceback; a hung teardown still gets SIGKILL."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


# Seconds the DDS teardown of a process may take before close() ends the process without it.
TEARDOWN_LIMIT_S = 15.0


def close(executor, nodes, context=None, exit_status=0):
    """Shut the executor down, destroy the nodes, then the context (try_shutdown: a signal may
    have shut it down already).

    Fast DDS 2.14 (Jazzy's) can deadlock in this teardown: the main thread waits in
    ResourceEvent::unregister_timer (a DataWriter's destructor) for the event thread, which waits
    for a lock the main thread holds (eProsima/Fast-DDS#6502, open). Here it happens now and then
    when many processes end at once, as the 51 of a 50-robot run do. Everything the process had to
    say is said and acknowledged by then, so a hung teardown must neither turn a finished run into
    a failed one nor leave the process up: after TEARDOWN_LIMIT_S an exit_timer (C, since the
    deadlocked thread holds the GIL) says so in one line and ends the process with the status it
    would have had, exit_status."""
    timer = exit_timer.arm(TEARDOWN_LIMIT_S, exit_status,
                           f'{os.path.basename(sys.argv[0])}: the DDS teardown did not end in '
                           f'{TEARDOWN_LIMIT_S:g} s (a Fast DDS deadlock, '
                           f'eProsima/Fast-DDS#6502); everything was delivered: exiting with status {exit_status} '
                           f'without it')
    try:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    finally:
        timer.cancel()
