"""`caepso run`: one mission (in-process or distributed) -> summary.json, events.jsonl, trajectories.png."""
import argparse
import os
import sys

from caepso_ros.core.registry import CONTROLLERS
from world_sim.core.swarm_step import STEP_MODES

from ..knowledge_files import bundled_knowledge
from ..swarm import SwarmSpec
from .common import (UsageError, add_world_args, domain_arg, path_arg, print_summary, probability, readable_file,
                     seed_int)


HELP = 'one mission'
DESCRIPTION = 'Run one mission and write its output directory.'


def add_arguments(parser):
    """The options of `caepso run`."""
    parser.add_argument('--engine', choices=('inprocess', 'ros'), default='inprocess',
                        help='inprocess: one Python process; ros: the world node and one robot process per robot')
    parser.add_argument('--controller', choices=CONTROLLERS, default='caepso', help='robot controller (default caepso)')
    parser.add_argument('--knowledge', type=readable_file, default=None,
                        help='past-knowledge file for caepso (default: the bundled one; "none" via --no-knowledge)')
    parser.add_argument('--no-knowledge', action='store_true', help='CAEPSO without past knowledge')
    add_world_args(parser)
    parser.add_argument('--seed', type=seed_int, default=1,
                        help='run seed: placement and every random draw (0..2**63-1)')
    parser.add_argument('--radio-loss', type=probability, default=0.0,
                        help='probability that the radio drops a copy (0-1)')
    parser.add_argument('--mode', choices=STEP_MODES, default='lockstep',
                        help='ros engine: lockstep (deterministic) or realtime (fixed rate)')
    parser.add_argument('--out', type=path_arg, default=None,
                        help='output directory (default runs/<controller>-seed<N>)')
    parser.add_argument('--force', action='store_true',
                        help='replace the run in --out even if it was made with another configuration')
    parser.add_argument('--domain', type=domain_arg, default=None,
                        help='ros engine: ROS_DOMAIN_ID of the run, 0-232, or "auto" for a free private one '
                             '(default: $ROS_DOMAIN_ID, else 0, as every ROS tool)')
    parser.add_argument('--record', default=None, metavar='BAG',
                        help='ros engine: also record the swarm into the new bag directory BAG (caepso record); '
                             'the world waits for the recorder before step 0, so the bag holds the whole run')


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


def main(a):
    """`caepso run`: one mission by the chosen engine, its output directory and the summary line."""
    knowledge = ''
    if a.controller == 'caepso' and not a.no_knowledge:
        knowledge = a.knowledge or bundled_knowledge()
        if not knowledge:
            raise UsageError('caepso run: no bundled knowledge file found; pass --knowledge FILE or --no-knowledge')
        from caepso_ros.knowledge_io import load_knowledge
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
    from world_sim.core import capacity
    capacity.check(a.robots, a.engine, a.steps, spec.robots_per_process, who='caepso run')
    from ..batch.experiment import run_config_key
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
    interrupted = None   # the in-process run's Ctrl-C or SIGTERM, raised at the end
    if a.engine == 'inprocess':
        from ..engines.inprocess import run_inprocess
        from ..processes import StopBetweenSteps

        def progress(step, world):
            s = world.summary()
            print(f'\rstep {step}/{a.steps}: rescued {s["rescued"]}, eliminated {s["eliminated"]}   ',
                  end='', file=sys.stderr, flush=True)
        from ..engines.inprocess import SetupInterrupted
        with StopBetweenSteps() as stop:
            try:
                summary, _ = run_inprocess(spec, out_dir=out, progress=progress, should_stop=stop)
            except SetupInterrupted:
                raise stop.signal_as_exception() from None   # nothing ran: exit 130 or 143
            if summary.get('ended') == 'interrupted':
                # raised once the partial run's files and summary line are out (below)
                interrupted = stop.signal_as_exception()
        print(file=sys.stderr)
    else:
        from caepso_msgs.msg import WorldStatus

        from ..engines.ros import run_ros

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
    from ..batch.runs import write_summary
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
    from ..plots import save_trajectories
    save_trajectories(os.path.join(out, 'trajectories.npz'), os.path.join(out, 'trajectories.png'),
                      title=f'{a.controller}, {a.scenario}, {a.noise}, seed {a.seed}')
    # an interrupted run's figures are what it reached, not a result: marked (exit 130/143 below)
    print_summary(summary, out, prefix='' if ended == 'done' else 'partial: ')
    if interrupted is not None:
        raise interrupted   # exit 130 or 143, as for the ros engine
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
    from ..batch.runs import saved_summary
    summary = saved_summary(out)
    if found[0] == 'summary.json' and summary is not None and summary.get('config_key') == key:
        return   # the same run again (resumed or repeated): its files are this run's
    if started:
        summary = {'config_key': started}   # said as another configuration below
    what = ('a run made with another configuration' if summary is not None and 'config_key' in summary
            else f'files of another run or tool ({", ".join(found)})')
    raise UsageError(f'caepso run: {out} holds {what}; choose another --out, or pass --force to replace it')
