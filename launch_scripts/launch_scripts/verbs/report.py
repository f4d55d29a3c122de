"""`caepso report`: redraw the figures and tables of saved runs; summary, events and figure of a bag."""
import json
import os
import sys

from .common import UsageError, print_summary


HELP = 'redraw figures and tables of saved runs, or analyse a bag'
DESCRIPTION = ('DIR is a `caepso paper` or `caepso sweep` directory, a `caepso run` directory, or a bag (a directory '
               'with metadata.yaml: summary, events and figure into --out).')


def add_arguments(parser):
    """The options of `caepso report`."""
    parser.add_argument('dir')
    parser.add_argument('--out', default=None, help='for a bag: output directory (default DIR/report)')


def main(a):
    """`caepso report`: redraw the figures and tables of a paper, sweep or run directory, or
    analyse a bag."""
    d = a.dir
    from ..bags.reader import is_bag
    if is_bag(d):
        from ..bags.report import report_command
        return report_command(a)
    if os.path.exists(os.path.join(d, 'sweep.json')):
        from ..batch.sweep import write_report as write_sweep_report
        print(_saved(d, 'sweep', lambda: write_sweep_report(d)))
        return 0
    if os.path.exists(os.path.join(d, 'protocol.json')):
        from ..batch.paper import write_report
        print(_saved(d, 'paper', lambda: write_report(d)))
        return 0
    if os.path.exists(os.path.join(d, 'summary.json')) and os.path.exists(os.path.join(d, 'trajectories.npz')):
        from ..plots import save_trajectories

        def redraw():
            path = os.path.join(d, 'summary.json')
            with open(path) as f:
                try:
                    s = json.load(f)
                except ValueError as e:
                    raise ValueError(f'summary.json is truncated or not JSON ({e})') from None
            from ..batch.runs import seal_problem, summary_problem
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
                print_summary(s, d, prefix='partial: ')
                print(f'caepso report: {d}: the run ended {s.get("ended")!r}'
                      f'{": " + str(s["failure"]) if s.get("failure") else ""}; this is no result', file=sys.stderr)
                return 1
            print_summary(s, d)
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
