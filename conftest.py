"""Session set-up of the test suite: a private ROS environment for this pytest run.

Before any test is collected, os.environ gets this run's ROS_DOMAIN_ID (free-ish in 1..101, or
$CAEPSO_TEST_DOMAIN), ROS_LOG_DIR and ROS_HOME in a temporary folder, and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (see helpers.setup_session). In-process rclpy and every
process started with helpers.spawn use it. At the end of the session every process still running
is stopped (SIGINT, SIGTERM, SIGKILL to its process group) and the temporary folder is removed
(kept when a test failed or CAEPSO_KEEP_TEST_LOGS=1; its path is printed).

Fixtures:
    ros_env   dict: the environment for a ROS subprocess (a copy; change it freely)
    spawn     spawn(cmd, env=None, name=None, cwd=None) like helpers.spawn, but every process it
              started is stopped when the test ends
    recorded  (session) the recorded mission of launch_scripts/test/test_bags.py, shared with test_monitor.py
              and test_play.py
"""

import os
import signal
import warnings

import pytest

import helpers

# How this process handles the stop signals, checked around every test (see _stop_signals).
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

# Test files that share one session fixture (`recorded`) run on one worker of `pytest -n`, so that
# its mission is recorded once, not once per worker.
_SHARED_FIXTURE_GROUPS = {'test_bags.py': 'recorded', 'test_monitor.py': 'recorded',
                          'test_play.py': 'recorded'}


def pytest_configure(config):
    # A shell without job control starts a background job (`make test &` in a script, a CI step
    # run with `&`) with SIGINT ignored, and an ignored signal is inherited across exec: every
    # `caepso run`, `ros2 launch` and node the tests start would then ignore the Ctrl-C the tests
    # send it. The tests run as a terminal's foreground job would: the stop signals handled.
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if signal.getsignal(signal.SIGTERM) == signal.SIG_IGN:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    env = helpers.setup_session()
    config._caepso_env = env
    try:
        import caepso_msgs  # noqa: F401  (built by colcon; importable only in the activated env)
    except ImportError as exc:
        raise pytest.UsageError(
            f'caepso_msgs is not importable ({exc}): run the tests with `make test`, or '
            f'`. ./activate` first (after `make setup`)') from exc


# The files that take minutes (`make test PYTEST_ARGS=--durations=50`): under `pytest -n` they start
# first, so that no worker begins one of them when the others have finished.
_LONG_FILES = ('test_restart.py', 'test_ros2_tools.py', 'test_hostile.py', 'test_faults.py',
               'test_paper.py', 'test_scale.py', 'test_faults_signals.py')


def pytest_collection_modifyitems(config, items):
    """With `pytest -n N --dist loadgroup` (make test) a file's tests stay on one worker, as its
    module fixtures assume; the files of one shared session fixture stay together too. Under
    workers, the long files come first."""
    for item in items:
        name = item.path.name
        item.add_marker(pytest.mark.xdist_group(_SHARED_FIXTURE_GROUPS.get(name, str(item.path))))
    if getattr(config, 'workerinput', None) is not None:
        rank = {name: i for i, name in enumerate(_LONG_FILES)}
        items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


def pytest_report_header(config):
    env = getattr(config, '_caepso_env', None) or {}
    return (f"ROS_DOMAIN_ID={env.get('ROS_DOMAIN_ID')}  ROS_LOG_DIR={env.get('ROS_LOG_DIR')}  "
            f"RMW_IMPLEMENTATION={os.environ.get('RMW_IMPLEMENTATION', '(default)')}")


def pytest_sessionfinish(session, exitstatus):
    reporter = session.config.pluginmanager.get_plugin('terminalreporter')
    say = reporter.write_line if reporter is not None else print
    left = helpers.stop_all()
    if left:
        say(f'conftest: stopped processes the tests left running: {", ".join(left)}')
    keep = exitstatus not in (0, 5) or os.environ.get('CAEPSO_KEEP_TEST_LOGS') == '1'
    if keep:
        say(f'ROS logs and process output kept in {helpers.session_dir()}')
    helpers.end_session(keep_dir=keep)


@pytest.fixture(autouse=True)
def _stop_signals(request):
    """Every test leaves SIGINT and SIGTERM handled as it found them. An ignored signal is
    inherited across exec: after one test left SIGINT ignored in pytest, every `caepso run`,
    `ros2 launch` and node that later tests started ignored its Ctrl-C. A test that changed them is
    named in a warning (pytest's summary shows it, from every xdist worker too)."""
    before = {sig: signal.getsignal(sig) for sig in _STOP_SIGNALS}
    yield
    for sig, handler in before.items():
        if signal.getsignal(sig) != handler and handler is not None:
            signal.signal(sig, handler)
            warnings.warn(f'{request.node.nodeid} left {signal.Signals(sig).name} handled otherwise; '
                          f'restored')


@pytest.fixture
def ros_env():
    """The environment of a ROS subprocess of this run (a fresh copy for each test)."""
    return helpers.ros_env()


@pytest.fixture
def spawn():
    """helpers.spawn whose processes are all stopped (helpers.stop) when the test ends."""
    started = []

    def _spawn(cmd, env=None, name=None, cwd=None, **kwargs):
        proc = helpers.spawn(cmd, env=env, name=name, cwd=cwd, **kwargs)
        started.append(proc)
        return proc

    yield _spawn
    for proc in reversed(started):
        helpers.stop(proc)


@pytest.fixture(scope='session')
def recorded(tmp_path_factory):
    """One real distributed mission recorded by `caepso record` and watched by a `monitor`, with a
    hostile publishing fake FINISHED statuses (test_bags.record_mission), once per session. Here
    and not in test_bags.py: a fixture imported into several test modules is one fixture per module
    there, and the mission ran once for each of test_bags, test_monitor and test_play."""
    from test_bags import record_mission
    return record_mission(tmp_path_factory)


@pytest.fixture
def context():
    """An rclpy context of its own for nodes in the test's process (other tests may hold the
    default one); shut down when the test ends."""
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)
