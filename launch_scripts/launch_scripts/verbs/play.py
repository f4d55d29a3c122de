"""`caepso play`: publish a recorded bag again (as ros2 bag play does)."""
from .common import seconds


HELP = 'publish a recorded bag again (what `ros2 bag play` does)'
DESCRIPTION = ('Publish every message of a rosbag2 (MCAP) bag on its topic, with the QoS it was recorded with, at '
               'the recorded pace. Options as `ros2 bag play`.')


def add_arguments(parser):
    """The options of `caepso play`."""
    parser.add_argument('bag', help='bag directory (metadata.yaml and its .mcap)')
    parser.add_argument('-r', '--rate', type=seconds(positive=True, what='a rate'), default=1.0,
                        help='rate at which to play back messages (> 0, default 1)')
    parser.add_argument('--topics', nargs='+', default=[], metavar='topic', help='topics to play (default: all)')
    parser.add_argument('-e', '--regex', default='', help='play only topics matching this regular expression')
    parser.add_argument('-x', '--exclude-regex', default='', help='do not play topics matching this regular expression')
    parser.add_argument('--clock', type=seconds(positive=True, what='a frequency'), nargs='?', const=40.0, default=0.0,
                        help='publish /clock at this frequency in Hz (default 40 when given) from the recording\'s '
                             'times; the /clock recorded in the bag is then not played')
    parser.add_argument('-l', '--loop', action='store_true', help='start again at the end, until Ctrl-C')
    parser.add_argument('-m', '--remap', nargs='+', default=[], metavar='FROM:=TO', help='topics to remap')
    parser.add_argument('--start-offset', type=seconds(), default=0.0,
                        help='start this many seconds into the bag (default 0)')
    parser.add_argument('-d', '--delay', type=seconds(), default=0.0,
                        help='sleep this many seconds before playing (each loop), e.g. for discovery')


def main(a):
    """`caepso play`: replay a bag's messages onto the graph (launch_scripts.bags.play)."""
    from ..bags.play import play_command
    return play_command(a)
