"""`caepso record`: record a swarm into a rosbag2 bag."""
from .common import seconds


HELP = 'record a swarm into a rosbag2 (MCAP) bag'
DESCRIPTION = ('Record the swarm topics into a rosbag2 bag (what `ros2 bag record -e` does), until Ctrl-C, '
               '--duration, or the run is FINISHED.')


def add_arguments(parser):
    """The options of `caepso record`."""
    parser.add_argument('-o', '--output', required=True, help='bag directory to create')
    parser.add_argument('--topics', default=None, help='regular expression of topics (default: every swarm topic)')
    parser.add_argument('--duration', type=seconds(positive=True), default=None, help='stop after this many seconds')
    parser.add_argument('--drain', type=seconds(), default=1.0,
                        help='seconds to keep recording after the run is FINISHED (default 1)')


def main(a):
    """`caepso record`: record a mission's topics into a bag (launch_scripts.bags.recorder)."""
    from ..bags.recorder import record_command
    return record_command(a)
