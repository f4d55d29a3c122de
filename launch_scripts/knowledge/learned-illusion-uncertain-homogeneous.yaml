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
weights: [-0.022968974420096693, -0.0591369214609739, -0.038562370627098184, -0.05585269206873336, -0.017569033404289516,
  -0.06536233342205212, 0.06387265838619606, 0.11640446156143727, 0.0530641065876059, -0.061642316656433674,
  -0.0323341590389858, 0.09475007173505313, -0.10382836716599925, 0.0956093735955851, -0.026053922053763418,
  -0.0630745308111886, 0.06073441709370426, 0.09143147230168666, 0.05639594400302968, -0.05969329278259671,
  -0.01673316156256925, -0.06515618259356666, -0.026639917854952472, -0.05209338422327218, -0.02377343730041852,
  -0.04098436903457734, 0.03570496859339674, 0.012847578332136548, -0.09631700864161741, 0.046060546762810094,
  -0.036437460640434634, 0.03874080558507061, 0.003701755424598102, 0.04681520739784886, -0.022082399009231427,
  0.03119658530690895, -0.04181164258306787, 0.0, 0.03541790857542889, -0.06494697336547511, 0.03125177996587703,
  -0.03006162619314436, 0.01749157839578366, 0.05740463242032217, -0.04654804840259902, -0.02416103008565017,
  0.008231609672702188, -0.05697135909855371, -0.0037494654696870163, 0.0383358260870609, 0.060175993767943955]
threshold: 0.2112696244246543
quality:
  held_out: {precision_at_k: 0.819047619047619, maps: 10, precision: 0.9216278329513623, recall: 0.8133333333333332}
  training: {precision_at_k: 0.818095238095238, maps: 10, precision: 0.844659090909091, recall: 0.8109523809523809}
provenance:
  software: caepso-ros2 0.1.0
  phase: training
  kind: learned window model
  training_key: 4fa07c260d31e4bab0ea67dbd2540595519049c5731b2eb9e90f92f2e818466b
  seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  validation_seeds: [900001, 900002, 900003, 900004, 900005, 900006, 900007, 900008, 900009, 900010]
  ridge_lambda: 1.0
  scenario: homogeneous
  noise: illusion-uncertain
  world: {seed: '0', size: '500', area_size: '20', robots: '5', survivors: '15', obstacles: '50', elimination_min: '5000',
    elimination_max: '20000', max_steps: '20000', detection_radius: '5.0', obstacle_clearance: '0.5',
    vmax: '1.0', noise: illusion-uncertain, noise_a: '0.125', noise_b: '0.125', illusion_warmup: '100',
    random_noise_s: '0.25', noise_weight_sigma: '0.5', noise_fade_steps: '200.0', noise_jitter_sigma: '0.25',
    scenario: homogeneous, robot_types: (), robot_start: (), comm_range: '100.0', radio_loss: '0.0', radio_delay: '0',
    end_when_done: 'True'}
