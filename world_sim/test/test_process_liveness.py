"""process_liveness against real DDS discovery: a SIGKILLed robot process leaves its command writer
in the world's graph (no goodbye: it stays until the participant's lease expires), the state a
restarted robot joins into. No rclpy mock: a real node in this process, a real robot-shaped node
in another.
"""
import os
import signal
import socket
import sys
import time

import rclpy
from std_msgs.msg import Empty

from caepso_common.joinkey import new_instance
from world_sim.process_liveness import ProcessLiveness, instance_alive

# a node named as a robot's, in robot 7's namespace, with a writer on its command topic
ROBOT_SHAPED = '''
import sys, time, rclpy
from std_msgs.msg import Empty
rclpy.init()
node = rclpy.create_node('robot', namespace='/robot_7')
node.create_publisher(Empty, '/robot_7/command', 10)
print('ready', flush=True)
time.sleep(120)
'''


def _wait(cond, timeout, what, spin=None):
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f'{what} not within {timeout} s')
        if spin is not None:
            spin()
        time.sleep(0.05)


def test_a_live_local_instance_is_alive_whatever_stale_writers_the_graph_still_holds(spawn):
    """The restart race: robot 7's first process was SIGKILLed, so its command writer is still in
    the world's graph and its pid is gone. The writers alone say "gone"; a restarted robot's live
    instance on this host overrides them (it joined before discovery reported its own writer, and
    must not be lost for its predecessor's death). An instance naming the dead pid is gone, one on
    another host leaves the writers to decide."""
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('world', context=context)
        node.create_publisher(Empty, '/world/status', 10)       # how ProcessLiveness learns its host id
        liveness = ProcessLiveness(node)
        robot = spawn([sys.executable, '-c', ROBOT_SHAPED], name='robot_7')
        _wait(lambda: 'ready' in robot.output(), 60, 'the robot-shaped node')
        # the writer comes first, its node's name later (ros_discovery_info): robot_gone needs both
        _wait(lambda: [x for x in node.get_publishers_info_by_topic('/robot_7/command') if x.node_name == 'robot'],
              60, "the world's graph showing robot 7's command writer and its node")
        _wait(lambda: liveness._host_id() is not None, 30, "the world's own host id in its graph")
        robot_pid = robot.pid         # the python process itself (no ros2 run between)
        assert liveness.robot_gone(7) is False             # its writer's process runs
        os.kill(robot_pid, signal.SIGKILL)
        robot.wait(10)
        dead = f'{socket.gethostname()}/{robot_pid}/1/0'
        _wait(lambda: instance_alive(dead) is False, 10, 'the killed process gone')
        # no goodbye: the dead writer is still in the graph (for the lease, 20 s)
        assert node.get_publishers_info_by_topic('/robot_7/command')
        assert liveness.robot_gone(7) is True              # no instance: the writers decide
        assert liveness.robot_gone(7, dead) is True
        assert liveness.robot_gone(7, new_instance()) is False    # this live process: the restart
        assert liveness.robot_gone(7, f'another-host/{os.getpid()}/1/0') is True   # writers decide
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
