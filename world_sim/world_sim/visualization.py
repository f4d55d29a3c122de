"""What RViz shows of the world: a MarkerArray and two credit maps, built from the world model.

Messages only, no rclpy, so the builders are tested without a running graph. The world node
publishes them (latched) every publish_period steps and at the end of a run:

  /world/markers            visualization_msgs/MarkerArray, frame map (1 px = 1 m):
                              ns survivors   one SPHERE per survivor (id = survivor id), coloured
                                             by state: alive orange, rescued green, eliminated grey
                              ns obstacles   one CUBE_LIST (id 0), a 1 m cube per obstacle
                              ns robots      one CYLINDER per robot (id = robot id), the robot's
                                             colour (the same tab10 colours as the figures)
                              ns robot_ids   one TEXT_VIEW_FACING per robot: its id
                              ns grid        one LINE_LIST (id 0): the borders of the grid x grid areas
  /world/true_credit_map    nav_msgs/OccupancyGrid of the true area credits
  /world/noisy_credit_map   nav_msgs/OccupancyGrid of the noisy area credits

Credit maps: one cell per area (grid x grid, resolution area_size m, origin (0, 0) of frame map,
cell (row, col) = data[row * grid + col], so row 0 is y = 0..area_size like the world's areas and
the robots' /robot_<i>/mask). A cell holds round(100 * credit / max credit of that map), so 0..100;
all 0 when the map's max is 0. The scale is per map and per message: colours compare the areas of
one map, not two maps or two steps. The values themselves are on /world/ground_truth
(true_credit) and /world/area_credits (credit).

Every message is stamped with the sim time of the step it shows.
"""

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from caepso_common.conversions import FRAME

# SurvivorState.state -> colour (alive, rescued, eliminated)
SURVIVOR_COLOURS = ((1.0, 0.55, 0.0), (0.1, 0.8, 0.2), (0.5, 0.5, 0.5))
# matplotlib's tab10, as launch_scripts.plots and swarm.rviz's paths use it
ROBOT_COLOURS = ((0.122, 0.467, 0.706), (1.0, 0.498, 0.055), (0.173, 0.627, 0.173),
                 (0.839, 0.153, 0.157), (0.580, 0.404, 0.741), (0.549, 0.337, 0.294),
                 (0.890, 0.467, 0.761), (0.498, 0.498, 0.498), (0.737, 0.741, 0.133),
                 (0.090, 0.745, 0.812))
SURVIVOR_DIAMETER = 8.0   # m: visible on the default 500 m map (the default detection radius is 5 m)
ROBOT_DIAMETER, ROBOT_HEIGHT = 6.0, 4.0


def _colour(rgb, a=1.0):
    return ColorRGBA(r=float(rgb[0]), g=float(rgb[1]), b=float(rgb[2]), a=float(a))


def _marker(ns, mid, kind, stamp):
    m = Marker()
    m.header.stamp, m.header.frame_id = stamp, FRAME
    m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.frame_locked = False
    return m


def static_markers(size, area_size, obstacles, stamp):
    """Markers that never change in a run: obstacles (CUBE_LIST) and the area grid (LINE_LIST)."""
    cubes = _marker('obstacles', 0, Marker.CUBE_LIST, stamp)
    cubes.scale.x = cubes.scale.y = cubes.scale.z = 1.0
    cubes.color = _colour((0.85, 0.7, 0.1))
    cubes.points = [Point(x=float(x), y=float(y), z=0.5) for x, y in obstacles]
    lines = _marker('grid', 0, Marker.LINE_LIST, stamp)
    lines.scale.x = 0.4   # line width, m
    lines.color = _colour((0.6, 0.6, 0.6), 0.5)
    pts = []
    for k in range(0, size + 1, area_size):
        v = float(k)
        pts += [Point(x=v, y=0.0, z=0.05), Point(x=v, y=float(size), z=0.05),
                Point(x=0.0, y=v, z=0.05), Point(x=float(size), y=v, z=0.05)]
    lines.points = pts
    return [cubes, lines]


class WorldMarkers:
    """Builds the MarkerArray of a step, reusing its Marker objects from step to step.

    Building a Marker in rclpy costs tens of microseconds (every field setter checks its value),
    so the markers are made once and only their stamp, position and colour change afterwards.
    """

    def __init__(self, size, area_size, obstacles):
        self.size, self.area_size, self.obstacles = size, area_size, obstacles
        self._statics = None
        self._survivors = {}    # id -> [Marker, state it is coloured for]
        self._robots = {}

    def update(self, survivors, positions, stamp):
        """survivors: objects with id, x, y, state (placement.Survivor); positions: {robot_id: (x, y)}."""
        if self._statics is None:
            self._statics = static_markers(self.size, self.area_size, self.obstacles, stamp)
        markers = []
        for s in survivors:
            entry = self._survivors.get(s.id)
            if entry is None:
                marker = _marker('survivors', int(s.id), Marker.SPHERE, stamp)
                marker.scale.x = marker.scale.y = marker.scale.z = SURVIVOR_DIAMETER
                marker.pose.position = Point(x=float(s.x), y=float(s.y), z=SURVIVOR_DIAMETER / 2)
                entry = self._survivors[s.id] = [marker, None]
            marker = entry[0]
            if entry[1] != s.state:
                marker.color, entry[1] = _colour(SURVIVOR_COLOURS[int(s.state)]), s.state
            marker.header.stamp = stamp
            markers.append(marker)
        for i in sorted(positions):
            x, y = float(positions[i][0]), float(positions[i][1])
            pair = self._robots.get(i)
            if pair is None:
                body = _marker('robots', int(i), Marker.CYLINDER, stamp)
                body.scale.x = body.scale.y = ROBOT_DIAMETER
                body.scale.z = ROBOT_HEIGHT
                body.color = _colour(ROBOT_COLOURS[i % len(ROBOT_COLOURS)])
                label = _marker('robot_ids', int(i), Marker.TEXT_VIEW_FACING, stamp)
                label.scale.z = 10.0   # text height, m
                label.color = _colour((1.0, 1.0, 1.0))
                label.text = str(i)
                pair = self._robots[i] = (body, label)
            body, label = pair
            body.header.stamp = label.header.stamp = stamp
            position = body.pose.position
            position.x, position.y, position.z = x, y, ROBOT_HEIGHT / 2
            position = label.pose.position
            position.x, position.y, position.z = x, y, ROBOT_HEIGHT + 6.0
            markers += [body, label]
        for marker in self._statics:
            marker.header.stamp = stamp
        return MarkerArray(markers=markers + self._statics)
