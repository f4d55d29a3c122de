"""The world node's joins after a robot said it leaves, on a real WorldNode (its own rclpy context)
fed through its join handler. A leaving robot's timer may still send a join after its leave (joins
are re-sent until the world has answered for a while): the world must not take that instance back,
only a new instance (the restart) of the same robot.
"""
import pytest
import rclpy
from rclpy.logging import LoggingSeverity
from rclpy.parameter import Parameter

from caepso_common.joinkey import new_instance
from caepso_msgs import msg as m
from world_sim.world_node import WorldNode


@pytest.fixture
def world():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = WorldNode(context=ctx, parameter_overrides=[
        Parameter('robots', value=2), Parameter('max_steps', value=10**6), Parameter('seed', value=3),
        Parameter('lockstep_timeout', value=1000.0)])
    node.get_logger().set_level(LoggingSeverity.ERROR)
    yield node
    node.radio_node.destroy_node()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def join(robot_id, instance, leaving=False):
    return m.Join(robot_id=robot_id, controller='aepso', robot_type=-1, instance=instance, leaving=leaving)


def close_step(world, robot_ids):
    """robot_ids answer the step under way (hold still, no outbox); the step closes."""
    step = world.run.world.step
    for i in robot_ids:
        world.answers.on_command(i, m.RobotCommand(step=step, robot_id=i, outbox_count=0))
    assert world.run.world.step == step + 1, world.run.swarm.barrier.missing()


def test_a_join_of_an_instance_that_left_is_ignored_and_its_restart_is_taken_back(world):
    first = {i: new_instance() for i in (0, 1)}
    for i, instance in first.items():
        world.joins.on_join(i, join(i, instance))
    world._start()
    swarm = world.run.swarm
    close_step(world, [0, 1])
    assert swarm.active() == [0, 1]

    world.joins.on_join(1, join(1, first[1], leaving=True))
    close_step(world, [0])
    assert swarm.active() == [0] and 1 in swarm.lost
    world.joins.on_join(1, join(1, first[1]))          # its timer's join, after the leave
    close_step(world, [0])
    close_step(world, [0])
    assert swarm.active() == [0], 'an instance that left was taken back'
    assert world.run.ignored['join_after_leave'] == 1

    again = new_instance()
    world.joins.on_join(1, join(1, again))              # the same command, started again
    close_step(world, [0])
    assert swarm.active() == [0, 1] and world.joins.instances[1] == again
    assert world.run.rejected['join'] == 0


def test_the_leaves_after_a_runs_end_are_recorded_and_end_the_worlds_wait_for_them():
    """At a one-run world's end its process spins until every robot said it leaves (world_process),
    so the leaves that follow the done observation must be taken, and must lose nobody."""
    from world_sim.world_process import _robots_left
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    world = WorldNode(context=ctx, parameter_overrides=[
        Parameter('robots', value=2), Parameter('max_steps', value=2), Parameter('seed', value=3),
        Parameter('lockstep_timeout', value=1000.0)])
    world.get_logger().set_level(LoggingSeverity.ERROR)
    try:
        instances = {i: new_instance() for i in (0, 1)}
        for i, instance in instances.items():
            world.joins.on_join(i, join(i, instance))
        world._start()
        assert not _robots_left(world)
        close_step(world, [0, 1])
        step = world.run.world.step
        for i in (0, 1):
            world.answers.on_command(i, m.RobotCommand(step=step, robot_id=i, outbox_count=0))
        assert world.run.finished and world.run.ended == 'done'
        world.joins.on_join(0, join(0, instances[0], leaving=True))
        assert not _robots_left(world)
        world.joins.on_join(1, join(1, new_instance(), leaving=True))    # a stranger's leave
        assert not _robots_left(world)
        world.joins.on_join(1, join(1, instances[1], leaving=True))
        assert _robots_left(world)
        assert not world.run.swarm.lost and world.run.ignored['leave_other'] == 1
    finally:
        world.radio_node.destroy_node()
        world.destroy_node()
        rclpy.try_shutdown(context=ctx)
