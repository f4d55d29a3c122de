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
        self._window = _window_table(grid)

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
                fell += 1
        return fell

    def observe(self, index):
        """The area is fully mapped: value 0, SELF_OBSERVATION (always)."""
        index = self._check_index(index)
        self.values[index] = 0.0
        self.flags[index] = SELF_OBSERVATION

    def leave_force(self, index, cut):
        """Cut the value by the fraction `cut` (0 < cut < 1), SELF_SPECULATION; not on observations."""
        index = self._check_index(index)
        try:
            ok = 0.0 < cut < 1.0
        except TypeError:
            ok = False
        if not ok:
            raise ValueError(f'leave force cut must be in (0, 1), got {cut!r}')
        if self.flags[index] in OBSERVATION_FLAGS:
            return
        self.values[index] = self.values[index] * (1.0 - cut)
        self.flags[index] = SELF_SPECULATION

    # -- sharing ------------------------------------------------------------------------------
    def cells_to_share(self, include_speculation):
        """Observation cells always, speculation cells only if include_speculation; sorted by index."""
        wanted = _KNOWN_SHARED_FLAGS if include_speculation else OBSERVATION_FLAGS
        values = self.values
        return tuple(MaskCell(index=i, value=values[i], flag=f)
                     for i, f in enumerate(self.flags) if f in wanted)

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
        return changed

    # -- summaries ----------------------------------------------------------------------------
    def self_observations(self):
        """How many areas this robot observed itself (counted in its expertness)."""
        return self.flags.count(SELF_OBSERVATION)

    def observations(self):
        """How many areas are observed, by this robot or a neighbour: their values are final."""
        return self.flags.count(SELF_OBSERVATION) + self.flags.count(NEIGHBOR_OBSERVATION)

    def as_arrays(self):
        """Copies: values (grid, grid) float64, flags (grid, grid) uint8."""
        import numpy as np
        values = np.array(self.values, dtype=np.float64).reshape(self.grid, self.grid)
        flags = np.array(self.flags, dtype=np.uint8).reshape(self.grid, self.grid)
        return values, flags


def expertness(self_observations, total_reward, total_punishment):
    """E = n + (R - P) / (R + P + 1) (SPEC 4.3 e); R and P are magnitudes, both >= 0."""
    n = float(self_observations)
    r = float(total_reward)
    p = float(total_punishment)
    if not (math.isfinite(n) and math.isfinite(r) and math.isfinite(p)) or r < 0.0 or p < 0.0 \
            or n < 0.0:
        raise ValueError(f'expertness needs finite n, R, P >= 0, got n={self_observations!r} '
                         f'R={total_reward!r} P={total_punishment!r}')
    return n + (r - p) / (r + p + 1.0)
