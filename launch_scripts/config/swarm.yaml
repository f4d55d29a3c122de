# Parameters of a swarm, for `ros2 launch launch_scripts swarm.launch.py params_file:=...` or
# `ros2 run ... --ros-args --params-file swarm.yaml`: every world and robot parameter, with its
# default, except `seed`, which is 1 here as `caepso run` uses (the nodes' default is 0).
# Change what you need; `ros2 param describe /world <name>` (or /robot_0/robot) says the text
# above each. [P] = stated by the paper, [C] = our interpretation (docs/SPEC.md). All are read-only
# once a node runs. With ros2 launch, the arguments given (robots:=3, seed:=2, output_dir:=...,
# ...) win over this file.
# Written by `python -m launch_scripts.params_file` from the parameter classes: edit those.
/**:
  ros__parameters:
    # The protocol runs on steady time; stamps are the sim time of the step.
    use_sim_time: false

/world:
  ros__parameters:
    # ---- the simulated world and radio (world_sim/core/config.py)
    # Run seed: placement and every world-side random draw derive from it (>= 0).
    seed: 1
    # Map side in px, 1 px = 1 m [P 500].
    size: 500
    # Area side in px [P 20]; the grid has size/area_size areas per side.
    area_size: 20
    # Number of robots the world waits for; ids 0..robots-1 [P 5].
    robots: 5
    # Survivors placed at random [P 15].
    survivors: 15
    # Obstacles placed at random [P 50].
    obstacles: 50
    # Earliest elimination step of a survivor [P 5000].
    elimination_min: 5000
    # Latest elimination step of a survivor [P 20000].
    elimination_max: 20000
    # Steps of a run at most [P 20000].
    max_steps: 20000
    # Detection and rescue radius, px [P 5].
    detection_radius: 5.0
    # A move passing closer than this (px) to an obstacle is blocked [C 0.5].
    obstacle_clearance: 0.5
    # Speed limit, px/step [C 1].
    vmax: 1.0
    # Noise on area credits: illusion-uncertain, illusion-sourced, illusion, illusion-
    # recomputed, relational, random, none, illusion-sourced-random (SPEC 2).
    noise: illusion-uncertain
    # Eq. 7 near-neighbour weight a [P 0.125].
    noise_a: 0.125
    # Eq. 7 pack weight b [P 0.125].
    noise_b: 0.125
    # Noise steps run before step 0 [C 100].
    illusion_warmup: 100
    # Amplitude s of the random noise mode [C 0.25].
    random_noise_s: 0.25
    # illusion-uncertain: log-normal spread of the per-area weights a_i, b_i, drawn per run
    # around a and b [C 0.5] (SPEC 2.3).
    noise_weight_sigma: 0.5
    # illusion-uncertain: time constant (steps) with which a gone survivor's share of the
    # illusion fades (0: at once) [C 200].
    noise_fade_steps: 200.0
    # illusion-uncertain: log-normal spread of the multiplicative jitter drawn afresh every step
    # for every area [C 0.25].
    noise_jitter_sigma: 0.25
    # Robot/survivor types: homogeneous, heterogeneous [C] (SPEC 5.1).
    scenario: homogeneous
    # Explicit robot types by id (empty: from the scenario).
    # robot_types: [0, 1, 0, 1, 0]
    # Explicit start poses [x0, y0, x1, y1, ...] in px (empty: random from the seed).
    # robot_start: [x0, y0, x1, y1, ...]
    # Radio range R_c in px [C 100]: messages reach robots within it (SPEC 4.2 d).
    comm_range: 100.0
    # Probability that the radio loses one delivered copy, 0..1.
    radio_loss: 0.0
    # Extra steps before a message is delivered (0: next step).
    radio_delay: 0
    # End the run early when no survivor is left to rescue [C].
    end_when_done: true
    # ---- how the world node runs the protocol (world_sim/node_params.py)
    # lockstep: a step advances when every robot answered it; realtime: fixed rate, robots act
    # on the latest observation.
    mode: lockstep
    # Seconds (wall) a step waits for a robot before holding it still (> 0).
    lockstep_timeout: 5.0
    # Late steps in a row after which a robot is declared lost (>= 1).
    lost_after: 10
    # Times in one run a robot lost after lost_after late steps may join again; lost once more,
    # it stays lost for the rest of the run (a deaf robot costs at most (rejoin_limit + 1) x
    # lost_after deadlines). A robot that left or whose process died is not counted: it costs no
    # deadlines (>= 0).
    rejoin_limit: 2
    # Seconds a robot is waited for before the world checks whether its process is gone (a robot
    # on this host whose process died is lost at once; 0: never check).
    gone_check_after: 1.0
    # Seconds to wait for all robots to join before giving up (0: forever).
    join_timeout: 0.0
    # Sim time of one step in seconds, published on /clock (> 0).
    step_duration: 0.1
    # Steps per second in realtime mode (> 0).
    realtime_rate: 50.0
    # Most steps per second in lockstep mode (0: no limit, a step closes when every robot
    # answered it). A paced run has the same events; it lasts at least max_steps / lockstep_rate
    # seconds, to watch it or to make it last as long on a fast machine as on a slow one (>= 0).
    lockstep_rate: 0.0
    # Steps between /world/area_credits and visualization messages (>= 1).
    publish_period: 10
    # Steps between /world/status messages (>= 1).
    status_period: 100
    # Executor: events (rclpy.experimental.EventsExecutor, fast) or single.
    executor: events
    # Directory for summary.json, events.jsonl, trajectories.npz ("": none).
    output_dir: ''
    # sha256 config key every robot must join with (caepso_common.joinkey: its controller,
    # parameters and knowledge content; the launchers set it): a robot with another is refused.
    # "": not checked (the map and swarm parameters a robot sends still are).
    robot_config_key: ''
    # Node name of a recorder (/caepso_recorder: caepso record; /rosbag2_recorder: ros2 bag
    # record) that must subscribe every swarm topic before step 0, so that a bag holds the whole
    # run, joins included ("": start without waiting).
    wait_for_recorder: ''
    # one: run one mission when every robot joined, then exit; action: stay up and run a mission
    # for each goal of the /world/run_mission action (caepso_msgs/RunMission), each in its own
    # folder mission-<n> under output_dir.
    missions: one
    # Seconds (wall) between the feedback messages of a mission run by action (> 0).
    feedback_period: 0.5

/**/robot:        # every robot node (/robot_<id>/robot); rcl wildcards are whole names
  ros__parameters:
    # ---- the robot node (caepso_ros/node_params.py)
    # Controller: random, linear, pso, aepso, caepso, oracle.
    controller: caepso
    # Robot type it declares when joining: -1 takes the type the world gives it (its scenario or
    # robot_types); another value must be that type, or the world refuses the join.
    robot_type: -1
    # Past-knowledge YAML of an AEPSO training phase (CAEPSO); "" for none. (ros2 launch and
    # caepso run: "" = the bundled learned file, none = without.)
    knowledge_file: ''
    # Seconds to wait for announced inbox messages before deciding without them.
    inbox_timeout: 5.0
    # Steps between mask (OccupancyGrid) publications (>= 1).
    mask_period: 50
    # Steps between state messages (>= 1).
    state_period: 10
    # Steps between poses added to the path; it is published every 10 additions.
    path_period: 10
    # Poses kept in the published path (>= 1).
    path_length: 2000
    # Executor: events (fast) or single.
    executor: events
    # Seconds without a new observation after which the robot re-sends its join (the world
    # rejoins it, or a restarted world starts a new run with it) (> 0).
    rejoin_after: 2.0
    # Inbox messages kept per sender and delivery step; more are dropped and counted (an honest
    # sender sends at most 2 a step) (>= 1).
    inbox_limit: 16
    # Inbox messages held for steps not yet decided, all senders; more are dropped and counted
    # (>= 1).
    inbox_buffer: 4096
    # Sim seconds per step, the world's step_duration: stamps of what the robot publishes (> 0).
    step_duration: 0.1
    # Mask value shown as 100 on the mask grid: 0 = the current maximum; > 0 a fixed scale
    # (values above it are shown as 100).
    mask_scale: 0.0
    # Stay up when the world ends a run and take part in its next one (a world that runs
    # missions by action, missions:=action); false: exit at the end of the run.
    stay_up: false
    # ---- its controller (caepso_ros/core/params.py)
    # Map side in px; must equal the world's. (The launchers give every robot the world's
    # value.)
    size: 500
    # Area side in px; must equal the world's. (The launchers give every robot the world's
    # value.)
    area_size: 20
    # Speed limit, px/step [C 1] (SPEC 3.1). (The launchers give every robot the world's value.)
    vmax: 1.0
    # Steps of a run (Eq. 2 maxiter) [P 20000]. (The launchers give every robot the world's
    # value.)
    max_steps: 20000
    # Detection radius, px [P 5]. (The launchers give every robot the world's value.)
    detection_radius: 5.0
    # Robots in the swarm (ids 0..swarm_size-1): linear strips, id checks. (The launchers give
    # every robot the world's value.)
    swarm_size: 5
    # Basic PSO starts with V(0) ~ U(-vmax, vmax) per axis (false: V(0) = 0, still until a
    # perceived area beats its own) [C true].
    random_initial_velocity: true
    # Basic PSO fitness: window (own area and the perceived window areas, credit plus reward),
    # area (own area only) or reward (the step reward alone) [C window].
    pso_fitness: window
    # Eq. 2 initial inertia weight [P 0.2].
    w1: 0.2
    # Eq. 2 final inertia weight [P 1.0].
    w2: 1.0
    # Cognitive acceleration coefficient [P 0.5].
    c1: 0.5
    # Social acceleration coefficient [P 2.5].
    c2: 2.5
    # Reward per survivor rescued [C 10].
    reward_rescue: 10.0
    # Reward per step inside a positive-credit area [C 1].
    reward_positive: 1.0
    # Punishment per step once idle for t_idle steps [C 1].
    punish_idle: 1.0
    # Punishment per collision [C 5].
    punish_collision: 5.0
    # Steps without finding a survivor before the idle punishment [C 100].
    t_idle: 100
    # Steps without finding a survivor before a suspend relocation [C 100].
    t_suspend: 100
    # One-off punishment of a suspend relocation [C 1].
    punish_suspend: 1.0
    # Suspend counter counts only steps exploiting the current area (else: since the last find)
    # [C false].
    suspend_per_area: false
    # Distance to the border (px) that triggers the boundary condition [C 10].
    boundary_margin: 10.0
    # Steps a boundary relocation keeps its heading [C 25].
    boundary_steps: 25
    # Max angle (deg) between the relocation heading and the centre [C 45].
    boundary_angle_deg: 45.0
    # How a suspend relocates: text (near the border towards the middle, elsewhere a random
    # heading), centre or random [C text].
    suspend_relocation: text
    # Boundary condition only for free-heading motion, not for exploiting or travelling [C
    # true].
    boundary_free_only: true
    # Share of an area's free pixels seen to count it observed [C 0.95].
    observe_fraction: 0.95
    # Pixels within this radius (px) of the robot count as seen [C 4.25].
    coverage_radius: 4.25
    # Steps of exploitation between leave-force cuts [C 100].
    t_leave: 100
    # Leave-force cut of an area's mask value [P 0.10].
    leave_cut: 0.1
    # Weight of past knowledge in the direction score [C 1].
    beta: 1.0
    # CAEPSO uses the past knowledge file when one is given.
    use_knowledge: true
    # CAEPSO: an area fully mapped counts as progress for the suspend factor [C true].
    suspend_on_observation: true
    # Steps between knowledge broadcasts [C 10].
    share_period: 10
    # A help request is forwarded while hops < this [C 3].
    help_max_hops: 3
    # Steps between re-sends of an unanswered help request [C 50].
    help_resend: 50
    # A help request expires this many steps after it is made [C 1000].
    help_deadline: 1000
    # Acknowledge help unless rescuing a detected survivor or unable to reach the target by the
    # deadline (false: unless exploiting) [C true].
    help_ack_on_evidence: true
    # A move passing closer than this (px) to an obstacle is blocked; the world's value [C 0.5].
    # (The launchers give every robot the world's value.)
    obstacle_clearance: 0.5
    # An Eq. 6 velocity below this (px/step) is a stall [C 0.001].
    stagnation_speed: 0.001
    # Credits closer than this are ties [C 1e-9].
    tie_tolerance: 1.0e-09
    # Area-choice ties left after the known elimination time go to a random direction (else the
    # lowest number) [C false].
    choice_ties_random: false
    # Ablation switch: CAEPSO leave force on (SPEC 4.3 d).
    leave_force: true
    # Ablation switch: CAEPSO speculation on (SPEC 4.3 c).
    speculation: true
    # Ablation switch: the robot makes help requests (SPEC 4.2 e).
    help_enabled: true
    # Random baseline: steps between new headings [C 50].
    random_heading_period: 50
    # Linear baseline: px between sweep lanes [C 10].
    lane_spacing: 10.0
    # Oracle: how it scores areas from the step-0 map: inverse (solve Eq. 7 with the nominal
    # constants) or ring (a matched filter of the ring).
    oracle_decoder: inverse
    # Oracle: the noise mode of the run.
    oracle_noise: illusion-uncertain
    # Oracle: the nominal Eq. 7 weight a of the run.
    oracle_noise_a: 0.125
    # Oracle: the nominal Eq. 7 weight b of the run.
    oracle_noise_b: 0.125
    # Oracle: the noise steps run before step 0.
    oracle_warmup: 100
    # Oracle: robot types of the scenario (robot i has type i mod this).
    oracle_type_count: 1
    # Oracle: survivors placed (the ring decoder's number of targets).
    oracle_survivors: 15
