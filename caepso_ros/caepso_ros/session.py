"""A robot's side of the lockstep protocol, pure: what the robot node does besides transport.

RobotSession takes observations and inbox messages (protocol dataclasses, already converted from
their messages) with the time they came, and decides when the controller steps: when the
observation of a step and exactly the inbox_count messages it announced are there, or when
inbox_timeout has passed. It also tells a replay (the same step again) from a world asking again
for the step just answered, and both from a restarted world (an observation of step 0 after a
silence), and counts every message it refuses or does not use, by reason (DROP_REASONS).

The node (robot_node.RobotNode) only converts messages, publishes what the session decided and
logs what it reports; tests drive the session with no ROS at all (caepso_ros/test/test_robot_session.py).
The decisions live here, not in the node, so that they are tested without a ROS graph.
"""
import math
from dataclasses import dataclass, replace
from typing import Optional

from caepso_common import validation
from caepso_common.protocol import Command, inbox_key

from .core.registry import make_controller

# why an inbox message or observation was refused or not used (RobotSession.dropped)
DROP_REASONS = ('invalid', 'stale', 'replay', 'duplicate', 'flood', 'excess', 'error')
# joins keep going out for this long after start, and until this many went out with a reader: a
# join sent before discovery matched it is lost, and a robot that gets the (transient local)
# observation at once would never be heard joining (the world could not see a second robot with
# a live id)
JOIN_AT_LEAST_S, JOINS_MATCHED = 3.0, 4


@dataclass
class Arrival:
    """What an observation was to the session (RobotSession.observe).

    kind: 'invalid' (why says why), 'done' (the world ended the run), 'replay' (a step already
    being decided or answered), 'again' (the world asks again for the step just answered: send
    that answer again), 'new_run' (a restarted world: silence is how long it was quiet; the
    controller was rebuilt and the observation accepted; expected is the step the old run
    expected next), or 'accepted'.
    """

    kind: str
    why: str = ''
    silence: float = 0.0
    expected: int = 0     # for 'new_run': the step the old run expected next


@dataclass
class Decision:
    """One decided step: the observation, the controller's command (a hold-still command when the
    controller failed), and the failure line when this step's controller call failed."""

    obs: object
    command: Command
    failure: Optional[str] = None


class RobotSession:
    """One robot's run state between the transport and its controller (see the module docstring).

    robot_id, controller_name, params (core.params.ControllerParams) and knowledge make the
    controller, with the seed the world hands in the observation that starts a run for this robot
    (its first one, a step 0 after a silence, or a seed not seen before: the robot never knows the
    run seed, SPEC 2.6); until then `controller` is None. inbox_limit and inbox_buffer bound the InboxBuffer;
    rejoin_after (s) is the silence after which the robot rejoins and a step-0 observation is a
    new run; inbox_timeout (s) how long announced inbox messages are waited for. Times are the
    caller's monotonic seconds.
    """

    def __init__(self, robot_id, controller_name, params, knowledge, *, inbox_limit, inbox_buffer,
                 rejoin_after, inbox_timeout, now):
        self.robot_id, self.controller_name, self.params = robot_id, controller_name, params
        self.knowledge = knowledge
        self.rejoin_after, self.inbox_timeout = rejoin_after, inbox_timeout
        # a controller is built once now, and dropped, so that a knowledge file or parameters that
        # do not fit are refused at start in one line, not at the first observation
        make_controller(controller_name, robot_id, params, 0, knowledge=knowledge)
        self.seed = None              # the seed of the run under way, as the world handed it
        self.controller = None        # built by the observation that starts a run for this robot
        self.run_steps = 0            # the run's max_steps as the world handed it (0: params.max_steps)
        self.buffer = InboxBuffer(inbox_limit, inbox_buffer)
        self.next_step = 0
        self.pending = None           # the observation waiting for its inbox
        self.pending_since = None
        self.answered = None          # step of the last decision (its answer can be sent again)
        self.joined = False
        self.finished = False
        self.done_step = None
        self.failure = None           # why the controller failed (the run is then failed), else None
        self.sent = self.received = self.decided = self.resent = 0
        self.runs = 1
        # every message refused or not used, by reason (logged when the node ends); `rejected` is
        # their sum without the replays
        self.dropped = dict.fromkeys(DROP_REASONS, 0)
        self.last_obs = now           # last new observation (or start): the silence measure
        self._created = now
        self._joins_matched = 0
        self._silence_told = False

    # ---- joining and silence -----------------------------------------------------------------
    def join_due(self, now):
        """(send a join now, silence to report or None). Joins go out before the first observation,
        in the first JOIN_AT_LEAST_S and until JOINS_MATCHED went out matched, and whenever the world
        went silent (it lost this robot and rejoins it on this join, or it is gone and a restarted
        world starts a new run with it). Only a silence is news, once per silence."""
        silent = now - self.last_obs
        went_silent = self.joined and self.pending is None and silent >= self.rejoin_after
        due = (not self.joined or went_silent or now - self._created < JOIN_AT_LEAST_S
               or self._joins_matched < JOINS_MATCHED)
        tell = None
        if went_silent and not self._silence_told:
            self._silence_told = True
            tell = silent
        return due, tell

    def join_sent(self, matched):
        """A join went out; matched: the join topic had a reader."""
        self._joins_matched += bool(matched)

    # ---- observations ------------------------------------------------------------------------
    def observe(self, obs, now):
        """Take an observation for this robot (a protocol.Observation); returns an Arrival."""
        why = check_observation(obs, self.robot_id, self.params.size, self.params.grid,
                                obs.run_steps or self.params.max_steps)
        if why:
            self.dropped['invalid'] += 1
            return Arrival('invalid', why)
        if obs.done:
            self.finished, self.done_step = True, obs.step
            return Arrival('done')
        after_done = self.finished
        if after_done:
            # the first observation after the world ended a run starts its next one (a world that
            # stays up for missions), whatever its step and seed: nothing of the last run is
            # replayed or answered again, and a controller failure was that run's (it failed)
            self.finished, self.pending, self.answered, self.failure = False, None, None, None
        # the run's length, which a controller is built with (Eq. 2's maxiter): a mission sets it
        self.run_steps = obs.run_steps
        if self.joined and self.pending is not None and obs.step == self.pending.step:
            self.last_obs = now       # asked again while deciding: the same observation
            self.dropped['replay'] += 1
            return Arrival('replay')
        if (self.joined and self.pending is None and self.answered is not None
                and obs.step == self.answered == self.next_step - 1):
            # the world asks again for the step just answered (its copy of the answer was lost,
            # e.g. pushed out of its reader by a flood): the same answer again, never a new decision
            self.last_obs = now
            self.dropped['replay'] += 1
            self.resent += 1
            return Arrival('again')
        arrival = Arrival('accepted')
        if self.joined and (obs.rng_seed != self.seed or after_done):
            # another seed is another run (a world restarted with another run seed), whatever its
            # step and however short the silence before it
            arrival = Arrival('new_run', silence=now - self.last_obs, expected=self.next_step)
            self.pending = None
            self._new_run(obs.rng_seed)
        elif self.joined and obs.step < self.next_step:
            silent = now - self.last_obs
            # a restarted world starts again at step 0; any other lower step is a replay of a step
            # already answered (transient local, or a slow world re-sending it), however long the
            # silence before it: treating that as a new run would reset the controller mid-run
            if self.pending is not None or silent < self.rejoin_after or obs.step != 0:
                self.dropped['replay'] += 1
                return Arrival('replay')
            arrival = Arrival('new_run', silence=silent, expected=self.next_step)
            self._new_run(obs.rng_seed)
        if self.controller is None:
            self.seed = obs.rng_seed
            self.controller = self._make_controller()
        self.joined = True
        self.last_obs = now
        self._silence_told = False
        self.next_step = obs.step
        self.pending, self.pending_since = obs, now
        self.dropped['stale'] += self.buffer.purge_before(obs.step)
        return arrival

    def _make_controller(self):
        params = replace(self.params, max_steps=self.run_steps) if self.run_steps else self.params
        return make_controller(self.controller_name, self.robot_id, params, self.seed, knowledge=self.knowledge)

    def _new_run(self, seed):
        self.seed = seed
        self.controller = self._make_controller()
        self.dropped['stale'] += self.buffer.clear()
        self.runs += 1
        self.next_step = 0
        self.answered = None

    # ---- inbox -------------------------------------------------------------------------------
    def take_inbox(self, message):
        """Take a peer message (KnowledgeShare or Help). None if it is held for its step, else
        (reason, why) of its refusal, already counted: reason one of 'invalid', 'stale',
        'duplicate', 'flood'; why the check's one line for 'invalid'."""
        why = validation.check_peer(message, self.params.swarm_size, self.params.size, self.params.grid)
        if why is None and message.sender_id == self.robot_id:
            why = f'claims to come from robot {self.robot_id} itself'
        if why:
            self.dropped['invalid'] += 1
            return 'invalid', why
        if message.delivery_step < self.next_step:
            self.dropped['stale'] += 1   # a replay, or a delivery that arrived after its step
            return 'stale', ''
        evicted = self.buffer.evicted
        refused = self.buffer.add(message)
        self.dropped['flood'] += self.buffer.evicted - evicted   # pushed out by a nearer step's
        if refused:
            self.dropped[refused] += 1
            return refused, ''
        self.received += 1
        return None

    def refuse_unreadable(self):
        """A message that could not even be read (counted as invalid)."""
        self.dropped['invalid'] += 1

    # ---- deciding ----------------------------------------------------------------------------
    def ready(self):
        """The pending step has all the inbox messages its observation announced."""
        return self.pending is not None and self.buffer.count(self.pending.step) >= self.pending.inbox_count

    def overdue(self, now):
        """(step, messages there, announced) when the pending step waited inbox_timeout, else None:
        the robot then decides without the rest."""
        if self.pending is not None and now - self.pending_since > self.inbox_timeout:
            return self.pending.step, self.buffer.count(self.pending.step), self.pending.inbox_count
        return None

    def decide(self):
        """Step the controller on the pending observation and its inbox (sorted by inbox_key)."""
        obs, self.pending = self.pending, None
        inbox, extra = self.buffer.take(obs.step, obs.inbox_count)
        self.dropped['excess'] += extra
        self.dropped['stale'] += self.buffer.purge_before(obs.step)
        inbox.sort(key=inbox_key)
        failure = None
        try:
            cmd = self.controller.step(obs, inbox) if self.failure is None else None
        except Exception as e:
            # a bug in the controller, or an input the checks let through: the robot stays up and
            # holds still, but the run is failed, never a result: the command says so and the world
            # ends the run (ended=failed)
            self.dropped['error'] += 1
            text = ' '.join(str(e).split())[:200]
            self.failure = failure = (f'robot {self.robot_id} at step {obs.step}: controller failed '
                                      f'({type(e).__name__}: {text})')
            cmd = None
        if cmd is None:
            cmd = Command(step=obs.step, robot_id=self.robot_id, vx=0.0, vy=0.0)
        self.sent += len(cmd.outbox)
        self.answered = obs.step
        self.next_step = obs.step + 1
        self.decided += 1
        return Decision(obs, cmd, failure)

    # ---- accounting --------------------------------------------------------------------------
    @property
    def rejected(self):
        """Messages refused or not used (replays of answered steps are normal and not counted)."""
        return sum(n for k, n in self.dropped.items() if k != 'replay')

    def stats_line(self):
        """The line a robot prints when it ends: steps, runs, messages and what was dropped."""
        dropped = ', '.join(f'{k} {n}' for k, n in self.dropped.items() if n) or 'none'
        return (f'robot {self.robot_id}: {self.decided} steps decided in {self.runs} run(s), sent {self.sent}, '
                f'received {self.received}, ' + (f'answers sent again {self.resent}, ' if self.resent else '')
                + f'dropped: {dropped}')


def check_observation(obs, robot_id, size, grid, max_steps=None):
    """None if an observation for robot_id is one the world could have sent, else a one-line reason.

    Only what would make a controller misbehave or fail: the world is trusted for the rest (see
    docs/SECURITY.md)."""
    if obs.robot_id != robot_id:
        return f'for robot {obs.robot_id} on robot {robot_id}\'s topic'
    if obs.done:
        return None
    if max_steps is not None and obs.step >= max_steps:
        return f'step {obs.step} beyond the run\'s steps 0..{max_steps - 1}'
    if not all(math.isfinite(v) for v in (obs.x, obs.y, obs.vx, obs.vy)):
        return 'non-finite position or velocity'
    if not (0.0 <= obs.x <= size and 0.0 <= obs.y <= size):
        return f'position ({obs.x}, {obs.y}) outside the map'
    if not (0 <= obs.area_row < grid and 0 <= obs.area_col < grid):
        return f'area ({obs.area_row}, {obs.area_col}) outside the grid'
    if obs.robot_type < 0:
        return f'robot type {obs.robot_type}'
    if not all(math.isfinite(v) for v in obs.window_credit + obs.window_obstacle_share):
        return 'non-finite window value'
    for d in obs.detections:
        if d.kind not in (0, 1) or d.id < 0 or not (math.isfinite(d.x) and math.isfinite(d.y)):
            return f'bad detection (kind {d.kind}, id {d.id}, at {d.x}, {d.y})'
        if not (0.0 <= d.x <= size and 0.0 <= d.y <= size):
            return f'detection at ({d.x}, {d.y}) outside the map'
    if obs.initial_map:
        if len(obs.initial_map) != grid * grid:
            return f'initial map of {len(obs.initial_map)} values, not {grid * grid}'
        if not all(math.isfinite(v) and v >= 0.0 for v in obs.initial_map):
            return 'initial map value non-finite or negative'
    if len(obs.rescued_ids) > 10_000:
        return f'{len(obs.rescued_ids)} rescued ids'
    return None


class InboxBuffer:
    """Inbox messages by delivery step, in arrival order, until the robot decides that step.

    Bounded whatever peers send: at most per_sender messages per (delivery step, sender) and total
    messages in all; a message with the inbox key (step, kind, sender, seq) of one already held
    for its delivery step is a duplicate. add() returns None, or the reason it refused. When the
    buffer is full, a message for a nearer step than the farthest one held takes the place of a
    message of that farthest step (counted in `evicted`): junk announced for far-future steps can
    never keep out the messages of the step under way (honest traffic never fills the buffer).
    """

    def __init__(self, per_sender, total):
        self.per_sender, self.total = per_sender, total
        self.steps = {}      # delivery step -> [messages]
        self._keys = {}      # delivery step -> {inbox key}
        self._senders = {}   # delivery step -> {sender id: count}
        self.size = 0
        self.evicted = 0     # messages pushed out by nearer ones (all time)

    def add(self, message):
        """Hold a message for its delivery step; None, or 'duplicate' / 'flood' when refused."""
        d = message.delivery_step
        key = inbox_key(message)
        keys = self._keys.get(d)
        if keys is not None and key in keys:
            return 'duplicate'
        senders = self._senders.get(d)
        if senders is not None and senders.get(message.sender_id, 0) >= self.per_sender:
            return 'flood'
        if self.size >= self.total:
            far = max(self.steps)
            if d >= far:
                return 'flood'
            old = self.steps[far].pop()
            self._keys[far].discard(inbox_key(old))
            self._senders[far][old.sender_id] -= 1
            self.size -= 1
            if not self.steps[far]:
                self._pop(far)
            self.evicted += 1
            keys, senders = self._keys.get(d), self._senders.get(d)
        if keys is None:
            self.steps[d], keys, senders = [], set(), {}
            self._keys[d], self._senders[d] = keys, senders
        self.steps[d].append(message)
        keys.add(key)
        senders[message.sender_id] = senders.get(message.sender_id, 0) + 1
        self.size += 1
        return None

    def count(self, step):
        """Messages held for a delivery step."""
        return len(self.steps.get(step, ()))

    def _pop(self, step):
        self._keys.pop(step, None)
        self._senders.pop(step, None)
        msgs = self.steps.pop(step, [])
        self.size -= len(msgs)
        return msgs

    def take(self, step, n):
        """The first n messages that arrived for step, and how many more were held (dropped)."""
        msgs = self._pop(step)
        return msgs[:n], max(0, len(msgs) - n)

    def purge_before(self, step):
        """Drop everything held for steps before `step`; returns how many messages."""
        old = [d for d in self.steps if d < step]
        return sum(len(self._pop(d)) for d in old)

    def clear(self):
        """Drop everything held (a new run); returns how many messages."""
        return sum(len(self._pop(d)) for d in list(self.steps))
