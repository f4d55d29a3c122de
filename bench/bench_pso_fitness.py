"""Basic PSO's fitness, measured: mapped % and rescued % of `pso` (perceived credit plus the step
reward of every position it perceives) and of its ablations `pso-areafitness` (its own area only)
and `pso-rewardfitness` (the step reward alone) on the same seeds, with the mapped % from step 0
every --every steps (the stagnation: it rises, then flattens), and --comm-range for another radio
range (710 px spans the map: Eq. 4's g over the whole swarm).

    python bench/bench_pso_fitness.py --seeds 1-20 --scenario homogeneous [--steps 20000]
        [--methods pso,pso-areafitness,pso-rewardfitness] [--plot docs/results/figures/pso-trajectories.png
        --plot-seeds 1001,1014]

One in-process mission at a time (the machine is shared). Prints one line per run and, per method,
the mean and the 95 % confidence half-width of the final figures and the mean mapped % at every
checkpoint. --plot draws the trajectories of the --plot-seeds runs of the first method and the mean
mapped % over time of every method.
"""
import argparse
import sys

from world_sim.core.peer_gate import PeerAdmission
from world_sim.core.swarm_step import SwarmStep

from launch_scripts.batch import experiment
from launch_scripts.engines.inprocess import answer_step, controller_failure, make_swarm
from launch_scripts.batch.paper import ci95
from launch_scripts.swarm import SwarmSpec


def run(method, seed, scenario, steps, every, comm_range=None):
    """(summary, recorder, [(step, mapped fraction)] from step 0 every `every` steps) of one
    mission, stepped as the in-process engine steps it (its answer_step and the swarm step);
    comm_range: another radio range (the world's, px), e.g. one that spans the map."""
    world = {} if comm_range is None else {'comm_range': comm_range}
    base = SwarmSpec().with_world(scenario=scenario, max_steps=steps, **world)
    spec = experiment.make_task(method, base, seed).spec
    w, radio, controllers = make_swarm(spec)
    swarm = SwarmStep(w, radio)
    admission = PeerAdmission(spec.world.robots, spec.world.size, spec.world.grid)
    steppers = {i: controllers[i].step for i in w.robot_ids}
    curve = [(0, w.mapped_fraction)]
    while not w.done:
        failed = answer_step(swarm, steppers, admission.admit)
        if failed is not None:
            raise RuntimeError(controller_failure(*failed))
        swarm.close()
        if w.step % every == 0:
            curve.append((w.step, w.mapped_fraction))
    # a run ends early when no survivor is left: its mapped % stays where it ended
    got = dict(curve)
    curve = [(s, got.get(s, w.mapped_fraction)) for s in range(0, steps + 1, every)]
    return swarm.recorder.summary(), swarm.recorder, curve


def draw_run(ax, recorder, title):
    """The robots' trajectories (one colour each, start ^, end x), survivors and obstacles, as the
    paper's Fig. 2."""
    pos = recorder.positions
    world = recorder.world
    obst = world.description()['obstacles']
    if obst:
        ax.scatter([o[0] for o in obst], [o[1] for o in obst], s=3, c='goldenrod', marker='s',
                   label='obstacles')
    ax.scatter([s.x for s in world.survivors], [s.y for s in world.survivors], s=10, c='blue',
               label='survivors')
    for i in range(pos.shape[1]):
        ax.plot(pos[:, i, 0], pos[:, i, 1], lw=1.0)
        ax.plot(pos[0, i, 0], pos[0, i, 1], 'k^', ms=4)
        ax.plot(pos[-1, i, 0], pos[-1, i, 1], 'kx', ms=5)
    size = world.config.size
    ax.set_xlim(0, size)
    ax.set_ylim(size, 0)
    ax.set_aspect('equal')
    ax.set_title(title, fontsize=8)
    ax.legend(loc='lower right', fontsize=6)


def figure(path, drawn, curves, title=''):
    """drawn: [(recorder, title)] trajectory panels; curves: {label: [(step, mean mapped %)]}."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(drawn) + 1, figsize=(4.2 * (len(drawn) + 1), 4.4))
    for ax, (recorder, panel) in zip(axes, drawn):
        draw_run(ax, recorder, panel)
    ax = axes[-1]
    for label, curve in curves.items():
        ax.plot([c[0] for c in curve], [c[1] for c in curve], marker='.', label=label)
    ax.set_xlabel('step')
    ax.set_ylabel('mapped % (mean over the seeds)')
    ax.set_ylim(bottom=0)
    ax.set_title('Mapped % over time', fontsize=8)
    ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', default='1-5')
    ap.add_argument('--scenario', default='homogeneous', choices=('homogeneous', 'heterogeneous'))
    ap.add_argument('--steps', type=int, default=20000)
    ap.add_argument('--every', type=int, default=1000, help='steps between mapped %% samples')
    ap.add_argument('--methods', default='pso,pso-areafitness,pso-rewardfitness')
    ap.add_argument('--comm-range', type=float, default=None,
                    help='radio range, px (default the world\'s 100; 710 spans the map: Eq. 4 over the whole swarm)')
    ap.add_argument('--plot', default='', help='PNG: trajectories and mapped %% curves')
    ap.add_argument('--plot-seeds', default='', help='seeds to draw, e.g. 1001,1014 (default: the first)')
    ap.add_argument('--plot-title', default='', help='a title over the figure (what the panels are)')
    a = ap.parse_args(argv)
    seeds = experiment.parse_seeds(a.seeds)
    plot_seeds = experiment.parse_seeds(a.plot_seeds) if a.plot_seeds else seeds[:1]
    drawn, mean_curves = [], {}
    for n, method in enumerate(a.methods.split(',')):
        mapped, rescued, curves, moved = [], [], [], []
        for seed in seeds:
            summary, recorder, curve = run(method, seed, a.scenario, a.steps, a.every, a.comm_range)
            m = 100.0 * summary['mapped_fraction']
            r = 100.0 * summary['rescued'] / max(1, summary['survivors'])
            mapped.append(m)
            rescued.append(r)
            curves.append(curve)
            pos = recorder.positions
            reach = ((pos - pos[0]) ** 2).sum(axis=-1).max(axis=0) ** 0.5
            left = int((reach > recorder.world.config.detection_radius).sum())
            moved.append((left, pos.shape[1]))
            print(f'{method} {a.scenario} seed {seed}: mapped {m:.2f} % rescued {r:.1f} %, {left} of '
                  f'{pos.shape[1]} robots left their start disc (farthest {reach.max():.0f} px)', flush=True)
            if a.plot and n == 0 and seed in plot_seeds:
                drawn.append((recorder, f'{method}, {a.scenario}, seed {seed}, {a.steps} steps:\n'
                                        f'mapped {m:.2f} %, rescued {r:.0f} %'))
        (mm, mh), (rm, rh) = ci95(mapped), ci95(rescued)
        rc = '' if a.comm_range is None else f', comm_range {a.comm_range:g}'
        print(f'== {method} {a.scenario} seeds {a.seeds} ({len(seeds)} runs, {a.steps} steps{rc}): '
              f'mapped {mm:.2f} +- {mh:.2f} %, rescued {rm:.1f} +- {rh:.1f} %, '
              f'{sum(k for k, _ in moved)} of {sum(n for _, n in moved)} robots left their start disc')
        steps = [s for s, _ in curves[0]]
        means = [100.0 * sum(c[j][1] for c in curves) / len(curves) for j in range(len(steps))]
        print('   mapped % over time: ' + ', '.join(f'{s}: {v:.2f}' for s, v in zip(steps, means)))
        mean_curves[f'{method} ({len(seeds)} seeds)'] = list(zip(steps, means))
    if a.plot:
        figure(a.plot, drawn, mean_curves, a.plot_title)
    return 0


if __name__ == '__main__':
    sys.exit(main())
