"""caepso_common.spin: the one spin loop every executable ends by, with a real rclpy executor and
node in a context of the test's own (a timer callback plays what a message callback would do).

That a real SIGINT/SIGTERM ends it is checked on the executables themselves (test_faults and
test_faults_signals: robots, world, launcher; test_monitor: Ctrl-C; test_bags: the recorder)."""
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor

from caepso_common.spin import close, spin_for, spin_until

pytestmark = pytest.mark.timeout(60)


def executor_with_timer(context, kind, on_tick):
    """An executor of `kind` spinning one node whose 20 ms timer calls on_tick(count)."""
    node = rclpy.create_node('spin_test', context=context)
    ticks = []

    def tick():
        ticks.append(time.monotonic())
        on_tick(len(ticks))
    node.create_timer(0.02, tick)
    executor = (EventsExecutor if kind == 'events' else SingleThreadedExecutor)(context=context)
    executor.add_node(node)
    return executor, node, ticks


@pytest.mark.parametrize('kind', ['events', 'single'])
def test_spin_until_returns_true_once_done_and_does_not_spin_after(context, kind):
    executor, node, ticks = executor_with_timer(context, kind, lambda n: None)
    try:
        assert spin_until(executor, lambda: len(ticks) >= 3, period=0.05, context=context) is True
        assert len(ticks) == 3       # done() is asked before every spin_once, so no tick after it
        assert rclpy.ok(context=context)
    finally:
        executor.shutdown()
        node.destroy_node()


@pytest.mark.parametrize('kind', ['events', 'single'])
def test_a_shutdown_ends_the_spin_without_an_error(context, kind):
    # what rclpy's signal handler does on SIGINT/SIGTERM: the context goes down
    executor, node, ticks = executor_with_timer(
        context, kind, lambda n: n == 2 and rclpy.shutdown(context=context))
    t0 = time.monotonic()
    assert spin_until(executor, context=context) is False
    assert time.monotonic() - t0 < 5 and len(ticks) >= 2 and not rclpy.ok(context=context)
    executor.shutdown()
    node.destroy_node()


def test_a_keyboard_interrupt_in_a_callback_ends_the_spin(context):
    def interrupt(n):
        if n == 2:
            raise KeyboardInterrupt
    executor, node, ticks = executor_with_timer(context, 'single', interrupt)
    try:
        assert spin_until(executor, lambda: len(ticks) >= 50, context=context) is False
        assert len(ticks) == 2
    finally:
        executor.shutdown()
        node.destroy_node()


def test_a_runtime_error_while_rclpy_is_up_is_a_real_error(context):
    # only a RuntimeError that a shutdown follows within a second is taken for the shutdown
    def fail(n):
        raise RuntimeError('a real bug')
    executor, node, _ = executor_with_timer(context, 'single', fail)
    try:
        with pytest.raises(RuntimeError, match='a real bug'):
            spin_until(executor, context=context)
    finally:
        executor.shutdown()
        node.destroy_node()


def test_spin_for_spins_about_that_long_and_close_ends_the_context(context):
    executor, node, ticks = executor_with_timer(context, 'events', lambda n: None)
    t0 = time.monotonic()
    spin_for(executor, 0.3, context=context)
    took = time.monotonic() - t0
    assert 0.3 <= took < 2.0 and ticks, (took, len(ticks))
    close(executor, [node], context=context)
    assert not rclpy.ok(context=context)


HUNG_TEARDOWN = '''
import ctypes, sys
import rclpy
from rclpy.executors import SingleThreadedExecutor
from caepso_common import spin
spin.TEARDOWN_LIMIT_S = 1.0
rclpy.init()
executor = SingleThreadedExecutor()   # no node of its own: no DDS participant to start on a loaded machine


class Deadlocked:
    """A node whose teardown never ends, as in Fast DDS's deadlock: waiting in C, holding the GIL
    (a PyDLL call keeps it), so that no Python thread could end the process."""
    def destroy_node(self):
        ctypes.PyDLL(None).sleep(120)


spin.close(executor, [Deadlocked()], exit_status=int(sys.argv[1]))
print('the teardown returned')
'''


@pytest.mark.parametrize('status', [0, 2])
def test_a_hung_teardown_ends_the_process_with_its_own_status_and_one_line(status):
    # a finished process whose DDS teardown deadlocks must neither stay up nor fail its run
    import subprocess
    import sys
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, '-c', HUNG_TEARDOWN, str(status)], capture_output=True, text=True,
                       timeout=50)
    assert p.returncode == status, p.stderr
    assert time.monotonic() - t0 < 20      # the limit (1 s here) and the start-up, far from the 120 s hang
    assert 'the teardown returned' not in p.stdout
    lines = [line for line in p.stderr.splitlines() if 'teardown' in line]
    assert len(lines) == 1 and 'did not end in 1 s' in lines[0] and f'with status {status} ' in lines[0], p.stderr


def test_a_teardown_that_ends_disarms_the_timer(context):
    # close() returned: nothing fires later (the process would end under the next test)
    from caepso_common import spin
    executor, node, _ = executor_with_timer(context, 'single', lambda n: None)
    limit = spin.TEARDOWN_LIMIT_S
    spin.TEARDOWN_LIMIT_S = 0.5
    try:
        close(executor, [node], context=context)
    finally:
        spin.TEARDOWN_LIMIT_S = limit
    time.sleep(1.5)   # past the limit and the exit: still here
