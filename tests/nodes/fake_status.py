"""A hostile participant for integration tests: says the run is FINISHED while it is not.

It follows the run on /world/status and, once the world has reported RUNNING at step >= --after,
publishes on /world/status (latched, as the world does, so late subscribers get it too) two
FINISHED statuses the world never sent:
  - the world's own last status, counts and step copied, with state FINISHED (the attack that
    would stop a naive recorder and make a monitor print a result at that step);
  - max_steps reached with every survivor rescued.
It prints 'fake FINISHED published at step S' and stays (its latched fakes with it) until SIGINT.

  python fake_status.py --after 100
"""
import argparse
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from caepso_msgs import msg as m

from caepso_common.qos import LATCHED_QOS
from caepso_common.spin import close, spin_until


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument('--after', type=int, default=100, help='publish once the world is at this step')
    a = ap.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node('fake_world_status')
    pub = node.create_publisher(m.WorldStatus, '/world/status', LATCHED_QOS)
    seen = {}

    def on_status(msg):
        if msg.state == m.WorldStatus.RUNNING:
            seen['last'] = msg

    def on_description(msg):
        seen['max_steps'] = msg.max_steps

    node.create_subscription(m.WorldStatus, '/world/status', on_status, LATCHED_QOS)
    node.create_subscription(m.WorldDescription, '/world/description', on_description, LATCHED_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print('fake status: listening', flush=True)
    done = False

    def publish_fakes_when_due():
        """Between two spins: the two fake FINISHED statuses, once, after step a.after; never ends
        the spin (the test stops this process)."""
        nonlocal done
        last = seen.get('last')
        if done or last is None or last.step < a.after or 'max_steps' not in seen:
            return False
        copied = m.WorldStatus()
        for field in ('header', 'step', 'robots_joined', 'robots_expected', 'survivors', 'rescued',
                      'eliminated', 'alive', 'steps_per_s', 'robots_late', 'robots_lost'):
            setattr(copied, field, getattr(last, field))
        copied.state = m.WorldStatus.FINISHED
        pub.publish(copied)
        everything = m.WorldStatus(step=seen['max_steps'], state=m.WorldStatus.FINISHED,
                                   robots_joined=last.robots_joined, robots_expected=last.robots_expected,
                                   survivors=last.survivors, rescued=last.survivors, eliminated=0, alive=0,
                                   steps_per_s=last.steps_per_s)
        time.sleep(0.05)   # two samples, not one overwriting the other before it is sent
        pub.publish(everything)
        done = True
        print(f'fake FINISHED published at step {last.step}', flush=True)
        return False

    try:
        spin_until(executor, publish_fakes_when_due, period=0.05)
    finally:
        close(executor, [node])
    return 0


if __name__ == '__main__':
    sys.exit(main())
