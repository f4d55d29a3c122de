"""What people, recorders and RViz watch of the world (not the robots): /world/ground_truth,
/world/area_credits, /world/markers and the two credit maps, all latched; and the robots' poses
(pose_topics: /tf and /robot_<i>/pose, streams), every step.

Nobody's step should wait for them, so during a run they are built only for a subscriber
(only_watched): one skipped for want of a subscriber is marked stale, and publish_stale() sends the
current one to a subscriber that comes later (a latched topic's late subscriber gets the current
state). At the start and the end of a run they are published whatever.

A latched topic that goes stale gets a new publisher, whose history is empty: the old one's
history would hand a late subscriber the last copy published, stamped long before /clock
(`ros2 topic echo --once /world/markers` showed 315 s with /clock at 337 s), before publish_stale
sends the current one. So a new subscriber's first message is always of the current step.
"""
from nav_msgs.msg import OccupancyGrid
from visualization_msgs.msg import MarkerArray
from caepso_msgs import msg as msgs

from caepso_common import conversions
from caepso_common.qos import LATCHED_QOS

from . import visualization
from .pose_topics import PoseTopics

# stale-able group -> (attribute, message type, topic) of its latched publishers
_GROUPS = {'truth': (('pub_truth', msgs.GroundTruth, '/world/ground_truth'),),
           'credits': (('pub_credits', msgs.AreaCredits, '/world/area_credits'),),
           'viz': (('pub_markers', MarkerArray, '/world/markers'),
                   ('pub_true_map', OccupancyGrid, '/world/true_credit_map'),
                   ('pub_noisy_map', OccupancyGrid, '/world/noisy_credit_map'))}


class WatchTopics:
    """The watch publishers of a world node (see the module docstring)."""

    def __init__(self, node, world, step_ns):
        self.node = node
        self.world = world
        self.step_ns = step_ns
        for group in _GROUPS.values():
            for attr, msg_type, topic in group:
                setattr(self, attr, node.create_publisher(msg_type, topic, LATCHED_QOS))
        self._viz_pubs = (self.pub_markers, self.pub_true_map, self.pub_noisy_map)
        self.poses = PoseTopics(node, world, step_ns)
        self.set_world(world)

    def set_world(self, world):
        """Watch this world from now on (the next run of a world node that stays up): its obstacles
        are its own, and nothing of the last run is stale; the poses start again from its start."""
        self.world = world
        self.poses.world = world
        self.poses._last = {}
        self.poses._yaw = {i: 0.0 for i in world.robot_ids}
        self._markers = visualization.WorldMarkers(world.size, world.area_size, world.description()['obstacles'])
        self.stale = set()            # topics skipped for want of a subscriber
        self.truth_version = -1       # world.truth_version last published

    def _watched(self, name, pubs, only_watched):
        """False (and `name` marked stale) if only_watched and none of pubs has a subscriber."""
        if only_watched and not any(p.get_subscription_count() for p in pubs):
            if name not in self.stale:
                self._forget(name)
            self.stale.add(name)
            return False
        self.stale.discard(name)
        return True

    def _forget(self, name):
        """New publishers for a group going stale: nothing old for a late subscriber (module docstring)."""
        for attr, msg_type, topic in _GROUPS[name]:
            self.node.destroy_publisher(getattr(self, attr))
            setattr(self, attr, self.node.create_publisher(msg_type, topic, LATCHED_QOS))
        self._viz_pubs = (self.pub_markers, self.pub_true_map, self.pub_noisy_map)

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
        """What a step publishes: the poses, the truth when it changed, credits and maps every
        publish_period."""
        self.poses.publish()
        if self.world.truth_version != self.truth_version:
            self.publish_truth(only_watched=True)
        if step % publish_period == 0:
            self.publish_credits(only_watched=True)
            self.publish_visualization(only_watched=True)

    def publish_all(self):
        """Everything, subscribers or not (the end of a run)."""
        self.poses.publish(only_watched=False)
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
