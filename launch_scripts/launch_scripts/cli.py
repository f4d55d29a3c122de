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

Each verb is a module of launch_scripts.verbs, as ros2cli's verbs are: HELP and DESCRIPTION,
add_arguments(parser) and main(args); this module builds the parser from them and dispatches.
"""
import sys

from caepso_ros.core.knowledge import KnowledgeError

from .processes import Terminated, sigterm_as_interrupt
from .verbs import paper, play, record, report, run, sweep, test, train
from .verbs.common import Parser, UsageError

# the verbs in the order `caepso --help` lists them
VERBS = {'run': run, 'train': train, 'test': test, 'paper': paper, 'sweep': sweep, 'report': report,
         'record': record, 'play': play}


def build_parser():
    """The `caepso` argument parser, every subcommand with its options and help."""
    ap = Parser(prog='caepso', description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='cmd', required=True, parser_class=Parser)
    for name, verb in VERBS.items():
        verb.add_arguments(sub.add_parser(name, help=verb.HELP, description=verb.DESCRIPTION))
    return ap


def main(argv=None):
    """The `caepso` command: parse, run the subcommand, turn a UsageError into one line and exit 2,
    Ctrl-C or SIGTERM into exit 130 or 143."""
    # SIGTERM ends a command like Ctrl-C (children stopped, results kept), only while it runs: main
    # is also called in-process (tests, scripts), whose own handler it gives back
    with sigterm_as_interrupt():
        try:
            a = build_parser().parse_args(argv)
            return VERBS[a.cmd].main(a)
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
