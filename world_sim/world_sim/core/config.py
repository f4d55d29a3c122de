"""Parameters of the world and the radio, with their SPEC defaults and validation.

[P] values come from the paper, [C] values are our interpretation (SPEC.md); every one is a field
here so that a reader with the 2010 paper can change it without touching code. `validate()` raises
ValueError with one line naming the parameter, which the nodes and the CLI print as is.
"""
import math
from dataclasses import dataclass, fields, replace
from typing import Tuple

from caepso_common.fielddoc import doc
from caepso_common.geometry import OnGrid, world_field

from .capacity import check_map

from .noise import MODES as NOISE_MODES   # one list of the modes, where they are implemented
SCENARIOS = ('homogeneous', 'heterogeneous')
STEP_MAX = 2**31 - 1     # any step count: messages carry steps as uint32, numpy draws them as int64


@dataclass(frozen=True)
class WorldConfig(OnGrid):
    """Every parameter of the world and the radio, with its default and its source ([P] paper, [C]
    our interpretation); one frozen object per run, checked by validate()."""
    seed: int = doc(0, 'Run seed: placement and every world-side random draw derive from it (>= 0).', low=0)
    size: int = world_field('size', low=1)
    area_size: int = world_field('area_size', low=1)
    robots: int = doc(5, 'Number of robots the world waits for; ids 0..robots-1 [P 5].', low=1)
    survivors: int = doc(15, 'Survivors placed at random [P 15].', low=1)
    obstacles: int = doc(50, 'Obstacles placed at random [P 50].', low=0)
    elimination_min: int = doc(5000, 'Earliest elimination step of a survivor [P 5000].', low=0, high=STEP_MAX)
    elimination_max: int = doc(20000, 'Latest elimination step of a survivor [P 20000].', low=0, high=STEP_MAX)
    max_steps: int = world_field('max_steps', low=1, high=STEP_MAX)
    detection_radius: float = world_field('detection_radius', low=0.0)
    obstacle_clearance: float = world_field('obstacle_clearance', low=0.0)
    vmax: float = world_field('vmax', low=0.0)
    noise: str = doc('illusion-uncertain', 'Noise on area credits: ' + ', '.join(NOISE_MODES) + ' (SPEC 2).')
    noise_a: float = doc(0.125, 'Eq. 7 near-neighbour weight a [P 0.125].', low=0.0)
    noise_b: float = doc(0.125, 'Eq. 7 pack weight b [P 0.125].', low=0.0)
    illusion_warmup: int = doc(100, 'Noise steps run before step 0 [C 100].', low=0, high=STEP_MAX)
    random_noise_s: float = doc(0.25, 'Amplitude s of the random noise mode [C 0.25].', low=0.0)
    noise_weight_sigma: float = doc(0.5, 'illusion-uncertain: log-normal spread of the per-area weights a_i, b_i, '
                                         'drawn per run around a and b [C 0.5] (SPEC 2.3).', low=0.0)
    noise_fade_steps: float = doc(200.0, 'illusion-uncertain: time constant (steps) with which a gone survivor\'s '
                                         'share of the illusion fades (0: at once) [C 200].', low=0.0)
    noise_jitter_sigma: float = doc(0.25, 'illusion-uncertain: log-normal spread of the multiplicative jitter drawn '
                                          'afresh every step for every area [C 0.25].', low=0.0)
    scenario: str = doc('homogeneous', 'Robot/survivor types: homogeneous, heterogeneous [C] (SPEC 5.1).')
    robot_types: Tuple[int, ...] = doc((), 'Explicit robot types by id (empty: from the scenario).')
    robot_start: Tuple[float, ...] = doc((), 'Explicit start poses [x0, y0, x1, y1, ...] in px (empty: random from '
                                             'the seed).')
    comm_range: float = doc(100.0, 'Radio range R_c in px [C 100]: messages reach robots within it (SPEC 4.2 d).',
                            low=0.0)
    radio_loss: float = doc(0.0, 'Probability that the radio loses one delivered copy, 0..1.', low=0.0, high=1.0)
    radio_delay: int = doc(0, 'Extra steps before a message is delivered (0: next step).', low=0, high=STEP_MAX)
    end_when_done: bool = doc(True, 'End the run early when no survivor is left to rescue [C].')

    def validate(self):
        """Check every value (finite, in range, consistent with the others); returns self, or
        raises ValueError with one line naming the parameter."""
        def need(ok, name, why):
            if not ok:
                raise ValueError(f'invalid parameter {name}={getattr(self, name)!r}: {why}')
        for name in ('detection_radius', 'obstacle_clearance', 'vmax', 'noise_a', 'noise_b', 'random_noise_s',
                     'noise_weight_sigma', 'noise_fade_steps', 'noise_jitter_sigma', 'comm_range', 'radio_loss'):
            # inf passes every comparison below and fails far away (int(inf), NaN credits)
            need(math.isfinite(getattr(self, name)), name, 'must be a finite number')
        for name in ('elimination_min', 'elimination_max', 'max_steps', 'illusion_warmup', 'radio_delay'):
            need(getattr(self, name) <= STEP_MAX, name, f'must be <= {STEP_MAX} (steps are uint32 in messages)')
        need(self.seed >= 0, 'seed', 'must be >= 0')
        need(self.area_size > 0, 'area_size', 'must be > 0')
        need(self.size > 0 and self.size % self.area_size == 0, 'size', 'must be a positive multiple of area_size')
        try:   # the map's upper bound: what this machine's memory holds (capacity.check_map); the
            # robots' own share is the swarm size's bound (capacity.check), not the map's
            check_map(self.size, self.area_size)
        except ValueError as e:
            need(False, 'size', str(e))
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
        for name in ('noise_weight_sigma', 'noise_fade_steps', 'noise_jitter_sigma'):
            need(getattr(self, name) >= 0, name, 'must be >= 0')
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
