"""The mask cells of a KnowledgeShare read from its CDR bytes, kept as three arrays (PackedCells).

Why: a late-mission share carries about 400 cells. Read into 400 MaskCell objects, checked one by
one and written back into bytes, one share cost the world's radio 0.8 ms and each receiving robot
0.4 ms, on the lockstep chain of every step that has shares (bench/README.md, "Speed"). Kept as
arrays, the radio checks a share and writes it on without a cell object, and a robot builds the
objects only when its controller reads the cells.

A PackedCells is an immutable sequence of MaskCell: it iterates, indexes, compares and hashes as
the tuple of the same cells, which it builds once on first use. Only conversions.knowledge_from_cdr
makes one; the in-process engine never sees one.
"""
import numpy as np

from .protocol import MaskCell


class PackedCells:
    """n cells as arrays: index (uint16), value (float64), flag (uint8), each read-only."""

    __slots__ = ('index', 'value', 'flag', '_cells')

    def __init__(self, index, value, flag):
        self.index = np.array(index, dtype=np.uint16)
        self.value = np.array(value, dtype=np.float64)
        self.flag = np.array(flag, dtype=np.uint8)
        if not len(self.index) == len(self.value) == len(self.flag):
            raise ValueError('packed cells: index, value and flag arrays of different lengths')
        for a in (self.index, self.value, self.flag):
            a.flags.writeable = False
        self._cells = None

    def cells(self):
        """The tuple of MaskCell (plain int, float, int fields), built once."""
        if self._cells is None:
            self._cells = tuple(map(MaskCell, self.index.tolist(), self.value.tolist(), self.flag.tolist()))
        return self._cells

    def __len__(self):
        return len(self.index)

    def __bool__(self):
        return len(self.index) > 0

    def __iter__(self):
        return iter(self.cells())

    def __getitem__(self, k):
        return self.cells()[k]

    def __eq__(self, other):
        if isinstance(other, PackedCells):
            return self.cells() == other.cells()
        if isinstance(other, tuple):
            return self.cells() == other
        return NotImplemented

    def __hash__(self):
        return hash(self.cells())

    def __repr__(self):
        return f'PackedCells({len(self)} cells)'
