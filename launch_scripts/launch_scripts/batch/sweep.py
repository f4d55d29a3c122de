"""`caepso sweep SPEC.yaml --out DIR`: runs over a grid (or a list) of world and robot parameters,
for several methods and seeds, and a table and plots of how the results move with them.

The YAML file (docs/OPERATIONS.md "Sweeps and clusters"; examples in launch_scripts/sweeps/):

  title: Swarm size x communication range      # optional
  methods: [caepso+pk, aepso]                  # names of `caepso test --methods` (and the ablations)
  seeds: 1001-1010                             # A-B, a,b,c, or a list
  engine: inprocess                            # or ros: every run a distributed mission
  knowledge: bundled                           # for +pk methods: a file (relative to the YAML) or bundled
  base: {max_steps: 20000}                     # parameters every point shares
  grid: {robots: [3, 5, 10], comm_range: [25, 100]}   # every combination ...
  # points: [{robots: 5, radio_loss: 0.1}, ...]       # ... or a list of points

Every parameter is one the nodes already have: a world parameter (world_sim.core.config.WorldConfig,
docs/INTERFACES.md "World parameters") or a robot parameter (ControllerParams, docs/INTERFACES.md
"Robot parameters"; not those the world sets for every robot, such as swarm_size). The whole file is checked before any
run starts: an unknown key or a bad value is one line (exit 2).

Runs go through experiment.run_batch (so through --jobs or --scheduler like every batch), one
directory each, DIR/points/<point>/runs/<scenario>-<noise>/<method>/seed_NNNN, <point> naming the
swept values (robots=10,comm_range=25): a rerun resumes, Ctrl-C keeps finished runs, and a saved
run counts only if it ended `done` with the configuration asked for (its config_key). DIR/sweep.json
(written first) is what `caepso report DIR` redraws DIR/sweep.md, sweep.csv and figures/ from.
"""
import csv
import difflib
import io
import itertools
import json
import math
import os
from dataclasses import dataclass, fields, replace
from statistics import mean

from world_sim.core.config import WorldConfig
from caepso_common import geometry
from caepso_common.files import write_atomic

from caepso_ros.core.params import ControllerParams

from . import experiment, runs
from ..swarm import SEED_MAX, SwarmSpec

TOP_KEYS = ('title', 'methods', 'seeds', 'engine', 'knowledge', 'base', 'grid', 'points')
WORLD_FIELDS = {f.name: f for f in fields(WorldConfig) if f.name != 'seed'}
ROBOT_FIELDS = {f.name: f for f in fields(ControllerParams) if f.name not in geometry.FROM_WORLD}
METRICS = (('rescued_pct', 'rescued %'), ('time_to_rescue', 'time to rescue (steps)'),
           ('eliminated', 'eliminated survivors'), ('mapped_pct', 'mapped %'))


MAX_POINTS = 10_000   # points of one sweep (a grid counted before it is made): checked in a few seconds
MAX_RUNS = 1_000_000   # points x methods x seeds


class SweepError(ValueError):
    """One line: the file, where in it, and what is wrong."""


@dataclass(frozen=True)
class Sweep:
    """A sweep as read from its file and checked: methods, seeds, engine, knowledge, the base
    values and every point's values."""
    title: str
    methods: tuple
    seeds: tuple
    engine: str
    knowledge: str       # absolute path, '' if no method uses past knowledge
    base: tuple          # ((name, value), ...) every point shares
    points: tuple        # (((name, value), ...), ...) the swept values of each point
    swept: tuple         # names of the swept parameters, in the file's order

    def point_specs(self):
        """[(point name, SwarmSpec)] of every point."""
        return [(point_name(p), point_spec(dict(self.base), dict(p))) for p in self.points]

    def tasks(self):
        """{(point name, method, seed): RunTask} of the whole sweep."""
        out = {}
        for name, spec in self.point_specs():
            for m in self.methods:
                for s in self.seeds:
                    t = experiment.make_task(m, spec, s, self.knowledge, self.engine)
                    # the point's own folder: run_key names scenario, noise and steps, not the swept values
                    out[name, m, s] = replace(t, key=os.path.join('points', name, t.key))
        return out

    def as_json(self):
        """The sweep as sweep.json holds it: what a rerun or `caepso report` reads back
        (read_sweep)."""
        return {'title': self.title, 'methods': list(self.methods), 'seeds': list(self.seeds),
                'engine': self.engine, 'knowledge': self.knowledge or 'none', 'base': dict(self.base),
                'points': [dict(p) for p in self.points], 'swept': list(self.swept)}


def _fmt(v):
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        text = repr(v)
        return text[:-2] if text.endswith('.0') else text
    if isinstance(v, tuple):
        return '-'.join(_fmt(x) for x in v)
    return str(v)


def point_name(point):
    """The folder of a point: its swept values, 'robots=10,comm_range=25' ('base' if none)."""
    return ','.join(f'{k}={_fmt(v)}' for k, v in point) or 'base'


def point_spec(base, point):
    """The SwarmSpec of a point: world parameters into the world, robot ones as overrides."""
    values = {**base, **point}
    world = {k: v for k, v in values.items() if k in WORLD_FIELDS}
    robot = tuple(sorted((k, v) for k, v in values.items() if k in ROBOT_FIELDS))
    return SwarmSpec(robot_overrides=robot).with_world(**world)


def _coerce(name, value, where):
    """value as the parameter's own type (a float parameter given 100 is 100.0, as on the command
    line: the same run has the same config key), or a SweepError line."""
    f = WORLD_FIELDS.get(name) or ROBOT_FIELDS.get(name)
    if f is None:
        known = sorted(WORLD_FIELDS) + sorted(ROBOT_FIELDS)
        close = difflib.get_close_matches(name, known, n=1)
        hint = f'; did you mean {close[0]!r}?' if close else ''
        if name == 'seed':
            hint = '; give the seeds with the top-level key seeds'
        elif name in geometry.FROM_WORLD:
            hint = '; every robot takes it from the world (robots, size, max_steps, ...)'
        raise SweepError(f'{where}: unknown parameter {name!r}: not a world or robot parameter{hint}')
    default = f.default

    def bad(why):
        return SweepError(f'{where}: {name}={value!r}: {why}')
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise bad('must be true or false')
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad('must be an integer')
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise bad('must be a finite number')
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise bad('must be a string')
        return value
    if isinstance(default, tuple):   # robot_types (ints), robot_start (numbers)
        if not isinstance(value, (list, tuple)):
            raise bad('must be a list')
        kind = int if name == 'robot_types' else float
        if any(isinstance(x, bool) or not isinstance(x, (int, float)) or (kind is int and not isinstance(x, int))
               for x in value):
            raise bad(f'must be a list of {"integers" if kind is int else "numbers"}')
        return tuple(kind(x) for x in value)
    raise bad('cannot be swept')


def _seeds(value, where):
    if isinstance(value, bool):
        raise SweepError(f'{where}: seeds={value!r}: use A-B, a,b,c or a list of integers')
    if isinstance(value, int):
        value = [value]
    if isinstance(value, str):
        try:
            seeds = experiment.parse_seeds(value)
        except ValueError as e:
            raise SweepError(f'{where}: seeds: {e}') from None
    elif isinstance(value, list) and value and all(isinstance(s, int) and not isinstance(s, bool) for s in value):
        if len(value) > experiment.MAX_SEEDS:
            raise SweepError(f'{where}: seeds: {len(value)} seeds, more than {experiment.MAX_SEEDS} (the most a '
                             'batch takes)')
        seeds = value
    else:
        raise SweepError(f'{where}: seeds={experiment._short(value)}: use A-B, a,b,c or a list of integers')
    if min(seeds) < 0 or max(seeds) > SEED_MAX:
        raise SweepError(f'{where}: seeds: every seed must be in 0..{SEED_MAX}')
    if len(set(seeds)) != len(seeds):
        raise SweepError(f'{where}: seeds: a seed is given twice')
    return tuple(seeds)


def _mapping(value, where, what):
    if not isinstance(value, dict):
        raise SweepError(f'{where}: {what} must be a mapping of parameter: value')
    for k in value:
        if not isinstance(k, str):
            raise SweepError(f'{where}: {what}: key {k!r} is not a parameter name')
    return value


def _bundled_past_knowledge():
    """The paper's past-knowledge file shipped with launch_scripts, whatever kind `caepso run`
    takes by default."""
    from ..knowledge_files import PAST_KNOWLEDGE, bundled_knowledge
    return bundled_knowledge(PAST_KNOWLEDGE)


def sweep_from_mapping(data, where, base_dir='.', check_capacity=True):
    """A Sweep from the YAML (or sweep.json) mapping, every key and value checked, and every
    point's SwarmSpec validated: any problem is one SweepError line naming `where`."""
    if not isinstance(data, dict):
        raise SweepError(f'{where}: not a sweep: the file must be a mapping (title, methods, seeds, base, grid ...)')
    unknown = [k for k in data if k not in TOP_KEYS]
    if unknown:
        close = difflib.get_close_matches(str(unknown[0]), TOP_KEYS, n=1)
        hint = (f'; did you mean {close[0]!r}?' if close
                else f' (keys: {", ".join(TOP_KEYS)}; parameters go under base, grid or points)')
        raise SweepError(f'{where}: unknown key {unknown[0]!r}{hint}')
    title = data.get('title', '')
    if not isinstance(title, str):
        raise SweepError(f'{where}: title must be a string')
    methods = data.get('methods', ['caepso+pk'])
    if isinstance(methods, str):
        methods = [m.strip() for m in methods.split(',')]
    if not isinstance(methods, list) or not methods:
        raise SweepError(f'{where}: methods must be a non-empty list')
    for m in methods:
        if not isinstance(m, str):
            raise SweepError(f'{where}: methods: {experiment._short(m)} is not a method name')
        if m not in experiment.VARIANTS:
            raise SweepError(f'{where}: unknown method {m!r} (choose from {", ".join(experiment.VARIANTS)})')
        if experiment.VARIANTS[m][1] not in (False, True):   # another kind of knowledge file than `knowledge`
            raise SweepError(f'{where}: method {m!r} needs {experiment.VARIANTS[m][1]} knowledge, which caepso sweep '
                             'does not take yet (methods with the paper\'s past knowledge: caepso+pk...)')
    if len(set(methods)) != len(methods):
        raise SweepError(f'{where}: methods: a method is given twice')
    seeds = _seeds(data.get('seeds', '1001-1010'), where)
    engine = data.get('engine', 'inprocess')
    if engine not in ('inprocess', 'ros'):
        raise SweepError(f'{where}: engine={engine!r}: must be inprocess or ros')
    knowledge = ''
    if any(experiment.VARIANTS[m][1] for m in methods):
        k = data.get('knowledge', 'bundled')
        if not isinstance(k, str) or not k.strip() or k == 'none':
            raise SweepError(f'{where}: knowledge={k!r}: a +pk method needs a knowledge file (or bundled)')
        if k == 'bundled':
            knowledge = _bundled_past_knowledge()
            if not knowledge:
                raise SweepError(f'{where}: knowledge: no bundled past-knowledge file found (run `make setup`)')
        else:
            knowledge = os.path.realpath(os.path.join(base_dir, k))
        from caepso_ros.core.knowledge import PastKnowledge
        from caepso_ros.knowledge_io import load_knowledge
        # KnowledgeError: one line naming the file; the +pk methods take the paper's kind only
        if not isinstance(load_knowledge(knowledge), PastKnowledge):
            raise SweepError(f'{where}: knowledge: {knowledge} is not past knowledge of `caepso train` '
                             '(the +pk methods)')
    base = _mapping(data.get('base', {}) or {}, where, 'base')
    base = {k: _coerce(k, v, f'{where}: base') for k, v in base.items()}
    if 'grid' in data and 'points' in data:
        raise SweepError(f'{where}: give grid or points, not both')
    points = []
    if 'grid' in data:
        grid = _mapping(data['grid'], where, 'grid')
        if not grid:
            raise SweepError(f'{where}: grid is empty')
        axes, count = [], 1
        for k, values in grid.items():
            if not isinstance(values, list) or not values:
                raise SweepError(f'{where}: grid: {k} must be a non-empty list of values')
            count *= len(values)
            if count > MAX_POINTS:   # counted before any point is made
                raise SweepError(f'{where}: grid: more than {MAX_POINTS} points (the most a sweep takes)')
            axes.append([(k, _coerce(k, v, f'{where}: grid')) for v in values])
        points = [tuple(p) for p in itertools.product(*axes)]
    elif 'points' in data:
        if not isinstance(data['points'], list) or not data['points']:
            raise SweepError(f'{where}: points must be a non-empty list of mappings')
        if len(data['points']) > MAX_POINTS:
            raise SweepError(f'{where}: points: {len(data["points"])} points, more than {MAX_POINTS} '
                             '(the most a sweep takes)')
        names = []
        for i, p in enumerate(data['points']):
            p = _mapping(p, where, f'points[{i}]')
            for k, v in p.items():   # every key and value checked before one is filled in elsewhere
                _coerce(k, v, f'{where}: points[{i}]')
            names += [k for k in p if k not in names]
        for i, p in enumerate(data['points']):
            # a parameter a point leaves out has the base's value there, else its default
            def value(k, p=p, i=i):
                if k in p:
                    return _coerce(k, p[k], f'{where}: points[{i}]')
                if k in base:
                    return base[k]
                return (WORLD_FIELDS.get(k) or ROBOT_FIELDS.get(k)).default
            points.append(tuple((k, value(k)) for k in names))
    else:
        points = [()]
    both = next((k for p in points for k, _ in p if k in base and 'grid' in data), None)
    if both is not None:
        raise SweepError(f'{where}: {both} is both in base and in grid')
    swept = tuple(k for k, _ in points[0])
    runs = len(points) * len(methods) * len(seeds)
    if runs > MAX_RUNS:
        raise SweepError(f'{where}: {len(points)} points x {len(methods)} methods x {len(seeds)} seeds = {runs} runs, '
                         f'more than {MAX_RUNS} (the most a sweep takes)')
    seen = set()
    for p in points:   # a set: linear (a count of each name was quadratic, 20 minutes at 10**6 points)
        name = point_name(p)
        if name in seen:
            raise SweepError(f'{where}: the point {name} is given twice')
        seen.add(name)
    sweep = Sweep(title, tuple(methods), seeds, engine, knowledge, tuple(sorted(base.items())), tuple(points), swept)
    _check_points(sweep, where, engine, check_capacity)
    return sweep


def _check_points(sweep, where, engine, check_capacity):
    """Every point's SwarmSpec validated (and its swarm size checked against this machine's
    memory), each distinct check once, with a progress line on stderr while it takes more than a
    second."""
    import sys
    import time
    from world_sim.core import capacity
    t0 = last = time.monotonic()
    checked, n = set(), len(sweep.points)
    available = capacity.available_mb()   # once: reading it a point made the checks slow
    base = dict(sweep.base)
    for i, p in enumerate(sweep.points):
        name, spec = point_name(p), point_spec(base, dict(p))
        try:
            spec.validate()
            need = (spec.world.robots, spec.world.max_steps, spec.robots_per_process)
            if check_capacity and need not in checked:
                capacity.check(need[0], engine, need[1], need[2], available=available, who='caepso sweep')
                checked.add(need)
        except ValueError as e:
            raise SweepError(f'{where}: point {name}: {e}') from None
        now = time.monotonic()
        if now - last >= 1.0:
            last = now
            print(f'\rchecking {where}: {i + 1}/{n} points, {now - t0:.0f} s   ', end='', file=sys.stderr, flush=True)
    if last != t0:
        print(file=sys.stderr)


def load_sweep(path, seeds=None):
    """The Sweep of a YAML file (SweepError, one line, for any problem); seeds (text, `caepso sweep
    --seeds`) in place of the file's."""
    import yaml
    from caepso_common.safe_yaml import safe_load
    try:
        with open(path) as f:
            data = safe_load(f)   # an alias bomb is a YAMLError line, before any walk of it
    except OSError as e:
        raise SweepError(f'{path}: cannot read: {e.strerror or e}') from None
    except yaml.YAMLError as e:
        mark = getattr(e, 'problem_mark', None)
        at = f' at line {mark.line + 1}' if mark is not None else ''
        raise SweepError(f'{path}: not YAML{at}: {getattr(e, "problem", None) or e}') from None
    if seeds is not None and isinstance(data, dict):
        data = {**data, 'seeds': seeds}
    return sweep_from_mapping(data, path, os.path.dirname(os.path.abspath(path)))


def run_sweep(sweep, out, jobs=1, quiet=False):
    """Every run of the sweep (resuming), then the report; returns sweep.md's text."""
    os.makedirs(out, exist_ok=True)
    # written first, so that an interrupted sweep can still be reported (`caepso report DIR`)
    write_atomic(os.path.join(out, 'sweep.json'), json.dumps(sweep.as_json(), indent=2) + '\n')
    try:
        experiment.run_batch(list(sweep.tasks().values()), out, jobs, label='sweep', quiet=quiet)
    except runs.RunNotFinished:
        write_report(out)   # what did finish, each cell saying how many runs it holds; exit 1
        raise
    return write_report(out)


def read_sweep(out):
    """The Sweep of a sweep directory, from its sweep.json (checked again as a file would be)."""
    with open(os.path.join(out, 'sweep.json')) as f:
        data = json.load(f)
    if isinstance(data, dict) and data.get('knowledge') == 'none':
        data = {k: v for k, v in data.items() if k != 'knowledge'}
    if isinstance(data, dict):
        data = {k: v for k, v in data.items() if k != 'swept'}
    return sweep_from_mapping(data, os.path.join(out, 'sweep.json'), check_capacity=False)


def time_to_rescue(summary, max_steps):
    """paper.time_to_rescue: mean rescue step over a run's survivors, an unrescued one = max_steps."""
    from . import paper
    return paper.time_to_rescue(summary, max_steps)


def point_rows(out, sweep):
    """One row per (point, method): the swept values and the metrics over the runs that finished."""
    from .paper import ci95
    tasks = sweep.tasks()
    rows = []
    for (name, spec), p in zip(sweep.point_specs(), sweep.points):
        for m in sweep.methods:
            sums = [runs.finished_summary(os.path.join(out, tasks[name, m, s].key), tasks[name, m, s].config_key)
                    for s in sweep.seeds]
            sums = [x for x in sums if x is not None]
            row = {'point': name, 'values': dict(p), 'method': m, 'runs': len(sums), 'of': len(sweep.seeds)}
            if sums:
                row['rescued_pct'], row['rescued_pct_ci95'] = ci95(
                    [100.0 * x['rescued'] / x['survivors'] for x in sums])
                row['time_to_rescue'], row['time_to_rescue_ci95'] = ci95(
                    [time_to_rescue(x, spec.world.max_steps) for x in sums])
                row['eliminated'] = mean(x['eliminated'] for x in sums)
                row['mapped_pct'] = 100.0 * mean(x['mapped_fraction'] for x in sums)
            rows.append(row)
    return rows


def _num(v, digits):
    return '' if v is None or (isinstance(v, float) and math.isnan(v)) else f'{v:.{digits}f}'


def write_csv(rows, sweep, path):
    """Write the rows (one per point and method) as sweep.csv at path, atomically."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    w.writerow(list(sweep.swept) + ['method', 'runs', 'of', 'rescued_pct', 'rescued_pct_ci95', 'time_to_rescue',
                                    'time_to_rescue_ci95', 'eliminated', 'mapped_fraction'])
    for r in rows:
        mapped = r.get('mapped_pct')
        w.writerow([_fmt(r['values'][k]) for k in sweep.swept] + [r['method'], r['runs'], r['of']] +
                   [_num(r.get('rescued_pct'), 2), _num(r.get('rescued_pct_ci95'), 2),
                    _num(r.get('time_to_rescue'), 1), _num(r.get('time_to_rescue_ci95'), 1),
                    _num(r.get('eliminated'), 2), _num(None if mapped is None else mapped / 100.0, 4)])
    write_atomic(path, buf.getvalue())


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def save_plots(rows, sweep, fig_dir):
    """figures/<parameter>.png for each swept parameter: the four metrics against it, one line per
    method (and per value of the other swept parameters), with the 95 % CI where there is one."""
    from .. import plots   # noqa: F401  (the Agg backend and the figures' style)
    import matplotlib.pyplot as plt
    from .paper import METHOD_LABEL
    os.makedirs(fig_dir, exist_ok=True)
    made = []
    colours = plt.get_cmap('tab10').colors
    styles = ('-', '--', ':', '-.')
    markers = ('o', 's', '^', 'v', 'D', 'x', '+', '*')
    for k, param in enumerate(sweep.swept):
        others = [q for q in sweep.swept if q != param]
        values = list(dict.fromkeys(r['values'][param] for r in rows))
        numeric = all(_is_number(v) for v in values)
        xs = sorted(values) if numeric else values
        xpos = {v: (v if numeric else i) for i, v in enumerate(xs)}
        groups = list(dict.fromkeys(tuple(r['values'][q] for q in others) for r in rows))
        fig, axes = plt.subplots(2, 2, figsize=(9, 6), dpi=110, squeeze=False)
        for ax, (metric, label) in zip(axes.ravel(), METRICS):
            for mi, m in enumerate(sweep.methods):
                for gi, g in enumerate(groups):
                    pts = sorted(((xpos[r['values'][param]], r) for r in rows if r['method'] == m and
                                  tuple(r['values'][q] for q in others) == g and r['runs']), key=lambda t: t[0])
                    if not pts:
                        continue
                    x = [t[0] for t in pts]
                    y = [t[1][metric] for t in pts]
                    err = [t[1].get(metric + '_ci95') for t in pts]
                    err = None if any(e is None or math.isnan(e) for e in err) else err
                    name = METHOD_LABEL.get(m, m) + ''.join(f', {q}={_fmt(v)}' for q, v in zip(others, g))
                    ax.errorbar(x, y, yerr=err, label=name, color=colours[mi % 10],
                                ls=styles[gi % len(styles)], marker=markers[gi % len(markers)], ms=3,
                                lw=1, capsize=2)
            ax.set_xlabel(param)
            ax.set_ylabel(label)
            if not numeric:
                ax.set_xticks(range(len(xs)))
                ax.set_xticklabels([_fmt(v) for v in xs])
            ax.grid(True, lw=0.3)
        handles, labels = axes[0][0].get_legend_handles_labels()
        if handles:
            fig.legend(handles, labels, fontsize=6, loc='lower center', ncol=min(4, len(labels)))
        fig.suptitle(f'{sweep.title or "Sweep"}: against {param}', fontsize=9)
        rows_of_legend = -(-len(labels) // 4) if handles else 0
        fig.tight_layout(rect=(0, min(0.35, 0.03 + 0.035 * rows_of_legend), 1, 0.97))
        path = os.path.join(fig_dir, f'{param}.png')
        fig.savefig(path)
        plt.close(fig)
        made.append(path)
    return made


def write_report(out):
    """sweep.md, sweep.csv and figures/ from the runs saved under out (what `caepso report DIR` redraws)."""
    sweep = read_sweep(out)
    rows = point_rows(out, sweep)
    write_csv(rows, sweep, os.path.join(out, 'sweep.csv'))
    figs = save_plots(rows, sweep, os.path.join(out, 'figures'))
    done = sum(r['runs'] for r in rows)
    asked = sum(r['of'] for r in rows)
    base = ', '.join(f'{k}={_fmt(v)}' for k, v in sweep.base) or 'the defaults'
    lines = [f'# {sweep.title or "Sweep"}', '',
             f'{len(sweep.points)} points x {len(sweep.methods)} methods x {len(sweep.seeds)} seeds '
             f'({sweep.seeds[0]}-{sweep.seeds[-1]}), {sweep.engine} engine; every point: {base}'
             f'{"; past knowledge " + os.path.basename(sweep.knowledge) if sweep.knowledge else ""}. '
             f'{done} of {asked} runs finished. Rescued: % of the survivors of a run, mean over runs with '
             'the 95 % confidence interval of the mean. Time to rescue: the mean step at which a survivor '
             'was rescued, an unrescued one counted as max_steps, then over runs. Generated by `caepso sweep`; '
             'redraw with `caepso report DIR`.', '',
             '| ' + ' | '.join(list(sweep.swept) + ['method', 'runs', 'rescued % (95 % CI)',
                                                    'time to rescue (95 % CI)', 'eliminated', 'mapped %']) + ' |',
             '|' + '---|' * (len(sweep.swept) + 6)]
    from .paper import METHOD_LABEL

    def pm(mu, hw, digits):
        return f'{mu:.{digits}f}' + ('' if math.isnan(hw) else f' ± {hw:.{digits}f}')
    for r in rows:
        cells = [_fmt(r['values'][k]) for k in sweep.swept] + [METHOD_LABEL.get(r['method'], r['method'])]
        if not r['runs']:
            cells += [f'0 of {r["of"]}', 'not run yet', '', '', '']
        else:
            cells += [f'{r["runs"]}' + ('' if r['runs'] == r['of'] else f' of {r["of"]}'),
                      pm(r['rescued_pct'], r['rescued_pct_ci95'], 1),
                      pm(r['time_to_rescue'], r['time_to_rescue_ci95'], 0),
                      f'{r["eliminated"]:.1f}', f'{r["mapped_pct"]:.1f}']
        lines.append('| ' + ' | '.join(cells) + ' |')
    lines.append('')
    for path in figs:
        name = os.path.basename(path)
        lines += [f'![against {name[:-4]}](figures/{name})', '']
    text = '\n'.join(lines) + '\n'
    write_atomic(os.path.join(out, 'sweep.md'), text)
    return text
