"""Geometry of the map (caepso_common.grid) against SPEC 1.1-1.3, written out by hand."""
import pytest
from hypothesis import given, strategies as st

from caepso_common import grid


def test_sizes():
    assert (grid.WORLD_SIZE, grid.AREA_SIZE, grid.GRID) == (500, 20, 25)
    assert grid.PACK == 5


def test_near_layer_numbered_clockwise_from_north_west():
    # SPEC 1.3: 1 NW, 2 N, 3 NE, 4 E, 5 SE, 6 S, 7 SW, 8 W; row 0 at the top (north = -1 row)
    assert grid.NEAR_OFFSETS == ((-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1))


def test_far_layer_numbered_clockwise_from_top_left():
    assert grid.FAR_OFFSETS[0] == (-2, -2)
    assert grid.FAR_OFFSETS[4] == (-2, 2)      # 5: top-right corner
    assert grid.FAR_OFFSETS[8] == (2, 2)       # 9: bottom-right corner
    assert grid.FAR_OFFSETS[12] == (2, -2)     # 13: bottom-left corner
    assert grid.FAR_OFFSETS[15] == (-1, -2)    # 16: just below the start
    ring = {(dr, dc) for dr in range(-2, 3) for dc in range(-2, 3) if max(abs(dr), abs(dc)) == 2}
    assert set(grid.FAR_OFFSETS) == ring and len(grid.FAR_OFFSETS) == 16
    # consecutive cells are neighbours on the ring (a walk, not a shuffle)
    for a, b in zip(grid.FAR_OFFSETS, grid.FAR_OFFSETS[1:] + grid.FAR_OFFSETS[:1]):
        assert abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1


def test_window_order_and_indices():
    assert len(grid.WINDOW_OFFSETS) == 25
    assert grid.WINDOW_OFFSETS[0] == (-2, -2) and grid.WINDOW_OFFSETS[1] == (-2, -1)
    assert grid.WINDOW_OFFSETS[5] == (-1, -2)              # row-major
    assert grid.WINDOW_OFFSETS[grid.WINDOW_CENTER] == (0, 0)
    for k, (dr, dc) in enumerate(grid.WINDOW_OFFSETS):
        assert grid.window_index(dr, dc) == k
    assert grid.NEAR_WINDOW_INDEX == (6, 7, 8, 13, 18, 17, 16, 11)
    assert sorted(grid.NEAR_WINDOW_INDEX + grid.FAR_WINDOW_INDEX + (12,)) == list(range(25))


@pytest.mark.parametrize('x, y, area', [
    (0, 0, (0, 0)), (19.999, 0, (0, 0)), (20, 0, (0, 1)), (0, 20, (1, 0)),
    (499.999, 499.999, (24, 24)), (500, 500, (24, 24)), (-0.1, 3, (0, 0)),
    (250, 130, (6, 12)),
])
def test_area_of(x, y, area):
    assert grid.area_of(x, y) == area


@given(st.floats(0, 499.999), st.floats(0, 499.999))
def test_area_of_contains_the_point(x, y):
    r, c = grid.area_of(x, y)
    assert c * 20 <= x < (c + 1) * 20 and r * 20 <= y < (r + 1) * 20
    cx, cy = grid.area_center(r, c)
    assert abs(cx - x) <= 10 and abs(cy - y) <= 10


def test_area_center_and_on_map():
    assert grid.area_center(0, 0) == (10.0, 10.0)
    assert grid.on_map(0, 24) and not grid.on_map(-1, 0) and not grid.on_map(0, 25)
