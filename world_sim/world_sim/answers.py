"""A world node's robots' answers to a step: the commands on /robot_<i>/command (command_reader:
read from the bytes, checked) and the peer messages the radio node admitted, each counted and
handed to the run under way (core.world_run.WorldRun), which feeds its swarm step.

A command whose robot says its controller failed ends the run as failed (fail); an answer that may
complete the step asks the node to close it (advance).
"""
from caepso_common import conversions

from .command_reader import checked_command, read_command_bytes
from .log_limit import warn_limited


class Answers:
    """The answers of a world node's robots (module docstring). It is handed what it uses: the
    node's parameters, its logger, and callbacks fail(why) and advance(); the run and its
    SilentRobots (when each realtime robot spoke last) are set for each run (set_run)."""

    def __init__(self, params, logger, *, fail, advance):
        self.params, self.logger, self.fail, self.advance = params, logger, fail, advance
        self.run = self.silent = None

    def get_logger(self):
        """The node's logger (warn_limited's)."""
        return self.logger

    def set_run(self, run, silent):
        """The run answers go to from now on, and its SilentRobots."""
        self.run, self.silent = run, silent

    def on_command_raw(self, robot_id, data):
        """A serialized command (command_reader: a flood's spoofed ids and past steps are refused
        before anything is deserialized)."""
        run = self.run
        kind, value = read_command_bytes(data, robot_id, run.config.robots, run.world.step,
                                         run.running and self.params.mode == 'lockstep')
        if kind == 'message':
            self.on_command(robot_id, *value)
        elif kind == 'stale':
            run.ignored['command_stale'] += 1
        else:
            run.rejected['command'] += 1
            why = f'claims robot_id {value}' if kind == 'spoofed' else f'unreadable ({value})'
            warn_limited(self, f'command on /robot_{robot_id}/command dropped: {why}')

    def on_command(self, robot_id, msg, convert=conversions.command_from_msg):
        """A command (a caepso_msgs/RobotCommand, or command_reader's ReadCommand and its convert)."""
        run = self.run
        if not run.running:
            run.ignored['before_start'] += not run.started
            return
        if msg.failure and msg.robot_id == robot_id:
            # the robot's controller raised: it held still, and a run in which a robot could not
            # decide is no result
            self.fail(' '.join(str(msg.failure).split())[:300])
            return
        cmd, why = checked_command(robot_id, msg, convert, run.config.robots, run.config.grid)
        if why:
            run.rejected['command'] += 1
            warn_limited(self, f'command on /robot_{robot_id}/command dropped: {why}')
            return
        may_close = run.take_command(robot_id, cmd, msg.outbox_count)
        if self.params.mode == 'realtime':
            self.silent.heard(robot_id)
        if may_close:
            self.advance()

    def on_outbox(self, robot_id, message):
        """A robot's peer message, admitted by the radio node: held for its step's barrier."""
        verdict = self.run.take_outbox(robot_id, message)
        if verdict == 'taken' and self.params.mode == 'lockstep':
            self.advance()
        elif verdict == 'ahead':
            # no honest robot is ahead of the world (it answers observations): counted, and said
            self.logger.warning(f'message on /robot_{robot_id}/outbox dropped: step {message.step} is ahead '
                                f'of the world (step {self.run.world.step})', throttle_duration_sec=2.0)
