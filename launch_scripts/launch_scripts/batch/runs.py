"""One run of a batch and its saved result: what the batches (experiment), the executors
(executor) and the CLI share.

  RunTask           one run: its directory key, swarm, engine and the config key a saved run must match
  run_task          run it (or take its finished run), seal and write its summary.json last
  RunNotFinished    a run, or a batch, that did not finish: no result is reported from it
  saved_summary, finished_summary, saved_run_problem, seal_run, seal_problem, summary_problem,
  write_summary     the checks a saved run passes before it is reused or counted, and its writing

A finished run is sealed (seal_run: the sha256 of its events.jsonl and trajectories.npz, and a
digest over the summary itself), and reused, or counted by a report, only if the seal holds and the
summary is a well-formed one (summary_problem). experiment.py's docstring says why.
"""
import hashlib
import json
import math
import os
from dataclasses import dataclass

from caepso_common.joinkey import file_sha256
from caepso_common.files import write_atomic

from ..engines.inprocess import run_inprocess
from ..swarm import SwarmSpec


@dataclass(frozen=True)
class RunTask:
    """One run of a batch: its directory key, the swarm to run, the engine and the config key a
    saved run there must match to be reused."""
    key: str                 # directory of the run, relative to the batch root
    spec: SwarmSpec
    knowledge_file: str = ''  # past knowledge for caepso+pk
    engine: str = 'inprocess'
    config_key: str = ''      # run_config_key of spec and engine: what a saved run must match


def saved_summary(out):
    """The summary.json of a run directory as a dict, or None (missing, unreadable, not a dict)."""
    try:
        with open(os.path.join(out, 'summary.json')) as f:
            summary = json.load(f)
    except (OSError, ValueError):
        return None
    return summary if isinstance(summary, dict) else None


SEALED_FILES = ('events.jsonl', 'trajectories.npz')   # the run's files its summary's seal covers
COUNTS = ('rescued', 'survivors', 'eliminated', 'alive', 'steps_run', 'collisions', 'robots')


def _digest(summary):
    """sha256 of the summary's canonical JSON without its digest."""
    body = {k: v for k, v in summary.items() if k != 'digest'}
    return hashlib.sha256(json.dumps(body, sort_keys=True, allow_nan=True).encode()).hexdigest()


def seal_run(out, summary):
    """The summary with its seal: the sha256 of each of SEALED_FILES in out, and a digest over the
    whole (written last, in summary.json)."""
    sealed = dict(summary, files_sha256={n: file_sha256(os.path.join(out, n)) for n in SEALED_FILES
                                         if os.path.isfile(os.path.join(out, n))})
    sealed['digest'] = _digest(sealed)
    return sealed


def seal_problem(out, summary):
    """Why the seal of a saved run does not hold (one line), or None."""
    if summary.get('digest') != _digest(summary):
        return 'summary.json does not match its digest (edited or damaged)'
    files = summary.get('files_sha256')
    if not isinstance(files, dict) or sorted(files) != [n for n in SEALED_FILES if os.path.isfile(
            os.path.join(out, n))] or not files:
        return "the run's files are not those its summary was sealed with"
    for name, sha in files.items():
        if file_sha256(os.path.join(out, name)) != sha:
            return f'{name} does not match the digest in summary.json (edited or damaged)'
    return None


def _is_count(v):
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _is_finite(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def summary_problem(summary):
    """Why a summary is not a well-formed summary of a run (one line), or None: every figure a
    report takes has its type and range, so none is ever aggregated from a damaged file."""
    if not isinstance(summary, dict):
        return 'summary.json is not a JSON object'
    for k in COUNTS:
        if k in summary or k in ('rescued', 'survivors', 'eliminated', 'steps_run'):
            if not _is_count(summary.get(k)):
                return f'summary.json: {k}={summary.get(k)!r} is not a count (an integer >= 0)'
    r, n, e = summary['rescued'], summary['survivors'], summary['eliminated']
    if n < 1:
        return f'summary.json: survivors={n}: a run has at least one survivor'
    if r + e > n:
        return f'summary.json: rescued {r} + eliminated {e} exceed the survivors ({n})'
    if 'alive' in summary and summary['alive'] > n:
        return f'summary.json: alive {summary["alive"]} exceed the survivors ({n})'
    mapped = summary.get('mapped_fraction')
    if not _is_finite(mapped) or not 0 <= mapped <= 1:
        return f'summary.json: mapped_fraction={mapped!r} is not a fraction in [0, 1]'
    steps = summary.get('rescue_steps', [])
    if not isinstance(steps, list) or len(steps) != r or not all(
            _is_count(x) and x <= summary['steps_run'] for x in steps):
        return f'summary.json: rescue_steps is not one step in 0..steps_run for each of the {r} rescued'
    for k in ('wall_s', 'steps_per_s'):
        if k in summary and not _is_finite(summary[k]):
            return f'summary.json: {k}={summary[k]!r} is not a finite number'
    counts = summary.get('event_counts', {})
    if not isinstance(counts, dict) or not all(isinstance(k, str) and _is_count(v) for k, v in counts.items()):
        return 'summary.json: event_counts is not a mapping of event kind: count'
    return None


def saved_run_problem(out, config_key=None):
    """(summary, why): the summary of a run directory if the run finished (ended 'done') and,
    given config_key, was made with that configuration, sealed and well formed; else None and why
    it is not reused (None for a run that is simply not there, did not finish or is another
    configuration's: those are run again without a word)."""
    summary = saved_summary(out)
    if summary is None or summary.get('ended') != 'done':
        return None, None
    if config_key is not None and summary.get('config_key') != config_key:
        return None, None
    why = summary_problem(summary) or (seal_problem(out, summary) if config_key is not None else None)
    return (None, why) if why else (summary, None)


def finished_summary(out, config_key=None):
    """The summary of a run directory if the run finished (ended 'done') and, given config_key,
    was made with that configuration (and its seal holds); else None. A run that was interrupted,
    whose swarm never joined, or that was made with other parameters or knowledge, wrote a summary
    too: it is not this run, and is run again; so is a summary that fails its checks
    (saved_run_problem), which is never counted."""
    return saved_run_problem(out, config_key)[0]


class RunNotFinished(RuntimeError):
    """A run, or a batch, that did not finish: no result is reported from it (a rerun redoes it)."""


def run_task(args):
    """Run one task (RunTask, batch root) unless its finished run is saved there: (key, summary,
    cached). A run that did not end `done` raises RunNotFinished (its files stay, never counted)."""
    task, root = args
    out = os.path.join(root, task.key)
    summary = finished_summary(out, task.config_key)
    if summary is not None:
        return task.key, summary, True
    if task.engine == 'ros':
        from ..engines.ros import run_ros
        summary = run_ros(task.spec, out)
    else:
        summary, _ = run_inprocess(task.spec, out_dir=out)
    if summary.get('ended') != 'done':
        # kept on disk for a look, never counted: a rerun runs it again
        why = f': {summary["failure"]}' if summary.get('failure') else ''
        raise RunNotFinished(f'{task.key}: the run ended {summary.get("ended")!r} after {summary.get("steps_run")} '
                             f'steps{why} (see {out})')
    # the key and the seal last, in the summary written last: a run that stops before this line is
    # run again
    summary = seal_run(out, dict(summary, config_key=task.config_key))
    write_summary(out, summary)
    return task.key, summary, False


def write_summary(out, summary):
    """Write summary.json atomically: its presence marks a finished run."""
    write_atomic(os.path.join(out, 'summary.json'), json.dumps(summary, indent=2, sort_keys=True) + '\n')
