"""The paper's protocol (SPEC 5) end to end, and its report (results.md, figures).

Training, per scenario under the default noise (SPEC 2.3), on the training seeds: AEPSO runs whose
area choices give the paper's past knowledge (SPEC 4.4), and the learned knowledge fitted on the
same worlds (SPEC 4.5). Testing: four sets, {homogeneous, heterogeneous} x {same placements as
training, new placements}, each with every method of METHODS; the homogeneous/new set again under
the other readings of Eq. 7 (the literal recurrence `illusion`, `illusion-recomputed`); the
ablations; and the shift sets (SPEC 5.6), where testing differs from training in the noise weights,
the noise, the swarm size or the scenario, with the knowledge of the default training.
"""
import json
import math
import os
from statistics import mean, stdev

from world_sim.core.config import WorldConfig
from caepso_common.files import write_atomic

from caepso_ros.core.knowledge import as_table
from caepso_ros.knowledge_io import load_knowledge

from . import experiment, runs
from ..swarm import SwarmSpec

# the paper's own figures (SPEC 5.3): % of survivors rescued in testing
PAPER = {('homogeneous', 'caepso+pk'): 99, ('heterogeneous', 'caepso+pk'): 95,
         ('homogeneous', 'aepso'): 50, ('heterogeneous', 'aepso'): 45}
METHOD_LABEL = {'random': 'Random walk', 'linear': 'Linear sweep', 'pso': 'Basic PSO', 'aepso': 'AEPSO',
                'caepso': 'CAEPSO, no past knowledge', 'caepso+pk': 'CAEPSO + past knowledge',
                'caepso+pk-leave': 'CAEPSO + pk, without leave force',
                'caepso+pk-speculation': 'CAEPSO + pk, without speculation',
                'caepso+pk-sharing': 'CAEPSO + pk, without knowledge sharing',
                'caepso+pk-help': 'CAEPSO + pk, without help requests',
                'aepso-randomties': 'AEPSO, random area-choice ties',
                'aepso-randomties-areasuspend': 'AEPSO, random ties + per-area suspend',
                'aepso-suspendrandom': 'AEPSO, every suspend relocation at a random heading',
                'aepso-suspendcentre': 'AEPSO, every suspend relocation towards the centre (earlier default)',
                'oracle': 'Oracle (knows the noise model: Eq. 7 inverse)',
                'oracle-ring': 'Oracle (knows the noise model: ring filter)',
                'pso-zerov': 'Basic PSO, V(0) = 0 (first version)',
                'pso-areafitness': 'Basic PSO, fitness = own area alone (second version)',
                'pso-rewardfitness': 'Basic PSO, fitness = step reward alone (first version)',
                'aepso-ackexploit': 'AEPSO, help acked only when not exploiting (first version)',
                'caepso+pk-ackexploit': 'CAEPSO + pk, help acked only when not exploiting (first version)',
                'caepso+lk': 'CAEPSO + learned knowledge',
                'caepso+lk-speculation': 'CAEPSO + lk, without speculation (no online re-scoring)',
                'caepso+lk-threshold0': 'CAEPSO + lk, threshold 0 (not chosen on held-out worlds)'}
# the methods of a shift set: CAEPSO without knowledge and with each kind. The credit-blind linear
# sweep only where its runs differ from the homogeneous-new set's (another swarm size): the noise
# does not change them
SHIFT_METHODS = ('caepso', 'caepso+pk', 'caepso+lk', 'oracle')
# the deterministic readings of Eq. 7 (SPEC 2.3), each a set of its own beside the default: under
# both the step-0 map is an exact code of the truth, which their oracle rows show
NAMED_NOISES = ('illusion-sourced', 'illusion')
# the shift of the noise weights: Eq. 7's a and b drawn per run, each from this range
# (training: a = b = 0.125)
SHIFT_AB = (0.05, 0.2)
LEARNED_ABLATIONS = ('caepso+lk', 'caepso+lk-speculation', 'caepso+lk-threshold0')
DEFAULT_NOISE = WorldConfig().noise
# two-sided 95 % Student t quantiles by degrees of freedom
_T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262,
        10: 2.228, 11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 16: 2.120, 17: 2.110,
        18: 2.101, 19: 2.093, 20: 2.086, 25: 2.060, 30: 2.042}


def ci95(values):
    """(mean, half-width of the 95 % confidence interval of the mean)."""
    n = len(values)
    if n == 0:
        return float('nan'), float('nan')
    if n == 1:
        return float(values[0]), float('nan')
    df = n - 1
    t = _T95.get(df) or next((_T95[k] for k in sorted(_T95) if k >= df), 1.96)
    return mean(values), t * stdev(values) / math.sqrt(n)


def shift_weights(seed):
    """(noise_a, noise_b) of one run of the noise-weight shift set: drawn from its own generator of
    (seed, PROTOCOL), so every method of the set meets the same weights on a seed."""
    from caepso_common import rng
    g = rng.make_rng(seed, rng.PROTOCOL, 0)
    a, b = g.uniform(*SHIFT_AB, size=2)
    return (('noise_a', float(a)), ('noise_b', float(b)))


def protocol(runs=20, train_seeds=None, new_seeds=None, max_steps=20000):
    """The sets of the protocol: name -> (base spec, seeds, methods, knowledge scenario), and for
    the shift sets two more: (..., tag, per-seed world changes as {seed: ((field, value), ...)})."""
    train_seeds = train_seeds or list(range(1, runs + 1))
    new_seeds = new_seeds or list(range(1001, 1001 + runs))
    sets = {}
    for scen in ('homogeneous', 'heterogeneous'):
        base = SwarmSpec().with_world(scenario=scen, noise=DEFAULT_NOISE, max_steps=max_steps)
        sets[f'{scen}-same'] = (base, train_seeds, experiment.METHODS, scen)
        sets[f'{scen}-new'] = (base, new_seeds, experiment.METHODS, scen)
    # the other readings of Eq. 7 (SPEC 2.3), with the knowledge trained under the default; under
    # the literal recurrence speculation can never fire, which its ablation shows
    for noise in NAMED_NOISES:
        if noise != DEFAULT_NOISE:
            base = SwarmSpec().with_world(scenario='homogeneous', noise=noise, max_steps=max_steps)
            extra = ('caepso+pk-speculation',) if noise == 'illusion' else ()
            sets[f'homogeneous-new-{noise}'] = (base, new_seeds, experiment.METHODS + extra, 'homogeneous')
    # ablations: CAEPSO + past knowledge minus one heuristic at a time, and the alternative [C]
    # readings (SPEC 4.1, 4.2 b, e, g), on the new placements
    # on the first half of the new placements: two cores must run the protocol within an hour
    half = new_seeds[:max(1, len(new_seeds) // 2)]
    base = SwarmSpec().with_world(scenario='homogeneous', noise=DEFAULT_NOISE, max_steps=max_steps)
    # each with the oracle, the ceiling its gap column is measured against (its runs are the
    # homogeneous-new and heterogeneous-new sets' own: the same world, seed and method)
    sets['ablations-homogeneous-new'] = (base, half, experiment.ABLATIONS + LEARNED_ABLATIONS + ('oracle',),
                                         'homogeneous')
    base = SwarmSpec().with_world(scenario='heterogeneous', noise=DEFAULT_NOISE, max_steps=max_steps)
    sets['ablations-heterogeneous-new'] = (base, half, experiment.HELP_ABLATIONS + ('oracle',), 'heterogeneous')
    # shifts (SPEC 5.6): testing unlike training, the knowledge of the homogeneous default training.
    # The noise-weight shift has a target (at most 5 points lost, docs/results/README.md) and all the
    # runs; the others half of them (a full protocol on two cores must stay within an afternoon).
    # The other readings of Eq. 7 are shifts too: their sets above have every method.
    hom = SwarmSpec().with_world(scenario='homogeneous', noise=DEFAULT_NOISE, max_steps=max_steps)
    sets['shift-noise-weights'] = (hom, new_seeds, SHIFT_METHODS, 'homogeneous', 'ab-shift',
                                   {s: shift_weights(s) for s in new_seeds})
    sets['shift-noise-illusion-sourced-random'] = (hom.with_world(noise='illusion-sourced-random'), half,
                                                   SHIFT_METHODS, 'homogeneous', '', {})
    sets['shift-robots-10'] = (hom.with_world(robots=10), half, ('linear',) + SHIFT_METHODS, 'homogeneous',
                               'robots10', {})
    het = hom.with_world(scenario='heterogeneous')
    sets['shift-heterogeneous'] = (het, half, ('caepso+pk', 'caepso+lk', 'oracle'), 'homogeneous', 'hom-knowledge',
                                   {})
    return train_seeds, sets


def set_tasks(entry, max_steps, engine):
    """The runs of one set as protocol.json records it (the same for running and reporting)."""
    base = SwarmSpec().with_world(scenario=entry['scenario'], noise=entry['noise'], max_steps=max_steps,
                                  robots=entry.get('robots', WorldConfig().robots))
    per_seed = entry.get('world_by_seed', {})
    learned = {'learned': entry.get('learned', ''), 'learned-threshold0': entry.get('learned_threshold0', '')}
    return [(m, experiment.make_task(m, base, seed, entry['knowledge'], engine, learned_file=learned,
                                     tag=entry.get('tag', ''), world=tuple(per_seed.get(str(seed), ()))))
            for m in entry['methods'] for seed in entry['seeds']]


def time_to_rescue(summary, max_steps):
    """Mean step at which the run's survivors were rescued, an unrescued one counted as max_steps:
    it separates methods that rescue everything at very different speeds."""
    steps = list(summary.get('rescue_steps', ()))
    n = summary['survivors']
    if n == 0:
        return 0.0
    return (sum(steps) + (n - len(steps)) * max_steps) / n


def knowledge_path(out, scenario, engine):
    """The training phase's knowledge file of a protocol directory (one per scenario and engine)."""
    return os.path.join(out, f'knowledge-{scenario}{"" if engine == "inprocess" else "-" + engine}.yaml')


def learned_path(out, scenario):
    """The learned knowledge of a protocol directory (fitted on worlds: the same for both engines)."""
    return os.path.join(out, f'learned-{scenario}.yaml')


def select_sets(sets, names):
    """The sets named (comma-separated names, or None for all); an unknown name: ValueError."""
    if not names:
        return sets
    wanted = [n.strip() for n in names.split(',') if n.strip()]
    unknown = [n for n in wanted if n not in sets]
    if unknown:
        raise ValueError(f'unknown set {unknown[0]!r}: the protocol has {", ".join(sets)}')
    return {n: s for n, s in sets.items() if n in wanted}


def run_paper(out, runs=20, jobs=1, max_steps=20000, quiet=False, engine='inprocess', sets=None):
    """Training, then the testing sets (all, or those named in `sets`), then the report."""
    train_seeds, all_sets = protocol(runs, max_steps=max_steps)
    sets = select_sets(all_sets, sets)
    from caepso_ros.knowledge_io import save_learned
    from .learning import learned_matches, train_learned, with_threshold
    knowledge, learned = {}, {}
    for scen in ('homogeneous', 'heterogeneous'):
        base = SwarmSpec().with_world(scenario=scen, noise=DEFAULT_NOISE, max_steps=max_steps)
        path = knowledge_path(out, scen, engine)
        # a knowledge file of another training (steps, runs, engine, parameters) is trained again
        if not experiment.trained_knowledge_matches(path, base, train_seeds, engine):
            experiment.train(base, train_seeds, path, out, jobs, quiet=quiet, engine=engine)
        knowledge[scen] = path
        lpath = learned_path(out, scen)
        if not learned_matches(lpath, base.world, train_seeds):
            train_learned(base.world, train_seeds, lpath, experiment.SOFTWARE)
        learned[scen] = lpath
        zero = lpath.replace('.yaml', '-threshold0.yaml')
        if not learned_matches(zero, base.world, train_seeds):
            save_learned(zero, with_threshold(load_knowledge(lpath), 0.0))
    entries = {}
    for name, (base, seeds, methods, kscen, *shift) in sets.items():
        tag, per_seed = shift if shift else ('', {})
        entries[name] = {'seeds': seeds, 'methods': list(methods), 'noise': base.world.noise,
                         'scenario': base.world.scenario, 'robots': base.world.robots,
                         'knowledge': knowledge[kscen], 'learned': learned[kscen],
                         'learned_threshold0': learned[kscen].replace('.yaml', '-threshold0.yaml'),
                         'knowledge_scenario': kscen,
                         'tag': tag, 'world_by_seed': {str(k): [list(p) for p in v] for k, v in per_seed.items()}}
    # written first, so that an interrupted protocol can still be reported (`caepso report DIR`)
    # (atomically: a Ctrl-C mid-write must not leave a truncated one that `caepso report` refuses)
    write_atomic(os.path.join(out, 'protocol.json'), json.dumps(
        {'runs': runs, 'max_steps': max_steps, 'engine': engine, 'train_seeds': train_seeds,
         'sets': entries}, indent=2))
    tasks = [t for e in entries.values() for _, t in set_tasks(e, max_steps, engine)]
    experiment.run_batch(tasks, out, jobs, label='testing', quiet=quiet)
    return write_report(out)


def describe_set(entry):
    """What a set's worlds are, for its heading."""
    parts = [entry['scenario'], f'noise {entry["noise"]}']
    if entry.get('robots', 5) != 5:
        parts.append(f'{entry["robots"]} robots')
    if entry.get('world_by_seed'):
        parts.append(f'Eq. 7 weights a, b drawn per run from U[{SHIFT_AB[0]}, {SHIFT_AB[1]}]')
    kscen = entry.get('knowledge_scenario', entry['scenario'])
    if kscen != entry['scenario']:
        parts.append(f'knowledge of the {kscen} training')
    return ', '.join(parts)


def learned_section(out, fig_dir):
    """The learned knowledge of each scenario: its weights as images, its ranking quality."""
    from caepso_ros.core import learned
    from .. import plots
    lines = []
    for scen in ('homogeneous', 'heterogeneous'):
        path = learned_path(out, scen)
        if not os.path.exists(path):
            continue
        k = load_knowledge(path)
        fig = f'learned-weights-{scen}.png'
        plots.save_learned_weights(k.weights, os.path.join(fig_dir, fig),
                                   title=f'Learned window model, {scen} training')
        q = k.quality.get('held_out', {})
        lines += [f'## Learned knowledge, {scen} training (SPEC 4.5)', '',
                  f'A ridge regression ({learned.FEATURES}) fitted on the step-0 worlds of training seeds '
                  f'{k.provenance["seeds"][0]}-{k.provenance["seeds"][-1]}; threshold {k.threshold:.3f} '
                  f'(highest F1 on {q.get("maps")} held-out worlds, seeds {k.provenance["validation_seeds"][0]}-'
                  f'{k.provenance["validation_seeds"][-1]}). On those held-out worlds: precision of the top K '
                  f'(K = survivor areas of the map) {q.get("precision_at_k", 0):.3f}; at the threshold, '
                  f'precision {q.get("precision", 0):.3f} and recall {q.get("recall", 0):.3f}. The raw '
                  'perceived credit ranks them far worse (docs/results/README.md).', '',
                  f'![learned weights](figures/{fig})', '']
    return lines


def _load_done(out, tasks):
    """Summaries of the runs among tasks that have finished with their configuration (an
    interrupted protocol has fewer; a run of another configuration is not one of them)."""
    found = (runs.finished_summary(os.path.join(out, t.key), t.config_key) for t in tasks)
    return [s for s in found if s is not None]


def write_report(out):
    """results.md and figures/ from the runs saved under out (what `caepso report DIR` redraws)."""
    from .. import plots
    with open(os.path.join(out, 'protocol.json')) as f:
        proto = json.load(f)
    max_steps = proto['max_steps']
    engine = proto.get('engine', 'inprocess')   # protocols written before --engine ros: in-process
    fig_dir = os.path.join(out, 'figures')
    os.makedirs(fig_dir, exist_ok=True)
    lines = ['# Results: CAEPSO vs AEPSO under illusion noise', '',
             f'Protocol of SPEC 5: {proto["runs"]} runs per method and set, {max_steps} steps at most, '
             f'{engine} engine, '
             f'training seeds {proto["train_seeds"][0]}-{proto["train_seeds"][-1]}. Rescued: % of the 15 '
             'survivors of a run, mean over runs with the 95 % confidence interval of the mean. Time to '
             'rescue: the step at which a survivor was rescued, averaged over all survivors of a run '
             f'with an unrescued one counted as {max_steps} (max_steps), then over runs. '
             'Generated by `caepso paper`; redraw with `caepso report DIR`.', '']
    for name, s in proto['sets'].items():
        by_method = {}
        for m, t in set_tasks(s, max_steps, engine):
            by_method.setdefault(m, []).append(t)
        what = describe_set(s)
        lines += [f'## {name} ({what}, seeds {s["seeds"][0]}-{s["seeds"][-1]})', '',
                  '| method | rescued % (95 % CI) | paper | time to rescue (95 % CI) | gap to oracle: rescued pp / '
                  'time | eliminated | mapped % | collisions | steps | knowledge msgs | help requests / acks |',
                  '|---|---|---|---|---|---|---|---|---|---|---|']
        curves = {}
        # the reference every method is reported against (SPEC 4.7): the oracle of this set
        oracle = _load_done(out, by_method['oracle']) if 'oracle' in by_method else []
        ref = (mean(100.0 * x['rescued'] / x['survivors'] for x in oracle),
               mean(time_to_rescue(x, max_steps) for x in oracle)) if oracle else None
        for m in s['methods']:
            sums = _load_done(out, by_method[m])
            paper = '' if name.startswith('shift-') else PAPER.get((s['scenario'], m), '')
            if not sums:
                lines.append(f'| {METHOD_LABEL[m]} | not run yet | {paper} | | | | | | | | |')
                continue
            label = METHOD_LABEL[m] + ('' if len(sums) == len(s['seeds'])
                                       else f' ({len(sums)} of {len(s["seeds"])} runs)')
            resc = [100.0 * x['rescued'] / x['survivors'] for x in sums]
            mu, hw = ci95(resc)
            tmu, thw = ci95([time_to_rescue(x, max_steps) for x in sums])
            ev = [x.get('event_counts', {}) for x in sums]
            gap = '' if ref is None else f'{mu - ref[0]:+.1f} / {tmu - ref[1]:+.0f}'
            lines.append(
                f'| {label} | {mu:.1f} ± {hw:.1f} | {paper} | {tmu:.0f} ± {thw:.0f} | {gap} | '
                f'{mean(x["eliminated"] for x in sums):.1f} | {100 * mean(x["mapped_fraction"] for x in sums):.1f} | '
                f'{mean(x["collisions"] for x in sums):.0f} | {mean(x["steps_run"] for x in sums):.0f} | '
                f'{mean(e.get("knowledge_share", 0) for e in ev):.0f} | '
                f'{mean(e.get("help_request", 0) for e in ev):.1f} / {mean(e.get("help_ack", 0) for e in ev):.1f} |')
            curves[METHOD_LABEL[m]] = [x.get('rescue_steps', []) for x in sums]
        plots.save_rescue_curves(curves, max_steps, os.path.join(fig_dir, f'rescues-{name}.png'),
                                 title=f'Survivors rescued over time: {name}')
        lines += ['', f'![rescues over time](figures/rescues-{name}.png)', '']
    # a/b/c tables: training (AEPSO) and testing (CAEPSO + past knowledge), like Tables 2 and 3
    for scen in ('homogeneous', 'heterogeneous'):
        kpath = knowledge_path(out, scen, engine)
        if os.path.exists(kpath):
            k = load_knowledge(kpath)
            lines += [f'## Past knowledge, {scen} training (AEPSO, summed over {k.provenance.get("runs")} runs; '
                      'cf. the paper\'s Table 2)', '', '```', as_table(k), '```', '']
        s = proto['sets'].get(f'{scen}-new')
        if s:
            from caepso_ros.core.knowledge import PastKnowledge
            base = SwarmSpec().with_world(scenario=scen, noise=s['noise'], max_steps=max_steps)
            tasks = [experiment.make_task('caepso+pk', base, seed, s['knowledge'], engine) for seed in s['seeds']]
            keys = [t.key for t in tasks
                    if runs.finished_summary(os.path.join(out, t.key), t.config_key) is not None]
            if keys:
                tk = experiment.knowledge_from_runs(out, keys, {})
                lines += [f'## Decisions in testing, {scen}-new (CAEPSO + past knowledge, {len(keys)} runs; '
                          'cf. Table 3)', '', '```', as_table(PastKnowledge(tk.a, tk.b, tk.c)), '```', '']
    lines += learned_section(out, fig_dir)
    # trajectory figures like Figs. 2, 5 and 6 (first seed of each set)
    items = []
    for name, s in list(proto['sets'].items())[:1]:
        for m, task in set_tasks(dict(s, seeds=s['seeds'][:1]), max_steps, engine):
            key = task.key
            if runs.finished_summary(os.path.join(out, key), task.config_key) is not None:
                items.append((os.path.join(out, key, 'trajectories.npz'),
                              f'{METHOD_LABEL[m]}, seed {s["seeds"][0]}'))
    plots.save_trajectory_grid(items, os.path.join(fig_dir, 'trajectories.png'))
    lines += ['## Trajectories (cf. the paper\'s Figs. 2, 5, 6)', '',
              'One colour per robot; survivors as blue dots (filled: rescued), obstacles as yellow squares.', '',
              '![trajectories](figures/trajectories.png)', '']
    text = '\n'.join(lines) + '\n'
    write_atomic(os.path.join(out, 'results.md'), text)
    return text
