"""Cost per step of each controller, driven by the real world model when it is there.

Not a test: it prints figures. Run with
    PYTHONPATH=world_sim:caepso_ros python bench/bench_controllers.py [--steps 20000] [--seed 1]

For every controller, a whole in-process run (world + radio + 5 controllers, the lockstep loop of
docs/DESIGN.md) of --steps steps (end_when_done off, so every run has the same length) is timed:
  ctrl us/step   mean time of one controller.step() call (one robot, one step)
  world us/step  the rest of the loop per robot-step (observe, radio, apply)
  run s          CPU time of the whole run (process time, so other load does not count)
and the mission result (rescued / survivors, mapped fraction) as a sanity check. Without
world_sim.core.world, controllers are driven by synthetic observations (a kinematic robot on a fixed
random credit map). A Python speed calibration (a 1000-iteration add loop) is printed first so
figures from different machines can be compared.
"""
import argparse
import time
import timeit

from caepso_common import grid
from caepso_common.protocol import Observation

from caepso_ros.core.params import ControllerParams
from caepso_ros.core.registry import CONTROLLERS, make_controller

try:
    from world_sim.core.config import WorldConfig
    from world_sim.core.radio import Radio
    from world_sim.core.world import World
except ImportError:          # the world model is written by someone else; bench without it
    World = None


def calibration():
    t = min(timeit.repeat('for i in range(1000): x += i', 'x = 0', number=200, repeat=5)) / 200
    return t * 1e6


def run_world(name, steps, seed, noise):
    cfg = WorldConfig(seed=seed, max_steps=steps, noise=noise, end_when_done=False)
    world = World(cfg)
    radio = Radio(cfg)
    params = ControllerParams(max_steps=steps)
    ctrls = {i: make_controller(name, i, params, seed) for i in world.robot_ids}
    ctrl_time = 0.0
    calls = 0
    perf = time.process_time       # CPU time: figures do not depend on the machine's load
    t0 = perf()
    while not world.done:
        step = world.step
        deliveries = radio.deliveries(step)
        commands = {}
        pairs = []
        for i in world.robot_ids:
            inbox = deliveries.get(i, [])
            o = world.observe(i, len(inbox))
            a = perf()
            cmd = ctrls[i].step(o, inbox)
            ctrl_time += perf() - a
            calls += 1
            commands[i] = cmd
            pairs.extend((i, m) for m in cmd.outbox)
        radio.route(step, pairs, world.positions())
        world.apply(commands)
    wall = perf() - t0
    s = world.summary()
    return dict(ctrl=ctrl_time / calls * 1e6, world=(wall - ctrl_time) / calls * 1e6, wall=wall,
                result=f"{s['rescued']}/{s['survivors']} rescued, mapped {s['mapped_fraction']:.2f}")


def run_synthetic(name, steps, seed, robots=5):
    g = grid.GRID
    credit = [((r * 7 + c * 13) % 11) / 5.0 for r in range(g) for c in range(g)]
    params = ControllerParams(max_steps=steps)
    ctrls = [make_controller(name, i, params, seed) for i in range(robots)]
    pos = [(50.5 + 97.3 * i, 60.5 + 71.1 * i) for i in range(robots)]
    vel = [(0.0, 0.0)] * robots
    ctrl_time = 0.0
    perf = time.process_time       # CPU time: figures do not depend on the machine's load
    t0 = perf()
    for t in range(steps):
        for i, c in enumerate(ctrls):
            x, y = pos[i]
            row, col = grid.area_of(x, y)
            win = tuple(credit[(row + dr) * g + col + dc] if grid.on_map(row + dr, col + dc) else -1.0
                        for dr, dc in grid.WINDOW_OFFSETS)
            o = Observation(t, i, 0, x, y, vel[i][0], vel[i][1], row, col, win,
                            tuple(0 if v >= 0 else -1 for v in win), (0.0,) * 25, (0,) * 25, (),
                            False, (), 0, tuple(credit) if t == 0 else ())
            a = perf()
            cmd = c.step(o, [])
            ctrl_time += perf() - a
            nx = min(max(x + cmd.vx, 0.0), 500 - 1e-9)
            ny = min(max(y + cmd.vy, 0.0), 500 - 1e-9)
            vel[i] = (nx - x, ny - y)
            pos[i] = (nx, ny)
    wall = perf() - t0
    calls = steps * robots
    return dict(ctrl=ctrl_time / calls * 1e6, world=(wall - ctrl_time) / calls * 1e6, wall=wall,
                result='synthetic')


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--steps', type=int, default=20000)
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--noise', default='illusion-sourced')
    ap.add_argument('--controllers', default=','.join(CONTROLLERS))
    ap.add_argument('--synthetic', action='store_true', help='ignore world_sim.core.world')
    args = ap.parse_args()
    print(f'python calibration: {calibration():.1f} us per 1000-iteration add loop '
          f'(~30 on a typical 2020s desktop)')
    engine = 'synthetic' if (World is None or args.synthetic) else 'world'
    print(f'{args.steps} steps, seed {args.seed}, noise {args.noise}, 5 robots, driven by {engine}')
    print(f'{"controller":10s} {"ctrl us/step":>12s} {"world us/step":>13s} {"run s":>7s}  result')
    for name in args.controllers.split(','):
        if engine == 'world':
            r = run_world(name, args.steps, args.seed, args.noise)
        else:
            r = run_synthetic(name, args.steps, args.seed)
        print(f'{name:10s} {r["ctrl"]:12.1f} {r["world"]:13.1f} {r["wall"]:7.2f}  {r["result"]}')


if __name__ == '__main__':
    main()
