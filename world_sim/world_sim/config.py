"""Parameters of the world and the radio, with their SPEC defaults and validation.

[P] values come from the paper, [C] values are our interpretation (SPEC.md); every one is a field
here so that a reader with the 2010 paper can change it without touching code. `validate()` raises
ValueError with one line naming the parameter, which the nodes and the CLI print as is.
"""
import math
from dataclasses import dataclass, fields, replace
from typing import Tuple

from .noise import MODES as NOISE_MODES   # one list of the modes, where they are implemented
SCENARIOS = ('homogeneous', 'heterogeneous')
STEP_MAX = 2**31 - 1     # any step count: messages carry steps as uint32, numpy draws them as int64


@dataclass(frozen=True)
class WorldConfig:
    """Every parameter of the world and the radio, with its default and its source ([P] paper, [C]
    our interpretation); one frozen object per run, checked by validate()."""
    seed: int = 0
    size: int = 500                     # [P] map side, px
    area_size: int = 20                 # [P] area side, px
    robots: int = 5                     # [P]
    survivors: int = 15                 # [P]
    obstacles: int = 50                 # [P]
    elimination_min: int = 5000         # [P] survivor elimination step range
    elimination_max: int = 20000        # [P]
    max_steps: int = 20000              # [P]
    detection_radius: float = 5.0       # [P] px
    obstacle_clearance: float = 0.5     # [C] a move passing closer than this to an obstacle is blocked
    vmax: float = 1.0                   # [C] px/step
    noise: str = 'illusion-sourced'     # [C] default mode, SPEC 2.3 (Eq. 7 with its sources tracked)
    noise_a: float = 0.125              # [P] Eq. 7
    noise_b: float = 0.125              # [P] Eq. 7
    illusion_warmup: int = 100          # [C] noise steps before step 0
    random_noise_s: float = 0.25        # [C] `random` mode amplitude
    scenario: str = 'homogeneous'       # [C] SPEC 5.1
    robot_types: Tuple[int, ...] = ()   # explicit types per robot id; () = from scenario
    robot_start: Tuple[float, ...] = ()  # explicit start x0, y0, x1, y1, ...; () = placed at random
    comm_range: float = 100.0           # [C] R_c, px (SPEC 4.2 d)
    radio_loss: float = 0.0             # probability a delivered copy is lost
    radio_delay: int = 0                # extra steps before delivery (0: next step)
    end_when_done: bool = True          # [C] end early when no survivor is left to rescue

    @property
    def grid(self):
        """Areas per side of the map (25 by default)."""
        return self.size // self.area_size

    def validate(self):
        """Check every value (finite, in range, consistent with the others); returns self, or
        raises ValueError with one line naming the parameter."""
        def need(ok, name, why):
            if not ok:
                raise ValueError(f'invalid parameter {name}={getattr(self, name)!r}: {why}')
        for name in ('detection_radius', 'obstacle_clearance', 'vmax', 'noise_a', 'noise_b', 'random_noise_s',
                     'comm_range', 'radio_loss'):
            # inf passes every comparison below and fails far away (int(inf), NaN credits)
            need(math.isfinite(getattr(self, name)), name, 'must be a finite number')
        for name in ('elimination_min', 'elimination_max', 'max_steps', 'illusion_warmup', 'radio_delay'):
            need(getattr(self, name) <= STEP_MAX, name, f'must be <= {STEP_MAX} (steps are uint32 in messages)')
        need(self.seed >= 0, 'seed', 'must be >= 0')
        need(self.area_size > 0, 'area_size', 'must be > 0')
        need(self.size > 0 and self.size % self.area_size == 0, 'size', 'must be a positive multiple of area_size')
        need(self.robots >= 1, 'robots', 'must be >= 1')
        need(self.survivors >= 1, 'survivors', 'must be >= 1')
        need(self.obstacles >= 0, 'obstacles', 'must be >= 0')
        need(self.robots + self.survivors + self.obstacles <= self.size * self.size, 'obstacles',
             'robots + survivors + obstacles exceed the free pixels')
        need(self.elimination_min >= 0, 'elimination_min', 'must be >= 0')
        need(self.elimination_max >= self.elimination_min, 'elimination_max', 'must be >= elimination_min')
        need(self.max_steps >= 1, 'max_steps', 'must be >= 1')
        need(self.detection_radius > 0, 'detection_radius', 'must be > 0')
        need(self.obstacle_clearance >= 0, 'obstacle_clearance', 'must be >= 0')
        need(self.vmax > 0, 'vmax', 'must be > 0')
        need(self.noise in NOISE_MODES, 'noise', f'must be one of {", ".join(NOISE_MODES)}')
        need(self.noise_a >= 0, 'noise_a', 'must be >= 0')
        need(self.noise_b >= 0, 'noise_b', 'must be >= 0')
        need(self.illusion_warmup >= 0, 'illusion_warmup', 'must be >= 0')
        need(self.random_noise_s >= 0, 'random_noise_s', 'must be >= 0')
        need(self.scenario in SCENARIOS, 'scenario', f'must be one of {", ".join(SCENARIOS)}')
        need(len(self.robot_types) in (0, self.robots), 'robot_types', 'must be empty or one type per robot')
        need(all(t >= 0 for t in self.robot_types), 'robot_types', 'types must be >= 0')
        need(len(self.robot_start) in (0, 2 * self.robots), 'robot_start',
             'must be empty or x, y for every robot')
        need(all(0 <= v < self.size for v in self.robot_start), 'robot_start', 'positions must be on the map')
        need(self.comm_range >= 0, 'comm_range', 'must be >= 0')
        need(0.0 <= self.radio_loss <= 1.0, 'radio_loss', 'must be in [0, 1]')
        need(self.radio_delay >= 0, 'radio_delay', 'must be >= 0')
        return self

    def types(self):
        """Type of each robot: explicit, else all 0 (homogeneous) or alternating 0, 1 (heterogeneous)."""
        if self.robot_types:
            return tuple(self.robot_types)
        if self.scenario == 'heterogeneous':
            return tuple(i % 2 for i in range(self.robots))
        return (0,) * self.robots

    def with_(self, **changes):
        """A copy with these fields changed (dataclasses.replace): a run of another seed, a sweep
        point."""
        return replace(self, **changes)

    def as_params(self):
        """name=value lines (WorldDescription.parameters, provenance)."""
        return [f'{f.name}={getattr(self, f.name)}' for f in fields(self)]
