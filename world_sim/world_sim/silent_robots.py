"""What the world does about robots that have not answered the step under way, before its deadline.

Two things, each checked from the world node's tick:
- ask again: the step's observation (the bytes already sent, not a new observe(), which could draw
  noise) is re-published to each silent robot after REASK_PERIOD, and at that period after;
- gone: a robot still silent after gone_check_after s (or already late) whose process is gone
  (process_liveness) is given up at once instead of after lost_after late steps. In realtime mode,
  where nothing waits for a robot, a robot whose last command is gone_check_after s old and whose
  process is gone leaves the run (tick_realtime): without it a dead realtime robot stays in the
  swarm, held at its last command, for the rest of the run.
"""
import time

# Why ask again: a reader keeps one history for all the writers of its topic, and anyone on the
# domain can write on /robot_<i>/command: a burst of spoofed commands larger than the reader's
# depth, arriving before the world takes the honest one, pushes it out of the history (as
# measured: the world's reader took 1,000-2,400 spoofed commands on that topic in the 60 s wait and
# never the robot's, which the robot had published). A robot asked again for a step it has answered
# sends its answer again, so the step completes as soon as one copy gets through: a flood costs
# time, not the run. (KEEP_ALL readers were tried and do not do it: the honest sample is then
# queued behind up to 400 spoofed ones per topic, and a loaded world slower than the flood stalled
# for minutes.)
REASK_PERIOD = 0.5
GONE_CHECK_PERIOD = 0.25   # s between two looks at the processes of the silent robots


class SilentRobots:
    """Asks silent robots again and gives up those whose process is gone (module docstring)."""

    def __init__(self, swarm, params, liveness, instances, logger, republish):
        """swarm: the run's SwarmStep; params: the node's WorldNodeParams; liveness: its
        ProcessLiveness; instances: {robot id: the instance it joined with}; republish(i, data)
        sends robot i's observation bytes again."""
        self.swarm, self.params, self.liveness, self.instances = swarm, params, liveness, instances
        self.logger, self.republish = logger, republish
        self.reasks = 0               # observations re-published to robots that had not answered
        self.observations = {}        # robot id -> the serialized observation of the step under way
        self._published = None        # when the step under way was published (monotonic)
        self._reasked = self._gone_checked = 0.0
        self._heard = {}              # realtime: robot id -> when its last command came (monotonic)

    def published(self, robot_id, data):
        """Robot robot_id was sent this observation (serialized) for the step under way."""
        self.observations[robot_id] = data

    def step_started(self):
        """The step's observations are all out: its silence is counted from now."""
        self._published = self._reasked = time.monotonic()

    def tick(self):
        """Ask again and check for gone processes, as due; True if a robot was given up."""
        if self._published is None:
            return False
        if self.params.gone_check_after and self._check_gone():
            return True       # the step closes now: nothing to ask again
        self._reask()
        return False

    def _check_gone(self):
        swarm, params = self.swarm, self.params
        now = time.monotonic()
        if now - self._gone_checked < GONE_CHECK_PERIOD:
            return False
        waited = now - self._published
        candidates = [i for i in swarm.missing() if i not in swarm.barrier.gone
                      and (waited >= params.gone_check_after or swarm.barrier.late_streak[i] > 0)]
        if not candidates:
            return False
        self._gone_checked = now
        for i in candidates:
            if self.liveness.robot_gone(i, self.instances.get(i)) and swarm.give_up(i):
                self.logger.warning(f'step {swarm.step}: the process of robot {i} is gone: '
                                    f'lost now, not after {params.lost_after} late steps')
        return bool(swarm.barrier.gone)

    def step_published_at(self):
        """When the step under way was published (monotonic; now if none was)."""
        return self._published if self._published is not None else time.monotonic()

    def heard_at(self, robot_id):
        """When robot robot_id's last command came (realtime; monotonic; now if none did)."""
        return self._heard.get(robot_id, time.monotonic())

    def heard(self, robot_id, now=None):
        """Robot robot_id sent a command (realtime: the measure of its silence)."""
        self._heard[robot_id] = time.monotonic() if now is None else now

    def tick_realtime(self):
        """Realtime mode: robots silent for gone_check_after s whose process is gone leave the run
        (lost when the step closes); returns their ids."""
        swarm = self.swarm
        after = self.params.gone_check_after
        now = time.monotonic()
        if not after or now - self._gone_checked < GONE_CHECK_PERIOD:
            return []
        self._gone_checked = now
        gone = []
        for i in swarm.active():
            silent = now - self._heard.setdefault(i, now)
            if silent >= after and self.liveness.robot_gone(i, self.instances.get(i)) and swarm.leave(i):
                gone.append(i)
                self.logger.warning(f'step {swarm.step}: the process of robot {i} is gone '
                                    f'({silent:.1f} s after its last command): lost now')
        return gone

    def _reask(self):
        now = time.monotonic()
        if now - self._published < REASK_PERIOD or now - self._reasked < REASK_PERIOD:
            return
        self._reasked = now
        swarm = self.swarm
        for i in swarm.missing():
            if i in swarm.barrier.gone or i not in self.observations:
                continue
            self.republish(i, self.observations[i])
            self.reasks += 1
