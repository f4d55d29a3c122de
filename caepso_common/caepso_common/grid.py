"""Geometry of the map and its areas (SPEC 1.1-1.3). Pure: no ROS, no state.

The map is WORLD_SIZE x WORLD_SIZE px, divided into GRID x GRID areas of AREA_SIZE px.
Area of pixel (x, y): row = floor(y / AREA_SIZE), col = floor(x / AREA_SIZE), row 0 at the top.
"""
import math

WORLD_SIZE = 500
AREA_SIZE = 20
GRID = WORLD_SIZE // AREA_SIZE  # 25
PACK = 5  # a pack is a block of PACK x PACK areas (SPEC 2.2)

# Near layer, numbered 1..8 clockwise from north-west; offsets are (d_row, d_col).
NEAR_OFFSETS = ((-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1))
# Far layer, numbered 1..16 clockwise from the top-left corner.
FAR_OFFSETS = ((-2, -2), (-2, -1), (-2, 0), (-2, 1), (-2, 2), (-1, 2), (0, 2), (1, 2),
               (2, 2), (2, 1), (2, 0), (2, -1), (2, -2), (1, -2), (0, -2), (-1, -2))

# The 5 x 5 perception window is row-major over d_row = -2..2, d_col = -2..2.
WINDOW = 5
WINDOW_OFFSETS = tuple((dr, dc) for dr in range(-2, 3) for dc in range(-2, 3))


def window_index(d_row, d_col):
    """Index in the WINDOW x WINDOW (25-element) window of the area at offset (d_row, d_col)."""
    return (d_row + 2) * WINDOW + (d_col + 2)


WINDOW_CENTER = window_index(0, 0)   # 12: the robot's own area
NEAR_WINDOW_INDEX = tuple(window_index(dr, dc) for dr, dc in NEAR_OFFSETS)
FAR_WINDOW_INDEX = tuple(window_index(dr, dc) for dr, dc in FAR_OFFSETS)


def area_of(x, y, size=WORLD_SIZE, area_size=AREA_SIZE):
    """(row, col) of the area holding point (x, y); points on the far border belong to the last area."""
    grid = size // area_size
    col = min(int(math.floor(x / area_size)), grid - 1)
    row = min(int(math.floor(y / area_size)), grid - 1)
    return max(row, 0), max(col, 0)


def area_center(row, col, area_size=AREA_SIZE):
    """Centre of an area in px (x, y)."""
    return ((col + 0.5) * area_size, (row + 0.5) * area_size)


def on_map(row, col, grid=GRID):
    """Whether (row, col) is an area of a grid x grid map: window cells beyond the border are not."""
    return 0 <= row < grid and 0 <= col < grid
