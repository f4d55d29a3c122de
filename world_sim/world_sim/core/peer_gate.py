"""The radio's admission of a robot's peer messages, one rule for both engines (PeerAdmission):
validation.check_peer's verdict, with every cell of a KnowledgeShare checked only once (PeerGate's
docstring says why that is the same verdict), then the sender the message claims.

Both engines route only what it admits; what it refuses is counted as the radio's
rejected_malformed or rejected_spoofed (Radio.reject), by the kind it names.
"""
from itertools import compress
from operator import attrgetter, is_not, not_
from typing import NamedTuple, Optional

from caepso_common import validation
from caepso_common.protocol import KnowledgeShare, MaskCell

_CELL_FIELDS = (attrgetter('index'), attrgetter('value'), attrgetter('flag'))
_CELL_TYPES = ({int}, {float}, {int})
_index = _CELL_FIELDS[0]


class PeerGate:
    """validation.check_peer verdicts (None = route it), with every cell of a KnowledgeShare
    checked only once.

    Why: checking the ~400 cells of every CAEPSO share was half the cost of a run, while a CAEPSO
    robot re-sends the very same MaskCell objects while their mask cells have not changed (the
    same tuple in most shares, and all but a few cells in the others). check_knowledge's rules on
    cells are per cell (index, value, flag), plus their count and distinct indices; a plain
    MaskCell (int, float, int fields) is immutable, so a cell object that passed once passes
    again. A share is thus checked as check_peer of the message carrying only its cell objects not
    seen before, plus the count and distinctness of the whole tuple (a tuple that passed as a whole
    needs neither). The fast path only ever says "passes" when all of that holds; anything else
    gets check_peer of the whole message, so the verdict is always check_peer's. Cheaper still,
    and first: a share of the same length as the sender's last one that passed is checked as
    check_peer of only the cells at places holding another object, each of which must keep the
    index of the cell it replaces (so the indices stay distinct).
    """

    MAX_KNOWN = 50_000      # cells and tuples remembered; past that the memory restarts

    def __init__(self, robots, size, grid_size):
        self.robots = robots
        self.limits = (size, grid_size)     # the map's: positions and cell indices are checked on it
        # id -> object of every plain cell and cells tuple that passed; holding the objects keeps
        # them alive, so no other object can have one of these ids
        self._known = {}
        # sender id -> the last cells tuple of theirs that passed whole (all plain cells): a
        # sender's next tuple mostly holds the same cell objects at the same places
        self._last = {}

    def check(self, message):
        """check_peer's verdict on a peer message (None: route it), with the cells already seen
        passed without a second check (see the class docstring)."""
        if type(message) is not KnowledgeShare or not message.cells:
            return validation.check_peer(message, self.robots, *self.limits)
        cells = message.cells
        known = self._known
        if type(cells) is tuple and len(cells) <= self.limits[1] ** 2:
            if id(cells) in known:          # this very tuple passed before
                why = validation.check_peer(_with_cells(message, ()), self.robots, *self.limits)
                if why is None and type(message.sender_id) is int:
                    self._last[message.sender_id] = cells
                return why
            # Same length as the sender's last tuple that passed: only the places holding another
            # object are checked (one pass at C speed, instead of an id look-up and an index set
            # of every cell). If each such cell is plain and has the index of the cell it
            # replaces, the indices are those of the last tuple, hence distinct; the cells kept
            # passed before; so check_peer of the message with only the replacing cells is the
            # verdict of the whole.
            sender = message.sender_id
            last = self._last.get(sender) if type(sender) is int else None
            if last is not None and len(last) == len(cells):
                places = list(compress(range(len(cells)), map(is_not, cells, last)))
                new = tuple([cells[k] for k in places])
                if ((not new or _plain_cells(new))
                        and all(cells[k].index == last[k].index for k in places)
                        and validation.check_peer(_with_cells(message, new), self.robots, *self.limits) is None):
                    self._last[sender] = cells
                    self._remember(cells, new)
                    return None
            # the cells whose id is not known, filtered at C speed
            new = tuple(compress(cells, map(not_, map(known.__contains__, map(id, cells)))))
            if (len(new) < len(cells) and (not new or _plain_cells(new))
                    and len(set(map(_index, cells))) == len(cells)
                    and validation.check_peer(_with_cells(message, new), self.robots, *self.limits) is None):
                self._remember(cells, new)
                if type(message.sender_id) is int:
                    self._last[message.sender_id] = cells
                return None
        why = validation.check_peer(message, self.robots, *self.limits)
        if why is None and type(cells) is tuple and _plain_cells(cells):
            self._remember(cells, cells)
            if type(message.sender_id) is int:
                self._last[message.sender_id] = cells
        return why

    def _remember(self, cells, new):
        known = self._known
        if len(known) + len(new) > self.MAX_KNOWN:
            known.clear()
            new = cells
        known[id(cells)] = cells
        known.update(zip(map(id, new), new))


class Rejection(NamedTuple):
    """Why a peer message is not routed: kind is the radio's counter ('malformed' or 'spoofed'),
    text the one line the radio node logs."""
    kind: str
    text: str


class PeerAdmission:
    """Whether a message on robot robot_id's outbox is routed (admit): a message check_peer refuses
    is malformed, whatever sender it names; one that passes but names another sender than the
    outbox's robot is spoofed."""

    def __init__(self, robots, size, grid_size):
        self.gate = PeerGate(robots, size, grid_size)

    def admit(self, robot_id, message) -> Optional[Rejection]:
        """None to route message (a protocol dataclass), else its Rejection."""
        try:
            why = self.gate.check(message)
        except Exception as e:  # never die on a peer's message
            why = f'unreadable ({e})'
        if why:
            return Rejection('malformed', f'message on /robot_{robot_id}/outbox dropped: {why}')
        if message.sender_id != robot_id:
            return Rejection('spoofed', f'message on /robot_{robot_id}/outbox claims sender {message.sender_id}: '
                                        f'rejected')
        return None


def _with_cells(m, cells):
    """replace(m, cells=cells) for a KnowledgeShare, without dataclasses.replace's field walk (a
    few microseconds a share)."""
    return KnowledgeShare(m.step, m.sender_id, m.seq, m.expertness, m.best_x, m.best_y,
                          m.best_fitness, cells, m.delivery_step)


def _plain_cells(cells):
    """Every cell is a MaskCell of an int, a float and an int (immutable: its check cannot change)."""
    if set(map(type, cells)) != {MaskCell}:
        return False
    return all(set(map(type, map(get, cells))) == want for get, want in zip(_CELL_FIELDS, _CELL_TYPES))
