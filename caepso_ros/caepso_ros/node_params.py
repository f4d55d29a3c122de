"""The robot nodes' own parameters (not their controller's, which are core.params.ControllerParams).

One field each, documented once (fielddoc.doc): the node declares them with
caepso_common.ros_params.declare_dataclass, so `ros2 param describe /robot_0/robot NAME` shows the
text written here. Pure: no rclpy.
"""
import math
import re
from dataclasses import dataclass

from caepso_common.fielddoc import doc

from .core.registry import CONTROLLERS

EXECUTORS = ('events', 'single')
EXECUTOR_DOC = 'Executor: events (fast) or single.'


@dataclass(frozen=True)
class RobotNodeParams:
    """How one robot node joins, waits, publishes and is spun; validate() names a bad one in one line."""

    robot_id: int = doc(-1, 'Robot id, 0..swarm_size-1: given alone it puts the node in /robot_<id>; -1 takes it '
                            'from the namespace /robot_<id>; both given must agree.')
    controller: str = doc('caepso', 'Controller: ' + ', '.join(CONTROLLERS) + '.')
    robot_type: int = doc(-1, 'Robot type it declares when joining: -1 takes the type the world gives it '
                              '(its scenario or robot_types); another value must be that type, or the world '
                              'refuses the join.', low=-1)
    knowledge_file: str = doc('', 'Past-knowledge YAML of an AEPSO training phase (CAEPSO); "" for none.')
    inbox_timeout: float = doc(5.0, 'Seconds to wait for announced inbox messages before deciding without them.',
                               low=0.0)
    mask_period: int = doc(50, 'Steps between mask (OccupancyGrid) publications (>= 1).', low=1)
    state_period: int = doc(10, 'Steps between state messages (>= 1).', low=1)
    path_period: int = doc(10, 'Steps between poses added to the path; it is published every 10 additions.', low=1)
    path_length: int = doc(2000, 'Poses kept in the published path (>= 1).', low=1)
    executor: str = doc('events', EXECUTOR_DOC)
    rejoin_after: float = doc(2.0, 'Seconds without a new observation after which the robot re-sends its join '
                                   '(the world rejoins it, or a restarted world starts a new run with it) (> 0).',
                              low=0.0)
    inbox_limit: int = doc(16, 'Inbox messages kept per sender and delivery step; more are dropped and counted '
                               '(an honest sender sends at most 2 a step) (>= 1).', low=1)
    inbox_buffer: int = doc(4096, 'Inbox messages held for steps not yet decided, all senders; more are dropped '
                                  'and counted (>= 1).', low=1)
    step_duration: float = doc(0.1, 'Sim seconds per step, the world\'s step_duration: stamps of what the robot '
                                    'publishes (> 0).', low=0.0)
    mask_scale: float = doc(0.0, 'Mask value shown as 100 on the mask grid: 0 = the current maximum; > 0 a fixed '
                                 'scale (values above it are shown as 100).', low=0.0)
    stay_up: bool = doc(False, 'Stay up when the world ends a run and take part in its next one (a world that '
                               'runs missions by action, missions:=action); false: exit at the end of the run.')

    def validate(self):
        """self, or ValueError('invalid parameter NAME=VALUE...'); robot_id is checked against the
        swarm by check_robot_id, which needs the controller's swarm_size."""
        if self.controller not in CONTROLLERS:
            raise ValueError(f'invalid parameter controller={self.controller!r}: '
                             f'must be one of {", ".join(CONTROLLERS)}')
        for ok, name in ((self.inbox_timeout > 0, 'inbox_timeout'), (self.mask_period >= 1, 'mask_period'),
                         (math.isfinite(self.rejoin_after) and self.rejoin_after > 0, 'rejoin_after'),
                         (self.inbox_limit >= 1, 'inbox_limit'), (self.inbox_buffer >= 1, 'inbox_buffer'),
                         (math.isfinite(self.mask_scale) and self.mask_scale >= 0, 'mask_scale'),
                         (math.isfinite(self.step_duration) and self.step_duration > 0, 'step_duration'),
                         (self.state_period >= 1, 'state_period'),
                         (self.path_period >= 1, 'path_period'), (self.path_length >= 1, 'path_length'),
                         (self.executor in EXECUTORS, 'executor')):
            if not ok:
                raise ValueError(f'invalid parameter {name}={getattr(self, name)!r}')
        return self

    def check_robot_id(self, swarm_size):
        """self, or ValueError when robot_id is not one of the swarm's ids 0..swarm_size-1."""
        if not 0 <= self.robot_id < swarm_size:
            raise ValueError(f'invalid parameter robot_id={self.robot_id}: must be in 0..{swarm_size - 1}')
        return self

    @property
    def step_ns(self):
        """Nanoseconds per step, for stamps only: the world owns /clock."""
        return int(round(self.step_duration * 1e9))


@dataclass(frozen=True)
class RobotsHostParams:
    """The `robots` executable's own parameters: which robots one process hosts, and how it spins them."""

    robot_ids: tuple = doc((0,), 'Ids of the robots this process hosts, each in namespace /robot_<id>.')
    executor: str = doc('events', EXECUTOR_DOC)

    def validate(self):
        """self, or ValueError: the ids must be distinct and >= 0, the executor one of EXECUTORS."""
        ids = list(self.robot_ids)
        if not ids or len(set(ids)) != len(ids) or any(i < 0 for i in ids):
            raise ValueError(f'invalid parameter robot_ids={ids!r}: distinct ids >= 0')
        if self.executor not in EXECUTORS:
            raise ValueError(f'invalid parameter executor={self.executor!r}')
        return self


_ROBOT_NS = re.compile(r'^/robot_(0|[1-9][0-9]{0,8})$')


def resolve_robot_id(namespace, robot_id):
    """(robot id, namespace) of a robot node by the one rule for its id: the namespace /robot_<id>
    alone gives the id, robot_id alone gives the namespace, both must agree; ValueError (one line)
    otherwise. Why one rule: the world talks to robot i on /robot_<i>/ only, and a robot whose two
    ids disagree would join for ever under one and be dropped under the other."""
    hit = _ROBOT_NS.match(namespace or '/')
    if robot_id < -1:
        raise ValueError(f'invalid parameter robot_id={robot_id}: a robot id >= 0, or -1 to take it from the '
                         f'namespace /robot_<id>')
    if namespace in ('', '/', None):
        if robot_id < 0:
            raise ValueError('no robot id: give -p robot_id:=N or the namespace -r __ns:=/robot_N')
        return robot_id, f'/robot_{robot_id}'
    if not hit:
        raise ValueError(f'namespace {namespace} is not /robot_<id>: the world talks to robot N on /robot_N only '
                         f'(give -r __ns:=/robot_N or -p robot_id:=N alone)')
    from_ns = int(hit.group(1))
    if robot_id >= 0 and robot_id != from_ns:
        raise ValueError(f'namespace {namespace} and robot_id {robot_id} disagree: give one of them '
                         f'(-r __ns:=/robot_N or -p robot_id:=N)')
    return from_ns, namespace
