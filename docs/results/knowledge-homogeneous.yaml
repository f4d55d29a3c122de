# caepso-ros2 past knowledge (SPEC 4.4; the paper's Table 1: caepso-past-knowledge, version 1).
# For each near direction d of an area, numbered 1..8 clockwise from north-west
#   1 2 3
#   8 . 4
#   7 6 5
# counted over the area choices of the training runs:
#   a = times d was the best area to choose (largest true credit among the 8)
#   b = times d was chosen as a positive-credit area
#   c = times the chosen d was in fact the best (may exceed b: positive is the perceived credit)
# Written by caepso_ros.core.knowledge.save_knowledge, read (and validated) by load_knowledge.
format: caepso-past-knowledge
version: 1
directions:
  1: {a: 52, b: 2210, c: 1}
  2: {a: 79, b: 1528, c: 0}
  3: {a: 60, b: 1347, c: 0}
  4: {a: 86, b: 1833, c: 0}
  5: {a: 63, b: 1445, c: 4}
  6: {a: 102, b: 1447, c: 0}
  7: {a: 56, b: 1340, c: 1}
  8: {a: 99, b: 1477, c: 0}
provenance:
  controller: aepso
  controller_params:
    area_size: '20'
    beta: '1.0'
    boundary_angle_deg: '45.0'
    boundary_free_only: 'True'
    boundary_margin: '10.0'
    boundary_steps: '25'
    c1: '0.5'
    c2: '2.5'
    choice_ties_random: 'False'
    coverage_radius: '4.25'
    detection_radius: '5.0'
    help_ack_on_evidence: 'True'
    help_deadline: '1000'
    help_enabled: 'True'
    help_max_hops: '3'
    help_resend: '50'
    lane_spacing: '10.0'
    leave_cut: '0.1'
    leave_force: 'True'
    max_steps: '20000'
    observe_fraction: '0.95'
    obstacle_clearance: '0.5'
    oracle_decoder: inverse
    oracle_noise: illusion-uncertain
    oracle_noise_a: '0.125'
    oracle_noise_b: '0.125'
    oracle_survivors: '15'
    oracle_type_count: '1'
    oracle_warmup: '100'
    pso_fitness: window
    punish_collision: '5.0'
    punish_idle: '1.0'
    punish_suspend: '1.0'
    random_heading_period: '50'
    random_initial_velocity: 'True'
    reward_positive: '1.0'
    reward_rescue: '10.0'
    share_period: '10'
    size: '500'
    speculation: 'True'
    stagnation_speed: '0.001'
    suspend_on_observation: 'True'
    suspend_per_area: 'False'
    suspend_relocation: text
    swarm_size: '5'
    t_idle: '100'
    t_leave: '100'
    t_suspend: '100'
    tie_tolerance: 1e-09
    use_knowledge: 'True'
    vmax: '1.0'
    w1: '0.2'
    w2: '1.0'
  engine: inprocess
  noise: illusion-uncertain
  phase: training
  runs: 20
  scenario: homogeneous
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  software: caepso-ros2 0.1.0
  training_key: ba5a3be5d804ce2a532cd473a5ed74fdde87ce8a6272460de6df9b5d4d346e8e
  world:
    area_size: '20'
    comm_range: '100.0'
    detection_radius: '5.0'
    elimination_max: '20000'
    elimination_min: '5000'
    end_when_done: 'True'
    illusion_warmup: '100'
    max_steps: '20000'
    noise: illusion-uncertain
    noise_a: '0.125'
    noise_b: '0.125'
    noise_fade_steps: '200.0'
    noise_jitter_sigma: '0.25'
    noise_weight_sigma: '0.5'
    obstacle_clearance: '0.5'
    obstacles: '50'
    radio_delay: '0'
    radio_loss: '0.0'
    random_noise_s: '0.25'
    robot_start: ()
    robot_types: ()
    robots: '5'
    scenario: homogeneous
    seed: '0'
    size: '500'
    survivors: '15'
    vmax: '1.0'
