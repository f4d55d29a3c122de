"""The console entry points of world_sim (setup.py): each imports its module only once Ctrl-C is
handled (caepso_common.start says why)."""
from caepso_common.start import run


def world():
    """`ros2 run world_sim world`."""
    return run('world', 'world_sim.world_process:main')
