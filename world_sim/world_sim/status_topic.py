"""/world/status (latched) and its copy for the launcher, progress.json in the output directory.

The world publishes its status when the run's state changes, when a robot joins or drops out
before the start, is lost or back, when a join is refused, and every status_period steps; the
launcher (launch_scripts.engines.ros) shows progress.json as its progress line without joining the graph.
"""
import json
import os
import time

from caepso_msgs import msg as msgs

from caepso_common import conversions

from .core.recorder import write_progress


class StatusTopic:
    """Publishes a world node's WorldStatus on publisher (and progress.json in the run's output
    directory, if it has one); step_ns is the sim time of a step."""

    def __init__(self, publisher, step_ns):
        self.pub = publisher
        self.step_ns = step_ns
        self._t = time.monotonic()    # when the last status went out, and at which step
        self._step = 0

    def restart_clock(self):
        """The step rate is counted from now (the run starts)."""
        self._t = time.monotonic()

    def publish(self, state, run, joins, output_dir):
        """Publish the status of run (a WorldRun) in this state (a WorldStatus constant; None: the
        run's current one); joins: the node's Joins (who joined, who is still missing, the refusals)."""
        if state is None:
            state = (msgs.WorldStatus.WAITING if not run.started else
                     msgs.WorldStatus.FINISHED if run.finished else msgs.WorldStatus.RUNNING)
        world = run.world
        now = time.monotonic()
        dt = now - self._t
        rate = (world.step - self._step) / dt if dt > 0 else 0.0
        self._t, self._step = now, world.step
        missing = joins.missing() if state == msgs.WorldStatus.WAITING else ()
        msg = conversions.world_status_to_msg(world, self.step_ns, state, len(joins.joined), run.config.robots,
                                              rate, run.late_now, run.swarm.lost, missing, joins.refused)
        self.pub.publish(msg)
        if output_dir:
            os.makedirs(output_dir, exist_ok=True)
            write_progress(os.path.join(output_dir, 'progress.json'), json.dumps(
                {'step': msg.step, 'state': int(state), 'rescued': msg.rescued, 'eliminated': msg.eliminated,
                 'alive': msg.alive, 'max_steps': run.config.max_steps, 'steps_per_s': round(msg.steps_per_s, 1)}))
