"""A scripted stand-in robot for integration tests of the world and radio.

It joins, answers every observation with a fixed velocity, optionally sends a KnowledgeShare
every step (possibly claiming another sender id, to test the radio's spoofing check), and at the
end writes what it saw as JSON: steps answered, the inbox_count of each observation answered and
inbox messages (sender, step, delivery_step).

  python standin_robot.py --id 1 --knowledge --out /tmp/r1.json

--delay S sleeps S seconds before each answer (a slow robot: the run lasts long enough to watch);
--hold-at T --until-file F does not answer step T before the file F exists (a gate the test
opens, e.g. once a hostile process has published its garbage while the world waits on step T).
"""
import argparse
import json
import os
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from caepso_msgs import msg as m

from caepso_common.qos import LOCKSTEP_QOS, PEER_QOS, STREAM_QOS
from caepso_common.spin import close, spin_until


class Standin(Node):
    """The stand-in robot node: joins, answers each observation with its scripted command once the
    inbox it announced has arrived, and records what it saw."""

    def __init__(self, a):
        super().__init__('robot', namespace=f'/robot_{a.id}')
        self.a = a
        self.steps, self.inbox, self.done = [], [], False
        self.pending = None
        self.got = {}
        self.inbox_counts = {}
        self.pub_join = self.create_publisher(m.Join, 'join', STREAM_QOS)
        self.pub_cmd = self.create_publisher(m.RobotCommand, 'command', LOCKSTEP_QOS)
        self.pub_k = self.create_publisher(m.KnowledgeShare, 'outbox/knowledge', PEER_QOS)
        self.pub_h = self.create_publisher(m.Help, 'outbox/help', PEER_QOS)
        self.create_subscription(m.Observation, 'observation', self.on_obs, LOCKSTEP_QOS)
        self.create_subscription(m.KnowledgeShare, 'inbox/knowledge', self.on_inbox, PEER_QOS)
        self.create_subscription(m.Help, 'inbox/help', self.on_inbox, PEER_QOS)
        self.create_timer(0.3, lambda: self.pub_join.publish(
            m.Join(robot_id=a.id, controller='standin', robot_type=-1)))
        if a.hold_at >= 0:
            self.create_timer(0.05, self.try_answer)   # re-check the gate file

    def on_obs(self, msg):
        """Take a new observation (replays ignored) and answer it when its inbox is complete."""
        if msg.done:
            self.done = True
            return
        if self.steps and msg.step <= self.steps[-1]:
            return
        self.pending = msg
        self.try_answer()

    def on_inbox(self, msg):
        """Record a delivered peer message and answer the pending observation if it was the last
        one awaited."""
        self.inbox.append({'sender': msg.sender_id, 'step': msg.step, 'delivery_step': msg.delivery_step})
        self.got[msg.delivery_step] = self.got.get(msg.delivery_step, 0) + 1
        self.try_answer()

    def try_answer(self):
        """Answer the pending observation once its inbox_count messages arrived (and, at --hold-at,
        once the gate file exists)."""
        o = self.pending
        if o is None or self.got.get(o.step, 0) < o.inbox_count:
            return
        if o.step == self.a.hold_at and not os.path.exists(self.a.until_file):
            return
        self.pending = None
        if self.a.delay > 0:
            time.sleep(self.a.delay)
        n = 0
        if self.a.knowledge:
            k = m.KnowledgeShare(step=o.step, sender_id=self.a.claim if self.a.claim >= 0 else self.a.id, seq=0)
            k.personal_best.x, k.personal_best.y = o.position.x, o.position.y
            self.pub_k.publish(k)
            n = 1
        cmd = m.RobotCommand(step=o.step, robot_id=self.a.id, outbox_count=n)
        cmd.velocity.x, cmd.velocity.y = self.a.vx, self.a.vy
        self.pub_cmd.publish(cmd)
        self.steps.append(o.step)
        self.inbox_counts[o.step] = o.inbox_count


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--id', type=int, required=True)
    ap.add_argument('--vx', type=float, default=0.0)
    ap.add_argument('--vy', type=float, default=0.0)
    ap.add_argument('--knowledge', action='store_true')
    ap.add_argument('--claim', type=int, default=-1, help='claim this sender id (spoofing)')
    ap.add_argument('--delay', type=float, default=0.0, help='seconds to sleep before each answer')
    ap.add_argument('--hold-at', type=int, default=-1, help='do not answer this step before --until-file exists')
    ap.add_argument('--until-file', default='')
    ap.add_argument('--out', required=True)
    a = ap.parse_args()
    rclpy.init()
    node = Standin(a)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        spin_until(executor, lambda: node.done)
    finally:
        with open(a.out, 'w') as f:
            json.dump({'steps': node.steps, 'inbox': node.inbox, 'done': node.done,
                       'inbox_counts': {str(k): v for k, v in node.inbox_counts.items()}}, f)
        close(executor, [node])


if __name__ == '__main__':
    main()
