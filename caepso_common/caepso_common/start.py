"""The first thing every console entry point runs: its module imported and its main() called, with
Ctrl-C before main() took over signals (rclpy and numpy take most of a second to import, and a
launcher's SIGINT may come then) ending the process in one line and exit 130, not a traceback of
the import machinery ("process has died [exit code -2]" under ros2 launch).

Imports nothing but the standard library, so that its own import is over at once: the packages'
executables.py modules name their targets as strings and call run().
"""
import importlib
import sys


def run(prog, target):
    """Import target ('module:function') and return what calling it returns; a KeyboardInterrupt
    that escapes (during the import, or before main() installed its handlers) is one line."""
    module, _, function = target.partition(':')
    try:
        return getattr(importlib.import_module(module), function)()
    except KeyboardInterrupt:
        print(f'{prog}: interrupted during set-up', file=sys.stderr, flush=True)
        return 130
