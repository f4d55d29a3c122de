"""The `world` executable: the world and radio nodes in one process, from set-up to the end of the run.

What a world process must do besides spinning: a signal ends the run as 'interrupted' with its
output written and every robot told (a done observation), so the world handles SIGINT and SIGTERM
itself (rclpy's handler would shut the context down before that); and at the end it waits for the
robots to acknowledge the done observation, which is what ends a robot.
"""
import signal
import time

from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from caepso_common import spin
from caepso_common.entry import build_or_exit, init_or_exit
from caepso_common.ros_params import seal

from .world_node import WorldNode

DONE_ACK_TIMEOUT = 10.0   # s for every robot to acknowledge the done observation
END_SPIN_S = 1.0          # s at most the world spins after its run, while its robots say they leave


def _robots_left(node):
    """Every robot that joined this world said it leaves (its normal end after the done observation,
    or a signal): nobody is left to hear what the world still has to say to the robots."""
    joins = node.joins
    return all(instance in joins.left for instance in joins.instances.values())


def _wait_for_acks(node):
    """Let the final observations and status reach their subscribers before the publishers go."""
    # the done observation is what ends a robot: a robot that never gets it waits for a restarted
    # world for ever. A starved robot process on a loaded machine can take seconds to acknowledge
    # it (CI saw one miss a 2 s budget), so these get DONE_ACK_TIMEOUT of their own.
    end = time.monotonic() + DONE_ACK_TIMEOUT
    unacked = [i for i, pub in sorted(node.pub_obs.items())
               if not pub.wait_for_all_acked(Duration(seconds=max(0.0, end - time.monotonic())))]
    if unacked:
        node.get_logger().warning(f'robots {unacked} did not acknowledge the end of the run in '
                                  f'{DONE_ACK_TIMEOUT:.0f} s: they keep waiting for a world (stop them by hand)')
    # at most 3 s more, whatever the other subscribers do: a writer whose history is not full sends
    # no heartbeat with its samples, so its readers acknowledge at Fast DDS's periodic heartbeat (3 s)
    end = time.monotonic() + 3.0
    for n in (node, node.radio_node):
        for pub in n.publishers:
            left = end - time.monotonic()
            if left <= 0 or not pub.wait_for_all_acked(Duration(seconds=left)):
                return


def _world_and_radio():
    """The world node; its radio node reads the same command line, so it accepts the world's
    parameters and refuses a name neither declares."""
    node = WorldNode()
    seal(node.radio_node, declared=node._parameters)
    return node


def main(args=None):
    """The `world` executable: the world and radio nodes in one process until the run ends."""
    init_or_exit('world', args, signal_handler_options=SignalHandlerOptions.NO)
    node = build_or_exit('world', _world_and_radio)
    received = []

    def on_signal(signum, frame):
        received.append(signum)
        # a second signal: leave at once (output written in finally), but never in the middle of
        # writing it (finished, not yet written): an exception raised inside numpy's zip writer
        # comes out as another one, with a traceback. ros2 launch sends SIGINT again after the
        # terminal's, so that second signal is the rule under launch, not the exception.
        writing = node.run.finished and not node.run.output_written
        if len(received) > 1 and not writing:
            raise KeyboardInterrupt

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    # EventsExecutor is 4x faster than SingleThreadedExecutor here
    executor = EventsExecutor() if node.params.executor == 'events' else SingleThreadedExecutor()
    executor.add_node(node)
    executor.add_node(node.radio_node)
    try:
        # a world serving missions by action ends only by a signal
        spin.spin_until(executor, lambda: (node.run.finished and node.missions is None) or bool(received))
        if received and not node.run.finished and len(received) < 2:
            node.get_logger().warning(f'{signal.Signals(received[0]).name} at step {node.run.world.step}: ending the '
                                      f'run (robots are told it ended, output written)')
            node.interrupt()
        # a reliable publisher that exits at once loses what was not acknowledged yet (a recorder or
        # monitor then misses the end of the run): spin while the robots take the end and say they
        # leave, at most END_SPIN_S; a second signal leaves at once (spin_until takes its
        # KeyboardInterrupt as the end of the spin)
        if len(received) < 2:
            end = time.monotonic() + END_SPIN_S
            spin.spin_until(executor, lambda: time.monotonic() >= end or _robots_left(node), period=0.02)
        if len(received) < 2:
            _wait_for_acks(node)
    except KeyboardInterrupt:
        pass
    finally:
        # nothing cuts the output or the teardown short now (a hung teardown still gets SIGKILL)
        spin.ignore_signals()
        if not node.run.output_written:       # never finished, or a signal cut _finish short
            node.write_output(node.run.ended or 'interrupted')
        spin.close(executor, [node.radio_node, node])


if __name__ == '__main__':
    main()
