"""Robot-side parameters of every controller, with their SPEC defaults and validation.

Tags as in SPEC.md: [P] stated by the paper, [C] our interpretation where it is silent. Every [C]
value is a field here, so a reader who has the 2010 paper can change it without touching code.
Fields hold only bool/int/float so that the robot node can declare each one as a ROS parameter;
`validate()` raises ValueError("invalid parameter NAME=VALUE: why"), one line, which the nodes and
the CLI print as is.
"""
import math
from dataclasses import dataclass, fields, replace

from caepso_common.fielddoc import doc
from caepso_common.geometry import OnGrid, robot_field


SUSPEND_RELOCATIONS = ('text', 'centre', 'random')
PSO_FITNESSES = ('window', 'area', 'reward')


@dataclass(frozen=True)
class ControllerParams(OnGrid):
    """Every parameter of a robot's controller, with its default and where it comes from ([P]
    paper, [C] this project's choice); one object per robot, checked by validate()."""
    # -- geometry, the world's (caepso_common.geometry: the launchers copy it) -----------------
    size: int = robot_field('size')
    area_size: int = robot_field('area_size')
    vmax: float = robot_field('vmax')
    max_steps: int = robot_field('max_steps')
    detection_radius: float = robot_field('detection_radius')
    swarm_size: int = doc(5, 'Robots in the swarm (ids 0..swarm_size-1): linear strips, id checks.')
    # -- PSO, Eq. 1 and 2 (as printed: w rises from w1 to w2) ----------------------------------
    # [C] basic PSO starts with V(0) ~ U(-vmax, vmax) per axis, seeded per robot (the standard PSO
    # start); False (ablation): V(0) = 0, with which p = g = x keep every term of Eq. 1 at 0 until
    # the robot perceives an area better than its own (SPEC 4.1)
    random_initial_velocity: bool = doc(True, 'Basic PSO starts with V(0) ~ U(-vmax, vmax) per axis (false: V(0) = 0,'
                                              ' still until a perceived area beats its own) [C true].')
    # [C] basic PSO's fitness (SPEC 4.1): window, the perceived credit plus the step's value of
    # every position the robot evaluates, its own and the centres of the window areas it perceives,
    # so p climbs the credit landscape it sees and stops at a local top; area (ablation): its own
    # position only, the newer winning ties, which moves p only as far as the robot drifts; reward
    # (ablation, the first version): the step's value alone, first on ties, flat almost everywhere
    pso_fitness: str = doc('window', 'Basic PSO fitness: window (own area and the perceived window areas, '
                                     'credit plus reward), area (own area only) or reward (the step '
                                     'reward alone) [C window].')
    w1: float = doc(0.2, 'Eq. 2 initial inertia weight [P 0.2].')
    w2: float = doc(1.0, 'Eq. 2 final inertia weight [P 1.0].')
    c1: float = doc(0.5, 'Cognitive acceleration coefficient [P 0.5].')
    c2: float = doc(2.5, 'Social acceleration coefficient [P 2.5].')
    # -- credit assignment (SPEC 4.2 c) ----------------------------------------------------------
    reward_rescue: float = doc(10.0, 'Reward per survivor rescued [C 10].')
    reward_positive: float = doc(1.0, 'Reward per step inside a positive-credit area [C 1].')
    punish_idle: float = doc(1.0, 'Punishment per step once idle for t_idle steps [C 1].')
    punish_collision: float = doc(5.0, 'Punishment per collision [C 5].')
    # [C] idle steps before the idle punishment (and, CAEPSO, exploiting steps without a find = low
    # performance)
    t_idle: int = doc(100, 'Steps without finding a survivor before the idle punishment [C 100].')
    # -- suspend factor and boundary condition (SPEC 4.2 f, g) ---------------------------------
    t_suspend: int = doc(100, 'Steps without finding a survivor before a suspend relocation [C 100].')
    punish_suspend: float = doc(1.0, 'One-off punishment of a suspend relocation [C 1].')
    # [C] False (SPEC 4.2 c, g): the suspend counter counts the steps since the last find or
    # relocation; True: only the steps spent exploiting the current area without a find (reset on
    # entering an area)
    suspend_per_area: bool = doc(False, 'Suspend counter counts only steps exploiting the current area (else: since '
                                        'the last find) [C false].')
    boundary_margin: float = doc(10.0, 'Distance to the border (px) that triggers the boundary condition [C 10].')
    boundary_steps: int = doc(25, 'Steps a boundary relocation keeps its heading [C 25].')
    boundary_angle_deg: float = doc(45.0, 'Max angle (deg) between the relocation heading and the centre [C 45].')
    # [C] how a suspend relocates (SPEC 4.2 g). 'text', the paper's words: the boundary condition is
    # for robots "too close to the boundary", which relocate "somewhere in the middle ... by
    # selecting an ad hoc direction", and the heuristic "solves the lack of diversity": a suspended
    # robot near the border heads for the middle, an interior one takes a seeded random heading.
    # 'centre': every suspend heads for the middle (ablation: it bunches idle robots); 'random':
    # every suspend takes a random heading (ablation)
    suspend_relocation: str = doc('text', 'How a suspend relocates: text (near the border towards the middle, '
                                          'elsewhere a random heading), centre or random [C text].')
    # [C] the boundary condition applies to free-heading motion only (random exploration, PSO
    # drift), not to a robot that exploits an edge area or travels to a chosen one
    boundary_free_only: bool = doc(True, 'Boundary condition only for free-heading motion, not for exploiting or '
                                         'travelling [C true].')
    # -- CAEPSO (SPEC 4.3) -----------------------------------------------------------------------
    observe_fraction: float = doc(0.95, 'Share of an area\'s free pixels seen to count it observed [C 0.95].')
    # [C] pixels counted as seen: within this radius of the robot's rounded position;
    # detection_radius - 0.75 so a pixel counted seen was truly within detection range
    coverage_radius: float = doc(4.25, 'Pixels within this radius (px) of the robot count as seen [C 4.25].')
    t_leave: int = doc(100, 'Steps of exploitation between leave-force cuts [C 100].')
    leave_cut: float = doc(0.10, 'Leave-force cut of an area\'s mask value [P 0.10].')
    beta: float = doc(1.0, 'Weight of past knowledge in the direction score [C 1].')
    use_knowledge: bool = doc(True, 'CAEPSO uses the past knowledge file when one is given.')
    # [C] CAEPSO: a self-observation (an area fully mapped) counts as progress for the suspend
    # factor
    suspend_on_observation: bool = doc(True, 'CAEPSO: an area fully mapped counts as progress for the suspend factor '
                                             '[C true].')
    # -- communication and help (SPEC 4.2 d, e; DESIGN.md protocols) ---------------------------
    share_period: int = doc(10, 'Steps between knowledge broadcasts [C 10].')
    help_max_hops: int = doc(3, 'A help request is forwarded while hops < this [C 3].')
    help_resend: int = doc(50, 'Steps between re-sends of an unanswered help request [C 50].')
    # [C] a request expires this many steps after it is made (sooner if the survivor's known
    # elimination is sooner)
    help_deadline: int = doc(1000, 'A help request expires this many steps after it is made [C 1000].')
    # [C] a capable receiver acknowledges unless it detects a survivor of its own to rescue or
    # cannot reach the target by the deadline; False (a literal reading of SPEC, an ablation): unless
    # it is exploiting an area (SPEC 4.2 e)
    help_ack_on_evidence: bool = doc(True, 'Acknowledge help unless rescuing a detected survivor or unable to reach '
                                           'the target by the deadline (false: unless exploiting) [C true].')
    # -- motion details ---------------------------------------------------------------------------
    # [C] a move passing closer than this to an obstacle is blocked (the world's, in the geometry group)
    obstacle_clearance: float = robot_field('obstacle_clearance')
    stagnation_speed: float = doc(1e-3, 'An Eq. 6 velocity below this (px/step) is a stall [C 0.001].')
    tie_tolerance: float = doc(1e-9, 'Credits closer than this are ties [C 1e-9].')
    # [C] area-choice ties left after the elimination time go to a random tied direction instead of
    # the lowest number (SPEC 4.2 b: lowest number)
    choice_ties_random: bool = doc(False, 'Area-choice ties left after the known elimination time go to a random '
                                          'direction (else the lowest number) [C false].')
    # -- ablation switches (the report's "CAEPSO minus one heuristic"; all on = the method) -------
    leave_force: bool = doc(True, 'Ablation switch: CAEPSO leave force on (SPEC 4.3 d).')
    speculation: bool = doc(True, 'Ablation switch: CAEPSO speculation on (SPEC 4.3 c).')
    help_enabled: bool = doc(True, 'Ablation switch: the robot makes help requests (SPEC 4.2 e).')
    # -- baselines (SPEC 4.6) ---------------------------------------------------------------------
    random_heading_period: int = doc(50, 'Random baseline: steps between new headings [C 50].')
    lane_spacing: float = doc(10.0, 'Linear baseline: px between sweep lanes [C 10].')
    # -- the oracle reference (SPEC 4.7): what only it is given, the noise model and the scenario --
    oracle_decoder: str = doc('inverse', 'Oracle: how it scores areas from the step-0 map: inverse (solve Eq. 7 '
                                         'with the nominal constants) or ring (a matched filter of the ring).')
    oracle_noise: str = doc('illusion-uncertain', 'Oracle: the noise mode of the run.')
    oracle_noise_a: float = doc(0.125, 'Oracle: the nominal Eq. 7 weight a of the run.')
    oracle_noise_b: float = doc(0.125, 'Oracle: the nominal Eq. 7 weight b of the run.')
    oracle_warmup: int = doc(100, 'Oracle: the noise steps run before step 0.')
    oracle_type_count: int = doc(1, 'Oracle: robot types of the scenario (robot i has type i mod this).')
    oracle_survivors: int = doc(15, 'Oracle: survivors placed (the ring decoder\'s number of targets).')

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
            elif isinstance(f.default, str):
                need(isinstance(v, str), f.name, 'must be a string')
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
        need(self.suspend_relocation in SUSPEND_RELOCATIONS, 'suspend_relocation',
             f'must be one of {", ".join(SUSPEND_RELOCATIONS)}')
        need(self.pso_fitness in PSO_FITNESSES, 'pso_fitness', f'must be one of {", ".join(PSO_FITNESSES)}')
        need(self.oracle_decoder in ('inverse', 'ring'), 'oracle_decoder', 'must be inverse or ring')
        for name in ('oracle_noise_a', 'oracle_noise_b', 'oracle_warmup', 'oracle_survivors'):
            need(getattr(self, name) >= 0, name, 'must be >= 0')
        need(self.oracle_type_count >= 1, 'oracle_type_count', 'must be >= 1')
        return self

    def with_(self, **changes):
        """A copy with these fields changed (dataclasses.replace), for ablations and tests."""
        return replace(self, **changes)

    def as_params(self):
        """name=value lines (provenance)."""
        return [f'{f.name}={getattr(self, f.name)}' for f in fields(self)]
