"""The geometry group (caepso_common.geometry): one default per field, the world's description and
range on the world's side, a robot's description on a robot's, and what the launchers copy."""
from dataclasses import dataclass, fields
from types import SimpleNamespace

from caepso_common import geometry
from caepso_common.fielddoc import doc_of, range_of


@dataclass(frozen=True)
class World(geometry.OnGrid):
    """A world's configuration placing two fields of the group after one of its own."""

    robots: int = 5
    size: int = geometry.world_field('size', low=1)
    area_size: int = geometry.world_field('area_size', low=1)


@dataclass(frozen=True)
class Robot(geometry.OnGrid):
    """A robot's configuration placing the same two fields."""

    size: int = geometry.robot_field('size')
    area_size: int = geometry.robot_field('area_size')


def test_each_side_places_the_field_with_its_own_description_and_the_one_default():
    world, robot = ({f.name: f for f in fields(cls)} for cls in (World, Robot))
    assert world['size'].default == robot['size'].default == geometry.FIELDS['size'][0] == 500
    assert doc_of(world['size']) == 'Map side in px, 1 px = 1 m [P 500].'
    assert doc_of(robot['size']) == 'Map side in px; must equal the world\'s.'
    assert range_of(world['size']) == (1, None) and range_of(robot['size']) is None
    assert [f.name for f in fields(World)] == ['robots', 'size', 'area_size']   # in the class's own order
    assert World().grid == Robot().grid == 25 and Robot(size=100, area_size=10).grid == 10


def test_from_world_is_every_geometry_field_and_the_robots_as_swarm_size():
    world = SimpleNamespace(size=300, area_size=15, vmax=0.5, max_steps=99, detection_radius=4.0,
                            obstacle_clearance=0.0, robots=7, seed=3)
    values = geometry.from_world(world)
    assert tuple(values) == geometry.FROM_WORLD
    assert values == dict(size=300, area_size=15, vmax=0.5, max_steps=99, detection_radius=4.0,
                          obstacle_clearance=0.0, swarm_size=7)
