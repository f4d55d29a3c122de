"""Batches of runs: the training phase, the testing phase and the paper's whole protocol.

Every run has its own directory named by what it is (method, scenario, noise, seed), so a run
needed by two sets is run once, a batch interrupted by Ctrl-C keeps every finished run (its
summary.json is written last) and a rerun resumes where it stopped.

A directory name does not say everything that determines a run (swarm size, knowledge, every
parameter): each summary also holds the run's config key, a sha256 over the whole SwarmSpec
(dataclasses.asdict: a field added later is in it without a change here), the controller
parameters, the engine, the knowledge file's content and the code that decides a result (a hash
of the installed sources, code_sha256: a result of older code is not this code's). A saved run is
reused only if its key is the one asked for; any other is run again in its place.

A saved summary is not trusted either: the batch seals a finished run (runs.seal_run: the sha256 of
its events.jsonl and trajectories.npz, and a digest over the summary itself), and a run is reused,
or counted by a report, only if the seal holds and the summary is a well-formed one (runs.summary_problem:
types, 0 <= rescued <= survivors, finite numbers...). A run that fails either is run again, with
one warning line. The digest has no secret: it finds an edited or damaged file, not a forger who
recomputes it (docs/SECURITY.md).
"""
import functools
import hashlib
import importlib.util
import json
import os
import sys
import time
from dataclasses import asdict, replace

from caepso_ros.core.knowledge import PastKnowledge, counts_from_events, merge_counts
from caepso_ros.knowledge_io import load_knowledge, save_knowledge

from caepso_common.joinkey import file_sha256

from .runs import RunNotFinished, RunTask, run_task, saved_run_problem
from ..swarm import SEED_MAX

METHODS = ('random', 'linear', 'pso', 'aepso', 'caepso', 'caepso+pk', 'caepso+lk', 'oracle', 'oracle-ring')
# Every method and variant a batch can run: name -> (controller, uses past knowledge, overrides of
# ControllerParams). The variants are the ablations of the report: CAEPSO + past knowledge minus
# one heuristic at a time, and AEPSO under the alternative [C] readings of SPEC 4.2 b and g.
VARIANTS = {
    'random': ('random', False, ()),
    'linear': ('linear', False, ()),
    'pso': ('pso', False, ()),
    'aepso': ('aepso', False, ()),
    'caepso': ('caepso', False, ()),
    'caepso+pk': ('caepso', True, ()),
    # the reference that knows the noise model (SPEC 4.7): the Eq. 7 inverse, and the ring filter
    'oracle': ('oracle', False, ()),
    'oracle-ring': ('oracle', False, (('oracle_decoder', 'ring'),)),
    'caepso+pk-leave': ('caepso', True, (('leave_force', False),)),
    'caepso+pk-speculation': ('caepso', True, (('speculation', False),)),
    'caepso+pk-sharing': ('caepso', True, (('share_period', 10 ** 9),)),
    'caepso+pk-help': ('caepso', True, (('help_enabled', False),)),
    'aepso-randomties': ('aepso', False, (('choice_ties_random', True),)),
    'aepso-randomties-areasuspend': ('aepso', False, (('choice_ties_random', True), ('suspend_per_area', True))),
    # other readings of the [C] choices, kept as ablations so the report shows what each choice is worth
    'aepso-suspendrandom': ('aepso', False, (('suspend_relocation', 'random'),)),
    'aepso-suspendcentre': ('aepso', False, (('suspend_relocation', 'centre'),)),
    'pso-zerov': ('pso', False, (('random_initial_velocity', False),)),
    'aepso-ackexploit': ('aepso', False, (('help_ack_on_evidence', False),)),
    'caepso+pk-ackexploit': ('caepso', True, (('help_ack_on_evidence', False),)),
    # basic PSO's earlier fitnesses: its own area's credit plus reward only (p follows x, a robot
    # with no better peer in range stays near its start), and the first one, the step reward alone
    # (flat almost everywhere: p and g never move)
    'pso-areafitness': ('pso', False, (('pso_fitness', 'area'),)),
    'pso-rewardfitness': ('pso', False, (('pso_fitness', 'reward'),)),
    # CAEPSO with the learned knowledge (SPEC 4.5) instead of the paper's counts; its speculation
    # (the online re-scoring of the current area) ablated
    'caepso+lk': ('caepso', 'learned', ()),
    'caepso+lk-speculation': ('caepso', 'learned', (('speculation', False),)),
    # the same model with threshold 0 (every area of positive score is worth exploiting): the
    # ablation of the threshold chosen on held-out worlds, a knowledge file of its own
    'caepso+lk-threshold0': ('caepso', 'learned-threshold0', ()),
}
ABLATIONS = ('caepso+pk', 'caepso+pk-leave', 'caepso+pk-speculation', 'caepso+pk-sharing', 'caepso+pk-help',
             'caepso', 'aepso', 'aepso-randomties', 'aepso-randomties-areasuspend', 'aepso-suspendrandom',
             'aepso-suspendcentre', 'pso', 'pso-zerov', 'pso-areafitness', 'pso-rewardfitness')
# the help rule matters where types differ: heterogeneous ablations
HELP_ABLATIONS = ('caepso+pk', 'caepso+pk-help', 'caepso+pk-ackexploit', 'aepso', 'aepso-ackexploit')
SOFTWARE = 'caepso-ros2 0.1.0'
MAX_SEEDS = 100_000   # seeds of one batch: 20000-step runs of a second each make a day of CPU
# the code that decides a result: these packages whole, and the launch_scripts modules that build
# and run a mission (the engines and the spec); plots, reports and the CLI change no figure
RESULT_PACKAGES = ('caepso_common', 'world_sim', 'caepso_ros')
RESULT_MODULES = ('launch_scripts.engines.inprocess', 'launch_scripts.engines.ros', 'launch_scripts.swarm',
                  'launch_scripts.processes', 'launch_scripts.launch_args', 'launch_scripts.summary_from_messages')


def sources_sha256(files):
    """sha256 over (name, content sha256) of each (name, path), in name order."""
    h = hashlib.sha256()
    for name, path in sorted(files):
        h.update(name.encode() + b'\0' + file_sha256(path).encode() + b'\n')
    return h.hexdigest()


def _package_sources(package):
    """(package/relative path, path) of every .py file of an installed package (not imported)."""
    spec = importlib.util.find_spec(package)
    out = []
    for root in (spec.submodule_search_locations or []):
        for dirpath, dirnames, names in os.walk(root):
            dirnames[:] = sorted(d for d in dirnames if d != '__pycache__')
            out += [(f'{package}/{os.path.relpath(os.path.join(dirpath, n), root)}', os.path.join(dirpath, n))
                    for n in names if n.endswith('.py')]
    return out


@functools.lru_cache(maxsize=None)
def code_sha256():
    """The hash of the installed sources that decide a result (RESULT_PACKAGES, RESULT_MODULES),
    computed once per process: a change of code is another run key."""
    files = [f for p in RESULT_PACKAGES for f in _package_sources(p)]
    files += [(m, importlib.util.find_spec(m).origin) for m in RESULT_MODULES]
    return sources_sha256(files)


def parse_seeds(text):
    """'1-20' or '1,2,5' or '7' -> list of ints (one-line ValueError otherwise; at most MAX_SEEDS,
    counted before any range is made: 0-100000000000 was a MemoryError)."""
    try:
        seeds = []
        for part in str(text).split(','):
            if '-' in part:
                a, b = part.split('-', 1)
                a, b = int(a), int(b)
                if len(seeds) + max(0, b - a + 1) > MAX_SEEDS:
                    raise OverflowError
                seeds.extend(range(a, b + 1))
            else:
                seeds.append(int(part))
            if len(seeds) > MAX_SEEDS:
                raise OverflowError
    except OverflowError:
        raise ValueError(f'invalid seeds {_short(text)}: more than {MAX_SEEDS} seeds '
                         '(the most a batch takes)') from None
    except ValueError:
        raise ValueError(f'invalid seeds {_short(text)}: use A-B or a comma-separated list of integers') from None
    if not seeds or min(seeds) < 0:
        raise ValueError(f'invalid seeds {text!r}: need at least one seed, all >= 0')
    if max(seeds) > SEED_MAX:
        raise ValueError(f'invalid seeds {text!r}: a seed must be <= {SEED_MAX} (a ROS int64 parameter)')
    return seeds


def _short(text, n=60):
    """repr of text, cut to n characters (a seed list can be a megabyte long)."""
    r = repr(text)
    return r if len(r) <= n else r[:n] + '...'


def run_config(spec, engine='inprocess'):
    """Everything that determines a run, as plain data: the whole spec (generic, so fields added to
    WorldConfig, SwarmSpec or ControllerParams are in it), the controller parameters it yields, the
    engine, the hash of the code (code_sha256) and the knowledge file's content hash (not its
    path: another file at the same path is another run, the same file elsewhere the same run)."""
    config = asdict(spec)
    knowledge = config.pop('knowledge_file')
    used = knowledge if spec.controller == 'caepso' else ''
    config.update(controller_params=asdict(spec.controller_params()), engine=engine, software=SOFTWARE,
                  code_sha256=code_sha256(),
                  knowledge_sha256=file_sha256(used) if used else '')
    return config


def run_config_key(spec, engine='inprocess'):
    """SHA-256 of everything that decides a run's result (run_config): a saved run is reused only
    under the same key."""
    text = json.dumps(run_config(spec, engine), sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def batch_layout(spec):
    """A batch's distributed run: every robot of the swarm a node of one `robots` process, unless
    the spec asks for more than one robot a process itself. Each robot is still its own node on
    its own topics (the information boundary is the topics: no node subscribes another robot's),
    and the events are those of one process per robot (test_scale). But a 5-robot run starts twice
    as soon and takes half the CPU: one robot process starts and stops instead of five, and a
    step wakes two processes instead of six (bench/README.md, 2026-12-25). `caepso run --engine
    ros` and the launch file keep one process per robot, the layout the paper's system describes."""
    if spec.robots_per_process != 1:
        return spec
    return replace(spec, robots_per_process=spec.world.robots)


def run_key(method, spec, engine='inprocess', tag=''):
    """The run's directory; `tag` names what a set changes beyond scenario, noise and steps (the
    noise weights of a shift set, a swarm size): runs of two such sets never share a directory."""
    w = spec.world
    extra = (f'-{tag}' if tag else '') + ('' if w.max_steps == 20000 else f'-{w.max_steps}steps')
    # both engines give the same events, but not the same summary (engine, speed): apart
    extra += '' if engine == 'inprocess' else f'-{engine}'
    return os.path.join('runs', f'{w.scenario}-{w.noise}{extra}', method, f'seed_{w.seed:04d}')


def make_task(method, base, seed, knowledge_file='', engine='inprocess', learned_file='', tag='', world=()):
    """The run of `method` (a VARIANTS name) on base's world with this seed, by that engine.
    knowledge_file: the paper's past knowledge (caepso+pk*); learned_file: the learned knowledge
    (caepso+lk*); world: WorldConfig changes of this run only (a shift set's noise weights).
    A distributed run of a batch has all its robots in one `robots` process (batch_layout)."""
    if engine not in ('inprocess', 'ros'):
        raise ValueError(f'invalid engine {engine!r}: must be inprocess or ros')
    controller, uses_knowledge, overrides = VARIANTS[method]
    if isinstance(uses_knowledge, str):    # a learned kind: learned_file, or {kind: file}
        kfile = learned_file.get(uses_knowledge, '') if isinstance(learned_file, dict) else (
            learned_file if uses_knowledge == 'learned' else '')
        if not kfile:
            raise ValueError(f'method {method} needs a {uses_knowledge} knowledge file')
    else:
        kfile = knowledge_file if uses_knowledge else ''
    spec = replace(base.with_world(seed=seed, **dict(world)), controller=controller, knowledge_file=kfile,
                   robot_overrides=tuple(base.robot_overrides) + overrides)
    if engine == 'ros':
        spec = batch_layout(spec)
    return RunTask(run_key(method, spec, engine, tag), spec, spec.knowledge_file, engine,
                   run_config_key(spec, engine))


def run_batch(tasks, root, jobs=1, label='runs', quiet=False):
    """Run tasks (skipping finished ones); returns {key: summary}. Ctrl-C keeps finished runs.
    jobs: runs in parallel on this machine, or an executor (executor.py: a Dask cluster)."""
    os.makedirs(root, exist_ok=True)
    unique = list({t.key: t for t in tasks}.values())
    first = {t.key: t for t in unique}
    clash = next((t for t in tasks if t.config_key != first[t.key].config_key), None)
    if clash is not None:   # two configurations for one directory: never one result for both
        raise ValueError(f'{clash.key}: two different runs of this batch would share this directory')
    results, t0, done_new, failed = {}, time.monotonic(), 0, []
    todo = []
    for t in unique:
        summary, why = saved_run_problem(os.path.join(root, t.key), t.config_key)
        if why is not None:   # a damaged or edited result: never counted, run again
            print(f'{label}: warning: {os.path.join(root, t.key)}: {why}: running it again', file=sys.stderr)
        if summary is None:
            todo.append(t)

    def report(key, summary, cached):
        nonlocal done_new
        if key is not None:
            results[key] = summary
        if cached:
            return
        done_new += 1   # runs ended in this batch, finished or failed
        if quiet:
            return
        elapsed = time.monotonic() - t0
        left = (len(todo) - done_new) * elapsed / done_new
        print(f'\r{label}: {len(results)}/{len(unique)} done, {len(failed)} failed, {len(todo) - done_new} '
              f'remaining, {elapsed:.0f} s, ~{left:.0f} s left   ', end='', file=sys.stderr, flush=True)

    for t in unique:
        if t not in todo:
            report(*run_task((t, root)))
    # the runs to do, wherever `jobs` runs them (executor.py: a local pool, or a Dask cluster); a
    # run that did not end `done` is a failed run, counted and named, while the others go on
    from contextlib import closing
    from .executor import as_executor
    # closing: on Ctrl-C the executor stops its pool or cancels its cluster tasks at once
    with closing(as_executor(jobs).run(todo, root)) as outcomes:
        for key, summary, cached, why in outcomes:
            if why is None:
                report(key, summary, cached)
            else:
                failed.append(why)
                if not quiet:
                    print(f'\n{label}: {why}', file=sys.stderr, flush=True)
                report(None, None, False)
    if todo and not quiet:
        print(file=sys.stderr)
    if failed:   # never a result from a batch with a run that did not finish: a rerun redoes those
        raise RunNotFinished(failed[0] if len(failed) == 1 else
                             f'{len(failed)} of {len(todo)} runs did not finish (each line above); '
                             f'the first: {failed[0]}')
    return results


def load_events(root, key):
    """The event log (events.jsonl) of a saved run, as dicts."""
    with open(os.path.join(root, key, 'events.jsonl')) as f:
        return [json.loads(line) for line in f if line.strip()]


def knowledge_from_runs(root, keys, provenance):
    """Past knowledge counted from the area-choice events of these runs (in key order), with its
    provenance."""
    k = PastKnowledge((0,) * 8, (0,) * 8, (0,) * 8)
    for key in sorted(keys):
        k = merge_counts(k, counts_from_events(load_events(root, key)))
    return PastKnowledge(k.a, k.b, k.c, provenance)


def training_tasks(base, seeds, engine='inprocess'):
    """The training runs (AEPSO, SPEC 5.2) of these seeds, from which past knowledge is counted."""
    return [make_task('aepso', base, s, engine=engine) for s in seeds]


def training_key(tasks):
    """One key for a training phase: those of its runs (in the knowledge file's provenance)."""
    return hashlib.sha256(' '.join(sorted(t.config_key for t in tasks)).encode()).hexdigest()


def trained_knowledge_matches(path, base, seeds, engine='inprocess'):
    """True if path is a knowledge file that train(base, seeds, engine) wrote (its provenance holds
    the training key of exactly these runs); a file of another training is trained again."""
    try:
        k = load_knowledge(path)
    except (OSError, ValueError):
        return False
    return k.provenance.get('training_key') == training_key(training_tasks(base, seeds, engine))


def train(base, seeds, out_file, root, jobs=1, quiet=False, engine='inprocess'):
    """SPEC 4.4.1: AEPSO runs, their area choices counted into a past-knowledge file."""
    tasks = training_tasks(base, seeds, engine)
    run_batch(tasks, root, jobs, label='training', quiet=quiet)
    w = base.world
    provenance = {'software': SOFTWARE, 'phase': 'training', 'controller': 'aepso', 'engine': engine,
                  'training_key': training_key(tasks),
                  'runs': len(seeds), 'seeds': list(seeds), 'scenario': w.scenario, 'noise': w.noise,
                  'world': dict(p.split('=', 1) for p in w.with_(seed=0).as_params()),
                  'controller_params': {k: str(v) for k, v in vars(base.controller_params()).items()}}
    knowledge = knowledge_from_runs(root, [t.key for t in tasks], provenance)
    save_knowledge(out_file, knowledge)
    return knowledge


def test(base, seeds, knowledge_file, root, jobs=1, methods=('caepso+pk',), quiet=False, engine='inprocess'):
    """The testing phase: methods on seeds with one knowledge file, of the kind the methods use
    (caepso+pk*: the paper's past knowledge; caepso+lk*: learned knowledge)."""
    from caepso_ros.core.learned import LearnedKnowledge
    k = load_knowledge(knowledge_file)  # refuse a bad file before any run starts
    kind = 'learned' if isinstance(k, LearnedKnowledge) else True
    wrong = [m for m in methods if VARIANTS[m][1] not in (False, kind)]
    if wrong:
        what = 'learned knowledge' if kind == 'learned' else "the paper's past knowledge"
        raise ValueError(f'{knowledge_file}: holds {what}, which method {wrong[0]} does not use '
                         f'(caepso+pk: past knowledge from caepso train; caepso+lk: caepso train --learned)')
    learned = knowledge_file if kind == 'learned' else ''
    tasks = {(m, s): make_task(m, base, s, knowledge_file, engine, learned_file=learned)
             for m in methods for s in seeds}
    results = run_batch(list(tasks.values()), root, jobs, label='testing', quiet=quiet)
    return {m: [results[tasks[m, s].key] for s in seeds] for m in methods}
