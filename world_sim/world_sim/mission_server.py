"""The /world/run_mission action server (caepso_msgs/action/RunMission) of a world that stays up.

A world node started with missions:=action waits idle; each goal it accepts resets the world to the
goal's mission (world_node.WorldNode.new_run: a run's state from new, as a restarted world process
would have it), the robots start a new run at its step-0 observation (each with the seed the world
derives for it and the mission's length), the mission runs as a one-shot run would, and its summary
is the result. Feedback (step, rescued, eliminated, steps/s) goes out every feedback_period s.

One goal at a time: a goal while a mission runs is rejected, and so is one the robots cannot run
(mission.goal_refusal) or with a value the world refuses; the reason is logged in one line (a goal
response carries no text). A cancel ends the mission as `interrupted` with its files written, as a
signal ends a one-shot run; a failed mission (a controller raised) or a join timeout aborts the goal.
"""
import time

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.task import Future
from caepso_msgs.action import RunMission

from .core.mission import goal_refusal, mission_config, mission_dir, result_fields


class MissionServer:
    """Serves RunMission on the world node `node` (see the module docstring): the node hosts the
    action server and the feedback timer, and runs each mission (new_run, interrupt, on_finish, run).
    base_config and params are the graph's WorldConfig and WorldNodeParams: every mission starts
    from the first and writes in a folder under the second's output_dir."""

    def __init__(self, node, base_config, params):
        self.node = node
        self.base = base_config       # the graph's configuration: every mission starts from it
        self.output_dir = params.output_dir             # missions write in folders under it
        self.feedback_period = params.feedback_period
        self.count = 0                # missions accepted so far (each writes mission-<count>)
        self.goal = None              # the goal handle of the mission under way
        self._done = None             # Future: the summary of the mission under way
        self._feedback = None
        self._last = (0.0, 0)         # (time, step) of the last feedback
        self.server = ActionServer(node, RunMission, '/world/run_mission', execute_callback=self._execute,
                                   goal_callback=self._on_goal, cancel_callback=self._on_cancel)

    def _refuse(self, why):
        self.node.get_logger().warning(f'RunMission goal rejected: {why}')
        return GoalResponse.REJECT

    def _on_goal(self, goal):
        if self.goal is not None or self._done is not None:
            return self._refuse(f'mission {self.count} is under way (one at a time: cancel it or wait for its result)')
        why = goal_refusal(goal, self.node.joins.joined, self.base)
        if why:
            return self._refuse(why)
        try:
            self._config = mission_config(self.base, goal.seed, goal.max_steps, goal.scenario, goal.noise)
        except ValueError as e:
            return self._refuse(str(e))
        # taken from here on, so that a second goal before this one executes is rejected too
        self._done = Future()
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle):
        if goal_handle is not self.goal or self.node.run.finished:
            return CancelResponse.REJECT
        self.node.get_logger().warning(f'mission {self.count} cancelled at step {self.node.run.world.step}: '
                                       f'ending it as interrupted (files written)')
        self.node.interrupt()
        return CancelResponse.ACCEPT

    async def _execute(self, goal_handle):
        node = self.node
        self.count += 1
        self.goal = goal_handle
        out = mission_dir(self.output_dir, self.count)
        config = self._config
        node.on_finish = self._done.set_result
        node.new_run(config, out)
        node.get_logger().info(f'mission {self.count}: seed {config.seed}, {config.max_steps} steps, '
                               f'{config.scenario}, noise {config.noise}' + (f', output {out}' if out else ''))
        self._last = (time.monotonic(), 0)
        self._feedback = node.create_timer(self.feedback_period, self._publish_feedback, clock=node.wall)
        # one feedback at once: a mission shorter than feedback_period still gives its client one
        self._publish_feedback(starting=True)
        try:
            summary = await self._done
        finally:
            node.run.idle()
            node.destroy_timer(self._feedback)
            node.on_finish = None
            self.goal, self._done, self._feedback = None, None, None
        result = RunMission.Result(**result_fields(summary, out))
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif summary.get('ended') == 'done':
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result

    def _publish_feedback(self, starting=False):
        node = self.node
        if self.goal is None or not (node.run.running or starting):
            return
        now, step = time.monotonic(), node.run.world.step
        t, last = self._last
        self._last = (now, step)
        s = node.run.world.summary()
        self.goal.publish_feedback(RunMission.Feedback(
            step=step, rescued=s['rescued'], eliminated=s['eliminated'],
            steps_per_s=(step - last) / (now - t) if now > t else 0.0))
