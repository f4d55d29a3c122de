"""Environment reduction (SPEC 4.2 b), boundary condition (4.2 f) and suspend relocation (4.2 g).

Environment reduction: the map is grid x grid areas (25 x 25 by default); a robot exploits
(searches inside) an area with a positive credit, or explores (leaves for another area). The next
area is chosen from the 5 x 5 perception window:
  1. the near neighbour (1..8) with the highest positive credit; ties (credits within
     tie_tolerance) go to the earliest KNOWN elimination time (eliminations.KnownSurvivors: only
     survivors the robot has detected; none known counts as never), then to the lowest direction
     number (SPEC 4.2 b), or,
     with the parameter choice_ties_random, to a random one of the tied directions [C];
  2. none positive: the far neighbour (1..16) by the same rule;
  3. none: exploration with no target (AEPSO: a random heading kept until the robot enters a new
     area; CAEPSO: towards the highest value of its mask).
A robot that leaves an area heads to the target area's centre at vmax [P] and has arrived when it
is inside the target area [C].

Boundary condition [P idea, C values]: a robot closer than boundary_margin px to the border picks a
heading drawn uniformly within boundary_angle_deg of the direction to the map centre and keeps it
at vmax for boundary_steps steps. The suspend factor (no find for t_suspend steps) uses the same
relocation.
"""
import math

from caepso_common import grid

NEAR_WINDOW_INDEX = grid.NEAR_WINDOW_INDEX
FAR_WINDOW_INDEX = grid.FAR_WINDOW_INDEX
NEAR_OFFSETS = grid.NEAR_OFFSETS
FAR_OFFSETS = grid.FAR_OFFSETS
WINDOW_OFFSETS = grid.WINDOW_OFFSETS


def best_of(scores, eliminations, tol, draw=None):
    """1-based number of the best positive score, 0 if none is positive.

    scores, eliminations: sequences in direction order (an off-map neighbour has a score <= 0).
    Ties within tol: the smallest positive elimination time (0 = none, after every positive one),
    then the lowest number; or, when draw is given (a U(0, 1) source), a random one of the tied.
    """
    top = 0.0
    for s in scores:
        if s > top:
            top = s
    if top <= 0.0:
        return 0
    floor = top - tol
    tied = []
    best_elim = math.inf
    for i, s in enumerate(scores):
        if s > 0.0 and s >= floor:
            e = eliminations[i]
            e = e if e > 0 else math.inf
            if not tied or e < best_elim:
                tied = [i + 1]
                best_elim = e
            elif e == best_elim:
                tied.append(i + 1)
    if draw is None or len(tied) == 1:
        return tied[0]
    return tied[min(int(draw() * len(tied)), len(tied) - 1)]


def window_choice(window_credit, known, row, col, step, tol, draw=None):
    """('near', d) / ('far', f) / (None, 0) from the perceived window (AEPSO's rule); ties by the
    elimination times `known` (an eliminations.KnownSurvivors) holds for the window's areas."""
    elim = known.window(row, col, step, NEAR_WINDOW_INDEX)
    d = best_of([window_credit[i] for i in NEAR_WINDOW_INDEX], elim, tol, draw)
    if d:
        return 'near', d
    elim = known.window(row, col, step, FAR_WINDOW_INDEX)
    f = best_of([window_credit[i] for i in FAR_WINDOW_INDEX], elim, tol, draw)
    if f:
        return 'far', f
    return None, 0


def near_target(row, col, direction):
    """(row, col) of the near neighbour of an area in direction 1..8 (NEAR_OFFSETS order)."""
    dr, dc = NEAR_OFFSETS[direction - 1]
    return row + dr, col + dc


def far_target(row, col, number):
    """(row, col) of the far-layer area number 1..16 of an area (FAR_OFFSETS order)."""
    dr, dc = FAR_OFFSETS[number - 1]
    return row + dr, col + dc


def area_center(row, col, area_size):
    """Centre (x, y) in px of area (row, col), where a robot travelling to an area heads."""
    return (col + 0.5) * area_size, (row + 0.5) * area_size


def near_border(x, y, size, margin):
    """Closer than `margin` to the border (strictly)."""
    return x < margin or y < margin or size - x < margin or size - y < margin


def random_heading(u):
    """A uniformly random heading (radians); u ~ U(0, 1). The suspend relocation's ablation."""
    return 2.0 * math.pi * u


def relocation_heading(x, y, size, angle_deg, u):
    """A heading (radians) within angle_deg of the direction to the map centre; u ~ U(0, 1)."""
    c = size / 2.0
    base = math.atan2(c - y, c - x)
    spread = math.radians(angle_deg)
    return base + (2.0 * u - 1.0) * spread
