"""What a swarm run is, and the processes that make it: defined once.

A `SwarmSpec` holds the world configuration, the controller of each robot, the robot-side
parameters and the knowledge file. `process_list(spec)` turns it into the processes of the
distributed system (one world; one robot per id, or robots_per_process robot nodes per
process). The ROS launch file (launch/swarm.launch.py)
and the project's own launcher (engines/ros.py) both read this list, so they cannot drift apart.
"""
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Tuple

from caepso_common import geometry, joinkey
from world_sim.core.config import WorldConfig
from world_sim.core.swarm_step import STEP_MODES

from caepso_ros.core.params import ControllerParams
from caepso_ros.core.registry import CONTROLLERS, given_of_world


@dataclass(frozen=True)
class ProcessSpec:
    """One node process: `ros2 run <package> <executable>` with a namespace and parameters."""
    name: str
    package: str
    executable: str
    namespace: str = ''
    parameters: Tuple[Tuple[str, object], ...] = ()

    def ros_args(self):
        """The --ros-args part of the command line, as `ros2 run` would receive it."""
        args = ['--ros-args']
        if self.namespace:
            args += ['-r', f'__ns:={self.namespace}']
        for k, v in self.parameters:
            # ROS reads a -p value as YAML: `name:=` alone would not be the empty string
            args += ['-p', f'{k}:=' + (joinkey.fmt(v) or "''")]
        return args


SEED_MAX = 2 ** 63 - 1   # a seed is a ROS int64 parameter for the ros engine: one rule for both engines


@dataclass(frozen=True)
class SwarmSpec:
    """A whole swarm to run: the world, the controller and its knowledge, robot overrides, the mode
    and node-only world parameters; both engines and the launch file start from it."""
    world: WorldConfig = field(default_factory=WorldConfig)
    controller: str = 'caepso'
    knowledge_file: str = ''
    robot_overrides: Tuple[Tuple[str, object], ...] = ()   # extra ControllerParams values
    mode: str = 'lockstep'
    world_extra: Tuple[Tuple[str, object], ...] = ()      # node-only world params (timeouts, ...)
    robot_extra: Tuple[Tuple[str, object], ...] = ()      # node-only robot params (inbox_limit, ...)
    robots_per_process: int = 1   # > 1: `robots` processes hosting that many robot nodes each

    def validate(self):
        """Check the world, the controller, the mode and the overrides; returns self, or raises
        ValueError with one line naming what is wrong."""
        self.world.validate()
        if self.world.seed > SEED_MAX:   # the ros engine passes it as an int64 parameter: one rule for both
            raise ValueError(f'invalid parameter seed={self.world.seed}: must be <= {SEED_MAX} (a ROS int64 parameter)')
        if self.controller not in CONTROLLERS:
            raise ValueError(f'invalid controller {self.controller!r}: must be one of {", ".join(CONTROLLERS)}')
        if self.mode not in STEP_MODES:
            raise ValueError(f'invalid mode {self.mode!r}: must be {" or ".join(STEP_MODES)}')
        if not isinstance(self.robots_per_process, int) or self.robots_per_process < 1:
            raise ValueError(f'invalid robots_per_process {self.robots_per_process!r}: must be an integer >= 1')
        self.controller_params().validate()
        return self

    def controller_params(self):
        """Robot-side parameters: the world's geometry, what the controller is given of the world
        (registry.given_of_world) and any override."""
        base = geometry.from_world(self.world)
        # what a controller is given of the world beyond that (the oracle alone: SPEC 4.7)
        base.update(given_of_world(self.controller, self.world))
        names = {f.name for f in fields(ControllerParams)}
        unknown = sorted(k for k, _ in self.robot_overrides if k not in names)
        if unknown:
            raise ValueError(f'unknown robot parameter {unknown[0]!r}')
        base.update(dict(self.robot_overrides))
        return ControllerParams(**base)

    def with_world(self, **changes):
        """A copy with these world fields changed (another seed, a sweep point)."""
        return replace(self, world=replace(self.world, **changes))


def serving_missions(spec):
    """spec as a graph that stays up: the world serves /world/run_mission (missions:=action) and the
    robots outlive the end of each run and take part in the next (stay_up)."""
    return replace(spec, world_extra=spec.world_extra + (('missions', 'action'),),
                   robot_extra=spec.robot_extra + (('stay_up', True),))


def world_parameters(spec, output_dir=''):
    """The world node's (name, value) parameters for this spec, with its robot_config_key and, if
    given, the output directory."""
    w = spec.world
    params = [(f.name, getattr(w, f.name)) for f in fields(WorldConfig)]
    params = [(k, v) for k, v in params if v != ()]  # an empty array parameter has no type in ROS
    params += [('mode', spec.mode)] + list(spec.world_extra)
    # the key every robot must join with: a robot started with other controller parameters or
    # knowledge than this spec's is refused (caepso_common.joinkey; the robot computes the same)
    params.append(('robot_config_key', robot_config_key(spec)))
    if output_dir:
        params.append(('output_dir', output_dir))
    return tuple(params)


def robot_config_key(spec):
    """The Join.config_key of every robot of spec (robot_node computes it from its parameters)."""
    parameters = joinkey.robot_parameters(spec.controller, asdict(spec.controller_params()))
    knowledge = spec.knowledge_file if spec.controller == 'caepso' else ''
    return joinkey.config_key(parameters, joinkey.file_sha256(knowledge))


def robot_parameters(spec, robot_id=None):
    """Parameters of one robot node (robot_id None: those its process-mates share, without robot_id)."""
    p = spec.controller_params()
    params = [] if robot_id is None else [('robot_id', robot_id)]
    # no seed: the world hands each robot its own in its observations (SPEC 2.6)
    params += [('controller', spec.controller)]
    if spec.controller == 'caepso':
        # '' too: CAEPSO without past knowledge, whatever a parameters file given to the node says
        params.append(('knowledge_file', spec.knowledge_file))
    defaults = ControllerParams()
    # what the robot must share with the world always (a parameters file given to every node, as
    # the launch file does, must not make a robot disagree with the world), the rest only where
    # it differs from the defaults, so the command lines stay readable
    shared = set(geometry.FROM_WORLD)
    params += [(f.name, getattr(p, f.name)) for f in fields(ControllerParams)
               if f.name in shared or getattr(p, f.name) != getattr(defaults, f.name)]
    # the world's sim seconds per step, so that the robots' stamps agree with /clock
    params += [(k, v) for k, v in spec.world_extra if k == 'step_duration']
    params += list(spec.robot_extra)
    return tuple(params)


def process_list(spec, output_dir=''):
    """The processes of one distributed run: the world (with its radio) and the robots.

    One `robot` process per id (namespace /robot_<id>), or with spec.robots_per_process = k > 1,
    `robots` processes hosting k consecutive ids each (the last one the rest), named
    robots_<first>-<last>, without a namespace (each node puts itself into /robot_<id>).
    """
    procs = [ProcessSpec('world', 'world_sim', 'world', '', world_parameters(spec, output_dir))]
    k = spec.robots_per_process
    if k <= 1:
        for i in range(spec.world.robots):
            procs.append(ProcessSpec(f'robot_{i}', 'caepso_ros', 'robot', f'/robot_{i}', robot_parameters(spec, i)))
        return procs
    for first in range(0, spec.world.robots, k):
        ids = tuple(range(first, min(first + k, spec.world.robots)))
        procs.append(ProcessSpec(f'robots_{ids[0]}-{ids[-1]}', 'caepso_ros', 'robots', '',
                                 (('robot_ids', ids),) + robot_parameters(spec)))
    return procs


def swarm_topics():
    """Regular expression of every topic of a swarm (for `ros2 bag record -e` and `caepso record`)."""
    return r'^/(clock|world/.*|radio/.*|robot_[0-9]+/.*)$'


# The node name of `caepso record` (launch_scripts.bags.recorder); `ros2 bag record` is /rosbag2_recorder. A
# world with wait_for_recorder set to it starts step 0 only once that node subscribes every topic.
RECORDER_NODE = '/caepso_recorder'
