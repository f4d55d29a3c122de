"""Robot-side parameters of every controller, with their SPEC defaults and validation.

Tags as in SPEC.md: [P] stated by the paper, [C] our interpretation where it is silent. Every [C]
value is a field here, so a reader who has the 2010 paper can change it without touching code.
Fields hold only bool/int/float so that the robot node can declare each one as a ROS parameter;
`validate()` raises ValueError("invalid parameter NAME=VALUE: why"), one line, which the nodes and
the CLI print as is.
"""
import math
from dataclasses import dataclass, fields, replace


@dataclass(frozen=True)
class ControllerParams:
    """Every parameter of a robot's controller, with its default and where it comes from ([P]
    paper, [C] this project's choice); one object per robot, checked by validate()."""
    # -- geometry, copied from the world (SwarmSpec.controller_params) -------------------------
    size: int = 500                     # [P] map side, px
    area_size: int = 20                 # [P] area side, px (25 x 25 areas on the default 500 px map)
    vmax: float = 1.0                   # [C] speed limit, px/step (SPEC 3.1)
    max_steps: int = 20000              # [P] maxiter of Eq. 2
    detection_radius: float = 5.0       # [P] px
    swarm_size: int = 5                 # [P] robots, ids 0..swarm_size-1 (linear strips, id checks)
    # -- PSO, Eq. 1 and 2 (as printed: w rises from w1 to w2) ----------------------------------
    # [C] basic PSO starts with V(0) ~ U(-vmax, vmax) per axis, seeded per robot (the standard PSO
    # start); False (ablation): V(0) = 0, with which p = g = x keep every term of Eq. 1 at 0 and the
    # swarm never moves (SPEC 4.1)
    random_initial_velocity: bool = True
    w1: float = 0.2                     # [P] initial inertia weight
    w2: float = 1.0                     # [P] final inertia weight
    c1: float = 0.5                     # [P] cognitive coefficient
    c2: float = 2.5                     # [P] social coefficient
    # -- credit assignment (SPEC 4.2 c) ----------------------------------------------------------
    reward_rescue: float = 10.0         # [C] per survivor rescued
    reward_positive: float = 1.0        # [C] per step inside a positive-credit area
    punish_idle: float = 1.0            # [C] per step once idle for t_idle steps
    punish_collision: float = 5.0       # [C] per blocked move
    # [C] idle steps before the idle punishment (and, CAEPSO, exploiting steps without a find = low
    # performance)
    t_idle: int = 100
    # -- suspend factor and boundary condition (SPEC 4.2 f, g) ---------------------------------
    t_suspend: int = 100                # [C] steps without a find before a suspend relocation
    punish_suspend: float = 1.0         # [C] one-off punishment of a suspend relocation
    # [C] False (SPEC 4.2 c, g): the suspend counter counts the steps since the last find or
    # relocation; True: only the steps spent exploiting the current area without a find (reset on
    # entering an area)
    suspend_per_area: bool = False
    boundary_margin: float = 10.0       # [C] a robot closer than this to the border (px) relocates
    boundary_steps: int = 25            # [C] steps a relocation keeps its heading at vmax
    boundary_angle_deg: float = 45.0    # [C] max angle between that heading and the map centre
    # [C] False (paper, Algorithm 2: a suspend "uses the boundary condition", whose relocation heads
    # for the middle): the suspend relocation heads within boundary_angle_deg of the centre; True: a
    # uniformly random heading (ablation, SPEC 4.2 g)
    suspend_relocation_random: bool = False
    # [C] the boundary condition applies to free-heading motion only (random exploration, PSO
    # drift), not to a robot that exploits an edge area or travels to a chosen one
    boundary_free_only: bool = True
    # -- CAEPSO (SPEC 4.3) -----------------------------------------------------------------------
    observe_fraction: float = 0.95      # [C] share of an area's free pixels seen = observed
    # [C] pixels counted as seen: within this radius of the robot's rounded position;
    # detection_radius - 0.75 so a pixel counted seen was truly within detection range
    coverage_radius: float = 4.25
    t_leave: int = 100                  # [C] exploiting steps between leave-force cuts
    leave_cut: float = 0.10             # [P] leave-force cut of the area's mask value
    beta: float = 1.0                   # [C] weight of past knowledge in the direction score
    use_knowledge: bool = True          # CAEPSO uses past knowledge when a knowledge object is given
    # [C] CAEPSO: a self-observation (an area fully mapped) counts as progress for the suspend
    # factor
    suspend_on_observation: bool = True
    # -- communication and help (SPEC 4.2 d, e; DESIGN.md protocols) ---------------------------
    share_period: int = 10              # [C] steps between knowledge broadcasts; pbest memory
    help_max_hops: int = 3              # [C] a request is forwarded while hops < this
    help_resend: int = 50               # [C] steps between re-sends of an unanswered request
    # [C] a request expires this many steps after it is made (sooner if the survivor's known
    # elimination is sooner)
    help_deadline: int = 1000
    # [C] a capable receiver acknowledges unless it detects a survivor of its own to rescue or
    # cannot reach the target by the deadline; False (the first version's rule, an ablation): unless
    # it is exploiting an area (SPEC 4.2 e)
    help_ack_on_evidence: bool = True
    # -- motion details ---------------------------------------------------------------------------
    # [C] a move passing closer than this to an obstacle is blocked (mirrors the world's
    # obstacle_clearance)
    obstacle_clearance: float = 0.5
    stagnation_speed: float = 1e-3      # [C] an Eq. 6 velocity below this (px/step) is a stall
    tie_tolerance: float = 1e-9         # [C] credits closer than this are ties
    # [C] area-choice ties left after the elimination time go to a random tied direction instead of
    # the lowest number (SPEC 4.2 b: lowest number)
    choice_ties_random: bool = False
    # -- ablation switches (the report's "CAEPSO minus one heuristic"; all on = the method) -------
    leave_force: bool = True            # CAEPSO leave force (SPEC 4.3 d)
    speculation: bool = True            # CAEPSO speculation on the perception window (SPEC 4.3 c)
    help_enabled: bool = True           # help requests are made (SPEC 4.2 e); acks and forwards stay
    # -- baselines (SPEC 4.6) ---------------------------------------------------------------------
    random_heading_period: int = 50     # [C] random walk: steps between new headings
    lane_spacing: float = 10.0          # [C] linear sweep: px between lanes

    @property
    def grid(self):
        """Areas per side of the map (25 by default)."""
        return self.size // self.area_size

    def validate(self):
        """Check every value (type, range); returns self, or raises ValueError naming the parameter
        and the rule it breaks."""
        def need(ok, name, why):
            if not ok:
                raise ValueError(f'invalid parameter {name}={getattr(self, name)!r}: {why}')

        def number(name):
            v = getattr(self, name)
            return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

        def integer(name):
            v = getattr(self, name)
            return isinstance(v, int) and not isinstance(v, bool)

        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(f.default, bool):
                need(isinstance(v, bool), f.name, 'must be true or false')
            elif isinstance(f.default, int):
                need(integer(f.name), f.name, 'must be an integer')
            else:
                need(number(f.name), f.name, 'must be a finite number')
        need(self.area_size > 0, 'area_size', 'must be > 0')
        need(self.size > 0 and self.size % self.area_size == 0, 'size',
             'must be a positive multiple of area_size')
        need(self.size // self.area_size >= 1, 'size', 'must hold at least one area')
        need(self.vmax > 0, 'vmax', 'must be > 0')
        need(self.max_steps >= 1, 'max_steps', 'must be >= 1')
        need(self.detection_radius > 0, 'detection_radius', 'must be > 0')
        need(self.swarm_size >= 1, 'swarm_size', 'must be >= 1')
        for name in ('w1', 'w2', 'c1', 'c2', 'reward_rescue', 'reward_positive', 'punish_idle',
                     'punish_collision', 'punish_suspend', 'beta', 'obstacle_clearance',
                     'stagnation_speed', 'tie_tolerance'):
            need(getattr(self, name) >= 0, name, 'must be >= 0')
        for name in ('t_idle', 't_suspend', 'boundary_steps', 't_leave', 'share_period',
                     'help_resend', 'help_deadline', 'random_heading_period'):
            need(getattr(self, name) >= 1, name, 'must be >= 1')
        need(self.help_max_hops >= 0, 'help_max_hops', 'must be >= 0')
        need(0 <= self.boundary_margin < self.size / 2, 'boundary_margin',
             'must be >= 0 and less than half the map side')
        need(0 <= self.boundary_angle_deg <= 180, 'boundary_angle_deg', 'must be in [0, 180]')
        need(0 < self.observe_fraction <= 1, 'observe_fraction', 'must be in (0, 1]')
        need(0 < self.coverage_radius <= self.detection_radius, 'coverage_radius',
             'must be in (0, detection_radius]')
        need(0 < self.leave_cut < 1, 'leave_cut', 'must be in (0, 1)')
        need(self.lane_spacing > 0, 'lane_spacing', 'must be > 0')
        return self

    def with_(self, **changes):
        """A copy with these fields changed (dataclasses.replace), for ablations and tests."""
        return replace(self, **changes)

    def as_params(self):
        """name=value lines (provenance)."""
        return [f'{f.name}={getattr(self, f.name)}' for f in fields(self)]
