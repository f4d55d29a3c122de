# How CAEPSO's lead over AEPSO moves with the swarm size and the communication range R_c
# (SPEC 4.2 d): 4 x 4 points x 2 methods x 10 seeds = 320 runs.
#   caepso sweep launch_scripts/sweeps/swarm-size-x-comm-range.yaml --out runs/sweep-size-range
# Try it smaller first with --seeds 1001-1002; add --scheduler tcp://HOST:8786 for a Dask cluster.
title: Swarm size x communication range
methods: [caepso+pk, aepso]
seeds: 1001-1010
engine: inprocess
knowledge: bundled            # the past knowledge shipped with launch_scripts
base:
  scenario: homogeneous
  max_steps: 20000
grid:
  robots: [3, 5, 10, 20]
  comm_range: [25, 50, 100, 200]
