"""Cost per step of the pure world model with 5 robots: world.apply + 5 observe() calls.

Not a test: it prints figures. Run with `PYTHONPATH=world_sim python bench/bench_world.py`.
Commands are precomputed random velocities, so the figures are the model's cost alone (no
controller). Two regimes, because the noise increment is recomputed only when a survivor is
rescued or eliminated:
  (a) quiet: the default world (15 survivors, eliminations >= 5000): almost no step changes truth;
  (b) busy:  as many survivors as steps, eliminated over the run: truth changes most steps.
"""
import argparse
import time

from caepso_common import protocol
from world_sim.core.config import WorldConfig
from caepso_common.rng import CONTROLLER, make_rng
from world_sim.core.world import World


def commands(seed, robots, steps):
    g = make_rng(seed, CONTROLLER, 99)
    v = g.uniform(-1.0, 1.0, size=(steps, robots, 2)).tolist()
    return [{i: protocol.Command(t, i, v[t][i][0], v[t][i][1]) for i in range(robots)}
            for t in range(steps)]


def bench(name, config, steps, repeats):
    cmds = commands(config.seed, config.robots, steps)
    best = None
    for _ in range(repeats):
        w = World(config)
        changes = 0
        t0 = time.perf_counter()
        for t in range(steps):
            if w.done:
                break
            for i in w.robot_ids:
                w.observe(i)
            v = w.truth_version
            w.apply(cmds[t])
            changes += w.truth_version != v
        dt = time.perf_counter() - t0
        n = t + 1 if not w.done else w.step
        per = dt / max(n, 1)
        if best is None or per < best[0]:
            best = (per, n, changes, w.summary())
    per, n, changes, s = best
    print(f'{name:6s} {per * 1e6:8.1f} us/step {1 / per:10.0f} steps/s   '
          f'({n} steps, {changes} with a survivor change, rescued {s["rescued"]}, '
          f'eliminated {s["eliminated"]}, best of {repeats})')
    return per


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--steps', type=int, default=3000)
    ap.add_argument('--repeats', type=int, default=3)
    a = ap.parse_args()
    print('world.apply + 5 x observe() per step, 5 robots')
    bench('quiet', WorldConfig(seed=1), a.steps, a.repeats)
    bench('busy', WorldConfig(seed=1, survivors=a.steps, elimination_min=1,
                              elimination_max=a.steps, max_steps=a.steps), a.steps, a.repeats)
    # mapped_fraction is lazy: its cost is paid once, here, for the whole quiet run
    w = World(WorldConfig(seed=1))
    for c in commands(1, 5, a.steps):
        w.apply(c)
    t0 = time.perf_counter()
    w.mapped_fraction
    print(f'mapped_fraction after {a.steps} steps: {(time.perf_counter() - t0) * 1e3:.1f} ms once')


if __name__ == '__main__':
    main()
