"""The linters ROS packages run in their test suites (ament_lint_auto's ament_flake8 and
ament_pep257), run as the real tools over every package of the workspace, the tests, the
benchmarks and the developer scripts; a failure is the tools' own report.

Configuration, chosen on purpose (CONTRIBUTING.md "Lint policy" says the same):
- ament_flake8 with the repository's .flake8: ament's default configuration but lines of 120
  columns, not 99. The code is written to 120; 99 would rewrap some 650 lines for no reader's gain.
- ament_pep257 with the checks that every public module, class, method and function has a
  docstring (D100-D104, D106; D419: not an empty one), not ament's default set: that one ignores
  exactly those and checks the layout of a docstring instead (D213, D209, D400 ...), which would
  rewrite every existing docstring for no gain in what it says.
- Under tests/ a test function's name is its documentation, and pydocstyle counts every `test_*`
  as a public function, so D103 is not checked there; modules, classes and methods of the tests
  (helpers, stand-in nodes) are. bench/ and scripts/ likewise: a benchmark or a developer script
  is a script whose module docstring says what it does and how to run it; its functions (main,
  bench_sizes ...) are the steps of that script, not an interface anyone calls. flake8 checks both like the rest.
- bench/barrier.py is left out: it is a copy of the project's shared reference barrier
  (/work/shared/bench/barrier.py), kept line for line so that the two compare with diff.
- No .py, .msg or .yaml source of the packages, the tests or the benchmarks names an issue or a
  session: a comment says why the code is as it is now, and its history is in the commit messages.
"""
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import helpers

ROOT = helpers.ROOT
# the packages' sources (launch/*.launch.py and setup.py included, their test/ folders too), the
# shared test helpers and session set-up, the benchmarks and the developer scripts
PATHS = ['caepso_common', 'world_sim', 'caepso_ros', 'launch_scripts', 'tests', 'bench', 'scripts'] + \
    [f for f in ('conftest.py',) if (ROOT / f).is_file()]
EXCLUDE = ['bench/barrier.py']
# each package's tests: held to the rules of tests/ (below), not of its modules
TEST_DIRS = [f'{p}/test' for p in ('caepso_common', 'world_sim', 'caepso_ros', 'launch_scripts')
             if (ROOT / p / 'test').is_dir()]
DOCSTRING_CODES = ['D100', 'D101', 'D102', 'D103', 'D104', 'D106', 'D419']

pytestmark = pytest.mark.timeout(120)


def tool(name):
    """The linter's executable: the one next to this Python (the .venv of `make deps`), else on
    PATH (a sourced ROS 2 Jazzy: apt install ros-jazzy-ament-flake8 ros-jazzy-ament-pep257)."""
    here = Path(sys.executable).parent / name
    found = str(here) if here.exists() else shutil.which(name)
    assert found, (f'{name} not found next to {sys.executable} or on PATH: run `make deps` (it is in '
                   f'requirements.txt), or apt install ros-jazzy-{name.replace("_", "-")}')
    return found


def run(cmd):
    """Run a linter from the repository root (its paths are relative to it) and return its output."""
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=100)
    return proc.returncode, proc.stdout + proc.stderr


def sources(*paths):
    """Every Python file the linters must see under these paths (as they walk them: no folder whose
    name starts with '.' or '_')."""
    out = set()
    for p in paths:
        if (ROOT / p).is_file():
            out.add(p)
        for f in (ROOT / p).rglob('*.py'):
            rel = f.relative_to(ROOT)
            if not any(part[0] in '._' for part in rel.parts[:-1]) and str(rel) not in EXCLUDE:
                out.add(str(rel))
    return out


def findings(output):
    """The tools' report without their lists of checked files (those are asserted on apart)."""
    return '\n'.join(line for line in output.splitlines()
                     if not line.startswith(('checking ', '* ')) and line != 'Checked files:')


def checked(pattern, output):
    """The files a linter says it checked (normalised to paths relative to the root)."""
    return {os.path.normpath(m) for m in re.findall(pattern, output, re.M)}


def test_flake8():
    # the paths before --exclude: its nargs='*' would take them as more exclusions
    rc, out = run([tool('ament_flake8'), '--config', str(ROOT / '.flake8'), *PATHS, '--exclude', *EXCLUDE])
    # every source was checked (a mistaken argument list checks something else and finds nothing)
    assert checked(r'^\* (\S+\.py)$', out) == sources(*PATHS), out
    assert rc == 0, findings(out)


# held to every docstring rule but D103 (see above)
SCRIPTS = ['tests', 'bench', 'scripts'] + [p for p in PATHS if p == 'conftest.py'] + TEST_DIRS


@pytest.mark.parametrize('paths, codes', [
    ([p for p in PATHS if p not in SCRIPTS], DOCSTRING_CODES),   # TEST_DIRS excluded below
    (SCRIPTS, [c for c in DOCSTRING_CODES if c != 'D103']),
], ids=['packages', 'tests-and-bench'])
def test_pep257(paths, codes):
    # --select=...: with a space, its nargs='+' would take the paths as codes
    excluded = EXCLUDE + [d for d in TEST_DIRS if d not in paths]
    rc, out = run([tool('ament_pep257'), '--select=' + ','.join(codes), *paths,
                   '--exclude', *excluded])
    want = {f for f in sources(*paths) if not any(f.startswith(d + '/') for d in excluded)}
    assert checked(r'^checking (\S+\.py)$', out) == want, out
    assert rc == 0, findings(out)


# A comment says why the code is as it is now; which issue or session changed it is history, and
# history belongs in the commit messages, where it stays true. Only comments and docstrings could
# say it: no program text names an issue or a session.
HISTORY = re.compile(r'\bissue ?[0-9]+|\bsession ?[0-9]+', re.I)
HISTORY_PATHS = PATHS + ['caepso_msgs']
HISTORY_SUFFIXES = ('.py', '.msg', '.yaml')


def history_mentions(text):
    """The lines (number, text) of a source that name an issue or a session."""
    return [(n, line.strip()) for n, line in enumerate(text.splitlines(), 1) if HISTORY.search(line)]


def test_the_history_finder_sees_issues_and_sessions_and_nothing_else():
    # the words are put together here so that this file does not name what it forbids
    issue, session = 'issue', 'session'
    text = (f'# was in RobotNode before {issue} 10\n"""As {issue.title()} 14 item 4 asked."""\n'
            f'# {session} 5 measured it\n# the {issue} is the noise, t{issue} 3 is not, re{issue}12 neither\n'
            f'x = 1\n# the {session} ends\n')
    assert [n for n, _ in history_mentions(text)] == [1, 2, 3]


def test_no_source_names_an_issue_or_a_session():
    found = []
    for p in HISTORY_PATHS:
        for f in sorted((ROOT / p).rglob('*')):
            rel = f.relative_to(ROOT)
            if (f.suffix in HISTORY_SUFFIXES and f.is_file()
                    and not any(part[0] in '._' for part in rel.parts[:-1])):
                found += [f'{rel}:{n}: {line}' for n, line in history_mentions(f.read_text(errors='replace'))]
    assert not found, 'history in the source (say why the code is as it is now):\n' + '\n'.join(found)
