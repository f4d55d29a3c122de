"""/world/status (latched) and its copy for the launcher, progress.json in the output directory.

The world publishes its status when the run's state changes, when a robot joins or drops out
before the start, is lost or back, when a join is refused, and every status_period steps; the
launcher (engine_ros) shows progress.json as its progress line without joining the graph.
"""
import json
import os
import time

from caepso_msgs import msg as msgs

from caepso_common import conversions
from caepso_common.qos import LATCHED_QOS

from .core.recorder import write_progress


class StatusTopic:
    """Publishes the world node's WorldStatus (and progress.json when it has an output_dir)."""

    def __init__(self, node):
        self.node = node
        self.pub = node.create_publisher(msgs.WorldStatus, '/world/status', LATCHED_QOS)
        self._t = time.monotonic()    # when the last status went out, and at which step
        self._step = 0

    def restart_clock(self):
        """The step rate is counted from now (the run starts)."""
        self._t = time.monotonic()

    def publish(self, state):
        """Publish the status of the world node's run in this state (a WorldStatus constant)."""
        node = self.node
        now = time.monotonic()
        dt = now - self._t
        rate = (node.world.step - self._step) / dt if dt > 0 else 0.0
        self._t, self._step = now, node.world.step
        missing = node.missing() if state == msgs.WorldStatus.WAITING else ()
        msg = conversions.world_status_to_msg(node.world, node.step_ns, state, len(node.joined), node.config.robots,
                                              rate, node.late_now, node.swarm.lost, missing, node.refused)
        self.pub.publish(msg)
        out = node.params.output_dir
        if out:
            os.makedirs(out, exist_ok=True)
            write_progress(os.path.join(out, 'progress.json'), json.dumps(
                {'step': msg.step, 'state': int(state), 'rescued': msg.rescued, 'eliminated': msg.eliminated,
                 'alive': msg.alive, 'max_steps': node.config.max_steps, 'steps_per_s': round(msg.steps_per_s, 1)}))
