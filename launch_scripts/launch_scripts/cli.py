"""The `caepso` command: run missions, train, test, reproduce the paper, report.

  caepso run    one mission (in-process or distributed) -> summary.json, events.jsonl, trajectories.png
  caepso train  AEPSO training phase -> past-knowledge YAML (SPEC 4.4.1)
  caepso test   CAEPSO testing phase with a knowledge file
  caepso paper  the whole protocol of SPEC 5 -> results.md and figures
  caepso sweep  runs over a grid of world/robot parameters -> sweep.md, sweep.csv, figures
  caepso report redraw figures and tables of saved runs; summary, events and figure of a bag
  caepso record record a swarm into a rosbag2 bag
  caepso play   publish a recorded bag again (as ros2 bag play does)

Every wrong argument or unreadable file gives one line on stderr and exit status 2.
"""
import argparse
import json
import os
import sys
import time

from world_sim.config import NOISE_MODES, SCENARIOS, WorldConfig

from caepso_ros.core.knowledge import KnowledgeError
from caepso_ros.core.registry import CONTROLLERS

from .knowledge_files import bundled_knowledge
from .swarm import SEED_MAX, SwarmSpec


class UsageError(Exception):
    """Bad command-line input: main prints it as one line and exits 2."""


class Parser(argparse.ArgumentParser):
    """argparse with errors as UsageError: one line and exit 2 instead of argparse's usage dump."""

    def error(self, message):  # one line, exit 2 (argparse prints usage too, which is noise here)
        """Raise the error as UsageError (one line, exit 2 in main) instead of printing usage and
        exiting."""
        raise UsageError(f'{self.prog}: {message}')


def int_at_least(minimum):
    """An argparse type: an integer >= minimum, or a one-line error."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not an integer')
        if v < minimum:
            raise argparse.ArgumentTypeError(f'{v} must be >= {minimum}')
        return v
    return parse


positive_int = int_at_least(1)
nonneg_int = int_at_least(0)
# SEED_MAX (swarm.py): a ROS int64 parameter, one rule for both engines


def seed_int(text):
    """argparse type of --seed: an int from 0 to SEED_MAX (the ros engine passes the seed as an
    int64 parameter)."""
    v = nonneg_int(text)
    if v > SEED_MAX:
        raise argparse.ArgumentTypeError(f'{v} must be <= {SEED_MAX} (the run seed is a ROS int64 parameter)')
    return v


def path_arg(text):
    """A file or directory name: '' would silently become the default or the current directory."""
    if not text.strip():
        raise argparse.ArgumentTypeError('must not be empty')
    return text


def probability(text):
    """argparse type of a probability: a number in [0, 1]."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number')
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f'{v} must be in [0, 1]')
    return v


def domain_arg(text):
    """A ROS_DOMAIN_ID (0..232, what rclpy accepts with the default port mapping), or 'auto'."""
    if text == 'auto':
        return text
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a domain id (0-232) nor "auto"')
    if not 0 <= v <= 232:
        raise argparse.ArgumentTypeError(f'{v} must be in 0-232')
    return v


def run_domain(option, environ=os.environ):
    """(domain id or 'auto', where it comes from) of `caepso run --engine ros`: --domain, else
    $ROS_DOMAIN_ID (as every ROS tool reads it), else 0 (ROS's default)."""
    if option is not None:
        return option, '--domain'
    text = environ.get('ROS_DOMAIN_ID', '').strip()
    if text:
        try:
            return domain_arg(text), 'ROS_DOMAIN_ID'
        except argparse.ArgumentTypeError as e:
            raise UsageError(f'caepso run: ROS_DOMAIN_ID={text}: {e}')
    return 0, 'the default: ROS_DOMAIN_ID is not set'


def readable_file(text):
    """argparse type of an input file: it must exist (checked before anything runs); its absolute
    path."""
    if not os.path.isfile(text):
        raise argparse.ArgumentTypeError(f'{text}: no such file')
    return os.path.abspath(text)


def scheduler_arg(text):
    """A Dask scheduler address (tcp://HOST:PORT, as `dask scheduler` prints it), or 'local'."""
    import re
    if text == 'local' or re.fullmatch(r'(?:[a-z]+://)?[^\s/:]+:[0-9]{1,5}', text):
        return text
    raise argparse.ArgumentTypeError(f'{text!r} is not a Dask scheduler address (tcp://HOST:PORT) nor "local"')


def add_scheduler_arg(p):
    """Add --scheduler (a Dask cluster, or local processes) to a subcommand that runs batches."""
    p.add_argument('--scheduler', type=scheduler_arg, default=None, metavar='ADDRESS',
                   help='run on a dask.distributed cluster: tcp://HOST:8786 of a running `dask scheduler`, or '
                        '"local" for a LocalCluster of --jobs worker processes (default: --jobs local processes)')


def executor(a):
    """Where the command's batch runs (executor.py): --scheduler's Dask cluster, else --jobs here."""
    from .executor import make_executor
    return make_executor(a.jobs, a.scheduler)


def add_world_args(p, steps=True):
    """Add the world options every running subcommand shares (scenario, noise, robots and, with
    steps, the step limit)."""
    p.add_argument('--scenario', choices=SCENARIOS, default='homogeneous',
                   help='homogeneous: any robot rescues any survivor; heterogeneous: 2 robot types (SPEC 5.1)')
    p.add_argument('--noise', choices=NOISE_MODES, default=WorldConfig().noise,
                   help='noise on the area credits (SPEC 2.3; default %(default)s)')
    p.add_argument('--robots', type=positive_int, default=5, help='swarm size (default 5)')
    if steps:
        p.add_argument('--steps', type=positive_int, default=20000, help='maximum steps (default 20000)')


def build_parser():
    """The `caepso` argument parser, every subcommand with its options and help."""
    ap = Parser(prog='caepso', description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='cmd', required=True, parser_class=Parser)

    r = sub.add_parser('run', help='one mission', description='Run one mission and write its output directory.')
    r.add_argument('--engine', choices=('inprocess', 'ros'), default='inprocess',
                   help='inprocess: one Python process; ros: the world node and one robot process per robot')
    r.add_argument('--controller', choices=CONTROLLERS, default='caepso', help='robot controller (default caepso)')
    r.add_argument('--knowledge', type=readable_file, default=None,
                   help='past-knowledge file for caepso (default: the bundled one; "none" via --no-knowledge)')
    r.add_argument('--no-knowledge', action='store_true', help='CAEPSO without past knowledge')
    add_world_args(r)
    r.add_argument('--seed', type=seed_int, default=1, help='run seed: placement and every random draw (0..2**63-1)')
    r.add_argument('--radio-loss', type=probability, default=0.0, help='probability that the radio drops a copy (0-1)')
    r.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep',
                   help='ros engine: lockstep (deterministic) or realtime (fixed rate)')
    r.add_argument('--out', type=path_arg, default=None, help='output directory (default runs/<controller>-seed<N>)')
    r.add_argument('--force', action='store_true',
                   help='replace the run in --out even if it was made with another configuration')
    r.add_argument('--domain', type=domain_arg, default=None,
                   help='ros engine: ROS_DOMAIN_ID of the run, 0-232, or "auto" for a free private one '
                        '(default: $ROS_DOMAIN_ID, else 0, as every ROS tool)')
    r.add_argument('--record', default=None, metavar='BAG',
                   help='ros engine: also record the swarm into the new bag directory BAG (caepso record); '
                        'the world waits for the recorder before step 0, so the bag holds the whole run')

    t = sub.add_parser('train', help='AEPSO training phase -> knowledge file',
                       description='Run AEPSO on the training seeds and count its area choices (SPEC 4.4.1).')
    t.add_argument('--runs', type=positive_int, default=20, help='training runs (default 20)')
    t.add_argument('--seeds', default=None, help='A-B or a,b,c (default 1-RUNS)')
    add_world_args(t)
    t.add_argument('--jobs', type=positive_int, default=max(1, (os.cpu_count() or 1)),
                   help='runs in parallel (default: the CPU count)')
    add_scheduler_arg(t)
    t.add_argument('--work', type=path_arg, default='runs/train', help='directory for the training runs')
    t.add_argument('--out', type=path_arg, required=True, help='knowledge YAML to write')
    t.add_argument('--learned', action='store_true',
                   help='fit the learned knowledge (SPEC 4.5: a model of the noise, from the training '
                        'worlds; no runs) instead of counting AEPSO area choices')

    e = sub.add_parser('test', help='CAEPSO testing phase',
                       description='Run CAEPSO with a knowledge file (and, with --methods, the others).')
    e.add_argument('--knowledge', type=readable_file, required=True, help='past-knowledge file from caepso train')
    e.add_argument('--runs', type=positive_int, default=20, help='testing runs per method (default 20)')
    e.add_argument('--seeds', default=None, help='A-B or a,b,c (default 1001-(1000+RUNS))')
    add_world_args(e)
    e.add_argument('--methods', default=None,
                   help='comma-separated, of: random,linear,pso,aepso,caepso,caepso+pk,caepso+lk '
                        '(default: caepso+pk, or caepso+lk for a learned knowledge file)')
    e.add_argument('--jobs', type=positive_int, default=max(1, (os.cpu_count() or 1)),
                   help='runs in parallel (default: the CPU count)')
    add_scheduler_arg(e)
    e.add_argument('--out', type=path_arg, default='runs/test',
                   help='directory for the testing runs (default runs/test)')

    pp = sub.add_parser('paper', help='the whole protocol of SPEC 5',
                        description='Training, the four test sets and the recomputed-noise set; writes DIR/results.md.')
    pp.add_argument('--runs', type=positive_int, default=20, help='runs per method and set (default 20)')
    pp.add_argument('--jobs', type=positive_int, default=max(1, (os.cpu_count() or 1)),
                    help='runs in parallel (default: the CPU count)')
    pp.add_argument('--engine', choices=('inprocess', 'ros'), default='inprocess',
                    help='inprocess (default), or ros: every run a distributed mission (same results, '
                         'some 15 times slower; runs of the two engines are kept apart)')
    pp.add_argument('--steps', type=positive_int, default=20000, help='maximum steps per run (default 20000)')
    pp.add_argument('--sets', default=None, metavar='A,B',
                    help='only these testing sets (names as in results.md, e.g. homogeneous-new,shift-noise-weights); '
                         'default: all')
    pp.add_argument('--out', type=path_arg, required=True,
                    help='protocol directory (runs/, results.md, figures/); a rerun resumes')
    add_scheduler_arg(pp)

    sw = sub.add_parser('sweep', help='runs over a grid of world/robot parameters x methods x seeds',
                        description='Run every point of SPEC (YAML: methods, seeds, base, grid or points; '
                                    'README "Sweeps and clusters"); writes DIR/sweep.md, sweep.csv, figures/.')
    sw.add_argument('spec', type=readable_file, help='sweep YAML file (examples in launch_scripts/sweeps/)')
    sw.add_argument('--out', type=path_arg, required=True,
                    help='sweep directory (points/, sweep.md ...); a rerun resumes')
    sw.add_argument('--seeds', default=None, help="A-B or a,b,c: these seeds instead of the file's (a smaller try)")
    sw.add_argument('--jobs', type=positive_int, default=max(1, (os.cpu_count() or 1)),
                    help='runs in parallel (default: the CPU count)')
    add_scheduler_arg(sw)

    rp = sub.add_parser('report', help='redraw figures and tables of saved runs, or analyse a bag',
                        description='DIR is a `caepso paper` or `caepso sweep` directory, a `caepso run` '
                                    'directory, or a bag (a directory with metadata.yaml: summary, events '
                                    'and figure into --out).')
    rp.add_argument('dir')
    rp.add_argument('--out', default=None, help='for a bag: output directory (default DIR/report)')

    rc = sub.add_parser('record', help='record a swarm into a rosbag2 (MCAP) bag',
                        description='Record the swarm topics into a rosbag2 bag (what `ros2 bag record -e` '
                                    'does), until Ctrl-C, --duration, or the run is FINISHED.')
    rc.add_argument('-o', '--output', required=True, help='bag directory to create')
    rc.add_argument('--topics', default=None, help='regular expression of topics (default: every swarm topic)')
    rc.add_argument('--duration', type=seconds(positive=True), default=None, help='stop after this many seconds')
    rc.add_argument('--drain', type=seconds(), default=1.0,
                    help='seconds to keep recording after the run is FINISHED (default 1)')

    pl = sub.add_parser('play', help='publish a recorded bag again (what `ros2 bag play` does)',
                        description='Publish every message of a rosbag2 (MCAP) bag on its topic, with the QoS '
                                    'it was recorded with, at the recorded pace. Options as `ros2 bag play`.')
    pl.add_argument('bag', help='bag directory (metadata.yaml and its .mcap)')
    pl.add_argument('-r', '--rate', type=seconds(positive=True, what='a rate'), default=1.0,
                    help='rate at which to play back messages (> 0, default 1)')
    pl.add_argument('--topics', nargs='+', default=[], metavar='topic', help='topics to play (default: all)')
    pl.add_argument('-e', '--regex', default='', help='play only topics matching this regular expression')
    pl.add_argument('-x', '--exclude-regex', default='', help='do not play topics matching this regular expression')
    pl.add_argument('--clock', type=seconds(positive=True, what='a frequency'), nargs='?', const=40.0, default=0.0,
                    help='publish /clock at this frequency in Hz (default 40 when given) from the recording\'s '
                         'times; the /clock recorded in the bag is then not played')
    pl.add_argument('-l', '--loop', action='store_true', help='start again at the end, until Ctrl-C')
    pl.add_argument('-m', '--remap', nargs='+', default=[], metavar='FROM:=TO', help='topics to remap')
    pl.add_argument('--start-offset', type=seconds(), default=0.0,
                    help='start this many seconds into the bag (default 0)')
    pl.add_argument('-d', '--delay', type=seconds(), default=0.0,
                    help='sleep this many seconds before playing (each loop), e.g. for discovery')
    return ap


def seconds(positive=False, what='a number of seconds'):
    """An argparse type: a finite number >= 0 (> 0 if positive); nan, inf and negatives are one line."""
    def parse(text):
        import math
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not {what}')
        if not math.isfinite(v) or v < 0 or (positive and v == 0):
            raise argparse.ArgumentTypeError(f'{text!r} must be finite and {"> 0" if positive else ">= 0"}')
        return v
    return parse


def _print_summary(s, out, prefix=''):
    print(f'{prefix}rescued {s["rescued"]}/{s["survivors"]}, eliminated {s["eliminated"]}, steps {s["steps_run"]}, '
          f'mapped {100 * s["mapped_fraction"]:.1f} %, wall {s["wall_s"]:.2f} s, {s["steps_per_s"]:.0f} steps/s')
    print(f'output: {out}/summary.json, events.jsonl, trajectories.png')


def cmd_run(a):
    """`caepso run`: one mission by the chosen engine, its output directory and the summary line."""
    knowledge = ''
    if a.controller == 'caepso' and not a.no_knowledge:
        knowledge = a.knowledge or bundled_knowledge()
        if not knowledge:
            raise UsageError('caepso run: no bundled knowledge file found; pass --knowledge FILE or --no-knowledge')
        from caepso_ros.core.knowledge import load_knowledge
        from caepso_ros.core.learned import LearnedKnowledge
        kind = 'learned' if isinstance(load_knowledge(knowledge), LearnedKnowledge) else 'past'
    spec = SwarmSpec(controller=a.controller, knowledge_file=knowledge, mode=a.mode).with_world(
        seed=a.seed, scenario=a.scenario, noise=a.noise, robots=a.robots, max_steps=a.steps,
        radio_loss=a.radio_loss)
    spec.validate()
    if a.engine != 'ros' and (a.record or a.domain is not None):
        raise UsageError(f'caepso run: {"--record" if a.record else "--domain"} needs --engine ros')
    if a.record and os.path.exists(a.record):
        raise UsageError(f'caepso run: --record {a.record}: exists already (a bag is written into a new directory)')
    # checked before anything is created (a bad ROS_DOMAIN_ID left an empty run directory behind)
    domain, source = run_domain(a.domain) if a.engine == 'ros' else (None, None)
    from world_sim import capacity
    capacity.check(a.robots, a.engine, a.steps, spec.robots_per_process, who='caepso run')
    from .experiment import run_config_key
    key = run_config_key(spec, a.engine)
    out = os.path.abspath(a.out if a.out is not None else os.path.join('runs', f'{a.controller}-seed{a.seed}'))
    if not a.force:
        _refuse_other_run(out, key)
    os.makedirs(out, exist_ok=True)
    # the directory is this configuration's from now on, whatever the run leaves: a ros run stopped
    # by Ctrl-C or a failure has the world's summary.json without config_key (written below only
    # for a run that returns), and the same command must be able to run it again
    from caepso_common.files import write_atomic
    write_atomic(os.path.join(out, RUN_KEY_FILE), key + '\n')
    print(f'caepso run: {a.engine} engine, {a.robots} {a.controller} robots'
          f'{f" with {kind} knowledge" if knowledge else ""}, {a.scenario}, noise {a.noise}, seed {a.seed}, '
          f'up to {a.steps} steps', flush=True)
    if a.engine == 'inprocess':
        from .engine_inprocess import run_inprocess
        from .processes import StopBetweenSteps

        def progress(step, world):
            s = world.summary()
            print(f'\rstep {step}/{a.steps}: rescued {s["rescued"]}, eliminated {s["eliminated"]}   ',
                  end='', file=sys.stderr, flush=True)
        from .engine_inprocess import SetupInterrupted
        with StopBetweenSteps() as stop:
            try:
                summary, _ = run_inprocess(spec, out_dir=out, progress=progress, should_stop=stop)
            except SetupInterrupted:
                raise stop.signal_as_exception() from None   # nothing ran: exit 130 or 143
        print(file=sys.stderr)
    else:
        from caepso_msgs.msg import WorldStatus

        from .engine_ros import run_ros

        def progress(elapsed, status):
            if status is None or status.get('state', WorldStatus.WAITING) == WorldStatus.WAITING:
                line = f'waiting for the robots to join{" and the recorder" if a.record else ""} ({elapsed:.0f} s)'
            else:
                line = (f'step {status["step"]}/{status["max_steps"]}: rescued {status["rescued"]}, '
                        f'eliminated {status["eliminated"]}, {status["steps_per_s"]:.0f} steps/s ({elapsed:.0f} s)')
            print(f'\r{line}   ', end='', file=sys.stderr, flush=True)

        def announce(domain_id):
            where = source if domain != 'auto' else 'a free private domain (--domain auto)'
            print(f'caepso run: ROS_DOMAIN_ID {domain_id} ({where}): `ros2 topic echo /world/status` '
                  f'there shows it{"; recording into " + a.record if a.record else ""}', flush=True)
        summary = run_ros(spec, out, domain_id=None if domain == 'auto' else domain,
                          exact_domain=domain != 'auto', progress=progress, record=a.record, announce=announce)
        print(file=sys.stderr)
    # what made this run, in its summary: a later run into this directory is refused unless it is
    # the same run (or --force)
    from .runs import write_summary
    summary['config_key'] = key
    write_summary(out, summary)
    ended = summary.get('ended')
    if ended == 'failed':
        # no result from a run in which a robot could not decide (its files stay for a look)
        raise RuntimeError(f'the run failed: {summary.get("failure", "see the logs")}; no result is reported '
                           f'(files in {out})')
    if ended not in ('done', 'interrupted'):   # e.g. a world given join_timeout whose robots never came
        raise RuntimeError(f'the run ended {ended!r} after {summary.get("steps_run")} steps; no result is reported '
                           f'(files in {out})')
    from .plots import save_trajectories
    save_trajectories(os.path.join(out, 'trajectories.npz'), os.path.join(out, 'trajectories.png'),
                      title=f'{a.controller}, {a.scenario}, {a.noise}, seed {a.seed}')
    # an interrupted run's figures are what it reached, not a result: marked (exit 130/143 below)
    _print_summary(summary, out, prefix='' if ended == 'done' else 'partial: ')
    if a.engine == 'inprocess' and summary.get('ended') == 'interrupted':
        raise stop.signal_as_exception()   # exit 130 or 143, as for the ros engine
    return 0


RUN_FILES = ('summary.json', 'events.jsonl', 'trajectories.npz', 'progress.json', 'protocol.json', 'metadata.yaml')
RUN_KEY_FILE = '.caepso-config-key'   # config_key of the last `caepso run` started into the directory


def _refuse_other_run(out, key):
    """UsageError if out holds another run's files (or a protocol, a bag): they would be replaced."""
    if not os.path.isdir(out):
        if os.path.exists(out):
            raise UsageError(f'caepso run: --out {out} exists and is not a directory')
        return
    found = [f for f in RUN_FILES if os.path.exists(os.path.join(out, f))]
    if not found:
        return
    try:
        with open(os.path.join(out, RUN_KEY_FILE)) as f:
            started = f.read().strip()
    except OSError:
        started = None
    if started == key:
        return   # the same configuration started here last (finished, interrupted or failed)
    from .runs import saved_summary
    summary = saved_summary(out)
    if found[0] == 'summary.json' and summary is not None and summary.get('config_key') == key:
        return   # the same run again (resumed or repeated): its files are this run's
    if started:
        summary = {'config_key': started}   # said as another configuration below
    what = ('a run made with another configuration' if summary is not None and 'config_key' in summary
            else f'files of another run or tool ({", ".join(found)})')
    raise UsageError(f'caepso run: {out} holds {what}; choose another --out, or pass --force to replace it')


def _seeds(text, default):
    from .experiment import parse_seeds
    return parse_seeds(text) if text else default


def cmd_train(a):
    """`caepso train`: the training runs (AEPSO, SPEC 5.2) and the past-knowledge file counted from
    them, or, with --learned, learned knowledge fitted on training worlds."""
    from .experiment import train
    from caepso_ros.core.knowledge import as_table
    seeds = _seeds(a.seeds, list(range(1, a.runs + 1)))
    base = SwarmSpec().with_world(scenario=a.scenario, noise=a.noise, robots=a.robots, max_steps=a.steps)
    base.validate()
    if a.learned:
        from .experiment import SOFTWARE
        from .learning import train_learned
        k = train_learned(base.world, seeds, a.out, SOFTWARE)
        q = k.quality['held_out']
        print(f'learned knowledge fitted on {len(seeds)} training worlds: on {q["maps"]} held-out worlds '
              f'top-K precision {q["precision_at_k"]:.3f}, at threshold {k.threshold:.3f} precision '
              f'{q["precision"]:.3f}, recall {q["recall"]:.3f}')
        print(f'knowledge written to {a.out}')
        return 0
    from world_sim import capacity
    capacity.check(a.robots, 'inprocess', a.steps, who='caepso train')
    with executor(a) as jobs:
        k = train(base, seeds, a.out, a.work, jobs)
    print(as_table(k))
    print(f'knowledge written to {a.out}')
    return 0


def cmd_test(a):
    """`caepso test`: runs of the chosen methods on a test set, with the mean rescued fraction and
    its 95 % CI."""
    from .experiment import METHODS, test
    from .paper import ci95
    if a.methods is None:
        from caepso_ros.core.knowledge import load_knowledge
        from caepso_ros.core.learned import LearnedKnowledge
        a.methods = 'caepso+lk' if isinstance(load_knowledge(a.knowledge), LearnedKnowledge) else 'caepso+pk'
    methods = tuple(m.strip() for m in a.methods.split(','))
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise UsageError(f'caepso test: unknown method {bad[0]!r} (choose from {", ".join(METHODS)})')
    seeds = _seeds(a.seeds, list(range(1001, 1001 + a.runs)))
    base = SwarmSpec().with_world(scenario=a.scenario, noise=a.noise, robots=a.robots, max_steps=a.steps)
    base.validate()
    from world_sim import capacity
    capacity.check(a.robots, 'inprocess', a.steps, who='caepso test')
    with executor(a) as jobs:
        res = test(base, seeds, a.knowledge, a.out, jobs, methods)
    for m, sums in res.items():
        mu, hw = ci95([100.0 * s['rescued'] / s['survivors'] for s in sums])
        print(f'{m:10s} rescued {mu:5.1f} % ± {hw:.1f} over {len(sums)} runs')
    return 0


def cmd_paper(a):
    """`caepso paper`: the whole protocol of SPEC 5 (training, test sets), results.md printed and
    written."""
    from .paper import protocol, run_paper, select_sets
    select_sets(protocol(a.runs, max_steps=a.steps)[1], a.sets)   # an unknown set: one line, before anything runs
    t0 = time.monotonic()
    with executor(a) as jobs:
        text = run_paper(os.path.abspath(a.out), a.runs, jobs, a.steps, engine=a.engine, sets=a.sets)
    print(text)
    print(f'caepso paper: {time.monotonic() - t0:.0f} s; results in {a.out}/results.md')
    return 0


def cmd_sweep(a):
    """`caepso sweep`: every point of a sweep file by every method and seed, then sweep.md,
    sweep.csv and the figures."""
    from .sweep import load_sweep, run_sweep
    sweep = load_sweep(a.spec, a.seeds)   # the whole file checked before anything runs (one line, exit 2)
    t0 = time.monotonic()
    with executor(a) as jobs:
        print(f'caepso sweep: {len(sweep.points)} points x {len(sweep.methods)} methods x {len(sweep.seeds)} seeds '
              f'on {jobs.describe()}', file=sys.stderr, flush=True)
        text = run_sweep(sweep, os.path.abspath(a.out), jobs)
    print(text)
    print(f'caepso sweep: {time.monotonic() - t0:.0f} s; results in {a.out}/sweep.md, sweep.csv, figures/')
    return 0


def cmd_report(a):
    """`caepso report`: redraw the figures and tables of a paper, sweep or run directory, or
    analyse a bag."""
    d = a.dir
    from .bags.reader import is_bag
    if is_bag(d):
        from .bags.report import report_command
        return report_command(a)
    if os.path.exists(os.path.join(d, 'sweep.json')):
        from .sweep import write_report as write_sweep_report
        print(_saved(d, 'sweep', lambda: write_sweep_report(d)))
        return 0
    if os.path.exists(os.path.join(d, 'protocol.json')):
        from .paper import write_report
        print(_saved(d, 'paper', lambda: write_report(d)))
        return 0
    if os.path.exists(os.path.join(d, 'summary.json')) and os.path.exists(os.path.join(d, 'trajectories.npz')):
        from .plots import save_trajectories

        def redraw():
            path = os.path.join(d, 'summary.json')
            with open(path) as f:
                try:
                    s = json.load(f)
                except ValueError as e:
                    raise ValueError(f'summary.json is truncated or not JSON ({e})') from None
            from .runs import seal_problem, summary_problem
            # the checks a batch makes before it reuses a run: no figure from a damaged summary
            why = summary_problem(s) or (seal_problem(d, s) if isinstance(s, dict) and 'digest' in s else None)
            if why:
                raise ValueError(why)
            try:
                save_trajectories(os.path.join(d, 'trajectories.npz'), os.path.join(d, 'trajectories.png'),
                                  title=f'{s.get("controller", "")}, seed {s.get("seed", "")}')
            except Exception as e:   # a truncated or foreign .npz raises zipfile, numpy, key errors
                raise ValueError(f'trajectories.npz is unreadable ({type(e).__name__}: {e})') from None
            if s.get('ended') != 'done':
                # no result from a run that did not finish (as `caepso report BAG`): what it holds, marked
                _print_summary(s, d, prefix='partial: ')
                print(f'caepso report: {d}: the run ended {s.get("ended")!r}'
                      f'{": " + str(s["failure"]) if s.get("failure") else ""}; this is no result', file=sys.stderr)
                return 1
            _print_summary(s, d)
            return 0
        return _saved(d, 'run', redraw)
    raise UsageError(f'caepso report: {d}: not a run or paper directory (no summary.json or protocol.json)')


def _saved(d, what, read):
    """read() of a saved run or paper directory; any sign of a corrupt file -> one UsageError line."""
    try:
        return read()
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError, EOFError) as e:
        why = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise UsageError(f'caepso report: {d}: unreadable {what} directory: {why}') from None


def cmd_record(a):
    """`caepso record`: record a mission's topics into a bag (launch_scripts.bags.recorder)."""
    from .bags.recorder import record_command
    return record_command(a)


def cmd_play(a):
    """`caepso play`: replay a bag's messages onto the graph (launch_scripts.bags.play)."""
    from .bags.play import play_command
    return play_command(a)


COMMANDS = {'run': cmd_run, 'train': cmd_train, 'test': cmd_test, 'paper': cmd_paper, 'sweep': cmd_sweep,
            'report': cmd_report,
            'record': cmd_record, 'play': cmd_play}


def main(argv=None):
    """The `caepso` command: parse, run the subcommand, turn a UsageError into one line and exit 2,
    Ctrl-C or SIGTERM into exit 130 or 143."""
    from .processes import Terminated, install_sigterm_as_interrupt
    install_sigterm_as_interrupt()   # SIGTERM ends a command like Ctrl-C: children stopped, results kept
    try:
        a = build_parser().parse_args(argv)
        return COMMANDS[a.cmd](a)
    except UsageError as e:
        print(str(e), file=sys.stderr)
        return 2
    except (KnowledgeError, ValueError, FileNotFoundError, OSError) as e:
        print(f'caepso: {e}', file=sys.stderr)
        return 2
    except RuntimeError as e:   # a distributed run that failed: the message names the log
        print(f'caepso: {e}', file=sys.stderr)
        return 1
    except KeyboardInterrupt as e:
        print('\ncaepso: interrupted; finished runs and results written so far are kept', file=sys.stderr)
        return 143 if isinstance(e, Terminated) else 130


if __name__ == '__main__':
    sys.exit(main())
