"""What every node executable does before it spins: rclpy.init, then building its node(s). Each
fails with one line on stderr and exit status 2, never a traceback (a malformed --ros-args, an
invalid parameter, an unreadable file); Ctrl-C during the set-up is one line and exit 130."""
import sys

import rclpy
from rclpy.exceptions import ParameterException


def init_or_exit(prog, args=None, **init_kwargs):
    """rclpy.init, or one line on stderr and exit 2 when it fails: a malformed --ros-args is bad
    input, not a crash with a traceback."""
    try:
        rclpy.init(args=args, **init_kwargs)
    except Exception as e:  # malformed --ros-args: rclpy's own message names the argument
        print(f'{prog}: {e}', file=sys.stderr)
        sys.exit(2)


def build_or_exit(prog, build):
    """build() (the node, or nodes); on failure one line, shutdown, exit 2. Invalid parameters and
    files (ValueError, rclpy's ParameterException) say their message, anything else its type too."""
    try:
        return build()
    except KeyboardInterrupt:   # Ctrl-C during a long set-up (a big swarm): one line, no traceback
        print(f'{prog}: interrupted during set-up', file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(130)
    except (ValueError, ParameterException) as e:
        print(f'{prog}: {e}', file=sys.stderr)
    except Exception as e:
        print(f'{prog}: {type(e).__name__}: {e}', file=sys.stderr)
    rclpy.try_shutdown()
    sys.exit(2)
