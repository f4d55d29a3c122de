"""How many robots this machine can hold: a swarm size is refused up front, in one line that says
the limit and why, instead of minutes of set-up that end out of memory.

The figures are measured on this project's nodes (docs/OPERATIONS.md "Faults and scale"; commands there):
  a `robot` process (rclpy, one node)                         79 MB
  each further robot node in a `robots` process (40 in one)     2 MB
  the world node: 88 MB with 5 robots, 201 MB with 200         0.6 MB a robot (its 7 endpoints)
  in-process: 200 CAEPSO robots, 500 steps, 71 MB peak          0.4 MB a robot
  in-process: 20 CAEPSO robots, 2000 steps, 33 MB peak          0.85 KB a robot and a step
                                                                (events and trajectory kept)
A size is refused when its estimate exceeds USABLE of the memory available now (MemAvailable).

The map has its bound the same way (check_map, applied by WorldConfig.validate): the world keeps
two flags a pixel (seen, free) and some 1.8 KB an area (its credits, noise and their pads), and a
CAEPSO robot some 0.5 KB an area (measured: World alone at size 8000 with one area 96 MB, with
area_size 20 377 MB, size 2000 / area_size 2 1628 MB; in-process CAEPSO, 5 robots, size 8000 /
area_size 20, 850 MB against 449 MB for AEPSO). Unbounded, `size:=100000 area_size:=1` passed
validation and then allocated 9.3 GiB.
"""
import os
import time

MB = 1 << 20
ROBOT_PROCESS_MB = 80.0
ROBOT_NODE_MB = 2.0
WORLD_BASE_MB = 90.0
WORLD_ROBOT_MB = 0.6
INPROCESS_BASE_MB = 40.0
INPROCESS_ROBOT_MB = 0.4
INPROCESS_ROBOT_STEP_MB = 0.85 / 1024
USABLE = 0.8   # of MemAvailable: the rest for the system and whatever else runs
MAP_PIXEL_BYTES = 2.0
MAP_AREA_KB = 1.8
ROBOT_AREA_KB = 0.5


# (monotonic time, MB) of the last reading: a sweep validates thousands of points in a second,
# each of which read the file
_last_reading = [None, None]


def available_mb():
    """Memory available for new processes, MB: /proc/meminfo MemAvailable, else free pages (read
    at most every 0.5 s)."""
    now = time.monotonic()
    if _last_reading[0] is not None and now - _last_reading[0] < 0.5:
        return _last_reading[1]
    _last_reading[:] = [now, _read_available_mb()]
    return _last_reading[1]


def _read_available_mb():
    try:
        with open('/proc/meminfo') as f:
            for line in f:
                if line.startswith('MemAvailable:'):
                    return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf('SC_AVPHYS_PAGES') * os.sysconf('SC_PAGE_SIZE') / MB
    except (ValueError, OSError, AttributeError):
        return float('inf')   # no way to tell: nothing is refused on a guess


def world_node_mb(robots):
    """Estimated memory (MB) of the world node with this many robots (figures in this module's
    docstring)."""
    return WORLD_BASE_MB + WORLD_ROBOT_MB * robots


def inprocess_mb(robots, max_steps):
    """Estimated peak memory (MB) of an in-process run: the engine's base, plus per robot its
    controller and its share of the events and trajectory kept for max_steps."""
    return INPROCESS_BASE_MB + robots * (INPROCESS_ROBOT_MB + INPROCESS_ROBOT_STEP_MB * max_steps)


def ros_mb(robots, robots_per_process=1):
    """The world node and the robot processes of a distributed run on this machine."""
    k = max(1, robots_per_process)
    processes = -(-robots // k)
    return world_node_mb(robots) + processes * ROBOT_PROCESS_MB + (robots - processes) * ROBOT_NODE_MB


def _largest(fits, hi):
    """The largest n in 0..hi with fits(n) (fits is monotone)."""
    lo = 0
    while lo < hi:
        mid = (lo + hi + 1) // 2
        lo, hi = (mid, hi) if fits(mid) else (lo, mid - 1)
    return lo


def check(robots, engine='inprocess', max_steps=20000, robots_per_process=1, available=None, who='caepso'):
    """Raise ValueError (one line: the limit and why) if `robots` do not fit in this machine's
    memory. engine: 'inprocess', 'ros' (world and robot processes here) or 'world' (the world
    node alone: its robots may run on other machines)."""
    avail = available_mb() if available is None else available
    budget = USABLE * avail
    if engine == 'inprocess':
        need = lambda n: inprocess_mb(n, max_steps)  # noqa: E731
        why = (f'in-process: {INPROCESS_ROBOT_MB} MB a robot + {INPROCESS_ROBOT_STEP_MB * 1024:.2f} KB a robot '
               f'and a step, {max_steps} steps')
    elif engine == 'ros':
        need = lambda n: ros_mb(n, robots_per_process)  # noqa: E731
        why = (f'distributed: {ROBOT_PROCESS_MB:.0f} MB a robot process'
               + (f' ({robots_per_process} robots a process, +{ROBOT_NODE_MB:.0f} MB a further node)'
                  if robots_per_process > 1 else '')
               + f', world node {WORLD_BASE_MB:.0f} MB + {WORLD_ROBOT_MB} MB a robot')
    elif engine == 'world':
        need = world_node_mb
        why = f'world node: {WORLD_BASE_MB:.0f} MB + {WORLD_ROBOT_MB} MB a robot'
    else:
        raise ValueError(f'invalid engine {engine!r}')
    if need(robots) <= budget:
        return
    limit = _largest(lambda n: need(n) <= budget, robots)
    raise ValueError(f'{who}: {robots} robots need about {need(robots) / 1024:.1f} GB ({why}); this machine has '
                     f'{avail / 1024:.1f} GB available, {int(USABLE * 100)} % of it holds at most {limit} robots')


def map_mb(size, area_size, robots=1):
    """Estimated memory (MB) that a map of size px and area_size areas takes: the world's pixels
    and areas, and each robot's areas (this module's docstring)."""
    grid = size // max(1, area_size)
    return (size * size * MAP_PIXEL_BYTES + grid * grid * 1024 * (MAP_AREA_KB + robots * ROBOT_AREA_KB)) / MB


def check_map(size, area_size, robots=1, available=None):
    """Raise ValueError (one line: the limit and why) if a map of this size and area size, with
    this many robots, does not fit in USABLE of this machine's memory."""
    avail = available_mb() if available is None else available
    budget = USABLE * avail
    if map_mb(size, area_size, robots) <= budget:
        return
    # the largest map side at this area size (a multiple of it) that fits
    grids = _largest(lambda g: map_mb(g * area_size, area_size, robots) <= budget, max(1, size // max(1, area_size)))
    raise ValueError(f'a map of {size} px with areas of {area_size} px needs about '
                     f'{map_mb(size, area_size, robots) / 1024:.1f} GB ({MAP_PIXEL_BYTES:g} B a pixel, '
                     f'{MAP_AREA_KB:g} KB an area, +{ROBOT_AREA_KB:g} KB an area a robot, {robots} '
                     f'robot{"s" if robots != 1 else ""}); '
                     f'this machine has {avail / 1024:.1f} GB available, {int(USABLE * 100)} % of it holds at most '
                     f'size {grids * area_size} at this area_size')
