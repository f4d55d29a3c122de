"""Seeded random generators, one per (run seed, stream, entity).

Every random draw of the system comes from a generator made here, so a result depends only on the
run seed and never on wall-clock time, process start order or dict ordering.
"""
import hashlib

import numpy as np

# Streams: which part of the system draws. Never renumber: it would change every result.
PLACEMENT = 1
WORLD = 2          # world-side draws during a run (random noise, best-direction ties)
RADIO = 3          # message loss
CONTROLLER = 4     # entity = robot id
# 5 was KNOWLEDGE, never drawn from: left unassigned
PROTOCOL = 6       # draws of the experiment protocol itself (a shift set's noise weights per seed)


def make_rng(seed, stream, entity=0):
    """A numpy Generator for (seed, stream, entity); the same triple always gives the same draws."""
    if seed < 0 or entity < 0:
        raise ValueError(f'seed and entity must be >= 0, got seed={seed} entity={entity}')
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), int(stream), int(entity)])))


# A robot's own seed is derived one way from (run seed, robot id): a robot holds its own streams
# and nothing from which the run seed, and so the world's placement and noise draws, can be rebuilt
# (SPEC 2.6). sha256 is the one-way step; 63 bits so that it fits a ROS int64 parameter.
ROBOT_SEED_BITS = 63


def robot_seed(seed, robot_id):
    """The seed of robot robot_id's controller in run `seed`: one way, different for every robot."""
    if seed < 0 or robot_id < 0:
        raise ValueError(f'seed and robot id must be >= 0, got seed={seed} robot_id={robot_id}')
    digest = hashlib.sha256(f'caepso-robot-seed/{int(seed)}/{int(robot_id)}'.encode()).digest()
    return int.from_bytes(digest[:8], 'big') >> (64 - ROBOT_SEED_BITS)
