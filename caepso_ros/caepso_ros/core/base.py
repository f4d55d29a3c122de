"""The controller base class: seeded randomness, credit bookkeeping, outbox stamping, peer checks.

Every controller draws only from make_rng(seed, CONTROLLER, robot_id); draws are taken from a
pre-filled block (same sequence as one draw at a time, far cheaper per step). Nothing iterates a
dict or a set to decide anything: peers are visited in sender-id order.

Semantic checks of peer messages (the inbox is already checked for shape by caepso_common.validation):
a message claiming our own id, or stamped in the future, or carrying non-finite or off-map values,
is refused and counted in `rejected`. Hostile cells are refused by Mask.merge, which never raises a
value.
"""
import math

from caepso_common import rng as rng_mod
from caepso_common.validation import finite
from caepso_common.protocol import EXPLORE, Command, Help, KnowledgeShare

from .credit import CreditAssignment

_BLOCK = 512


class Outbox:
    """Messages of one step, stamped step = obs.step, sender_id = robot id, seq 0, 1, ..."""

    __slots__ = ('sender', 'step', 'items')

    def __init__(self, sender):
        self.sender = sender
        self.step = 0
        self.items = []

    def reset(self, step):
        """Empty the outbox for a new step; the messages it then holds are stamped with that step."""
        self.step = step
        self.items = []

    def help(self, kind, origin, request_seq, helper, row, col, tx, ty, survivor_type, deadline,
             hops):
        """Queue a Help message (request or ack) stamped with this step, this robot and the next
        seq."""
        self.items.append(Help(self.step, kind, self.sender, len(self.items), origin, request_seq,
                               helper, row, col, float(tx), float(ty), survivor_type, deadline, hops))

    def share(self, expertness, bx, by, bf, cells=()):
        """Queue a KnowledgeShare stamped with this step, this robot and the next seq."""
        self.items.append(KnowledgeShare(self.step, self.sender, len(self.items), float(expertness),
                                         float(bx), float(by), float(bf), cells))


class Controller:
    """Base of every controller. Subclasses implement step(obs, inbox) -> Command."""

    name = 'base'

    def __init__(self, robot_id, params, seed, knowledge=None):
        self.params = params.validate()
        self.robot_id = int(robot_id)
        if self.robot_id < 0:
            raise ValueError(f'invalid robot id {robot_id!r}: must be >= 0')
        self.seed = int(seed)
        self.rng = rng_mod.make_rng(self.seed, rng_mod.CONTROLLER, self.robot_id)
        self._rbuf = []
        self._ri = 0
        self.knowledge = knowledge
        self.credit = CreditAssignment(params)
        self.outbox = Outbox(self.robot_id)
        self.rejected = 0
        self._behaviour = EXPLORE
        self._size = float(params.size)

    # -- randomness ------------------------------------------------------------------------
    def uniform(self):
        """One U(0, 1) draw from the controller's stream."""
        i = self._ri
        if i >= len(self._rbuf):
            self._rbuf = self.rng.random(_BLOCK).tolist()
            i = 0
        self._ri = i + 1
        return self._rbuf[i]

    def uniform4(self):
        """Four U(0, 1) draws (the same as four uniform() calls)."""
        i = self._ri
        buf = self._rbuf
        if i + 4 > len(buf):
            return self.uniform(), self.uniform(), self.uniform(), self.uniform()
        self._ri = i + 4
        return buf[i], buf[i + 1], buf[i + 2], buf[i + 3]

    # -- API ---------------------------------------------------------------------------------
    def step(self, observation, inbox):
        """One decision: the Command for this observation given this step's delivered peer messages
        (inbox)."""
        raise NotImplementedError

    def mask(self):
        """(values, flags) of the robot's area mask, which the robot node reports (observed cells
        in its state, the mask topic); None for a controller without one."""
        return None

    @property
    def behaviour(self):
        """The behaviour (EXPLORE, EXPLOIT, HELP ...) of the last command, as the robot reports it."""
        return self._behaviour

    @property
    def expertness(self):
        """Expertness the robot shares: (R - P)/(R + P + 1) of its credit assignment; CAEPSO adds
        its self-observations."""
        return self.credit.ratio()

    def _command(self, obs, vx, vy, behaviour, target_row=-1, target_col=-1, area_choice=None):
        self._behaviour = behaviour
        c = self.credit
        return Command(obs.step, self.robot_id, vx, vy, behaviour, target_row, target_col,
                       area_choice, c.last, c.total_reward, c.total_punishment, self.expertness,
                       self.outbox.items)

    def _hold(self, obs):
        """Zero command (a finished run)."""
        self.outbox.reset(obs.step)
        return self._command(obs, 0.0, 0.0, self._behaviour)

    # -- peer checks ---------------------------------------------------------------------------
    def _peer_ok(self, msg, step):
        """Common semantic checks; counts a refusal."""
        if msg.sender_id == self.robot_id or msg.step > step:
            self.rejected += 1
            return False
        return True

    def _share_ok(self, msg, step):
        if not self._peer_ok(msg, step):
            return False
        s = self._size
        if not (finite(msg.expertness, msg.best_x, msg.best_y, msg.best_fitness)
                and 0.0 <= msg.best_x <= s and 0.0 <= msg.best_y <= s):
            self.rejected += 1
            return False
        return True

    def _help_ok(self, msg, step):
        if not self._peer_ok(msg, step):
            return False
        s = self._size
        g = self.params.grid
        if not (finite(msg.target_x, msg.target_y) and 0.0 <= msg.target_x <= s
                and 0.0 <= msg.target_y <= s and 0 <= msg.area_row < g and 0 <= msg.area_col < g
                and msg.hops >= 0 and msg.origin_id >= 0):
            self.rejected += 1
            return False
        return True


class PersonalBest:
    """Personal best (Eq. 3) and the best heard from peers (Eq. 4), SPEC 4.1.

    p = the position of the best fitness so far (the first one on ties, or with newer_on_ties the
    latest); g = the best of p and the personal bests heard within the last share_period steps
    (ties: own first, then the lowest sender id).
    """

    __slots__ = ('x', 'y', 'fitness', 'peers', 'memory')

    def __init__(self, memory):
        self.x = self.y = 0.0
        self.fitness = -math.inf
        self.peers = {}            # sender id -> (step, fitness, x, y)
        self.memory = memory

    def update(self, x, y, fitness, newer_on_ties=False):
        """Keep (x, y) as the personal best when its fitness is strictly better (the first one
        stands on ties, Eq. 3), or with newer_on_ties at least as good (the latest one wins)."""
        if fitness > self.fitness or (newer_on_ties and fitness == self.fitness):
            self.x, self.y, self.fitness = x, y, fitness

    def hear(self, msg):
        """Remember a peer's personal best with the step it was sent, for g within share_period
        steps (Eq. 4)."""
        self.peers[msg.sender_id] = (msg.step, msg.best_fitness, msg.best_x, msg.best_y)

    def social(self, step):
        """(gx, gy) for this step."""
        gx, gy, gf = self.x, self.y, self.fitness
        if self.peers:
            oldest = step - self.memory
            for sid in sorted(self.peers):
                s, f, x, y = self.peers[sid]
                if s >= oldest and f > gf:
                    gx, gy, gf = x, y, f
        return gx, gy
