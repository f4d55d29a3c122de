"""What every node executable does before it spins: rclpy.init, then building its node(s). Each
fails with one line on stderr and exit status 2, never a traceback (a malformed --ros-args, an
invalid or unknown parameter, an unreadable file); Ctrl-C during the set-up is one line and exit 130.

These lines are printed, not logged: they come before any node exists (or instead of it), so
there is no /rosout to reach; from the first node on, a process speaks through its node's logger.

Signals: init_or_exit installs spin.handle_signals() before rclpy.init and starts rclpy without
its own handler. rclpy's handler shuts the context down at once, so a node that logs its end of
run afterwards gets "publisher's context is invalid", and it chains a KeyboardInterrupt into
whatever Python code runs, a subscription callback included, which the executor reports as FATAL.
With spin's handler a signal during the set-up is a KeyboardInterrupt here (one line, exit 130),
and once build_or_exit returned it is a note that spin_until ends on, between two callbacks.
"""
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from . import spin
from .ros_params import remember_argv
from .start import ignore_signals


def _interrupted(prog):
    ignore_signals()   # the launcher's own SIGINT follows the terminal's
    print(f'{prog}: interrupted during set-up', file=sys.stderr)
    rclpy.try_shutdown()
    sys.exit(130)


def init_or_exit(prog, args=None, **init_kwargs):
    """rclpy.init, or one line on stderr and exit 2 when it fails: a malformed --ros-args is bad
    input, not a crash with a traceback."""
    spin.handle_signals()
    remember_argv(args)
    init_kwargs.setdefault('signal_handler_options', SignalHandlerOptions.NO)
    try:
        rclpy.init(args=args, **init_kwargs)
    except KeyboardInterrupt:
        _interrupted(prog)
    except Exception as e:  # malformed --ros-args: rclpy's own message names the argument
        print(f'{prog}: {e}', file=sys.stderr)
        sys.exit(2)


def build_or_exit(prog, build):
    """build() (the node, or nodes); on failure one line, shutdown, exit 2. Invalid parameters and
    files (ValueError, rclpy's ParameterException) say their message, anything else its type too.
    Once it returns, a signal no longer interrupts: it ends spin_until."""
    try:
        built = build()
        spin.set_up_done()
        if spin.signalled():   # a signal between the end of build() and here
            raise KeyboardInterrupt
        return built
    except (KeyboardInterrupt, ExternalShutdownException):   # Ctrl-C during a long set-up (a big swarm)
        _interrupted(prog)
    except (ValueError, ParameterException) as e:
        print(f'{prog}: {e}', file=sys.stderr)
    except Exception as e:
        print(f'{prog}: {type(e).__name__}: {e}', file=sys.stderr)
    rclpy.try_shutdown()
    sys.exit(2)
