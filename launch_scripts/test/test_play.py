"""`caepso play BAG`: a recorded mission published again into a live ROS graph.

The bag is test_bags.py's (one real distributed mission recorded by `caepso record`, with a hostile
publishing fake FINISHED statuses during it). Played into a fresh ROS_DOMAIN_ID, the `monitor`
node listening there must write the same summary as the monitor that watched the live run, and the
upstream `ros2 topic echo` must see the played topics. The pace (--rate, --start-offset, --clock)
is checked on a small bag whose times are known exactly. Bad input (damaged bags, bad options) is
one line and exit 2 (test_bag_damage.py runs every damaged bag through `caepso play` too).
"""
import json
import shutil
import signal
import time

import pytest

import helpers
from helpers import spawn, stop, wait_for_output

from test_bags import caepso, cli, free_domain, monitor_cmd, small_bag  # noqa: F401

pytestmark = pytest.mark.timeout(300)


def ros2():
    """The `ros2` executable. Where the upstream tools are missing: the one line of
    tests/test_ros2_tools.py (what is missing, how to get it), a failure under CI=true."""
    helpers.require_ros2_tools()
    return shutil.which('ros2')


def wait_exit(proc, timeout):
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    return proc.poll()


@pytest.fixture
def fresh_domain(recorded):
    """A domain no run holds while the test runs, and not the one the mission was recorded in."""
    from launch_scripts.processes import DomainLease
    leases = [DomainLease()]
    while leases[-1].domain_id == recorded['domain']:
        leases.append(DomainLease())
    yield leases[-1].domain_id
    for lease in leases:
        lease.release()


def test_the_played_mission_gives_the_live_summary_and_ros2_sees_it(recorded, tmp_path, fresh_domain):
    ros2_cmd = ros2()
    domain = fresh_domain
    env = {'ROS_DOMAIN_ID': domain}
    out = tmp_path / 'replay.json'
    mon = spawn(monitor_cmd(out), env=env, name='monitor-replay')
    # latched topics: an echo that subscribes transient local gets them whenever it starts
    latched = ['--qos-durability', 'transient_local', '--qos-reliability', 'reliable']
    echo_desc = spawn([ros2_cmd, 'topic', 'echo', '--once', *latched, '/world/description',
                       'caepso_msgs/msg/WorldDescription'], env=env, name='echo-description')
    echo_obs = spawn([ros2_cmd, 'topic', 'echo', '--once', *latched, '/robot_0/observation',
                      'caepso_msgs/msg/Observation'], env=env, name='echo-observation')
    wait_for_output(mon, 'monitoring', timeout=60)
    # the echoes' own start (ros2cli imports) can take seconds on a loaded machine: the player
    # starts once they listen, as a user starts the listeners first; --delay lets the player's
    # discovery finish before its first message
    helpers.wait_subscribed(domain, ['/world/description', '/robot_0/observation'], [echo_desc, echo_obs])
    player = spawn(caepso('play', str(recorded['bag']), '--delay', '2'), env=env, name='caepso-play')
    assert wait_exit(player, 180) == 0, player.output()
    assert wait_exit(mon, 60) is not None, mon.output()
    assert stop(mon) == 0, mon.output()
    with open(out) as f:
        replayed = json.load(f)
    with open(recorded['monitor_file']) as f:
        live = json.load(f)
    assert replayed == live
    assert replayed['steps_run'] == recorded['summary']['steps_run']
    # the monitor there also saw the fakes in the bag, and did not take them
    assert 'is not believed' in mon.output() and mon.output().count('FINISHED: rescued') == 1
    for echo in (echo_desc, echo_obs):
        assert wait_exit(echo, 60) == 0, echo.output()
        stop(echo)   # its process group: the ros2 daemon the first ros2 command starts
    desc = echo_desc.output()
    assert f'seed: {recorded["summary"]["seed"]}' in desc and 'robot_ids:' in desc, desc
    assert 'robot_id: 0' in echo_obs.output(), echo_obs.output()
    played = player.output()
    assert 'messages on' in played and 'Traceback' not in played
    n_played = int(played.rsplit('caepso play: ', 1)[1].split()[0])
    with open(recorded['bag'] / 'metadata.yaml') as f:
        import yaml
        assert n_played == yaml.safe_load(f)['rosbag2_bagfile_information']['message_count']


def test_rate_10_start_offset_and_clock_keep_the_recorded_pace(tmp_path):
    """200 messages 50 ms apart (10 s of recording): at --rate 10 they come 5 ms apart, from
    --start-offset 5 only the second half comes, and /clock runs 10 times faster than the wall."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String
    bag = small_bag(tmp_path / 'paced', messages=200, period_ns=50_000_000, depth=1000)
    domain = free_domain()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node('pace_listener', context=ctx)
        chatter, clock = [], []
        # transient local: a player whose discovery here is slow (a new participant on a loaded
        # machine can take seconds) still delivers everything, from its history
        node.create_subscription(String, '/paced', lambda m: chatter.append((time.monotonic(), m.data)),
                                 QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        node.create_subscription(Clock, '/clock', lambda m: clock.append(
            (time.monotonic(), m.clock.sec * 10**9 + m.clock.nanosec)),
            QoSProfile(depth=2000, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)

        def play(*args):
            chatter.clear()
            clock.clear()
            p = spawn(caepso('play', str(bag), '--remap', '/chatter:=/paced', '--delay', '4', *args),
                      env={'ROS_DOMAIN_ID': domain}, name='caepso-play-pace')
            while p.poll() is None:
                ex.spin_once(timeout_sec=0.01)
            deadline = time.monotonic() + 2   # the last ones in flight
            while time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.01)
            assert p.returncode == 0, p.output()
            return p

        play('--rate', '10', '--clock', '100')
        assert [d.split()[0] for _, d in chatter] == [str(i) for i in range(200)]   # all, in order
        # the pace: arrival time against index over the last 140 (matched by then, whatever
        # discovery took), fitted so that one message held up on a loaded machine does not decide
        # it. 50 ms of recording between messages at rate 10: 5 ms (50 ms at rate 1)
        import numpy as np
        idx = np.arange(60, 200)
        slope = np.polyfit(idx, np.array([chatter[i][0] for i in idx]), 1)[0]
        assert 0.004 <= slope <= 0.0075, slope
        span = chatter[-1][0] - chatter[60][0]
        assert 0.6 <= span <= 2.5, span          # 0.7 s; far from the 7 s of rate 1
        # /clock is best effort and volatile (as ros2 bag play's): only the ticks after it matched
        ticks = clock
        assert 10 <= len(ticks) <= 130, len(ticks)   # 100 Hz for about 1 s
        wall = ticks[-1][0] - ticks[0][0]
        sim = (ticks[-1][1] - ticks[0][1]) / 1e9
        assert 7 <= sim / wall <= 13, (sim, wall)  # recording time runs 10 times faster
        t0 = 1_700_000_000_000_000_000
        assert all(t0 <= ns <= t0 + 10 * 10**9 for _, ns in clock)   # the recording's times

        play('--rate', '10', '--start-offset', '5')
        assert [d.split()[0] for _, d in chatter] == [str(i) for i in range(100, 200)]
        assert clock == []                        # no --clock: no /clock (the bag has none)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_clock_of_a_held_up_player_waits_for_the_next_message():
    """/clock is the wall clock times the rate, but a player that is late (a loaded machine) stops
    it at the next message it has still to publish: never a time whose messages were not sent."""
    from launch_scripts.bags.play import playback_ns
    start, next_stamp = 1_000_000_000, 1_500_000_000
    assert playback_ns(start, 0.01, 10, next_stamp) == start + 100_000_000      # on time: 0.1 s of recording
    assert playback_ns(start, 0.05, 10, next_stamp) == next_stamp               # exactly due
    assert playback_ns(start, 0.2, 10, next_stamp) == next_stamp                # 150 ms late: held


def test_ctrl_c_stops_a_loop_cleanly(tmp_path):
    bag = small_bag(tmp_path / 'loop', messages=200, period_ns=10_000_000)
    p = spawn(caepso('play', str(bag), '--loop'), name='caepso-play-loop')
    wait_for_output(p, 'playing', timeout=60)
    time.sleep(4)                                 # 2 s a loop: it has looped
    p.send_signal(signal.SIGINT)
    assert wait_exit(p, 20) == 0, p.output()
    out = p.output()
    assert 'stopped' in out and 'Traceback' not in out
    assert int(out.rsplit('caepso play: ', 1)[1].split()[0]) > 200   # more than one pass


def test_a_loop_with_nothing_to_play_ends_by_itself(tmp_path):
    """--loop with --start-offset past the end: every pass plays nothing, so it stops (before, it
    repeated empty passes at full speed until Ctrl-C)."""
    bag = small_bag(tmp_path / 'short', messages=20, period_ns=10_000_000)   # 0.2 s of recording
    p = spawn(caepso('play', str(bag), '--loop', '--start-offset', '60'), env={'ROS_DOMAIN_ID': free_domain()},
              name='caepso-play-empty-loop')
    code = wait_exit(p, 60)
    out = p.output()
    stop(p)
    assert code == 0, out
    assert 'caepso play: 0 messages on 1 topics' in out and 'stopped' not in out, out


@pytest.mark.parametrize('args, says', [
    (['--rate', '0'], '--rate'), (['--rate', 'nan'], '--rate'), (['--rate', '-1'], '--rate'),
    (['--start-offset', '-1'], '--start-offset'), (['--clock', 'inf'], '--clock'),
    (['--remap', 'chatter'], 'FROM:=TO'), (['--remap', '/a:=b c'], 'not a topic name'),
    (['--topics', '/nothing'], '/nothing is not in the bag'), (['--regex', '('], 'regular expression'),
    (['--exclude-regex', '.'], 'no topic to play'),
])
def test_bad_play_options_are_one_line(tmp_path, capsys, args, says):
    bag = small_bag(tmp_path / 'b', messages=10)
    code, _, err = cli(capsys, 'play', str(bag), *args)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and says in lines[0], err
