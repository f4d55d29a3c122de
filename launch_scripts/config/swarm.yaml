# Parameters of a swarm, for `ros2 launch launch_scripts swarm.launch.py params_file:=...` or
# `ros2 run ... --ros-args --params-file swarm.yaml`: every world and robot parameter, with the
# value the launch uses. These are the nodes' defaults except `seed`, which is 1 here as
# `caepso run` uses (the nodes' default is 0). Change what you need; `ros2 param describe /world
# <name>` (or /robot_0/robot) explains each. [P] = stated by the paper, [C] = our interpretation
# (docs/SPEC.md). All are read-only once a node runs. With ros2 launch, the arguments given
# (robots:=3, seed:=2, output_dir:=..., ...) win over this file.
/**:
  ros__parameters:
    use_sim_time: false       # the protocol runs on steady time; stamps are sim time of the step

/world:
  ros__parameters:
    seed: 1                   # run seed: placement and every world-side draw
    size: 500                 # [P] map side, px (1 px = 1 m)
    area_size: 20             # [P] area side, px (25 x 25 areas)
    robots: 5                 # [P] robots the world waits for (ids 0..robots-1)
    # robot_types: [0, 1, 0, 1, 0]          # explicit type per id (default: from the scenario)
    # robot_start: [x0, y0, x1, y1, ...]    # explicit start poses, px (default: random from the seed)
    # (empty lists have no type in a ROS parameters file: set them only to give values)
    survivors: 15             # [P]
    obstacles: 50             # [P]
    elimination_min: 5000     # [P] survivor elimination step range
    elimination_max: 20000    # [P]
    max_steps: 20000          # [P]
    detection_radius: 5.0     # [P] px, detection and rescue
    obstacle_clearance: 0.5   # [C] a move passing closer to an obstacle is blocked
    vmax: 1.0                 # [C] px/step
    noise: illusion-sourced   # [C] illusion-sourced | illusion | illusion-recomputed | relational | random | none
    noise_a: 0.125            # [P] Eq. 7
    noise_b: 0.125            # [P] Eq. 7
    illusion_warmup: 100      # [C] noise steps before step 0
    random_noise_s: 0.25      # [C] amplitude of the random mode
    scenario: homogeneous     # [C] homogeneous | heterogeneous
    comm_range: 100.0         # [C] radio range R_c, px
    radio_loss: 0.0           # probability a delivered copy is lost
    radio_delay: 0            # extra steps before delivery
    end_when_done: true       # [C] end when no survivor is left to rescue
    mode: lockstep            # lockstep | realtime
    lockstep_timeout: 5.0     # s a step waits for a robot before holding it still
    lost_after: 10            # late steps in a row before a robot is declared lost
    gone_check_after: 1.0     # s a robot is waited for before the world checks its process is gone (0: never)
    join_timeout: 0.0         # s to wait for all robots (0: forever)
    step_duration: 0.1        # sim seconds per step on /clock
    realtime_rate: 50.0       # steps/s in realtime mode
    publish_period: 10        # steps between /world/area_credits
    status_period: 100        # steps between /world/status
    executor: events          # events | single
    output_dir: ''            # summary.json, events.jsonl, trajectories.npz ('' = none)
    robot_config_key: ''      # key every robot must join with ('' = not checked; the launchers set it)
    wait_for_recorder: ''     # recorder node to wait for before step 0 (record:=true sets /caepso_recorder)

/**/robot:        # every robot node (/robot_<id>/robot); rcl wildcards are whole names: * one, ** any
  ros__parameters:
    controller: caepso        # random | linear | pso | aepso | caepso
    robot_type: -1            # -1: the world assigns it from the scenario
    knowledge_file: ''        # past knowledge (CAEPSO). Launch: '' = the bundled file, none = without; a node alone: '' = without
    seed: 1                   # must equal the world's seed
    swarm_size: 5             # must equal the world's robots
    # the world's geometry: the launchers give every robot the world's values (WORLD_DERIVED),
    # whatever is written here; a node started by hand must be given them (README)
    size: 500                 # Map side in px; must equal the world's.
    area_size: 20             # Area side in px; must equal the world's.
    vmax: 1.0                 # Speed limit, px/step [C 1].
    max_steps: 20000          # Steps of a run (Eq. 2 maxiter) [P 20000].
    detection_radius: 5.0     # Detection radius, px [P 5].
    obstacle_clearance: 0.5   # A move passing closer than this (px) to an obstacle is blocked; the world's value [C 0.5].
    # controller (caepso_ros/core/params.py; [P] paper, [C] our reading)
    w1: 0.2                   # [P] Eq. 2 (as printed: w rises from w1 to w2)
    w2: 1.0                   # [P]
    c1: 0.5                   # [P]
    c2: 2.5                   # [P]
    random_initial_velocity: true  # Basic PSO starts with V(0) ~ U(-vmax, vmax) per axis (false: V(0) = 0, which never moves) [C true].
    reward_rescue: 10.0       # Reward per survivor rescued [C 10].
    reward_positive: 1.0      # Reward per step inside a positive-credit area [C 1].
    punish_idle: 1.0          # Punishment per step once idle for t_idle steps [C 1].
    punish_collision: 5.0     # Punishment per collision [C 5].
    t_idle: 100               # [C] steps without a find before the idle punishment
    t_suspend: 100            # [C] steps without a find before a relocation
    punish_suspend: 1.0       # One-off punishment of a suspend relocation [C 1].
    suspend_per_area: false   # Suspend counter counts only steps exploiting the current area (else: since the last find) [C false].
    boundary_margin: 10.0     # Distance to the border (px) that triggers the boundary condition [C 10].
    boundary_steps: 25        # Steps a boundary relocation keeps its heading [C 25].
    boundary_angle_deg: 45.0  # Max angle (deg) between the relocation heading and the centre [C 45].
    suspend_relocation_random: false  # A suspend relocation takes a uniformly random heading (false: towards the middle, as the boundary condition) [C false].
    boundary_free_only: true  # Boundary condition only for free-heading motion, not for exploiting or travelling [C true].
    observe_fraction: 0.95    # Share of an area's free pixels seen to count it observed [C 0.95].
    coverage_radius: 4.25     # Pixels within this radius (px) of the robot count as seen [C 4.25].
    t_leave: 100              # Steps of exploitation between leave-force cuts [C 100].
    leave_cut: 0.1            # Leave-force cut of an area's mask value [P 0.10].
    beta: 1.0                 # [C] weight of past knowledge
    use_knowledge: true       # CAEPSO uses the past knowledge file when one is given.
    suspend_on_observation: true  # CAEPSO: an area fully mapped counts as progress for the suspend factor [C true].
    share_period: 10          # [C] steps between knowledge broadcasts
    help_max_hops: 3          # A help request is forwarded while hops < this [C 3].
    help_resend: 50           # Steps between re-sends of an unanswered help request [C 50].
    help_deadline: 1000       # A help request expires this many steps after it is made [C 1000].
    help_ack_on_evidence: true  # Acknowledge help unless rescuing a detected survivor or unable to reach the target by the deadline (false: unless exploiting) [C true].
    stagnation_speed: 0.001   # An Eq. 6 velocity below this (px/step) is a stall [C 0.001].
    tie_tolerance: 1.0e-09    # Credits closer than this are ties [C 1e-9].
    choice_ties_random: false # Area-choice ties left after the known elimination time go to a random direction (else the lowest number) [C false].
    leave_force: true         # Ablation switch: CAEPSO leave force on (SPEC 4.3 d).
    speculation: true         # Ablation switch: CAEPSO speculation on (SPEC 4.3 c).
    help_enabled: true        # Ablation switch: the robot makes help requests (SPEC 4.2 e).
    random_heading_period: 50 # Random baseline: steps between new headings [C 50].
    lane_spacing: 10.0        # Linear baseline: px between sweep lanes [C 10].
    # node: what it publishes for people, and its limits
    inbox_timeout: 5.0        # s to wait for announced inbox messages
    mask_period: 50           # steps between mask OccupancyGrid messages
    path_period: 10           # steps between path poses
    state_period: 10          # steps between /robot_<i>/state messages
    path_length: 2000         # poses kept in the published path
    mask_scale: 0.0           # mask value shown as 100 on the mask grid (0: the current maximum)
    rejoin_after: 2.0         # s without an observation before the robot re-sends its join
    inbox_limit: 16           # inbox messages kept per sender and delivery step
    inbox_buffer: 4096        # inbox messages held for steps not yet decided, all senders
    step_duration: 0.1        # sim seconds per step, the world's (the launchers pass it)
    executor: events          # events | single
