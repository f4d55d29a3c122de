"""The CAEPSO mask: a robot's private memory of area credits (SPEC 4.3 a-e). Pure: no rclpy.

A Mask holds one value and one flag per area (grid x grid, row-major, index = row * grid + col).
It starts as the noisy map the robot receives at step 0 (flags INITIAL) and only ever falls:

- speculate(): every iteration, each on-map cell of the 5 x 5 perception window that is not an
  observation becomes min(mask, perceived); SELF_SPECULATION if it fell (SPEC 4.3 c);
- observe(): a fully mapped area becomes 0, SELF_OBSERVATION (SPEC 4.3 b);
- leave_force(): the value is cut by a fraction, SELF_SPECULATION, never on observations (SPEC 4.3 d);
- merge(): cells heard from a peer (SPEC 4.3 e, DESIGN "Knowledge sharing protocol"): observations
  always (0, NEIGHBOR_OBSERVATION), speculations only from a strictly more expert sender
  (min, NEIGHBOR_SPECULATION), never over an own observation. Hostile cells are refused and
  counted in `rejected_cells`; merge never raises and never raises a value.

What a robot shares (cells_to_share) and shows (arrays) is cached and rebuilt only at the cells
that changed since: every change goes through a method here, which marks its cell. Expertness
(SPEC 4.3 e) is the mask's count of self-observations plus the reward part the credit keeps.
"""
import math

from caepso_common import grid as _grid
from caepso_common.protocol import (INITIAL, NEIGHBOR_OBSERVATION, NEIGHBOR_SPECULATION,
                                    OBSERVATION_FLAGS, SELF_OBSERVATION, SELF_SPECULATION,
                                    SPECULATION_FLAGS, MaskCell)

_KNOWN_SHARED_FLAGS = OBSERVATION_FLAGS + SPECULATION_FLAGS

_WINDOW_TABLES = {}


def _window_table(grid):
    """For each area index: tuple of (window position, area index) pairs that lie on the map."""
    table = _WINDOW_TABLES.get(grid)
    if table is None:
        table = []
        for row in range(grid):
            for col in range(grid):
                pairs = []
                for pos, (d_row, d_col) in enumerate(_grid.WINDOW_OFFSETS):
                    r, c = row + d_row, col + d_col
                    if 0 <= r < grid and 0 <= c < grid:
                        pairs.append((pos, r * grid + c))
                table.append(tuple(pairs))
        table = tuple(table)
        _WINDOW_TABLES[grid] = table
    return table


def _is_int(x):
    return isinstance(x, int) and not isinstance(x, bool)


def validate_cell(cell, n_cells):
    """(index, value, flag) of a received cell, or None if it is hostile or malformed.

    Refused: index not an int in [0, n_cells); value not a finite number >= 0; flag not one of
    the four shared flags (INITIAL is never shared). Never raises.
    """
    try:
        index = cell.index
        value = cell.value
        flag = cell.flag
        if hasattr(index, '__index__') and not isinstance(index, bool):
            index = index.__index__()
        else:
            return None
        if hasattr(flag, '__index__') and not isinstance(flag, bool):
            flag = flag.__index__()
        else:
            return None
        if isinstance(value, (bool, str, bytes)):
            return None
        value = float(value)
    except Exception:  # noqa: BLE001 - a hostile object may raise anything from its attributes
        return None
    if not 0 <= index < n_cells:
        return None
    if not (math.isfinite(value) and value >= 0.0):
        return None
    if flag not in _KNOWN_SHARED_FLAGS:
        return None
    return index, value, flag


class Mask:
    """grid x grid area credits with a flag per cell (SPEC 4.3 a)."""

    def __init__(self, initial_map=None, grid=25):
        if not _is_int(grid) or grid < 1:
            raise ValueError(f'mask grid must be a positive int, got {grid!r}')
        self.grid = grid
        self.n_cells = grid * grid
        if initial_map is None:
            values = [0.0] * self.n_cells
        else:
            try:
                import numpy as np
                arr = np.asarray(initial_map, dtype=float).ravel()
            except (TypeError, ValueError) as exc:
                raise ValueError(f'mask initial map is not a sequence of numbers: '
                                 f'{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}') from None
            if arr.size != self.n_cells:
                raise ValueError(f'mask initial map has {arr.size} values, expected {self.n_cells} '
                                 f'({grid} x {grid})')
            values = [float(v) for v in arr]
            for i, v in enumerate(values):
                if not math.isfinite(v) or v < 0.0:
                    raise ValueError(f'mask initial map value at index {i} (row {i // grid}, '
                                     f'col {i % grid}) is {v!r}: must be finite and >= 0')
        self.values = values
        self.flags = [INITIAL] * self.n_cells
        self.rejected_cells = 0
        self.n_self_observations = 0
        self._window = _window_table(grid)
        # the share cache: a rebuild of every cell each share period would dominate a robot's step
        n = self.n_cells
        self._slots = [None] * n        # MaskCell of every cell with a shared flag
        self._obs_slots = [None] * n    # ... of the observation cells only
        self._dirty = bytearray([1]) * n
        self._dirty_list = list(range(n))
        self._shared = [None, None]     # the cached tuples: [observations only, all]
        self._arrays = None             # the cached read-only arrays()

    def _touch(self, index):
        """Cell `index` changed: the caches rebuild it."""
        self._arrays = None
        if not self._dirty[index]:
            self._dirty[index] = 1
            self._dirty_list.append(index)

    # -- access -------------------------------------------------------------------------------
    def _check_index(self, index):
        if not _is_int(index):
            try:
                if isinstance(index, bool):
                    raise TypeError
                index = index.__index__()
            except (AttributeError, TypeError):
                raise ValueError(f'mask index must be an int, got {index!r}') from None
        if not 0 <= index < self.n_cells:
            raise ValueError(f'mask index {index} out of range 0..{self.n_cells - 1}')
        return index

    def value(self, index):
        """Mask value of the area with this index (checked: an index off the grid raises)."""
        return self.values[self._check_index(index)]

    def flag(self, index):
        """Flag of the area with this index: how its value is known (INITIAL, observed,
        speculated)."""
        return self.flags[self._check_index(index)]

    # -- own updates --------------------------------------------------------------------------
    def speculate(self, area_row, area_col, window_credit):
        """min(mask, perceived) over the on-map, non-observation cells of the 5 x 5 window.

        window_credit: 25 perceived noisy credits in grid.WINDOW_OFFSETS order; -1.0 (or any
        negative or NaN value) marks an off-map cell and is skipped. Returns how many cells fell.
        """
        if not (0 <= area_row < self.grid and 0 <= area_col < self.grid):
            raise ValueError(f'speculate: area ({area_row}, {area_col}) is off the '
                             f'{self.grid} x {self.grid} map')
        if len(window_credit) != len(_grid.WINDOW_OFFSETS):
            raise ValueError(f'speculate: window has {len(window_credit)} values, expected '
                             f'{len(_grid.WINDOW_OFFSETS)}')
        values = self.values
        flags = self.flags
        fell = 0
        for pos, idx in self._window[area_row * self.grid + area_col]:
            perceived = window_credit[pos]
            # NaN and negative (off-map marker) fail this test, so they can never raise or set a value.
            if 0.0 <= perceived < values[idx]:
                f = flags[idx]
                if f == SELF_OBSERVATION or f == NEIGHBOR_OBSERVATION:
                    continue
                values[idx] = float(perceived)
                flags[idx] = SELF_SPECULATION
                self._touch(idx)
                fell += 1
        return fell

    def lower(self, index, value):
        """min(mask, value) at one cell that is not an observation, SELF_SPECULATION if it fell
        (a learned model's score of the window perceived now); returns whether it fell."""
        index = self._check_index(index)
        f = self.flags[index]
        if value < self.values[index] and f != SELF_OBSERVATION and f != NEIGHBOR_OBSERVATION:
            self.values[index] = value
            self.flags[index] = SELF_SPECULATION
            self._touch(index)
            return True
        return False

    def observe(self, index):
        """The area is fully mapped: value 0, SELF_OBSERVATION (always)."""
        index = self._check_index(index)
        if self.flags[index] != SELF_OBSERVATION:
            self.n_self_observations += 1
        self.values[index] = 0.0
        self.flags[index] = SELF_OBSERVATION
        self._touch(index)

    def leave_force(self, index, cut):
        """Cut the value by the fraction `cut` (0 < cut < 1), SELF_SPECULATION; not on observations.
        Returns whether the cell changed."""
        index = self._check_index(index)
        try:
            ok = 0.0 < cut < 1.0
        except TypeError:
            ok = False
        if not ok:
            raise ValueError(f'leave force cut must be in (0, 1), got {cut!r}')
        if self.flags[index] in OBSERVATION_FLAGS:
            return False
        before = (self.values[index], self.flags[index])
        self.values[index] = self.values[index] * (1.0 - cut)
        self.flags[index] = SELF_SPECULATION
        if (self.values[index], SELF_SPECULATION) == before:
            return False           # an unchanged cell keeps the shared tuple (receivers skip it)
        self._touch(index)
        return True

    # -- sharing ------------------------------------------------------------------------------
    def cells_to_share(self, include_speculation):
        """Observation cells always, speculation cells only if include_speculation; sorted by index.

        The same tuple (of the same MaskCell objects) while nothing changed, and a changed mask
        rebuilds only the cells that changed: receivers and the radio recognise what they saw."""
        if self._dirty_list:
            values, flags, dirty = self.values, self.flags, self._dirty
            slots, obs_slots = self._slots, self._obs_slots
            for i in self._dirty_list:
                dirty[i] = 0
                f = flags[i]
                if f in OBSERVATION_FLAGS:
                    slots[i] = obs_slots[i] = MaskCell(i, values[i], f)
                elif f in SPECULATION_FLAGS:
                    slots[i] = MaskCell(i, values[i], f)
                    obs_slots[i] = None
                else:
                    slots[i] = obs_slots[i] = None
            self._dirty_list = []
            self._shared = [None, None]
        k = 1 if include_speculation else 0
        cells = self._shared[k]
        if cells is None:
            cells = self._shared[k] = tuple(filter(None, self._slots if k else self._obs_slots))
        return cells

    def merge(self, cells, sender_more_expert):
        """Merge cells heard from a peer; returns how many own cells changed. Never raises.

        A received observation (SELF_ or NEIGHBOR_OBSERVATION in the sender's view) sets the cell
        to 0, NEIGHBOR_OBSERVATION, unless the own cell is already an observation. A received
        speculation is used only when sender_more_expert: min(own, received), NEIGHBOR_SPECULATION
        if it fell, unless the own cell is an observation. Malformed cells are counted in
        rejected_cells and skipped.
        """
        if cells is None:
            return 0
        try:
            iterator = iter(cells)
        except TypeError:
            self.rejected_cells += 1
            return 0
        values = self.values
        flags = self.flags
        n = self.n_cells
        changed = 0
        while True:
            try:
                cell = next(iterator)
            except StopIteration:
                break
            except Exception:  # noqa: BLE001 - a hostile iterable: stop reading it
                self.rejected_cells += 1
                break
            checked = validate_cell(cell, n)
            if checked is None:
                self.rejected_cells += 1
                continue
            index, value, flag = checked
            own = flags[index]
            if own == SELF_OBSERVATION or own == NEIGHBOR_OBSERVATION:
                continue
            if flag == SELF_OBSERVATION or flag == NEIGHBOR_OBSERVATION:
                values[index] = 0.0
                flags[index] = NEIGHBOR_OBSERVATION
                changed += 1
            elif sender_more_expert and value < values[index]:
                values[index] = value
                flags[index] = NEIGHBOR_SPECULATION
                changed += 1
            else:
                continue
            self._touch(index)
        return changed

    # -- summaries ----------------------------------------------------------------------------
    def self_observations(self):
        """How many areas this robot observed itself (counted in its expertness)."""
        return self.n_self_observations

    def expertness(self, reward_ratio):
        """E = n + (R - P) / (R + P + 1) (SPEC 4.3 e): n the self-observations counted here, the
        reward part (credit.CreditAssignment.ratio) kept by the robot's credit assignment."""
        return self.n_self_observations + reward_ratio

    def observations(self):
        """How many areas are observed, by this robot or a neighbour: their values are final."""
        return self.flags.count(SELF_OBSERVATION) + self.flags.count(NEIGHBOR_OBSERVATION)

    def as_arrays(self):
        """Copies: values (grid, grid) float64, flags (grid, grid) uint8."""
        import numpy as np
        values = np.array(self.values, dtype=np.float64).reshape(self.grid, self.grid)
        flags = np.array(self.flags, dtype=np.uint8).reshape(self.grid, self.grid)
        return values, flags

    def arrays(self):
        """as_arrays(), read-only and rebuilt only after a change (a robot node shows its mask
        every few steps)."""
        if self._arrays is None:
            values, flags = self.as_arrays()
            values.flags.writeable = False
            flags.flags.writeable = False
            self._arrays = (values, flags)
        return self._arrays
