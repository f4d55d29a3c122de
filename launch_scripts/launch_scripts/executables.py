"""The console entry points of launch_scripts (setup.py): each imports its module only once Ctrl-C
is handled (caepso_common.start says why)."""
from caepso_common.start import run


def caepso():
    """The `caepso` command line."""
    return run('caepso', 'launch_scripts.cli:main')


def monitor():
    """`ros2 run launch_scripts monitor`."""
    return run('monitor', 'launch_scripts.monitor:main')
