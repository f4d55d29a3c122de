"""One step of a swarm, pure (no ROS, no clock): what both engines and the tests drive.

A step is: the radio's deliveries for it and each active robot's observation; the robots' answers
(a command and the outbox messages it announced) in whatever order they come; then close(), which
ends the step: late robots held still and counted, lost ones given up, the step's messages routed
(positions before the move), the commands applied, robots that joined again taken back, and the
step's events recorded. The in-process engine calls it with every answer at once; the world node
feeds it what DDS brings and calls close() when the barrier is ready or the deadline passed. Only
the clock, the transport and the logs stay in the node, so one rule set makes both engines' runs.

Realtime mode (the world node's `mode: realtime`) does not wait: each step applies every robot's
latest command (it stays in force until the robot sends another) and routes what robots sent since
the previous step, restamped to this step, since a realtime robot answers whichever observation it
last had. A realtime robot is lost only by leave(): it said it leaves, or its process is gone.

A lost robot joins again through rejoin(); one lost after lost_after late steps more than
rejoin_limit times in a run stays lost (a deaf robot, which sends its joins but never hears its
observations, would otherwise cost lost_after deadlines again and again for the whole run).
"""
from dataclasses import replace
from typing import NamedTuple, Tuple

from caepso_common.protocol import Event

from .lockstep import StepBarrier
from .recorder import RunRecorder

# the world's step modes (module docstring), the one list the node's parameters and the
# launchers check a mode against
STEP_MODES = ('lockstep', 'realtime')


class StepResult(NamedTuple):
    """What close() did: the step closed, its events, and who was late, lost or taken back (a
    NamedTuple: one is made every step, and a frozen dataclass costs several times more)."""
    step: int
    events: list                # of Event, in the order recorded
    late: Tuple[int, ...]       # held still this step (did not answer in time, or gone)
    lost: Tuple[int, ...]       # given up from this step on
    gone: Tuple[int, ...]       # of the lost, those whose process was gone (not lost_after lates)
    rejoined: Tuple[int, ...]   # waited for again from the next step on


class SwarmStep:
    """The world, its radio and the barrier of the step under way (see the module docstring)."""

    def __init__(self, world, radio, lost_after=10, mode='lockstep', rejoin_limit=None):
        if mode not in STEP_MODES:
            raise ValueError(f'invalid mode {mode!r}: must be {" or ".join(STEP_MODES)}')
        self.world = world
        self.radio = radio
        self.mode = mode
        self.rejoin_limit = rejoin_limit   # None: no limit
        self.barrier = StepBarrier(world.robot_ids, lost_after)
        self.late_losses = {}       # robot id -> times lost after lost_after late steps this run
        self.given_up = set()       # lost more than rejoin_limit times: never taken back
        self._leaving = set()       # realtime: robots to lose when the step closes
        self.recorder = RunRecorder(world)
        self._rejoining = set()     # lost robots that joined again: active from the next step
        self._latest = {}           # realtime: robot id -> its latest command
        self._sent = {}             # realtime: robot id -> {(step, seq): message} since the last step

    # ---- the step under way -----------------------------------------------------------------
    @property
    def step(self):
        """The step under way (the world's)."""
        return self.world.step

    @property
    def lost(self):
        """Ids of the robots given up (lost), a set."""
        return self.barrier.lost

    def active(self):
        """Ids of the robots this step waits for, sorted: who gets an observation."""
        return sorted(self.barrier.active)

    def deliveries(self):
        """The radio's deliveries for the step under way: {robot id: [messages]}."""
        return self.radio.deliveries(self.world.step)

    def observe(self, robot_id, inbox_count):
        """Robot robot_id's observation of the step under way (inbox_count: its deliveries)."""
        return self.world.observe(robot_id, inbox_count)

    # ---- answers --------------------------------------------------------------------------
    def add_command(self, robot_id, command, outbox_count):
        """A robot's command for a step, announcing outbox_count outbox messages. Returns 'taken',
        'duplicate' (a second answer to the step under way: the first one stands) or 'stale'
        (another step's, or a robot not waited for). The caller has checked its fields and that
        robot_id is the topic's robot."""
        if self.mode == 'realtime':
            self._latest[robot_id] = command
            return 'taken'
        if self.barrier.add_command(command, outbox_count):
            return 'taken'
        if command.step == self.world.step and robot_id in self.barrier.active:
            return 'duplicate'
        return 'stale'

    def add_outbox(self, robot_id, message):
        """A robot's outbox message (checked by the radio's gate). Returns 'taken', 'duplicate' (a
        seq already in, or a robot not waited for), 'stale' (a past step) or 'ahead' (a step the
        world has not reached: no honest robot sends one); the last two are counted as the radio's
        rejected_stale."""
        if self.mode == 'realtime':
            self._sent.setdefault(robot_id, {})[(message.step, message.seq)] = message
            return 'taken'
        if self.barrier.add_outbox(robot_id, message):
            return 'taken'
        if message.step != self.world.step:
            self.radio.reject('stale')
            return 'stale' if message.step < self.world.step else 'ahead'
        return 'duplicate'

    def ready(self):
        """Whether the step may close: every active robot answered or was given up."""
        return self.barrier.ready()

    def missing(self):
        """Active robots that have not answered the step under way, sorted."""
        return self.barrier.missing()

    def give_up(self, robot_id):
        """Robot robot_id's process is gone: the step closes without it, and it is lost then.
        False if it is not waited for or has answered."""
        return self.barrier.give_up(robot_id)

    def leave(self, robot_id):
        """Robot robot_id left (it said so, its process is gone, or a new instance took its id): it
        is lost when the step under way closes, with no deadline waited for. False if it is not
        active (lost already, or leaving)."""
        if self.mode == 'realtime':
            if robot_id not in self.barrier.active or robot_id in self._leaving:
                return False
            self._leaving.add(robot_id)
            return True
        if robot_id in self.barrier.gone:
            return False
        return self.barrier.leave(robot_id)

    def rejoin(self, robot_id):
        """A lost robot joined again: it is waited for from the step after the one under way (whose
        traffic is already routed). False if it is not lost, already coming back, or given up."""
        if robot_id not in self.barrier.lost or robot_id in self._rejoining or robot_id in self.given_up:
            return False
        self._rejoining.add(robot_id)
        return True

    # ---- closing --------------------------------------------------------------------------
    def close(self):
        """End the step under way (rules in the module docstring); returns its StepResult. The
        world's step is then the next one (world.done may now be true)."""
        world = self.world
        step = world.step
        if self.mode == 'realtime':
            commands = {i: self._latest.get(i) for i in world.robot_ids}
            sent = sorted(((i, msg) for i, box in self._sent.items() for msg in box.values()),
                          key=lambda pair: (pair[0], pair[1].step, pair[1].seq))
            self._sent = {}
            pairs = [(i, replace(msg, step=step)) for i, msg in sent if msg.step <= step]
            late, lost = [], sorted(self._leaving & self.barrier.active)
            gone = tuple(lost)
            self._leaving.clear()
            for i in lost:
                self.barrier.active.discard(i)
                self.barrier.lost.add(i)
                self._latest.pop(i, None)      # a robot back later acts on its new commands only
                commands[i] = None
                pairs = [(j, msg) for j, msg in pairs if j != i]
        else:
            gone = tuple(sorted(self.barrier.gone))
            commands, pairs, late, lost = self.barrier.close()
        for i in lost:
            if i not in gone:
                self.late_losses[i] = self.late_losses.get(i, 0) + 1
                if self.rejoin_limit is not None and self.late_losses[i] > self.rejoin_limit:
                    self.given_up.add(i)
        events = [Event(step=step, kind='robot_late', robot_id=i) for i in late]
        for i in lost:
            world.mark_lost(i)
            events.append(Event(step=step, kind='robot_lost', robot_id=i))
        rejoined = ()
        if self._rejoining:
            rejoined = sorted(i for i in self._rejoining if i in self.barrier.lost)
            self._rejoining.clear()
        # route() of nothing is a no-op: most steps send no message
        radio_events = self.radio.route(step, pairs, world.positions()) if pairs else None
        world_events = world.apply(commands)
        for i in rejoined:
            # active again from the next step, where the world kept it (no longer held still)
            x, y = world.positions()[i]
            world.set_pose(i, x, y)
            self.barrier.rejoin(i)
            events.append(Event(step=step, kind='robot_joined', robot_id=i, x=float(x), y=float(y)))
        events.extend(world_events)
        if radio_events:
            events.extend(radio_events)
        self.recorder.add_step(events)
        return StepResult(step, events, tuple(late), tuple(lost),
                          tuple(i for i in lost if i in gone) if lost else (), tuple(rejoined))
