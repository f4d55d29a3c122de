# Rescues under radio loss, 0 to 50 % of the copies dropped (the radio of SPEC 4.2 d): CAEPSO, which
# shares its knowledge by radio, with and without past knowledge. 6 points x 2 methods x 20 seeds
# = 240 runs (add aepso, which shares nothing, for a flat control line).
#   caepso sweep launch_scripts/sweeps/radio-loss.yaml --out runs/sweep-radio-loss
# For the distributed system itself (each mission world + robot processes in its own ROS domain),
# set engine: ros (about 15 times slower).
title: Radio loss
methods: [caepso+pk, caepso]
seeds: 1001-1020
engine: inprocess
knowledge: bundled
base:
  max_steps: 20000
grid:
  radio_loss: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
