# Parameters of a swarm, for `ros2 launch launch_scripts swarm.launch.py params_file:=...` or
# `ros2 run ... --ros-args --params-file swarm.yaml`: the commonly changed world and robot
# parameters, with the values the launch uses. These are the nodes' defaults except `seed`, which
# is 1 here, as `caepso run` uses (the nodes' default is 0). Not every parameter is listed (e.g.
# robot_types, robot_start, rejoin_after, inbox_limit and most controller fields are not): the full
# list with defaults is in the README's parameter tables and `ros2 param describe /world <name>`
# (or /robot_0/robot). Change what you need. [P] = stated by the paper, [C] = our interpretation
# (docs/SPEC.md). All are read-only once a node runs.
/**:
  ros__parameters:
    use_sim_time: false       # the protocol runs on steady time; stamps are sim time of the step

/world:
  ros__parameters:
    seed: 1                   # run seed: placement and every world-side draw
    size: 500                 # [P] map side, px (1 px = 1 m)
    area_size: 20             # [P] area side, px (25 x 25 areas)
    robots: 5                 # [P] robots the world waits for (ids 0..robots-1)
    survivors: 15             # [P]
    obstacles: 50             # [P]
    elimination_min: 5000     # [P] survivor elimination step range
    elimination_max: 20000    # [P]
    max_steps: 20000          # [P]
    detection_radius: 5.0     # [P] px, detection and rescue
    obstacle_clearance: 0.5   # [C] a move passing closer to an obstacle is blocked
    vmax: 1.0                 # [C] px/step
    noise: illusion           # [P] illusion | illusion-recomputed | relational | random | none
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
    join_timeout: 0.0         # s to wait for all robots (0: forever)
    step_duration: 0.1        # sim seconds per step on /clock
    realtime_rate: 50.0       # steps/s in realtime mode
    publish_period: 10        # steps between /world/area_credits
    status_period: 100        # steps between /world/status
    executor: events          # events | single
    output_dir: ''            # summary.json, events.jsonl, trajectories.npz ('' = none)

/robot_*/robot:
  ros__parameters:
    controller: caepso        # random | linear | pso | aepso | caepso
    robot_type: -1            # -1: the world assigns it from the scenario
    knowledge_file: ''        # past knowledge (CAEPSO). Launch: '' = the bundled file, none = without; a node alone: '' = without
    seed: 1                   # must equal the world's seed
    swarm_size: 5             # must equal the world's robots
    w1: 0.2                   # [P] Eq. 2 (as printed: w rises from w1 to w2)
    w2: 1.0                   # [P]
    c1: 0.5                   # [P]
    c2: 2.5                   # [P]
    t_idle: 100               # [C] steps without a find before the idle punishment
    t_suspend: 100            # [C] steps without a find before a relocation
    share_period: 10          # [C] steps between knowledge broadcasts
    beta: 1.0                 # [C] weight of past knowledge
    inbox_timeout: 5.0        # s to wait for announced inbox messages
    mask_period: 50           # steps between mask OccupancyGrid messages
    path_period: 10           # steps between path poses
