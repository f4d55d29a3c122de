"""Checks of messages that come from other processes (robots, peers, anything on the domain).

Pure: works on protocol dataclasses. Each check returns None when the message is acceptable, or a
one-line reason. Nodes drop a rejected message, count it and log the reason; they never raise.
"""
import math

import numpy as np

from .packed_cells import PackedCells
from .protocol import (HELP_ACK, HELP_REQUEST, OBSERVATION_FLAGS, SPECULATION_FLAGS, Help,
                       KnowledgeShare)

MAX_HOPS = 16          # far above any honest hop count (help_max_hops = 3)


def finite(*values):
    """Whether every value is a finite int or float (a bool is not a number here: True is no
    position)."""
    return all(type(v) is not bool and isinstance(v, (int, float)) and math.isfinite(v) for v in values)


def check_robot_id(robot_id, robots):
    """None for an id of this swarm (0..robots - 1), else the reason: an id outside it would index
    past every per-robot table."""
    if not isinstance(robot_id, int) or not 0 <= robot_id < robots:
        return f'unknown robot id {robot_id!r} (swarm has ids 0..{robots - 1})'
    return None


_FLAGS = frozenset(OBSERVATION_FLAGS + SPECULATION_FLAGS)
_NUMBER = frozenset((int, float))


def _cells_ok(cells, max_cells):
    """True only if the cell loop of check_knowledge would find nothing wrong, checked a whole
    share at a time (a late-mission share has about 400 cells: 0.1 ms instead of 0.7). False means
    "not sure": the loop then runs and names the first bad cell, so every verdict and reason is
    the loop's. Only plain ints for indices and plain numbers for values take this path."""
    if not cells:
        return True
    if type(cells) is PackedCells:
        return _packed_cells_ok(cells, max_cells)
    try:
        idx = [c.index for c in cells]
        if set(map(type, idx)) != {int} or len(set(idx)) != len(idx) or min(idx) < 0 or max(idx) >= max_cells:
            return False
        if not set(c.flag for c in cells) <= _FLAGS:
            return False
        values = [c.value for c in cells]
        if not set(map(type, values)) <= _NUMBER:
            return False
        v = np.fromiter(values, dtype=np.float64, count=len(values))
        return bool(np.isfinite(v).all() and (v >= 0.0).all())
    except (TypeError, ValueError, OverflowError, AttributeError):
        return False


_KNOWN_FLAG = np.zeros(256, dtype=bool)      # by uint8 code: whether it is a flag of _FLAGS
_KNOWN_FLAG[sorted(_FLAGS)] = True


def _packed_cells_ok(cells, max_cells):
    """_cells_ok of cells read from bytes (PackedCells), on their arrays: the dtypes make every
    index and flag a plain int and every value a float, so the same rules remain (indices distinct
    and in range, known flags, finite values >= 0) without a cell object."""
    idx = cells.index
    # bincount and a table look-up: np.unique and np.isin cost some 20 µs each on 400 cells
    if int(idx.max()) >= max_cells or int(np.bincount(idx).max()) > 1:
        return False
    if not _KNOWN_FLAG[cells.flag].all():
        return False
    v = cells.value
    return bool(np.isfinite(v).all() and (v >= 0.0).all())


def check_knowledge(msg, robots, size, grid_size):
    """None for an acceptable KnowledgeShare from a peer, else the one-line reason (sender id,
    finite values, a personal best on the map, cells of this grid with known flags)."""
    max_cells = grid_size * grid_size
    if not isinstance(msg, KnowledgeShare):
        return 'not a KnowledgeShare'
    why = check_robot_id(msg.sender_id, robots)
    if why:
        return why
    if not finite(msg.expertness, msg.best_x, msg.best_y, msg.best_fitness):
        return 'non-finite expertness or personal best'
    if not (0.0 <= msg.best_x <= size and 0.0 <= msg.best_y <= size):
        return f'personal best ({msg.best_x}, {msg.best_y}) outside the map'
    if len(msg.cells) > max_cells:
        return f'{len(msg.cells)} cells, more than the {max_cells} areas'
    if _cells_ok(msg.cells, max_cells):
        return None
    seen = set()
    for cell in msg.cells:
        if not 0 <= cell.index < max_cells:
            return f'cell index {cell.index} outside 0..{max_cells - 1}'
        if cell.index in seen:
            return f'cell index {cell.index} twice'
        seen.add(cell.index)
        if not finite(cell.value) or cell.value < 0:
            return f'cell {cell.index} has value {cell.value!r}'
        if cell.flag not in OBSERVATION_FLAGS + SPECULATION_FLAGS:
            return f'cell {cell.index} has unknown flag {cell.flag!r}'
    return None


def check_help(msg, robots, size, grid_size):
    """None for an acceptable Help message, else the one-line reason (ids of this swarm, a known
    kind, an area on the map, a finite target, a bounded hop count)."""
    if not isinstance(msg, Help):
        return 'not a Help message'
    for name in ('sender_id', 'origin_id'):
        why = check_robot_id(getattr(msg, name), robots)
        if why:
            return f'{name}: {why}'
    if msg.kind not in (HELP_REQUEST, HELP_ACK):
        return f'unknown help kind {msg.kind!r}'
    if msg.kind == HELP_ACK:
        why = check_robot_id(msg.helper_id, robots)
        if why:
            return f'helper_id: {why}'
    if not (0 <= msg.area_row < grid_size and 0 <= msg.area_col < grid_size):
        return f'area ({msg.area_row}, {msg.area_col}) outside the grid'
    if not finite(msg.target_x, msg.target_y) or not (0 <= msg.target_x <= size and 0 <= msg.target_y <= size):
        return f'target ({msg.target_x}, {msg.target_y}) outside the map'
    if not 0 <= msg.hops <= MAX_HOPS:
        return f'hop count {msg.hops} above {MAX_HOPS}'
    return None


def check_peer(msg, robots, size, grid_size):
    """Check a KnowledgeShare or Help message (of a map of side size px, grid_size areas a side)."""
    if isinstance(msg, KnowledgeShare):
        return check_knowledge(msg, robots, size, grid_size)
    if isinstance(msg, Help):
        return check_help(msg, robots, size, grid_size)
    return f'unexpected message type {type(msg).__name__}'


def check_command(cmd, robots, grid_size):
    """None for an acceptable robot command, else the one-line reason (robot id, a finite velocity,
    an area choice of this grid)."""
    why = check_robot_id(cmd.robot_id, robots)
    if why:
        return why
    if not finite(cmd.vx, cmd.vy):
        return f'non-finite velocity ({cmd.vx}, {cmd.vy})'
    ac = cmd.area_choice
    if ac is not None:
        if not 0 <= ac.direction <= 8:
            return f'area choice direction {ac.direction} outside 0..8'
        if not (0 <= ac.from_row < grid_size and 0 <= ac.from_col < grid_size):
            return f'area choice from ({ac.from_row}, {ac.from_col}) outside the grid'
    return None
