"""Baselines (SPEC 4.6, after the 2010 JIRS abstract): random walk and linear sweep.

Both ignore credits and send no messages; both keep the credit-assignment book only so that R and
P are reported like every other controller's.

- `random`: a heading drawn uniformly in [0, 2 pi) every random_heading_period steps, at vmax. At a
  wall it bounces: when the next position would leave the map, the heading's component across that
  wall is reflected (and kept) [C].
- `linear`: the map is split into swarm_size vertical strips, strip k for robot id k (mod
  swarm_size). Each strip is swept boustrophedon along vertical lanes lane_spacing px apart, the
  first lane_spacing / 2 px from the strip's left edge, each lane from lane_spacing / 2 px below the
  top to lane_spacing / 2 px above the bottom [C]. The robot first travels straight to the end of
  the first lane nearer to it, then sweeps lane after lane; after the last lane it sweeps the strip
  back the other way, and so on. A waypoint is reached exactly (the last step lands on it), or
  within WAYPOINT_REACH px when a detected obstacle blocks the last step [C].

Obstacles [C]: a move a detected obstacle would block is rotated (motion.avoid), as for AEPSO.
"""
import math

from caepso_common.grid import WINDOW_CENTER
from caepso_common.protocol import EXPLORE, OBSTACLE, SWEEP

from .base import Controller
from .motion import avoid, blocked, heading, steer

WAYPOINT_REACH = 1.0


def detected_obstacles(obs):
    """The (x, y) of the obstacles an observation detects."""
    if not obs.detections:
        return ()
    return [(d.x, d.y) for d in obs.detections if d.kind == OBSTACLE]


def _found(obs):
    if obs.rescued_ids:
        return True
    for d in obs.detections:
        if d.kind != OBSTACLE and d.survivor_type == obs.robot_type:
            return True
    return False


class Baseline(Controller):
    """What the controllers that read no message share (the baselines, the oracle): the step's
    credit bookkeeping, and an inbox only screened."""

    def _book(self, obs, inbox):
        """The step's credit bookkeeping, and the inbox screened (a baseline reads no message)."""
        if inbox:
            self._screen(inbox)
        self.outbox.reset(obs.step)
        self.credit.update(len(obs.rescued_ids), obs.window_credit[WINDOW_CENTER] > 0.0, _found(obs),
                           obs.collided)

    def _screen(self, inbox):
        for msg in inbox:
            if msg.sender_id == self.robot_id:
                self.rejected += 1


class RandomController(Baseline):
    """Random-walk baseline (SPEC 4.6): a uniformly random heading at vmax, drawn anew every
    random_heading_period steps, bouncing off the border and steering round obstacles; no areas,
    no help."""
    name = 'random'

    def __init__(self, robot_id, params, seed, knowledge=None):
        super().__init__(robot_id, params, seed, knowledge)
        self.heading = 0.0
        self.next_draw = 0            # step of the next heading draw
        self._clear2 = params.obstacle_clearance ** 2

    def step(self, obs, inbox):
        """One decision: the current heading at vmax (redrawn when due), mirrored at the border,
        kept off obstacles."""
        if obs.done:
            return self._hold(obs)
        self._book(obs, inbox)
        p = self.params
        t = obs.step
        if t >= self.next_draw:
            self.heading = 2.0 * math.pi * self.uniform()
            self.next_draw = t + p.random_heading_period
        vx, vy = heading(self.heading, p.vmax)
        x, y = obs.x, obs.y
        hi = p.size - 1e-9
        bounced = False
        if not 0.0 <= x + vx <= hi:
            vx = -vx
            bounced = True
        if not 0.0 <= y + vy <= hi:
            vy = -vy
            bounced = True
        if bounced:
            self.heading = math.atan2(vy, vx)
        vx, vy = avoid(x, y, vx, vy, detected_obstacles(obs), self._clear2)
        return self._command(obs, vx, vy, EXPLORE)


class LinearController(Baseline):
    """Linear-sweep baseline (SPEC 4.6): each robot sweeps its own vertical strip of the map lane
    by lane (lanes lane_spacing apart), the coverage a plain lawnmower achieves."""
    name = 'linear'

    def __init__(self, robot_id, params, seed, knowledge=None):
        super().__init__(robot_id, params, seed, knowledge)
        p = self.params
        n = p.swarm_size
        width = p.size / n
        k = self.robot_id % n
        x0 = k * width
        spacing = p.lane_spacing
        lanes = max(1, int(math.ceil(width / spacing - 1e-9)))
        hi = p.size - 1e-9
        self.lanes = tuple(min(x0 + spacing / 2.0 + i * spacing, x0 + width - 1e-9, hi)
                           for i in range(lanes))
        half = min(spacing / 2.0, p.size / 2.0)
        self.ends = (half, min(p.size - half, hi))
        self.strip = (x0, x0 + width)
        self.lane = 0
        self.lane_dir = 1             # +1: left to right through the lanes, -1 back
        self.end = None               # index in self.ends of the current waypoint's y
        self.along = False            # True: the current waypoint is the far end of the lane
        self._clear2 = params.obstacle_clearance ** 2

    def waypoint(self):
        """(x, y) of the waypoint the robot heads for: the current end of the current lane."""
        return self.lanes[self.lane], self.ends[self.end]

    def _advance(self):
        if not self.along:
            self.end = 1 - self.end          # sweep along the lane
            self.along = True
            return
        nxt = self.lane + self.lane_dir
        if not 0 <= nxt < len(self.lanes):
            self.lane_dir = -self.lane_dir
            nxt = self.lane + self.lane_dir
            if not 0 <= nxt < len(self.lanes):
                nxt = self.lane                # a single lane: sweep it back and forth
        self.lane = nxt                        # shift to the next lane, same end
        self.along = False

    def step(self, obs, inbox):
        """One decision: vmax towards the waypoint, the next one once it is reached."""
        if obs.done:
            return self._hold(obs)
        self._book(obs, inbox)
        p = self.params
        x, y = obs.x, obs.y
        if self.end is None:
            self.end = 0 if abs(y - self.ends[0]) <= abs(y - self.ends[1]) else 1
        obstacles = detected_obstacles(obs)
        for _ in range(4):
            tx, ty = self.waypoint()
            d2 = (tx - x) ** 2 + (ty - y) ** 2
            if d2 <= 1e-12:
                self._advance()
            elif d2 <= WAYPOINT_REACH ** 2 and obstacles and blocked(
                    x, y, tx - x, ty - y, obstacles, self._clear2):
                self._advance()               # an obstacle sits on the waypoint
            else:
                break
        tx, ty = self.waypoint()
        vx, vy = steer(x, y, tx, ty, p.vmax, obstacles, self._clear2)
        a = p.area_size
        g = p.size // a
        return self._command(obs, vx, vy, SWEEP, min(int(ty) // a, g - 1), min(int(tx) // a, g - 1))
