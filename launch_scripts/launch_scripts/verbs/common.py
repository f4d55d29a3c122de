"""What the verbs of `caepso` share: the parser class whose errors are one line (exit 2), the
argument types, the option groups several verbs take, and the summary line of a run."""
import argparse
import os

from world_sim.core.config import NOISE_MODES, SCENARIOS, WorldConfig

from ..swarm import SEED_MAX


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


def number_in(text, kind, low, high, what, bounds):
    """text as a number of kind (int or float) in [low, high], or a one-line argparse error: text
    is not `what`, or the number must be in `bounds` (the range as the user reads it)."""
    try:
        v = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not {what}')
    if not low <= v <= high:
        raise argparse.ArgumentTypeError(f'{v} must be in {bounds}')
    return v


def probability(text):
    """argparse type of a probability: a number in [0, 1]."""
    return number_in(text, float, 0.0, 1.0, 'a number', '[0, 1]')


def domain_arg(text):
    """A ROS_DOMAIN_ID (0..232, what rclpy accepts with the default port mapping), or 'auto'."""
    if text == 'auto':
        return text
    return number_in(text, int, 0, 232, 'a domain id (0-232) nor "auto"', '0-232')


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
    from ..batch.executor import make_executor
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


def print_summary(s, out, prefix=''):
    """The summary line of a run and where its files are."""
    print(f'{prefix}rescued {s["rescued"]}/{s["survivors"]}, eliminated {s["eliminated"]}, steps {s["steps_run"]}, '
          f'mapped {100 * s["mapped_fraction"]:.1f} %, wall {s["wall_s"]:.2f} s, {s["steps_per_s"]:.0f} steps/s')
    print(f'output: {out}/summary.json, events.jsonl, trajectories.png')


def seed_list(text, default):
    """--seeds (A-B or a,b,c) as a list, or default when it is not given."""
    from ..batch.experiment import parse_seeds
    return parse_seeds(text) if text else default
