"""A hostile participant for integration tests: floods a swarm's peer topics while it runs.

It follows the run through /robot_<target>/observation (the step under way) and publishes a batch
on every new step it sees and every --period seconds:

--mode inbox: on /robot_<target>/inbox/knowledge, KnowledgeShare messages that claim to come
  from the other robots, "delivered" for the step under way, the next ones, far-future and past
  (replayed) steps, with huge expertness and cells of huge values (speculation flags), a personal
  best in a corner of the map; on /robot_<target>/inbox/help, requests from the robot itself and
  with 255 hops.
--mode outbox: on every robot's outbox/knowledge and command topics, messages the radio and the
  world must refuse: other robots' ids, past steps, steps 1000 ahead (never reached: a message
  for a step the world later reaches would be accepted, docs/SECURITY.md), unknown ids.

It stops when the run ends (a done observation) or after --duration s, prints how many messages it
published, and exits 0.

  python hostile_flood.py --mode inbox --target 0 --robots 2
"""
import argparse
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from caepso_msgs import msg as m

from caepso_common.spin import close, spin_until
from caepso_common.qos import LOCKSTEP_QOS, PEER_QOS

HUGE = 1e300


def share(step, delivery, sender, seq, cells, best=(499.9, 0.1)):
    k = m.KnowledgeShare(step=max(0, step), delivery_step=max(0, delivery), sender_id=sender, seq=seq,
                         expertness=HUGE, personal_best_fitness=HUGE, cells=cells)
    k.personal_best.x, k.personal_best.y = best
    return k


class Flood(Node):
    """The flooding node: follows the target robot's observations and publishes a batch of hostile
    messages per new step (see the module docstring)."""

    def __init__(self, a):
        super().__init__('hostile_flood')
        self.a = a
        self.step, self.done, self.sent, self.n = -1, False, 0, 0
        self.create_subscription(m.Observation, f'/robot_{a.target}/observation', self.on_obs, LOCKSTEP_QOS)
        others = [i for i in range(a.robots) if i != a.target]
        self.others = others or [a.target]
        if a.mode == 'inbox':
            self.k = self.create_publisher(m.KnowledgeShare, f'/robot_{a.target}/inbox/knowledge', PEER_QOS)
            self.h = self.create_publisher(m.Help, f'/robot_{a.target}/inbox/help', PEER_QOS)
        else:
            self.out = {i: self.create_publisher(m.KnowledgeShare, f'/robot_{i}/outbox/knowledge', PEER_QOS)
                        for i in range(a.robots)}
            self.cmd = {i: self.create_publisher(m.RobotCommand, f'/robot_{i}/command', LOCKSTEP_QOS)
                        for i in range(a.robots)}
        flags = (m.MaskCell.SELF_SPECULATION, m.MaskCell.NEIGHBOR_SPECULATION)
        self.cells = [m.MaskCell(index=j, value=HUGE, flag=flags[j % 2]) for j in range(0, 625, 9)]
        self.last_burst = 0.0     # main() bursts every --period s (not a timer: see there)

    def on_obs(self, msg):
        """Follow the run: a new step triggers a burst, the done observation ends the flood."""
        if msg.done:
            self.done = True
        elif msg.step > self.step:
            self.step = msg.step
            self.burst()      # one burst per step seen, whatever the speed of the run, and more by the timer

    def burst(self):
        """Publish one batch of hostile messages for the step under way (nothing before the first
        observation or after the end)."""
        t = self.step
        self.last_burst = time.monotonic()
        if t < 0 or self.done:
            return
        self.n += 1
        if self.a.mode == 'inbox':
            # t is the step this node last saw, and a fast run is already some steps further on:
            # deliveries up to 100 steps ahead are still ahead of the robot whatever the speed
            # (so some are taken in place of honest ones: what the test shows to be harmless)
            for d in (t, t + 1, t + 2, t + 10, t + 30, t + 100, t + 1000, t - 5):
                for sender in self.others:
                    self.k.publish(share(d - 1, d, sender, self.n % 7, self.cells))
                    self.sent += 1
            h = m.Help(step=t, delivery_step=t + 1, kind=m.Help.REQUEST, sender_id=self.a.target, seq=0,
                       origin_id=self.a.target, request_seq=self.n, helper_id=-1, area_row=0, area_col=24,
                       survivor_type=0, deadline_step=t + 100, hops=255)
            h.target.x, h.target.y = 495.0, 5.0
            self.h.publish(h)
            self.sent += 1
            return
        for i in range(self.a.robots):
            other = (i + 1) % self.a.robots
            msgs = [share(t, 0, other, 0, self.cells),                 # spoofed: another robot's id
                    share(t + 1000, 0, i, 0, self.cells),              # far ahead
                    share(t, 0, 42, 0, self.cells)]                    # an unknown robot
            cmds = [m.RobotCommand(step=t, robot_id=other, outbox_count=0)]   # another robot's id
            if t >= 1:
                # replays of a past step; at step 0 there is none (a "past" step clamped to 0 would
                # be the step under way, with the robot's own id: a message the world must accept)
                msgs.append(share(t - 1, 0, i, 0, self.cells))
                cmds.append(m.RobotCommand(step=t - 1, robot_id=i, outbox_count=0))
            for msg in msgs:
                self.out[i].publish(msg)
                self.sent += 1
            for c in cmds:
                c.velocity.x = 1.0
                self.cmd[i].publish(c)
                self.sent += 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--mode', choices=('inbox', 'outbox'), required=True)
    ap.add_argument('--target', type=int, default=0)
    ap.add_argument('--robots', type=int, required=True)
    ap.add_argument('--period', type=float, default=0.01)
    ap.add_argument('--duration', type=float, default=120.0)
    a = ap.parse_args()
    rclpy.init()
    node = Flood(a)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    end = time.monotonic() + a.duration
    pubs = [pub for pub in node.publishers if pub.topic_name.startswith('/robot_')]
    matched = False

    def burst_when_due():
        """Between two spins: the timed bursts from here, not from a timer: a burst can take longer
        than --period, and a timer always ready then starved the observation callback (the flood
        stopped following the run once the robots took its messages quickly). True: the flood is over."""
        nonlocal matched
        if node.done or time.monotonic() >= end:
            return True
        if time.monotonic() - node.last_burst >= a.period:
            node.burst()
        if not matched and all(pub.get_subscription_count() > 0 for pub in pubs):
            # the test starts the rest of the swarm only now: a short run could otherwise be
            # over before discovery (up to ~3 s here) lets a single message through
            matched = True
            print(f'hostile_flood: matched {len(pubs)} topics', flush=True)
        return False

    try:
        spin_until(executor, burst_when_due, period=min(0.05, a.period))
    finally:
        print(f'hostile_flood: {a.mode}: {node.sent} messages in {node.n} bursts, last step seen {node.step}',
              flush=True)
        close(executor, [node])
    sys.exit(0)


if __name__ == '__main__':
    main()
