"""The world's side of the lockstep barrier, pure (no ROS, no clock).

A step may advance when every active robot has answered it: its command has arrived and so have
all the outbox messages the command announced. The node feeds arrivals in whatever order DDS
delivers them; the barrier sorts them, so the step's result never depends on that order. A robot
that misses the deadline is held still for the step ("late"); after `lost_after` late steps in a
row it is declared lost and no longer waited for. A robot known to be gone (its process died:
silent_robots.SilentRobots) is given up at once: not waited for, late and lost in the step
under way, without the lost_after deadlines.
"""


class StepBarrier:
    """One step's barrier over the robots still waited for (rules in this module's docstring):
    collects commands and announced outbox messages, tells when the step may close, and counts
    late steps up to lost."""

    def __init__(self, robot_ids, lost_after=10):
        self.active = set(robot_ids)
        self.lost = set()
        self.lost_after = lost_after
        self.late_streak = {i: 0 for i in robot_ids}
        self.step = 0
        self._reset()

    def _reset(self):
        self.commands = {}
        self.announced = {}
        self.outbox = {}          # robot id -> {seq: message}
        self.gone = set()         # given up in this step: late and lost when it closes

    def add_command(self, command, outbox_count):
        """Returns False for a command of another step or of a robot not waited for."""
        if command.step != self.step or command.robot_id not in self.active:
            return False
        if command.robot_id in self.commands:
            return False          # a duplicate answer: the first one stands
        self.commands[command.robot_id] = command
        self.announced[command.robot_id] = outbox_count
        return True

    def add_outbox(self, robot_id, message):
        """Take one outbox message of this step; False for another step's, an unwaited robot's or a
        duplicate seq (the first one stands)."""
        if message.step != self.step or robot_id not in self.active:
            return False
        box = self.outbox.setdefault(robot_id, {})
        if message.seq in box:
            return False
        box[message.seq] = message
        return True

    def give_up(self, robot_id):
        """A robot whose process is gone: the step no longer waits for it, and closes with it late
        and lost. Returns False for a robot not waited for or that has already answered."""
        if robot_id not in self.active or self.answered(robot_id):
            return False
        self.gone.add(robot_id)
        return True

    def leave(self, robot_id):
        """A robot that left (it said so, or another instance took its id): the step no longer
        waits for it, and it is lost when the step closes, answered or not (an answer it sent
        stands for this step). False for a robot not waited for."""
        if robot_id not in self.active:
            return False
        self.gone.add(robot_id)
        return True

    def answered(self, robot_id):
        """Whether this robot's command and every outbox message it announced have arrived."""
        return (robot_id in self.commands
                and len(self.outbox.get(robot_id, ())) >= self.announced[robot_id])

    def ready(self):
        """Whether the step may close: every active robot answered or is given up."""
        return all(self.answered(i) or i in self.gone for i in self.active)

    def missing(self):
        """Ids of the active robots that have not answered yet, sorted: who a late step waits for."""
        return sorted(i for i in self.active if not self.answered(i))

    def close(self):
        """End the step: returns (commands, outbox pairs in (sender, seq) order, late ids, newly lost).

        Commands of late robots are None (held still); a late robot's partial outbox is dropped so
        that what happened does not depend on how much of it arrived in time.
        """
        order = sorted(self.active)
        outbox = self.outbox
        announced = self.announced
        if not self.gone and len(self.commands) == len(order) and (
                not any(announced.values())      # no message announced: most steps
                or all(len(outbox.get(i, ())) >= n for i, n in announced.items())):
            # every robot answered (the in-process engine's every step): nobody late or lost
            commands = {i: self.commands[i] for i in order}
            pairs = []
            for i in order:
                box = outbox.get(i)
                if box:
                    pairs.extend((i, box[s]) for s in sorted(box))
            streak = self.late_streak
            for i in order:
                streak[i] = 0
            self.step += 1
            self._reset()
            return commands, pairs, [], []
        late = self.missing()
        commands = {i: (None if i in late else self.commands[i]) for i in order}
        pairs = []
        for i in order:
            if i in late:
                continue
            box = outbox.get(i, {})
            pairs.extend((i, box[s]) for s in sorted(box))
        newly_lost = []
        for i in order:
            self.late_streak[i] = self.late_streak[i] + 1 if i in late else 0
            if self.late_streak[i] >= self.lost_after or i in self.gone:
                newly_lost.append(i)
        for i in newly_lost:
            self.active.discard(i)
            self.lost.add(i)
        self.step += 1
        self._reset()
        return commands, pairs, late, newly_lost

    def rejoin(self, robot_id):
        """A lost robot that joins again is waited for from the next step on."""
        if robot_id in self.lost:
            self.lost.discard(robot_id)
            self.active.add(robot_id)
            self.late_streak[robot_id] = 0
            return True
        return False
