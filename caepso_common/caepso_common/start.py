"""The first thing every console entry point runs: its module imported and its main() called, with
Ctrl-C before main() took over signals (rclpy and numpy take most of a second to import, and a
launcher's SIGINT may come then) ending the process in one line and exit 130, not a traceback of
the import machinery ("process has died [exit code -2]" under ros2 launch).

While the module imports, a signal ends the process at once (os._exit: nothing is open yet that
would need closing): a KeyboardInterrupt raised inside the import machinery is reported as an
"Exception ignored" traceback, or cut an import lock's callback short. Then the default handlers
are back for main(), which installs its own (caepso_common.entry, the caepso CLI).

Imports nothing but the standard library, so that its own import is over at once: the packages'
executables.py modules name their targets as strings and call run().
"""
import importlib
import os
import signal
import sys


def run(prog, target):
    """Import target ('module:function') and return what calling it returns; a signal during the
    import, or a KeyboardInterrupt that escapes main(), is one line and exit 130."""
    module, _, function = target.partition(':')

    def leave(signum, frame):
        os.write(2, f'{prog}: interrupted during set-up\n'.encode())
        os._exit(130)

    previous = {sig: signal.signal(sig, leave) for sig in (signal.SIGINT, signal.SIGTERM)}
    main = getattr(importlib.import_module(module), function)
    for sig, handler in previous.items():
        signal.signal(sig, handler)
    try:
        return main()
    except KeyboardInterrupt:
        ignore_signals()
        print(f'{prog}: interrupted during set-up', file=sys.stderr, flush=True)
        return 130


def ignore_signals():
    """From here on SIGINT and SIGTERM do nothing: Ctrl-C in a terminal reaches the node and its
    launcher, which sends SIGINT again, and that second one must not cut the way out short."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
