"""What people, recorders and RViz watch of the world (not the robots): /world/ground_truth,
/world/area_credits, /world/markers and the two credit maps, all latched.

Nobody's step should wait for them, so during a run they are built only for a subscriber
(only_watched): one skipped for want of a subscriber is marked stale, and publish_stale() sends the
current one to a subscriber that comes later (a latched topic's late subscriber gets the current
state). At the start and the end of a run they are published whatever.
"""
from nav_msgs.msg import OccupancyGrid
from visualization_msgs.msg import MarkerArray
from caepso_msgs import msg as msgs

from caepso_common import conversions
from caepso_common.qos import LATCHED_QOS

from . import visualization


class WatchTopics:
    """The watch publishers of a world node (see the module docstring)."""

    def __init__(self, node, world, step_ns):
        self.world = world
        self.step_ns = step_ns
        self.pub_truth = node.create_publisher(msgs.GroundTruth, '/world/ground_truth', LATCHED_QOS)
        self.pub_credits = node.create_publisher(msgs.AreaCredits, '/world/area_credits', LATCHED_QOS)
        self.pub_markers = node.create_publisher(MarkerArray, '/world/markers', LATCHED_QOS)
        self.pub_true_map = node.create_publisher(OccupancyGrid, '/world/true_credit_map', LATCHED_QOS)
        self.pub_noisy_map = node.create_publisher(OccupancyGrid, '/world/noisy_credit_map', LATCHED_QOS)
        self._viz_pubs = (self.pub_markers, self.pub_true_map, self.pub_noisy_map)
        self.set_world(world)

    def set_world(self, world):
        """Watch this world from now on (the next run of a world node that stays up): its obstacles
        are its own, and nothing of the last run is stale."""
        self.world = world
        self._markers = visualization.WorldMarkers(world.size, world.area_size, world.description()['obstacles'])
        self.stale = set()            # topics skipped for want of a subscriber
        self.truth_version = -1       # world.truth_version last published

    def _watched(self, name, pubs, only_watched):
        """False (and `name` marked stale) if only_watched and none of pubs has a subscriber."""
        if only_watched and not any(p.get_subscription_count() for p in pubs):
            self.stale.add(name)
            return False
        self.stale.discard(name)
        return True

    def publish_truth(self, only_watched=False):
        """/world/ground_truth of the current step."""
        self.truth_version = self.world.truth_version
        if self._watched('truth', (self.pub_truth,), only_watched):
            self.pub_truth.publish(conversions.ground_truth_to_msg(self.world, self.step_ns))

    def publish_credits(self, only_watched=False):
        """/world/area_credits of the current step."""
        if self._watched('credits', (self.pub_credits,), only_watched):
            self.pub_credits.publish(conversions.area_credits_to_msg(self.world, self.step_ns))

    def publish_visualization(self, only_watched=False):
        """Markers and credit maps of the current step."""
        if not self._watched('viz', self._viz_pubs, only_watched):
            return
        world = self.world
        stamp = conversions.sim_time(world.step, self.step_ns)
        self.pub_markers.publish(self._markers.update(world.survivors, world.positions(), stamp))
        self.pub_true_map.publish(conversions.area_grid(world.true_credit, world.area_size, stamp))
        self.pub_noisy_map.publish(conversions.area_grid(world.noisy_credit, world.area_size, stamp))

    def publish_step(self, step, publish_period):
        """What a step publishes: the truth when it changed, credits and maps every publish_period."""
        if self.world.truth_version != self.truth_version:
            self.publish_truth(only_watched=True)
        if step % publish_period == 0:
            self.publish_credits(only_watched=True)
            self.publish_visualization(only_watched=True)

    def publish_all(self):
        """Everything, subscribers or not (the end of a run)."""
        self.publish_truth()
        self.publish_credits()
        self.publish_visualization()

    def publish_stale(self):
        """The current state of each stale topic that has a subscriber now."""
        if 'truth' in self.stale and self.pub_truth.get_subscription_count():
            self.publish_truth()
        if 'credits' in self.stale and self.pub_credits.get_subscription_count():
            self.publish_credits()
        if 'viz' in self.stale and any(p.get_subscription_count() for p in self._viz_pubs):
            self.publish_visualization()
