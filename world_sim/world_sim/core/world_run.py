"""One run of the world node, pure (no ROS): the world, radio and swarm step of a configuration,
and what the node counts and decides around them.

The node owns the clocks, the topics and the logs; what a run is made of (its world, each robot's
seed, its swarm step), whether it is under way, what it dropped and why, what became of each answer
that arrived, the lines a closed step says about lost and rejoined robots, and the summary's fields
beyond the world's are this module's. A mission of a world that stays up is a new WorldRun, as a
restarted world process would have it.
"""
import time

from caepso_common import rng

from .radio import Radio
from .swarm_step import SwarmStep
from .world import World

# s the world waits for the first step of a robot that just joined again, whatever lockstep_timeout
# is: a restarted robot process sends its join at once, while its readers are still being matched
# (the world's view of its endpoints can be the dead process's, not yet expired), so its first
# answer may take longer than a step's deadline (CI saw that one step late with a 0.5 s timeout)
REJOIN_GRACE = 5.0


class WorldRun:
    """The state of one run of the world node (module docstring); config is its WorldConfig,
    params the node's WorldNodeParams."""

    def __init__(self, config, params):
        self.config = config
        self.world = World(config)
        # each robot's own seed, handed in its observations: the run seed, from which the world's
        # survivors can be rebuilt, never leaves the world (SPEC 2.6)
        self.robot_seeds = {i: rng.robot_seed(config.seed, i) for i in self.world.robot_ids}
        self.radio = Radio(config)
        self.swarm = SwarmStep(self.world, self.radio, params.lost_after, params.mode,
                               rejoin_limit=params.rejoin_limit)
        self.recorder = self.swarm.recorder
        self.mode = params.mode
        self.lost_after = params.lost_after
        self.started = self.finished = False
        self.interrupted = False
        self.ended = None             # why the run ended, once it has
        self.failure = None           # why the run failed (ended 'failed'): one line, in the summary
        self.output_written = False   # summary.json and the rest (or the summary) are written
        self.rejected = {'command': 0, 'join': 0}
        # dropped without being hostile: commands of another step (a late robot, a restarted
        # robot answering replayed observations), duplicate answers, and what arrives before the
        # run starts (the transient-local history of a robot that served a previous world), leaves
        # of another instance, and joins of an instance that said it leaves
        self.ignored = {'command_stale': 0, 'command_duplicate': 0, 'outbox_duplicate': 0, 'before_start': 0,
                        'leave_other': 0, 'join_after_leave': 0}
        self.late_now = []            # late in the last step closed (/world/status)
        self.why_lost = {}            # robot id -> why it is lost now (its step's log line; None: said)
        self.given_up_told = set()    # robots told once that they stay lost (rejoin_limit)
        self.refused_at = None        # when a join was last refused (before step 0: the settle time)
        self.rejoin_grace = False     # the next step's deadline is the rejoin grace (step_timeout)
        self.t_created = time.monotonic()
        self.t_start = None

    @property
    def running(self):
        """Whether the run is under way (started, not finished)."""
        return self.started and not self.finished

    def idle(self):
        """No run under way, none to start (a world serving missions, before its first and between
        two): nothing to write, and joins and leaves taken as before a run's step 0."""
        self.started = False
        self.finished = self.output_written = True

    def take_command(self, robot_id, command, outbox_count):
        """A checked command for the swarm step; True when it may complete the step (taken in
        lockstep mode), the rest counted as ignored."""
        verdict = self.swarm.add_command(robot_id, command, outbox_count)
        if verdict != 'taken':
            self.ignored['command_' + verdict] += 1
        return verdict == 'taken' and self.mode == 'lockstep'

    def take_outbox(self, robot_id, message):
        """An admitted peer message for the swarm step: its verdict ('taken', 'duplicate', 'stale',
        'ahead', or 'before_start' before step 0), what is dropped without being hostile counted."""
        if not self.started:
            # an honest robot sends only in answer to an observation: this is the history of a
            # robot that served a previous world (transient local), replayed on matching
            self.ignored['before_start'] += 1
            return 'before_start'
        verdict = self.swarm.add_outbox(robot_id, message)
        if verdict == 'duplicate':
            self.ignored['outbox_duplicate'] += 1   # a seq already in, or a robot not waited for
        return verdict

    def close(self):
        """Close the step under way (the swarm step decides); returns its StepResult and the lines
        to log about it, [(level, text)] with level 'warning' or 'info'."""
        result = self.swarm.close()
        lines = []
        for i in result.lost:
            if i in self.why_lost:
                why = self.why_lost.pop(i)
                if why:
                    lines.append(('warning', f'robot {i} lost: {why}'))
                continue
            why = '(its process is gone)' if i in result.gone else f'after {self.lost_after} late steps'
            lines.append(('warning', f'robot {i} lost {why}'))
        for i in result.rejoined:
            x, y = self.world.positions()[i]
            lines.append(('info', f'robot {i} rejoined: waited for from step {result.step + 1}, at ({x:.1f}, {y:.1f})'))
            self.rejoin_grace = True
        return result, lines

    def step_timeout(self, lockstep_timeout):
        """Seconds the step being published may take: lockstep_timeout, or at least REJOIN_GRACE
        for the first step after a robot rejoined (the grace is used up by this call)."""
        if self.rejoin_grace:
            self.rejoin_grace = False
            return max(lockstep_timeout, REJOIN_GRACE)
        return lockstep_timeout

    def wall(self):
        """Seconds since the run started (0 before)."""
        return time.monotonic() - (self.t_start or time.monotonic())

    def write_output(self, output_dir, ended, joined, reasks):
        """Write the run's files in output_dir (summary.json last; '': none) however it ended, and
        return its summary; ended is why it ended, joined {robot id: controller}, reasks the
        observations asked again."""
        extra = self.summary_fields(ended, joined, reasks)
        summary = self.recorder.write(output_dir, **extra) if output_dir else self.recorder.summary(**extra)
        self.output_written = True
        return summary

    def summary_fields(self, ended, joined, reasks):
        """The summary's fields beyond the world's (RunRecorder.summary's extra; write_output's
        arguments)."""
        wall = self.wall()
        c = self.config
        return dict(engine='ros', noise=c.noise, scenario=c.scenario, seed=c.seed, robots=c.robots, ended=ended,
                    wall_s=round(wall, 3), steps_per_s=round(self.world.step / wall, 1) if wall > 0 else 0.0,
                    radio=dict(self.radio.counters), rejected=dict(self.rejected), ignored=dict(self.ignored),
                    reasks=reasks, radio_pending=self.radio.pending(), robots_lost=sorted(self.swarm.lost),
                    **({'failure': self.failure} if self.failure else {}),
                    controllers={str(k): v for k, v in sorted(joined.items())})
