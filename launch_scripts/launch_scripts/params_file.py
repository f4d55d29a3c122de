"""config/swarm.yaml, written from the parameter dataclasses: every parameter is documented once, on
its field (caepso_common.fielddoc), and the file a user copies says the same as
`ros2 param describe` (launch_scripts/test/test_launch.py checks that the committed file is this output).

  python -m launch_scripts.params_file > launch_scripts/config/swarm.yaml    # after changing a field
"""
import textwrap
from dataclasses import MISSING, fields

import yaml

from caepso_common import geometry
from caepso_common.fielddoc import doc_of
from caepso_ros.core.params import ControllerParams
from caepso_ros.node_params import RobotNodeParams
from world_sim.core.config import WorldConfig
from world_sim.node_params import WorldNodeParams


RUN_SEED = 1      # the seed `caepso run` and the launch file use (the nodes' default is 0)

HEADER = f"""\
# Parameters of a swarm, for `ros2 launch launch_scripts swarm.launch.py params_file:=...` or
# `ros2 run ... --ros-args --params-file swarm.yaml`: every world and robot parameter, with its
# default, except `seed`, which is {RUN_SEED} here as `caepso run` uses (the nodes' default is 0).
# Change what you need; `ros2 param describe /world <name>` (or /robot_0/robot) says the text
# above each. [P] = stated by the paper, [C] = our interpretation (docs/SPEC.md). All are read-only
# once a node runs. With ros2 launch, the arguments given (robots:=3, seed:=2, output_dir:=...,
# ...) win over this file.
# Written by `python -m launch_scripts.params_file` from the parameter classes: edit those.
"""


def _default(f):
    return f.default if f.default is not MISSING else f.default_factory()


def _lines(cls, skip=(), note=None):
    """Each field of cls as its wrapped description (comments) and `name: value`; an empty list
    has no type in a parameters file, so it is written as a comment."""
    out = []
    for f in fields(cls):
        if f.name in skip:
            continue
        value = RUN_SEED if f.name == 'seed' else _default(f)
        text = doc_of(f) or f.name
        if note and f.name in note:
            text += ' ' + note[f.name]
        out += textwrap.wrap(text, 96, initial_indent='    # ', subsequent_indent='    # ')
        line = yaml.safe_dump({f.name: value}, default_flow_style=True, width=1000).strip()
        line = line[1:-1] if line.startswith('{') else line       # {name: value} -> name: value
        if value == ():
            # an empty list has no type in a parameters file: shown with an example, commented out
            line = f'# {f.name}: ' + ('[x0, y0, x1, y1, ...]' if 'float' in str(f.type) else '[0, 1, 0, 1, 0]')
        out.append('    ' + line)
    return out


def params_file():
    """The text of config/swarm.yaml."""
    derived = {name: '(The launchers give every robot the world\'s value.)' for name in geometry.FROM_WORLD}
    robot_notes = {'knowledge_file': '(ros2 launch and caepso run: "" = the bundled learned file, none = without.)'}
    lines = [HEADER.rstrip('\n'),
             '/**:', '  ros__parameters:',
             '    # The protocol runs on steady time; stamps are the sim time of the step.',
             '    use_sim_time: false', '',
             '/world:', '  ros__parameters:', '    # ---- the simulated world and radio (world_sim/core/config.py)']
    lines += _lines(WorldConfig)
    lines += ['    # ---- how the world node runs the protocol (world_sim/node_params.py)']
    lines += _lines(WorldNodeParams)
    lines += ['', '/**/robot:        # every robot node (/robot_<id>/robot); rcl wildcards are whole names',
              '  ros__parameters:', '    # ---- the robot node (caepso_ros/node_params.py)']
    lines += _lines(RobotNodeParams, skip=('robot_id',), note=robot_notes)
    lines += ['    # ---- its controller (caepso_ros/core/params.py)']
    lines += _lines(ControllerParams, note=derived)
    return '\n'.join(lines) + '\n'


if __name__ == '__main__':
    print(params_file(), end='')
