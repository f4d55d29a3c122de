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
weights: [-0.022424433280135412, -0.05535001232867677, -0.03795903758753417, -0.05279714753453032, -0.020511147303692776,
  -0.05732175122376465, 0.059378852122313815, 0.10297845085572704, 0.057965008530361156, -0.05874427255872136,
  -0.03997637208926671, 0.098843486977399, -0.10272965048516558, 0.09319174072222978, -0.03556128641098065,
  -0.06092333646184586, 0.05388461799960002, 0.10204021593213385, 0.06016724631867111, -0.05987654768224566,
  -0.017970537238341647, -0.05781165145376473, -0.031290379628558906, -0.0533987228817084, -0.02106735553371447,
  -0.026972940580155706, 0.014614943200773799, 0.03343259070582522, -0.08639008229930473, 0.01986902860399407,
  -0.010510819876447038, 0.03967971402004992, -0.06170134154801185, 0.06527393681641099, 0.002227781419905569,
  0.0012484328639764922, 0.011651673178068178, 0.0, 0.026155403867884845, -0.0667327151147315, 0.014005230913383574,
  -0.08397867042988041, 0.05672809854015292, 0.06567068395518173, -0.030045977563433753, -0.01941418893289615,
  0.04121699297485031, -0.0494555376368952, -0.03001268214725664, 0.022891590290295027, 0.06071322606157325]
threshold: 0.20061462153871698
quality:
  held_out: {precision_at_k: 0.8590476190476192, maps: 20, precision: 0.8653181255019492, recall: 0.8661904761904763}
  training: {precision_at_k: 0.8235714285714287, maps: 20, precision: 0.8188466925231632, recall: 0.847857142857143}
provenance:
  software: caepso-ros2 0.1.0
  phase: training
  kind: learned window model
  training_key: a72b3524860d298e7b078c08c3900d8d314c7d3b5df528a8fc8997bf55fc2dfb
  seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
  validation_seeds: [900001, 900002, 900003, 900004, 900005, 900006, 900007, 900008, 900009, 900010, 900011,
    900012, 900013, 900014, 900015, 900016, 900017, 900018, 900019, 900020]
  ridge_lambda: 1.0
  scenario: homogeneous
  noise: illusion-uncertain
  world: {seed: '0', size: '500', area_size: '20', robots: '5', survivors: '15', obstacles: '50', elimination_min: '5000',
    elimination_max: '20000', max_steps: '20000', detection_radius: '5.0', obstacle_clearance: '0.5',
    vmax: '1.0', noise: illusion-uncertain, noise_a: '0.125', noise_b: '0.125', illusion_warmup: '100',
    random_noise_s: '0.25', noise_weight_sigma: '0.5', noise_fade_steps: '200.0', noise_jitter_sigma: '0.25',
    scenario: homogeneous, robot_types: (), robot_start: (), comm_range: '100.0', radio_loss: '0.0', radio_delay: '0',
    end_when_done: 'True'}
