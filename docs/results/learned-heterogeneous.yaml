# caepso-ros2 learned knowledge (caepso-learned-knowledge, version 1; SPEC 4.5).
# A ridge regression from the 5 x 5 window of perceived credits around an area to "the area holds a
# survivor", fitted on the training runs' worlds. weights: 25 for the window's credits divided by
# their maximum (window order of grid.WINDOW_OFFSETS, row by row), 25 for its off-map cells, 1
# constant. threshold: the score from which an area is worth exploiting (chosen on held-out maps).
# Written by caepso_ros.core.learned, read (and validated) by caepso_ros.core.knowledge.load_knowledge.
format: caepso-learned-knowledge
version: 1
features: window5-max-normalised+offmap+bias
grid: 25
weights: [-0.02562774152310551, -0.009125845491484484, -0.08278680879458503, -0.009780410730355547, -0.02125587294824693,
  -0.009624495267922577, -0.0860774577000967, 0.28279303962338365, -0.09170207574061788, -0.008951467556707778,
  -0.08710038636712757, 0.2864986497753096, -0.37266015999240326, 0.27366803813501084, -0.082913591734998,
  -0.013193224697136938, -0.0914389888852957, 0.28184725034871155, -0.08926068943115435, -0.008816145274663808,
  -0.01982886300602524, -0.013632078293794987, -0.08192559948377581, -0.0021418369060791738, -0.02632517457937146,
  -0.017020170843141717, 0.0015742710948249685, -0.016126741360721775, -0.06471763082842509, 0.027420822607143316,
  -0.005175408938714875, -0.0070321826134082215, 0.07529054763977576, -0.008484703038098822, 0.0011517884029812711,
  -0.04828520509517584, 0.12998146883389733, 0.0, 0.17482959735288947, -0.10527019824146736, -0.001696545455677733,
  -0.07755124480137206, 0.17285346733644538, -0.042601504213966794, -0.014652480247402884, 0.014443991445867015,
  -0.009804906788886587, -0.07593538645149868, -0.005015918656949859, 0.022749100364331778, 0.0658100127217781]
threshold: 0.24227776783436927
quality:
  held_out: {precision_at_k: 0.9800000000000001, maps: 20, precision: 0.9690686274509804, recall: 0.9866666666666667}
  training: {precision_at_k: 1.0, maps: 20, precision: 0.99375, recall: 0.9790476190476192}
provenance:
  software: caepso-ros2 0.1.0
  phase: training
  kind: learned window model
  training_key: 5b2f6c2c5f06c0dd3b23f80b0511d31649c724aedcfc456818721b5673921073
  seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
  validation_seeds: [900001, 900002, 900003, 900004, 900005, 900006, 900007, 900008, 900009, 900010, 900011,
    900012, 900013, 900014, 900015, 900016, 900017, 900018, 900019, 900020]
  ridge_lambda: 1.0
  scenario: heterogeneous
  noise: illusion-sourced
  world: {seed: '0', size: '500', area_size: '20', robots: '5', survivors: '15', obstacles: '50', elimination_min: '5000',
    elimination_max: '20000', max_steps: '20000', detection_radius: '5.0', obstacle_clearance: '0.5',
    vmax: '1.0', noise: illusion-sourced, noise_a: '0.125', noise_b: '0.125', illusion_warmup: '100',
    random_noise_s: '0.25', scenario: heterogeneous, robot_types: (), robot_start: (), comm_range: '100.0',
    radio_loss: '0.0', radio_delay: '0', end_when_done: 'True'}
