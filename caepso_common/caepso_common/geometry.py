"""The world's geometry: one field group for the two configurations that carry it. Pure: no rclpy.

The world (world_sim.core.config.WorldConfig) and every robot's controller
(caepso_ros.core.params.ControllerParams) must agree on the map, the speed limit, the length of a
run, the detection radius and the obstacle clearance (a robot that does not is refused at its join:
joinkey), and on the swarm's size, which the world calls `robots` and a robot `swarm_size`. Neither
package imports the other, so the group lives here. Each field has one default and one description
per side (the world's says where the value comes from, a robot's that it is the world's); each
configuration places the field among its own, where its parameters stay in their order:

    size: int = world_field('size', low=1)       # WorldConfig; the range is the world's check
    size: int = robot_field('size')              # ControllerParams

FROM_WORLD names the robot parameters the launchers copy from the world (from_world): never given
per robot. OnGrid gives both configurations their `grid`.
"""
from .fielddoc import doc

# name: (default, the world's description, a robot's description)
FIELDS = {
    'size': (500, 'Map side in px, 1 px = 1 m [P 500].', 'Map side in px; must equal the world\'s.'),
    'area_size': (20, 'Area side in px [P 20]; the grid has size/area_size areas per side.',
                  'Area side in px; must equal the world\'s.'),
    'vmax': (1.0, 'Speed limit, px/step [C 1].', 'Speed limit, px/step [C 1] (SPEC 3.1).'),
    'max_steps': (20000, 'Steps of a run at most [P 20000].', 'Steps of a run (Eq. 2 maxiter) [P 20000].'),
    'detection_radius': (5.0, 'Detection and rescue radius, px [P 5].', 'Detection radius, px [P 5].'),
    'obstacle_clearance': (0.5, 'A move passing closer than this (px) to an obstacle is blocked [C 0.5].',
                           'A move passing closer than this (px) to an obstacle is blocked; the world\'s value '
                           '[C 0.5].'),
}
# the robot's name of the world's `robots`
SWARM_SIZE = 'swarm_size'
FROM_WORLD = tuple(FIELDS) + (SWARM_SIZE,)


def world_field(name, low=None, high=None):
    """The WorldConfig field `name` of the group, with the world's description and range."""
    default, text, _ = FIELDS[name]
    return doc(default, text, low=low, high=high)


def robot_field(name):
    """The ControllerParams field `name` of the group, with a robot's description."""
    default, _, text = FIELDS[name]
    return doc(default, text)


def from_world(world):
    """The robot parameters FROM_WORLD of a world configuration (a WorldConfig): its geometry, and
    its robots as swarm_size."""
    values = {name: getattr(world, name) for name in FIELDS}
    values[SWARM_SIZE] = world.robots
    return values


class OnGrid:
    """The grid of a configuration that has size and area_size."""

    @property
    def grid(self):
        """Areas per side of the map (25 by default)."""
        return self.size // self.area_size
