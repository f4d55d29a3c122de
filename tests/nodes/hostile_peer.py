"""A hostile participant for integration tests: publishes garbage on one robot's topics.

It waits until that robot's observation of step --step is out (the world then waits for the
robot's answer: the test holds the real robot with standin_robot.py --hold-at), publishes one
batch of malformed or misdirected messages on /robot_<id>/{command,join,outbox/knowledge,
outbox/help}, waits until the world acknowledged every one (reliable QoS), writes --done-file and
exits 0. The batch (see BATCH below) is printed one line per message, so a test can read it.

  python hostile_peer.py --id 0 --step 10 --done-file /tmp/go
"""
import argparse
import math
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from caepso_msgs import msg as m

from caepso_common.qos import LOCKSTEP_QOS, PEER_QOS, STREAM_QOS
from caepso_common.spin import close, spin_until


def command(step, robot_id, vx=1.0, vy=0.0):
    c = m.RobotCommand(step=step, robot_id=robot_id, outbox_count=0)
    c.velocity.x, c.velocity.y = vx, vy
    return c


def knowledge(step, sender, expertness=0.0, cells=()):
    k = m.KnowledgeShare(step=step, sender_id=sender, seq=0, expertness=expertness,
                         cells=[m.MaskCell(index=i, value=0.0, flag=m.MaskCell.SELF_OBSERVATION)
                                for i in cells])
    k.personal_best.x, k.personal_best.y = 100.0, 100.0
    return k


def help_msg(step, sender, kind=m.Help.REQUEST, hops=0):
    h = m.Help(step=step, kind=kind, sender_id=sender, seq=0, origin_id=sender, request_seq=0,
               helper_id=-1, area_row=5, area_col=5, survivor_type=0, deadline_step=1000, hops=hops)
    h.target.x, h.target.y = 110.0, 110.0
    return h


def batch(rid, t):
    """(topic kind, what, message) for robot rid while the world waits on step t."""
    return [
        ('command', 'wrong step (next)', command(t + 1, rid)),
        ('command', 'wrong step (past)', command(t - 1, rid)),
        ('command', 'wrong step (far)', command(100000, rid)),
        ('command', 'NaN velocity', command(t, rid, vx=math.nan)),
        ('command', 'claims robot_id 1', command(t, 1 if rid != 1 else 0, vx=0.0)),
        ('command', 'unknown robot_id 42', command(t, 42, vx=0.0)),
        ('join', 'claims robot_id 42', m.Join(robot_id=42, controller='hostile', robot_type=0)),
        ('knowledge', 'cell index 9999', knowledge(t, rid, cells=(9999,))),
        ('knowledge', 'NaN expertness', knowledge(t, rid, expertness=math.nan)),
        ('knowledge', 'unknown sender 42', knowledge(t, 42)),
        ('knowledge', 'spoofed sender', knowledge(t, 1 if rid != 1 else 0)),
        ('knowledge', 'past step', knowledge(t - 1, rid)),
        ('knowledge', 'future step', knowledge(t + 1000, rid)),
        ('help', 'hops 200', help_msg(t, rid, hops=200)),
        ('help', 'unknown kind 7', help_msg(t, rid, kind=7)),
    ]


class Hostile(Node):
    """The hostile node, in the namespace of the robot it impersonates: one publisher on each of
    that robot's topics."""

    def __init__(self, rid):
        super().__init__('hostile', namespace=f'/robot_{rid}')
        self.pubs = {
            'command': self.create_publisher(m.RobotCommand, 'command', LOCKSTEP_QOS),
            'join': self.create_publisher(m.Join, 'join', STREAM_QOS),
            'knowledge': self.create_publisher(m.KnowledgeShare, 'outbox/knowledge', PEER_QOS),
            'help': self.create_publisher(m.Help, 'outbox/help', PEER_QOS),
        }
        self.seen_step = -1
        self.create_subscription(m.Observation, 'observation', self.on_obs, LOCKSTEP_QOS)

    def on_obs(self, msg):
        """Remember the latest step observed, so the batch goes out while the world waits on
        --step."""
        if not msg.done:
            self.seen_step = max(self.seen_step, msg.step)


def send_batch(node, a):
    """Publish the hostile batch of step a.step (if that is the step seen); 0 when every reader acked it."""
    if node.seen_step != a.step:
        print(f'hostile: saw step {node.seen_step}, not {a.step} (matched: '
              f'{[kind for kind, pub in node.pubs.items() if pub.get_subscription_count()]})', file=sys.stderr)
        return 1
    for kind, what, msg in batch(a.id, a.step):
        node.pubs[kind].publish(msg)
        print(f'hostile: {kind}: {what}')
    acked = all(pub.wait_for_all_acked(Duration(seconds=10)) for pub in node.pubs.values())
    print(f'hostile: all acked: {acked}')
    return 0 if acked else 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--id', type=int, default=0)
    ap.add_argument('--step', type=int, required=True, help='publish once this step is observed')
    ap.add_argument('--done-file', required=True)
    ap.add_argument('--timeout', type=float, default=30.0)
    a = ap.parse_args()
    rclpy.init()
    node = Hostile(a.id)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    rc = 1
    deadline = time.monotonic() + a.timeout

    def ready_or_too_late():
        return time.monotonic() >= deadline or (
            node.seen_step >= a.step and all(pub.get_subscription_count() > 0 for pub in node.pubs.values()))
    try:
        if spin_until(executor, ready_or_too_late, period=0.05):   # False: a signal ended it, nothing sent
            rc = send_batch(node, a)
            with open(a.done_file, 'w') as f:
                f.write('done\n')
    except KeyboardInterrupt:
        pass
    finally:
        close(executor, [node])
    sys.exit(rc)


if __name__ == '__main__':
    main()
