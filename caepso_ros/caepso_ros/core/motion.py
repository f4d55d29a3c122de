"""Motion of the PSO family: Eq. 1, 2 and 6 of the paper, the Eq. 6 fitness, coverage, steering.

Pure and lean: plain floats, tuples and precomputed tables, since a controller step is meant to
cost tens of microseconds.

- Eq. 2 (as printed) [P]: w = (w1 - w2) (maxiter - t) / maxiter + w2; with w1 = 0.2, w2 = 1.0 the
  weight rises from 0.2 at t = 0 to 1.0 at t = maxiter [C: printed form kept, parameterised].
- Eq. 1 [P]: V = w V + c1 r1 (p - x) + c2 r2 (g - x), r per dimension; clamped to vmax [C].
- Eq. 6 [P]: the fittest of 7 candidates, numbered 1 social c2 r2 (g - x), 2 cognitive
  c1 r1 (p - x), 3 inertia w V, 4 = 1+2, 5 = 1+3, 6 = 2+3, 7 = 1+2+3. Each is clamped to vmax and
  the random numbers are drawn once per iteration and shared by the candidates [C].

Fitness of a candidate V [C] (`Eq6Scorer`): the credit-assignment reward the robot predicts for
x + V, from what it perceives now: +reward_positive if the area of x + V has a positive perceived
credit, +reward_rescue per detected survivor it can rescue within the detection radius of x + V,
-punish_collision if the move is blocked by a detected obstacle (the robot then stays at x).
Ties are broken by the number of not-yet-seen pixels of the current area the move would reveal
(0 for a move that leaves the area), so exploitation sweeps the area, then by the lowest candidate
number (deterministic).

Coverage [C] (`Coverage`): per area, the pixels within coverage_radius of the robot's rounded
positions count as seen; each area is one Python int bitmap, so marking and "how many unseen
pixels would this move reveal" are a shift, an and and a popcount.
"""
import math

from caepso_common.grid import WINDOW, WINDOW_CENTER

_SHRINK = 1.0 - 1e-12      # scaled velocities land strictly inside the vmax disc


def inertia_weight(t, w1, w2, maxiter):
    """Eq. 2 as printed; t is clamped to [0, maxiter]."""
    if t < 0:
        t = 0
    elif t > maxiter:
        t = maxiter
    return (w1 - w2) * (maxiter - t) / maxiter + w2


def clamp(vx, vy, vmax):
    """(vx, vy) scaled down to norm <= vmax (unchanged when already inside)."""
    n2 = vx * vx + vy * vy
    if n2 > vmax * vmax:
        k = vmax / math.sqrt(n2) * _SHRINK
        return vx * k, vy * k
    return vx, vy


def pso_velocity(vx, vy, x, y, px, py, gx, gy, w, c1, c2, r1x, r1y, r2x, r2y, vmax):
    """Eq. 1: w V + c1 r1 (p - x) + c2 r2 (g - x), clamped to vmax."""
    return clamp(w * vx + c1 * r1x * (px - x) + c2 * r2x * (gx - x),
                 w * vy + c1 * r1y * (py - y) + c2 * r2y * (gy - y), vmax)


def eq6_candidates(vx, vy, x, y, px, py, gx, gy, w, c1, c2, r1x, r1y, r2x, r2y, vmax):
    """The 7 candidates of Eq. 6 (index 0 = candidate 1), each clamped to vmax."""
    sx, sy = c2 * r2x * (gx - x), c2 * r2y * (gy - y)      # 1 social
    cx, cy = c1 * r1x * (px - x), c1 * r1y * (py - y)      # 2 cognitive
    ix, iy = w * vx, w * vy                                 # 3 inertia
    vm2 = vmax * vmax
    out = []
    for ax, ay in ((sx, sy), (cx, cy), (ix, iy), (sx + cx, sy + cy), (sx + ix, sy + iy),
                   (cx + ix, cy + iy), (sx + cx + ix, sy + cy + iy)):
        n2 = ax * ax + ay * ay
        if n2 > vm2:
            k = vmax / math.sqrt(n2) * _SHRINK
            ax *= k
            ay *= k
        out.append((ax, ay))
    return out


# ------------------------------------------------------------------------------- obstacles
def blocked(x, y, vx, vy, obstacles, clear2):
    """True if the segment (x, y) -> (x + vx, y + vy) passes within the clearance of an obstacle.

    Conservative (<=, where the world blocks on <): a predicted block never surprises the robot.
    obstacles: iterable of (ox, oy).
    """
    l2 = vx * vx + vy * vy
    if l2 == 0.0:
        return False
    for ox, oy in obstacles:
        ax, ay = ox - x, oy - y
        t = (ax * vx + ay * vy) / l2
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
        dx, dy = ax - t * vx, ay - t * vy
        if dx * dx + dy * dy <= clear2:
            # already too close and moving away: the world lets it go
            d0 = ax * ax + ay * ay
            if d0 <= clear2 and (ax - vx) ** 2 + (ay - vy) ** 2 > d0:
                continue
            return True
    return False


# Detour order when a heading is blocked [C]: +45, -45, +90, -90, +135, -135, 180 degrees.
_DETOUR = tuple((math.cos(math.radians(a)), math.sin(math.radians(a)))
                for a in (45, -45, 90, -90, 135, -135, 180))


def avoid(x, y, vx, vy, obstacles, clear2):
    """(vx, vy) if it is free, else the first free rotation of it in the detour order, else (0, 0)."""
    if not obstacles or not blocked(x, y, vx, vy, obstacles, clear2):
        return vx, vy
    for c, s in _DETOUR:
        rx, ry = vx * c - vy * s, vx * s + vy * c
        if not blocked(x, y, rx, ry, obstacles, clear2):
            return rx, ry
    return 0.0, 0.0


def steer(x, y, tx, ty, speed, obstacles=(), clear2=0.25):
    """Velocity towards (tx, ty) at `speed` (the exact remaining step when closer), detouring
    around detected obstacles."""
    dx, dy = tx - x, ty - y
    d2 = dx * dx + dy * dy
    if d2 <= speed * speed:
        vx, vy = dx, dy
    else:
        k = speed / math.sqrt(d2) * _SHRINK
        vx, vy = dx * k, dy * k
    if obstacles:
        return avoid(x, y, vx, vy, obstacles, clear2)
    return vx, vy


def heading(theta, speed):
    """(vx, vy) at speed along angle theta, shrunk by a hair so that rounding cannot take it past
    vmax."""
    return speed * math.cos(theta) * _SHRINK, speed * math.sin(theta) * _SHRINK


# ------------------------------------------------------------------------------- coverage
_TABLES = {}


def _tables(radius, area_size):
    """Bit patterns of the coverage disc and of an area in its padded frame.

    An area's coverage is one Python int: bit (fy * W + fx) is frame pixel (fx, fy), the frame
    being the area padded by 2 * reach px on every side (W = area_size + 4 * reach), so the disc of
    a robot up to `reach` px outside the area still fits without wrapping.
    """
    key = (radius, area_size)
    tab = _TABLES.get(key)
    if tab is None:
        reach = int(math.floor(radius + 1e-9))
        r2 = radius * radius + 1e-9
        w = area_size + 4 * reach
        disc = 0
        n = 0
        for dy in range(-reach, reach + 1):
            for dx in range(-reach, reach + 1):
                if dx * dx + dy * dy <= r2:
                    disc |= 1 << ((dy + reach) * w + dx + reach)
                    n += 1
        pad = 2 * reach
        row = ((1 << area_size) - 1) << pad
        area = 0
        for j in range(area_size):
            area |= row << ((pad + j) * w)
        # rings of unit width around a centre, radius 1..pad, each in a (2r+1)^2 box
        rings = []
        for r in range(1, pad + 1):
            bits = 0
            for dy in range(-r, r + 1):
                for dx in range(-r, r + 1):
                    if (r - 1) ** 2 < dx * dx + dy * dy <= r * r:
                        bits |= 1 << ((dy + r) * w + dx + r)
            rings.append((r, bits))
        tab = _TABLES[key] = (reach, w, disc, area, n, tuple(rings))
    return tab


class Coverage:
    """Which pixels of each area a robot has seen [C].

    The pixels within coverage_radius of the robot's rounded position count as seen. remember=False
    (AEPSO): only the current area is tracked and it is forgotten when the robot leaves it, so an
    area is fresh at every visit (AEPSO has no memory of areas, SPEC 4.2). remember=True (CAEPSO)
    keeps every area's coverage, including pixels of neighbouring areas seen from outside them.
    """

    def __init__(self, size, area_size, radius, remember):
        self.size = size
        self.area_size = area_size
        self.grid = size // area_size
        self.remember = remember
        (self.reach, self.w, self.disc, self.area_bits, self.disc_pixels,
         self._rings) = _tables(float(radius), area_size)
        self.areas = [0] * (self.grid * self.grid)   # seen bits per area (frame coordinates)
        self.index = -1
        self.row = self.col = -1
        self.ax0 = self.ay0 = 0
        self.unseen = 0                  # unseen pixels of the current area (bits)
        self.cx = self.cy = -1           # rounded centre last marked
        self._target = -1                # cached nearest unseen pixel (bit position)

    # -- area ---------------------------------------------------------------------------------
    def set_area(self, row, col):
        """The robot is now in area (row, col); AEPSO forgets the area it left."""
        index = row * self.grid + col
        if index == self.index:
            return
        if not self.remember and self.index >= 0:
            self.areas[self.index] = 0
        self.index, self.row, self.col = index, row, col
        self.ax0, self.ay0 = col * self.area_size, row * self.area_size
        self.unseen = self.area_bits & ~self.areas[index]
        self.cx = self.cy = -1
        self._target = -1

    @property
    def area_seen(self):
        """Seen pixels of the current area."""
        return self.area_size * self.area_size - self.unseen.bit_count()

    # -- marking --------------------------------------------------------------------------------
    def mark(self, x, y):
        """Mark the pixels seen from (x, y)."""
        cx, cy = int(x + 0.5), int(y + 0.5)
        if cx == self.cx and cy == self.cy:
            return
        self.cx, self.cy = cx, cy
        reach, w, a = self.reach, self.w, self.area_size
        disc, areas = self.disc, self.areas
        if self.remember:
            g = self.grid
            r0, r1 = (cy - reach) // a, (cy + reach) // a
            c0, c1 = (cx - reach) // a, (cx + reach) // a
            if r0 == r1 and c0 == c1 and 0 <= r0 < g and 0 <= c0 < g:
                areas[r0 * g + c0] |= disc << ((cy - r0 * a + reach) * w + cx - c0 * a + reach)
            else:
                if r0 < 0:
                    r0 = 0
                if r1 > g - 1:
                    r1 = g - 1
                if c0 < 0:
                    c0 = 0
                if c1 > g - 1:
                    c1 = g - 1
                for r in range(r0, r1 + 1):
                    oy = (cy - r * a + reach) * w
                    for c in range(c0, c1 + 1):
                        areas[r * g + c] |= disc << (oy + cx - c * a + reach)
        else:
            fx, fy = cx - self.ax0 + reach, cy - self.ay0 + reach
            if fx < 0 or fy < 0 or fx > a + 2 * reach - 1 or fy > a + 2 * reach - 1:
                return
            areas[self.index] |= disc << (fy * w + fx)
        self.unseen = self.area_bits & ~areas[self.index]

    def reveal(self, nx, ny):
        """Unseen pixels of the current area a robot at (nx, ny) would see (after mark()); 0 when
        (nx, ny) is outside the current area (a move that leaves the area does not sweep it)."""
        a = self.area_size
        if not (0.0 <= nx - self.ax0 < a and 0.0 <= ny - self.ay0 < a):
            return 0
        reach = self.reach
        fx, fy = int(nx + 0.5) - self.ax0 + reach, int(ny + 0.5) - self.ay0 + reach
        return ((self.disc << (fy * self.w + fx)) & self.unseen).bit_count()

    def seen(self, px, py):
        """Has pixel (px, py) of the current area been seen?"""
        pad = 2 * self.reach
        bit = (py - self.ay0 + pad) * self.w + (px - self.ax0 + pad)
        return not (self.unseen >> bit) & 1

    # -- sweeping -------------------------------------------------------------------------------
    def nearest_unseen(self, x, y, hx=0.0, hy=0.0):
        """(px, py) of the nearest unseen pixel of the current area, None if it is fully seen.

        The target is kept while it is unseen. A new one comes from the smallest unit-width ring
        around the robot's rounded position that holds an unseen pixel (nearest to within 1 px):
        the pixel of that ring most in line with (hx, hy), the robot's velocity (ties: row-major
        order), so a sweep keeps its direction; beyond 2 * reach px, the exact nearest by a row
        scan (ties: rows top-down, left before right)."""
        unseen = self.unseen
        if not unseen:
            return None
        a, w, pad = self.area_size, self.w, 2 * self.reach
        t = self._target
        if t >= 0 and (unseen >> t) & 1:
            return self.ax0 + t % w - pad, self.ay0 + t // w - pad
        ax0, ay0 = self.ax0, self.ay0
        fx, fy = int(x + 0.5) - ax0 + pad, int(y + 0.5) - ay0 + pad
        if pad <= fx <= pad + a and pad <= fy <= pad + a:
            for r, ring in self._rings:
                base = (fy - r) * w + fx - r
                v = (ring << base) & unseen
                if v:
                    # Visit the set bits lowest first (the tie order) through the binary string
                    # of v >> base: a few C-level rfind calls instead of three big-int operations
                    # per bit. Bit j of v >> base is bits[n - 1 - j].
                    bits = format(v >> base, 'b')
                    top = base + len(bits) - 1
                    best, bd = -1, -math.inf
                    i = bits.rfind('1')
                    while i >= 0:
                        t = top - i
                        d = (t % w - fx) * hx + (t // w - fy) * hy
                        if d > bd:
                            best, bd = t, d
                        i = bits.rfind('1', 0, i)
                    self._target = best
                    return ax0 + best % w - pad, ay0 + best // w - pad
        return self._scan(x, y)

    def _scan(self, x, y):
        unseen = self.unseen
        a, w, pad = self.area_size, self.w, 2 * self.reach
        ax0, ay0 = self.ax0, self.ay0
        c = int(x - ax0) if x >= ax0 else -1
        if c > a - 1:
            c = a - 1
        left_mask = (1 << (c + 1)) - 1
        row_mask = (1 << a) - 1
        best, bd = None, math.inf
        for j in range(a):
            dy = ay0 + j - y
            dy2 = dy * dy
            if dy2 >= bd:
                continue
            bits = (unseen >> ((pad + j) * w + pad)) & row_mask
            if not bits:
                continue
            left = bits & left_mask
            if left:
                col = left.bit_length() - 1
                d = (ax0 + col - x) ** 2 + dy2
                if d < bd:
                    best, bd = (col, j), d
            right = bits >> (c + 1)
            if right:
                col = (right & -right).bit_length() + c
                d = (ax0 + col - x) ** 2 + dy2
                if d < bd:
                    best, bd = (col, j), d
        if best is None:
            return None
        col, j = best
        self._target = (pad + j) * w + pad + col
        return ax0 + col, ay0 + j


# ------------------------------------------------------------------------------- Eq. 6 fitness
class Eq6Scorer:
    """Predicted credit-assignment reward of a candidate move, with the reveal tie-break.

    Per step the controller sets: x, y, area_row, area_col, window (perceived credits),
    survivors ((sx, sy) of detected survivors it can rescue), obstacles ((ox, oy) detected).
    """

    __slots__ = ('size', 'area_size', 'hi', 'r2', 'clear2', 'reward_positive', 'reward_rescue',
                 'punish_collision', 'coverage', 'x', 'y', 'area_row', 'area_col', 'window',
                 'survivors', 'obstacles', 'stay_fitness', '_memo', '_memo_unseen')

    def __init__(self, params, coverage):
        self.size = params.size
        self.area_size = params.area_size
        self.hi = params.size - 1e-9
        self.r2 = params.detection_radius * params.detection_radius
        self.clear2 = params.obstacle_clearance * params.obstacle_clearance
        self.reward_positive = params.reward_positive
        self.reward_rescue = params.reward_rescue
        self.punish_collision = params.punish_collision
        self.coverage = coverage
        self.x = self.y = 0.0
        self.area_row = self.area_col = 0
        self.window = ()
        self.survivors = ()
        self.obstacles = ()
        self.stay_fitness = 0.0       # primary fitness of staying still, set by best()
        # reveal counts by disc shift, valid while the coverage's unseen bits are those they were
        # computed with (see best())
        self._memo = {}
        self._memo_unseen = None

    def primary(self, nx, ny):
        """Predicted reward at (nx, ny), without the collision term."""
        a = self.area_size
        dr = int(ny) // a - self.area_row
        dc = int(nx) // a - self.area_col
        f = 0.0
        if -2 <= dr <= 2 and -2 <= dc <= 2 and self.window[(dr + 2) * WINDOW + dc + 2] > 0.0:
            f = self.reward_positive
        for sx, sy in self.survivors:
            if (sx - nx) ** 2 + (sy - ny) ** 2 <= self.r2:
                f += self.reward_rescue
        return f

    def stay(self):
        """Predicted reward of staying where the robot is: the bar a candidate move has to beat."""
        return self.primary(self.x, self.y)

    def best(self, candidates):
        """(number 1..7, vx, vy, primary, reveal) of the fittest candidate.

        Order: highest primary fitness, then most pixels revealed, then lowest candidate number.
        """
        x, y = self.x, self.y
        obstacles = self.obstacles
        survivors = self.survivors
        cov = self.coverage
        a = self.area_size
        ax0, ay0 = cov.ax0, cov.ay0
        unseen, disc, w, reach = cov.unseen, cov.disc, cov.w, cov.reach
        # The reveal count of a candidate is a pure function of its disc shift (rounded position in
        # the area frame) and of the unseen bits: the 7 candidates often round to the same few
        # pixels, and a robot that saw nothing new keeps the same unseen bits, so counts are
        # memoised by disc shift (three operations on a ~1300-bit int each saved).
        memo = self._memo
        if unseen != self._memo_unseen:
            memo.clear()
            self._memo_unseen = unseen
        pos = self.reward_positive
        here = pos if self.window[WINDOW_CENTER] > 0.0 else 0.0
        bk, bvx, bvy, bp, br = 0, 0.0, 0.0, -math.inf, -1
        k = -1
        for vx, vy in candidates:
            k += 1
            if obstacles and blocked(x, y, vx, vy, obstacles, self.clear2):
                p = self.primary(x, y) - self.punish_collision
                if p > bp:
                    bk, bvx, bvy, bp, br = k, vx, vy, p, 0
                continue
            nx, ny = x + vx, y + vy
            rx, ry = nx - ax0, ny - ay0
            inside = 0.0 <= rx < a and 0.0 <= ry < a
            if inside:
                p = here
            else:
                p = self._outside(nx, ny)
            if survivors:
                for sx, sy in survivors:
                    if (sx - nx) ** 2 + (sy - ny) ** 2 <= self.r2:
                        p += self.reward_rescue
            if p < bp:
                continue
            if inside:
                shift = (int(ry + 0.5) + reach) * w + int(rx + 0.5) + reach
                r = memo.get(shift)
                if r is None:
                    r = memo[shift] = ((disc << shift) & unseen).bit_count()
            else:
                r = 0
            if p > bp or r > br:
                bk, bvx, bvy, bp, br = k, vx, vy, p, r
        self.stay_fitness = here + self._rescue_at(x, y) if survivors else here
        return bk + 1, bvx, bvy, bp, br

    def _rescue_at(self, x, y):
        f = 0.0
        for sx, sy in self.survivors:
            if (sx - x) ** 2 + (sy - y) ** 2 <= self.r2:
                f += self.reward_rescue
        return f

    def _outside(self, nx, ny):
        """Positive-area reward at a point outside the current area (clamped to the map)."""
        hi = self.hi
        nx = 0.0 if nx < 0.0 else (hi if nx > hi else nx)
        ny = 0.0 if ny < 0.0 else (hi if ny > hi else ny)
        a = self.area_size
        dr = int(ny) // a - self.area_row
        dc = int(nx) // a - self.area_col
        if -2 <= dr <= 2 and -2 <= dc <= 2 and self.window[(dr + 2) * WINDOW + dc + 2] > 0.0:
            return self.reward_positive
        return 0.0
