"""The data exchanged in one lockstep step, as plain Python (no ROS).

These are the core's own types. The world model produces Observation, controllers produce Command
and peer messages (KnowledgeShare, Help), the radio routes peer messages. ROS nodes convert them
to and from caepso_msgs one to one (caepso_common.conversions), so the in-process engine and the
distributed system run the same code on the same values.

One step t of the protocol (both engines):
  1. the world makes Observation(t) for every robot; its inbox_count is the number of peer messages
     the radio delivers for step t;
  2. every robot's controller runs step(observation, inbox) with the inbox sorted by inbox_key,
     returning a Command and its outbox messages (stamped step t, seq 0, 1, ...);
  3. the radio routes the outbox messages of step t by the robots' positions at step t; a copy is
     delivered at step t + 1 + delay;
  4. the world applies all commands at once and becomes step t + 1.
"""
from dataclasses import MISSING, dataclass, field, fields
from typing import List, Optional, Tuple

# The codes below are the .msg constants, kept as plain ints because this core imports no ROS
# package; launch_scripts/test/test_msg_constants.py fails if one differs from its generated message class.

# Behaviours (RobotCommand constants).
EXPLORE, EXPLOIT, BOUNDARY, HELP, SWEEP = 0, 1, 2, 3, 4

# Detection kinds (Detection constants).
SURVIVOR, OBSTACLE = 0, 1

# Mask cell flags (MaskCell constants, SPEC 4.3 a).
INITIAL, SELF_OBSERVATION, SELF_SPECULATION, NEIGHBOR_OBSERVATION, NEIGHBOR_SPECULATION = 0, 1, 2, 3, 4
OBSERVATION_FLAGS = (SELF_OBSERVATION, NEIGHBOR_OBSERVATION)
SPECULATION_FLAGS = (SELF_SPECULATION, NEIGHBOR_SPECULATION)

# Help message kinds (Help.REQUEST, Help.ACK).
HELP_REQUEST, HELP_ACK = 0, 1


def _fast_init(cls):
    """Give a frozen slotted dataclass an __init__ that stores the fields through their slot
    descriptors: same signature and defaults, same instances, about twice as fast.

    Why: the generated frozen __init__ calls object.__setattr__(self, 'name', value) per field;
    the world builds an Observation (19 fields) per robot per step and that was a tenth of a
    step's cost. Instances stay frozen (assignment still raises FrozenInstanceError)."""
    names, params, env = [], [], {}
    for i, f in enumerate(fields(cls)):
        if f.default_factory is not MISSING:
            return cls          # not used by the frozen types; keep the generated __init__
        env[f'_s{i}'] = getattr(cls, f.name).__set__
        if f.default is MISSING:
            params.append(f.name)
        else:
            env[f'_d{i}'] = f.default
            params.append(f'{f.name}=_d{i}')
        names.append(f.name)
    body = ''.join(f'    _s{i}(self, {n})\n' for i, n in enumerate(names))
    exec(f'def __init__(self, {", ".join(params)}):\n{body}', env)
    init = env['__init__']
    init.__qualname__ = f'{cls.__qualname__}.__init__'
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init
    return cls


@_fast_init
@dataclass(frozen=True, slots=True)
class Detection:
    """One thing a robot perceives within its detection radius: a survivor (with its type and the
    step it is eliminated unless rescued) or an obstacle."""
    kind: int            # SURVIVOR or OBSTACLE
    id: int
    x: float
    y: float
    survivor_type: int   # -1 for obstacles
    elimination_step: int = 0   # survivors: the step it is eliminated unless rescued; obstacles 0


@_fast_init
@dataclass(frozen=True, slots=True)
class Observation:
    """What one robot perceives at the start of a step (SPEC 2.5)."""
    step: int
    robot_id: int
    robot_type: int
    x: float
    y: float
    vx: float            # velocity applied in the last step
    vy: float
    area_row: int
    area_col: int
    window_credit: Tuple[float, ...]          # 25 values, grid.WINDOW_OFFSETS order; -1.0 off-map
    window_obstacle_share: Tuple[float, ...]  # 25 values; -1.0 off-map (public static map, SPEC 2.6)
    detections: Tuple[Detection, ...]
    collided: bool
    rescued_ids: Tuple[int, ...]
    inbox_count: int
    initial_map: Tuple[float, ...] = ()       # grid x grid noisy credits, row-major, at step 0 only
    done: bool = False
    rng_seed: int = 0    # this robot's own seed (rng.robot_seed), set by the world node's transport
    run_steps: int = 0   # the run's max_steps, set by the world node's transport (0: the robot's own)


@_fast_init
@dataclass(frozen=True, slots=True)
class MaskCell:
    """One area's value in a robot's mask, as shared in a KnowledgeShare; the flag says how it is
    known (observed or speculated, by the robot itself or a neighbour)."""
    index: int           # row * grid + col (grid = size / area_size)
    value: float
    flag: int


@_fast_init
@dataclass(frozen=True, slots=True)
class KnowledgeShare:
    """A robot's periodic broadcast (SPEC 4.2 d): expertness, personal best and mask cells, which
    its peers use for PSO's global best and their own masks; delivery_step is set by the radio."""
    step: int
    sender_id: int
    seq: int
    expertness: float
    best_x: float
    best_y: float
    best_fitness: float
    cells: Tuple[MaskCell, ...] = ()
    delivery_step: int = 0


@_fast_init
@dataclass(frozen=True, slots=True)
class Help:
    """A help request or its acknowledgement (SPEC 4.2 e), forwarded hop by hop; core/help.py has
    the protocol."""
    step: int
    kind: int            # HELP_REQUEST or HELP_ACK
    sender_id: int
    seq: int
    origin_id: int
    request_seq: int
    helper_id: int       # -1 in a request
    area_row: int
    area_col: int
    target_x: float
    target_y: float
    survivor_type: int   # -1: any
    deadline_step: int
    hops: int
    delivery_step: int = 0


def inbox_key(message):
    """Order in which a robot reads its inbox: independent of DDS arrival order."""
    kind = 0 if isinstance(message, KnowledgeShare) else 1
    return (message.step, kind, message.sender_id, message.seq)


@_fast_init
@dataclass(frozen=True, slots=True)
class AreaChoice:
    """The area decision a robot reports with its command (from which area, towards which neighbour
    direction, on a positive credit or not), so the world can score it against ground truth."""
    from_row: int
    from_col: int
    direction: int       # 1..8, 0 = none
    positive: bool


@dataclass(slots=True)
class Command:
    """A controller's answer to one observation."""
    step: int
    robot_id: int
    vx: float
    vy: float
    behaviour: int = EXPLORE
    target_row: int = -1
    target_col: int = -1
    area_choice: Optional[AreaChoice] = None
    reward: float = 0.0
    total_reward: float = 0.0
    total_punishment: float = 0.0
    expertness: float = 0.0
    outbox: List[object] = field(default_factory=list)  # KnowledgeShare / Help, seq in order


@_fast_init
@dataclass(frozen=True, slots=True)
class Event:
    """One world event (WorldEvent); robot_id and other_id hold kind-specific ids, see WorldEvent.msg."""
    step: int
    # kind: a WorldEvent constant's name in lower case ('rescued', 'help_ack', ...:
    # conversions.EVENT_KINDS, read from the generated class)
    kind: str
    robot_id: int = -1
    other_id: int = -1
    x: float = 0.0
    y: float = 0.0
    best_direction: int = 0
    positive: bool = False
    correct: bool = False

    def as_dict(self):
        """The event as a plain dict: one line of events.jsonl, and what past knowledge is counted
        from."""
        return {'step': self.step, 'kind': self.kind, 'robot_id': self.robot_id,
                'other_id': self.other_id, 'x': self.x, 'y': self.y,
                'best_direction': self.best_direction, 'positive': self.positive,
                'correct': self.correct}
