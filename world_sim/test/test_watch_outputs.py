"""What people watch is built only for a subscriber, and a latched topic skipped for want of one
reaches a subscriber that comes later (so that it is off the lockstep path when nobody watches).

The world node runs in the test's process (its own rclpy context, this run's domain), with no
robot: the test calls the step-time publications as _publish_step calls them, then subscribes.
"""
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from helpers import spin_until
from caepso_msgs import msg as m
from caepso_common.qos import LATCHED_QOS
from world_sim.world_node import WorldNode

pytestmark = pytest.mark.timeout(60)


def test_skipped_latched_outputs_reach_a_later_subscriber(context):
    world = WorldNode(context=context, parameter_overrides=[Parameter('robots', value=1)])
    listener = rclpy.create_node('watch_listener', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(world)
    executor.add_node(listener)
    try:
        assert world.watch.pub_credits.get_subscription_count() == 0
        world.watch.publish_credits(only_watched=True)
        world.watch.publish_visualization(only_watched=True)
        assert world.watch.stale == {'credits', 'viz'}, 'nothing built without a subscriber'

        got = {'credits': [], 'map': []}
        listener.create_subscription(m.AreaCredits, '/world/area_credits', got['credits'].append, LATCHED_QOS)
        from nav_msgs.msg import OccupancyGrid
        listener.create_subscription(OccupancyGrid, '/world/true_credit_map', got['map'].append, LATCHED_QOS)
        assert spin_until(executor, lambda: world.watch.pub_credits.get_subscription_count() > 0
                          and world.watch.pub_true_map.get_subscription_count() > 0)
        # latched (transient local): had anything been published, the new reader would get it now
        spin_until(executor, lambda: got['credits'] or got['map'], timeout=1.0)
        assert got == {'credits': [], 'map': []}, 'a skipped publication was published after all'

        world.watch.publish_stale()        # what _tick does every 0.05 s of a running world
        assert spin_until(executor, lambda: got['credits'] and got['map'])
        assert not world.watch.stale
        msg = got['credits'][-1]
        assert msg.step == world.run.world.step and len(msg.credit) == msg.rows * msg.cols == world.config.grid ** 2
        assert list(msg.credit) == world.run.world.noisy_credit.ravel().tolist()

        # with the subscriber there, a step-time publication goes out at once and nothing is stale
        world.watch.publish_credits(only_watched=True)
        assert 'credits' not in world.watch.stale
        assert spin_until(executor, lambda: len(got['credits']) >= 2)
    finally:
        executor.shutdown()
        listener.destroy_node()
        world.radio_node.destroy_node()
        world.destroy_node()
