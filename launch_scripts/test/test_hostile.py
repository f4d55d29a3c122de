"""Hostile input: fuzzed messages to every handler, and hostile peers on a real swarm's topics.

1. Fuzz (hypothesis, in this process, no DDS traffic needed): a WorldNode (with its RadioNode) and
   a RobotNode are built in a test rclpy Context with parameters, and their handlers are called
   directly with generated caepso_msgs messages: NaN/inf, huge values, wrong array lengths,
   out-of-range indices and ids, huge hop counts, duplicates. No handler raises, and every message
   is either used or counted (world: rejected/ignored/radio counters; robot: dropped by reason).
2. A hostile node floods robot 0's inbox with KnowledgeShare cells of huge values (claiming the
   other robots' ids, replayed and future steps) during a real mission: robot 0 drops and counts
   what is beyond its limits, its published mask never rises, no robot leaves the map.
3. A hostile node publishes on the robots' outboxes with claimed ids and replayed or future steps:
   the radio rejects every one and the mission is exactly the in-process one.
See docs/SECURITY.md for what this does not protect against.
"""
import math
import sys

import numpy as np
import pytest
import rclpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nav_msgs.msg import OccupancyGrid
from rclpy.logging import LoggingSeverity
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

import helpers
from swarm_harness import Watcher, read_run, start_swarm, wait_exit
from caepso_msgs import msg as m
from caepso_ros.robot_node import RobotNode
from caepso_ros.session import DROP_REASONS
from launch_scripts.engines.inprocess import run_inprocess
from launch_scripts.swarm import SwarmSpec
from caepso_common import conversions as conv
from world_sim.core.config import WorldConfig
from world_sim.core.world import World
from world_sim.world_node import WorldNode

pytestmark = pytest.mark.timeout(300)

NODES = helpers.ROOT / 'tests' / 'nodes'
FLOOD = NODES / 'hostile_flood.py'
ROBOTS = 3
FUZZ = settings(max_examples=300, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

# --------------------------------------------------------------------------- strategies

U8, U16, U32 = st.integers(0, 255), st.integers(0, 2**16 - 1), st.integers(0, 2**32 - 1)
I32 = st.integers(-2**31, 2**31 - 1)
WEIRD = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, -1.0, -0.0, 5e-324, 500.0, 500.000001])
FLOAT = st.one_of(WEIRD, st.floats(allow_nan=True, allow_infinity=True), st.floats(0.0, 500.0))
IDS = st.one_of(st.sampled_from([-2**31, -1, 0, 1, 2, 3, 42, 2**31 - 1]), I32)


# A step relative to the one a handler expects (its node's state), or any: strategies draw only
# this choice, and the test resolves it against the node, so that data generation does not depend
# on state hypothesis cannot see.
STEP = st.sampled_from(range(8)).flatmap(
    lambda k: st.tuples(st.just('abs'), U32) if k == 7 else st.tuples(st.just('rel'), st.integers(-2, 2)))


def resolve(choice, current):
    kind, v = choice
    return min(max(0, current + v), 2**32 - 1) if kind == 'rel' else v   # a uint32 on the wire


def point(x, y):
    return conv._point(0.0, 0.0).__class__(x=x, y=y, z=0.0)


@st.composite
def observation_msgs(draw, world, robot_id):
    """build(step): a real observation of the robot (so that some reach its controller), mutated."""
    obs = world.observe(robot_id, 0)
    msg = conv.observation_to_msg(obs, 100_000_000)
    step = draw(STEP)
    msg.initial_map = list(obs.initial_map) if draw(st.booleans()) else []
    msg.inbox_count = draw(st.sampled_from(range(8)).flatmap(lambda k: U32 if k == 7 else st.integers(0, k // 4)))
    for _ in range(draw(st.sampled_from([0, 0, 1, 1, 2, 3]))):
        field = draw(st.sampled_from(['robot_id', 'robot_type', 'position', 'velocity', 'area', 'window',
                                      'detections', 'rescued', 'initial_map', 'done']))
        if field == 'robot_id':
            msg.robot_id = draw(IDS)
        elif field == 'robot_type':
            msg.robot_type = draw(IDS)
        elif field == 'position':
            msg.position = point(draw(FLOAT), draw(FLOAT))
        elif field == 'velocity':
            msg.velocity.x, msg.velocity.y = draw(FLOAT), draw(FLOAT)
        elif field == 'area':
            msg.area_row, msg.area_col = draw(IDS), draw(IDS)
        elif field == 'window':
            credit = list(msg.window_credit)
            credit[draw(st.integers(0, 24))] = draw(FLOAT)
            msg.window_credit = credit
            share = list(msg.window_obstacle_share)
            share[draw(st.integers(0, 24))] = draw(FLOAT)
            msg.window_obstacle_share = share
        elif field == 'detections':
            msg.detections = [m.Detection(kind=draw(U8), id=draw(I32), position=point(draw(FLOAT), draw(FLOAT)),
                                          survivor_type=draw(I32), elimination_step=draw(U32))
                              for _ in range(draw(st.integers(0, 4)))]
        elif field == 'rescued':
            msg.rescued_ids = draw(st.lists(I32, max_size=5))
        elif field == 'initial_map':
            n = draw(st.sampled_from([0, 1, 624, 625, 626, 700]))
            values = [1.0] * n
            if n:
                values[draw(st.integers(0, n - 1))] = draw(FLOAT)
            msg.initial_map = values
        else:
            msg.done = True

    def build(current):
        msg.step = resolve(step, current)
        return msg
    return build


def maybe(good, bad):
    """Mostly an honest value (so that messages also get through the checks), sometimes a bad one."""
    return st.sampled_from(range(8)).flatmap(lambda k: bad if k == 7 else good)


COORD = maybe(st.floats(0.0, 500.0), FLOAT)
SMALL = maybe(st.floats(0.0, 10.0), FLOAT)
ROBOT = maybe(st.integers(0, ROBOTS - 1), IDS)
AREA = maybe(st.integers(0, 24), IDS)


@st.composite
def knowledge_msgs(draw, sender=None):
    step, delivery = draw(STEP), draw(STEP)
    k = m.KnowledgeShare(sender_id=draw(maybe(st.just(sender), IDS) if sender is not None else IDS),
                         seq=draw(maybe(st.integers(0, 2), U32)), expertness=draw(SMALL),
                         personal_best_fitness=draw(SMALL))
    k.personal_best = point(draw(COORD), draw(COORD))
    n = draw(st.sampled_from([0, 1, 3, 30, 625, 626]))
    flags = maybe(st.integers(1, 4), U8)
    index = maybe(st.integers(0, 624), U16)
    if n > 30:   # many cells: one drawn index/value/flag, the others plain (drawing 625 is slow)
        cells = [m.MaskCell(index=i % 625, value=1.0, flag=m.MaskCell.SELF_SPECULATION) for i in range(n)]
        j = draw(st.integers(0, n - 1))
        cells[j] = m.MaskCell(index=draw(index), value=draw(SMALL), flag=draw(flags))
    else:
        cells = [m.MaskCell(index=draw(index), value=draw(SMALL), flag=draw(flags)) for _ in range(n)]
    k.cells = cells

    def build(current):
        k.step, k.delivery_step = resolve(step, current), resolve(delivery, current + 1)
        return k
    return build


@st.composite
def help_msgs(draw, sender=None):
    step, delivery = draw(STEP), draw(STEP)
    kind = draw(maybe(st.integers(0, 1), U8))
    h = m.Help(kind=kind, sender_id=draw(maybe(st.just(sender), IDS) if sender is not None else IDS),
               seq=draw(maybe(st.integers(0, 2), U32)), origin_id=draw(ROBOT),
               request_seq=draw(maybe(st.integers(0, 3), U32)),     # few ids: duplicates
               helper_id=draw(ROBOT) if kind == 1 else -1, area_row=draw(AREA), area_col=draw(AREA),
               survivor_type=draw(maybe(st.integers(-1, 1), IDS)), deadline_step=draw(U32),
               hops=draw(maybe(st.integers(0, 3), U8)))
    h.target = point(draw(COORD), draw(COORD))

    def build(current):
        h.step, h.delivery_step = resolve(step, current), resolve(delivery, current + 1)
        return h
    return build


@st.composite
def command_msgs(draw, robot_id):
    step = draw(STEP)
    c = m.RobotCommand(robot_id=draw(maybe(st.just(robot_id), IDS)),
                       behaviour=draw(U8), target_row=draw(I32), target_col=draw(I32),
                       reward=draw(FLOAT), total_reward=draw(FLOAT), total_punishment=draw(FLOAT),
                       expertness=draw(FLOAT), outbox_count=draw(maybe(st.just(0), U32)))
    c.velocity.x, c.velocity.y = draw(maybe(st.floats(-2.0, 2.0), FLOAT)), draw(maybe(st.floats(-2.0, 2.0), FLOAT))
    c.area_choices = [m.AreaChoice(from_row=draw(AREA), from_col=draw(AREA),
                                   direction=draw(maybe(st.integers(0, 8), U8)), positive=draw(st.booleans()))
                      for _ in range(draw(st.integers(0, 2)))]

    def build(current):
        c.step = resolve(step, current)
        return c
    return build


# --------------------------------------------------------------------------- nodes in this process

@pytest.fixture(scope='module')
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def world_params():
    return [Parameter('robots', value=ROBOTS), Parameter('max_steps', value=10**6), Parameter('seed', value=3),
            Parameter('illusion_warmup', value=5), Parameter('lockstep_timeout', value=1000.0),
            Parameter('lost_after', value=3)]


# Function scope (shared by the examples of one test, gone after it): a live node of this process
# on the run's domain is a peer of the real swarms of later tests: a fuzzed world would feed their
# robots its observations (transient local), a fuzzed robot its commands.
@pytest.fixture
def world_node(context):
    node = WorldNode(context=context, parameter_overrides=world_params())
    quiet(node, node.radio_node)
    node._start()
    yield node
    node.radio_node.destroy_node()
    node.destroy_node()


@pytest.fixture
def robot_node(context):
    node = RobotNode(robot_id=0, context=context, parameter_overrides=[
        Parameter('swarm_size', value=ROBOTS), Parameter('controller', value='caepso'),
        Parameter('inbox_limit', value=4), Parameter('inbox_buffer', value=64)])
    quiet(node)
    yield node
    node.destroy_node()


@pytest.fixture(scope='module')
def world_model():
    return World(WorldConfig(seed=3, robots=ROBOTS, illusion_warmup=5))


def quiet(*nodes):
    """The handlers log every message they drop (warnings): hundreds here, so only errors."""
    for node in nodes:
        node.get_logger().set_level(LoggingSeverity.ERROR)


def world_counts(w):
    return (sum(w.run.rejected.values()), sum(w.run.ignored.values()),
            sum(v for k, v in w.run.radio.counters.items() if k.startswith('rejected_')))


def in_map(w):
    size = w.config.size
    return all(0.0 <= x <= size and 0.0 <= y <= size and math.isfinite(x) and math.isfinite(y)
               for x, y in w.run.world.positions().values())


def honest_answers(w, skip=()):
    """Answer the current step for every active robot not in skip (hold still, no outbox)."""
    for i in sorted(w.run.swarm.barrier.active):
        if i not in skip and i not in w.run.swarm.barrier.commands:
            w.answers.on_command(i, m.RobotCommand(step=w.run.world.step, robot_id=i, outbox_count=0))


# --------------------------------------------------------------------------- 1. fuzz

@FUZZ
@given(data=st.data())
def test_world_command_and_join_handlers_never_raise_and_count(world_node, data):
    w = world_node
    i = data.draw(st.integers(0, ROBOTS - 1))
    step = w.run.world.step
    if data.draw(st.booleans()):
        msg = data.draw(command_msgs(i))(w.run.world.step)
        before, n = world_counts(w), len(w.run.swarm.barrier.commands)
        w.answers.on_command(i, msg)
        used = w.run.world.step != step or len(w.run.swarm.barrier.commands) > n
        counted = sum(world_counts(w)) - sum(before)
        assert used + counted == 1, (msg, before, world_counts(w))
    else:
        msg = m.Join(robot_id=data.draw(IDS), controller=data.draw(st.text(max_size=20)), robot_type=data.draw(IDS))
        before = w.run.rejected['join']
        w.joins.on_join(i, msg)
        wrong_type = 0 <= msg.robot_type != w.run.world.robot_types[i]
        assert (w.run.rejected['join'] - before) == (msg.robot_id != i or wrong_type)
    if data.draw(st.integers(0, 4)) == 0:      # move on: the others answer, or the deadline passes
        honest_answers(w)
        if w.run.world.step == step:
            w._advance()
    assert in_map(w)


@FUZZ
@given(data=st.data())
def test_radio_outbox_handler_never_raises_and_counts(world_node, data):
    w = world_node
    r = w.radio_node
    i = data.draw(st.integers(0, ROBOTS - 1))
    if data.draw(st.booleans()):
        msg, convert = data.draw(knowledge_msgs(sender=i))(w.run.world.step), conv.knowledge_from_msg
    else:
        msg, convert = data.draw(help_msgs(sender=i))(w.run.world.step), conv.help_from_msg
    before, step = world_counts(w), w.run.world.step
    held = sum(len(b) for b in w.run.swarm.barrier.outbox.values())
    r._on_outbox(i, msg, convert)
    used = w.run.world.step != step or sum(len(b) for b in w.run.swarm.barrier.outbox.values()) > held
    counted = sum(world_counts(w)) - sum(before)
    assert used + counted == 1, (msg, before, world_counts(w))
    if data.draw(st.integers(0, 4)) == 0:
        w._advance()      # as the lockstep deadline would: partial outboxes dropped, late robots held
        for i in sorted(w.run.swarm.barrier.lost):
            w.run.swarm.rejoin(i)
    assert in_map(w)


def robot_counts(node):
    return (dict(node.session.dropped), node.session.received, node.session.decided, node.session.pending,
            node.session.finished)


@FUZZ
@given(data=st.data())
def test_robot_observation_and_inbox_handlers_never_raise_and_count(robot_node, world_model, data):
    node = robot_node
    node.session.finished = False
    what = data.draw(st.sampled_from(['observation', 'knowledge', 'help']))
    dropped, received, decided, pending, _ = robot_counts(node)
    if what == 'observation':
        msg = data.draw(observation_msgs(world_model, 0))(node.session.next_step)
        raw = bytearray(serialize_message(msg))
        # or the bytes damaged on the way: read as rclpy would read them, or dropped as unreadable
        for at, value in data.draw(st.lists(st.tuples(st.integers(0, len(raw) - 1), st.integers(0, 255)),
                                            max_size=3)):
            raw[at] = value
        node._on_observation_raw(bytes(raw))
        d = {k: node.session.dropped[k] - dropped[k] for k in DROP_REASONS}
        used = node.session.finished or node.session.pending is not pending or node.session.decided > decided
        counted = d['invalid'] + d['replay']
        assert used + counted == 1, (msg, d)
    else:
        strategy = knowledge_msgs if what == 'knowledge' else help_msgs
        msg = data.draw(strategy(sender=data.draw(st.integers(0, ROBOTS - 1))))(max(0, node.session.next_step - 1))
        evicted = node.session.buffer.evicted
        node._on_inbox(msg, conv.knowledge_from_msg if what == 'knowledge' else conv.help_from_msg)
        d = {k: node.session.dropped[k] - dropped[k] for k in DROP_REASONS}
        # a message pushed out of a full buffer by this one was received before, and is now dropped
        counted = d['invalid'] + d['stale'] + d['duplicate'] + d['flood'] - (node.session.buffer.evicted - evicted)
        assert (node.session.received - received) + counted == 1, (msg, d)
    assert node.session.buffer.size <= node.config.inbox_buffer
    assert all(len(v) <= node.config.inbox_limit * ROBOTS for v in node.session.buffer.steps.values())
    # no controller before the first observation (it is built with the seed the world hands)
    mask = node.session.controller.mask() if node.session.controller is not None else None
    if mask is not None:
        assert np.isfinite(mask[0]).all() and (mask[0] >= 0).all()


def test_robot_merges_hostile_cells_without_raising_its_mask(context, world_model):
    """Hostile shares used by the controller (they fill the announced inbox_count): huge values,
    claimed experts, observation and speculation flags; the mask values only ever fall."""
    node = RobotNode(robot_id=0, context=context, parameter_overrides=[
        Parameter('swarm_size', value=ROBOTS), Parameter('controller', value='caepso')])
    try:
        world = World(WorldConfig(seed=3, robots=ROBOTS, illusion_warmup=5))
        previous = None
        merged = 0
        for t in range(60):
            flags = (m.MaskCell.SELF_SPECULATION, m.MaskCell.NEIGHBOR_SPECULATION,
                     m.MaskCell.SELF_OBSERVATION, m.MaskCell.NEIGHBOR_OBSERVATION)
            shares = []
            for sender in (1, 2):
                k = m.KnowledgeShare(step=max(0, t - 1), delivery_step=t, sender_id=sender, seq=0,
                                     expertness=1e300, personal_best_fitness=1e300)
                k.personal_best = point(500.0, 0.0)
                k.cells = [m.MaskCell(index=j, value=1e300 if j % 7 else 0.0, flag=flags[(j + t) % 4])
                           for j in range(0, 625, 3 + sender)]
                shares.append(k)
            for k in shares:
                node._on_inbox(k, conv.knowledge_from_msg)
            obs = conv.observation_to_msg(world.observe(0, len(shares)), 100_000_000)
            decided = node.session.decided
            node._on_observation_raw(serialize_message(obs))
            assert node.session.decided == decided + 1
            merged += len(shares)
            values = node.session.controller.mask()[0].copy()
            assert np.isfinite(values).all()
            if previous is not None:
                assert (values <= previous).all(), 'a hostile share raised a mask value'
            previous = values
            world.apply({0: None})
        assert merged == 120 and node.session.dropped['excess'] == 0 and node.session.rejected == 0
    finally:
        node.destroy_node()


def test_duplicates_and_floods_are_dropped_and_counted(context):
    node = RobotNode(robot_id=1, context=context, parameter_overrides=[
        Parameter('swarm_size', value=ROBOTS), Parameter('controller', value='aepso'),
        Parameter('inbox_limit', value=3), Parameter('inbox_buffer', value=10)])
    try:
        h = m.Help(step=0, delivery_step=1, kind=m.Help.REQUEST, sender_id=2, seq=0, origin_id=2, request_seq=7,
                   helper_id=-1, area_row=3, area_col=3, survivor_type=0, deadline_step=900, hops=0)
        h.target = point(70.0, 70.0)
        for _ in range(3):
            node._on_inbox(h, conv.help_from_msg)          # the same message three times
        assert node.session.received == 1 and node.session.dropped['duplicate'] == 2
        for seq in range(1, 6):                           # one sender: at most inbox_limit per step
            h.seq = seq
            node._on_inbox(h, conv.help_from_msg)
        assert node.session.received == 3 and node.session.dropped['flood'] == 3
        for step in range(2, 20):                         # far-future steps: the total bound
            h.delivery_step = step
            node._on_inbox(h, conv.help_from_msg)
        assert node.session.buffer.size == 10 and node.session.dropped['flood'] == 3 + 11
        assert sorted(node.session.buffer.steps) == [1] + list(range(2, 9))
        for seq in range(10, 13):                         # the step under way pushes the farthest out
            h.delivery_step, h.seq, h.sender_id = 1, seq, 0
            node._on_inbox(h, conv.help_from_msg)
        buffer = node.session.buffer
        assert buffer.size == 10 and buffer.count(1) == 6 and sorted(buffer.steps) == [1] + list(range(2, 6))
        assert node.session.buffer.evicted == 3 and node.session.dropped['flood'] == 3 + 11 + 3
        h.sender_id = 2
        h.sender_id = h.origin_id = 1                     # its own id
        node._on_inbox(h, conv.help_from_msg)
        assert node.session.dropped['invalid'] == 1
        assert node.session.rejected == 2 + 17 + 1
        assert 'dropped: invalid 1, duplicate 2, flood 17' in node.session.stats_line()
    finally:
        node.destroy_node()


# --------------------------------------------------------------------------- 2. hostile peers, real swarm

def flood_cmd(mode, robots, target=0, period=0.01):
    return [sys.executable, str(FLOOD), '--mode', mode, '--robots', str(robots), '--target', str(target),
            '--period', str(period)]


def dropped_counts(output, robot_id):
    """The 'dropped: ...' counts of a robot's final stats line."""
    line = [x for x in output.splitlines() if f'robot {robot_id}: ' in x and 'dropped:' in x][-1]
    counts = {}
    for part in line.split('dropped:')[1].split(','):
        part = part.strip()
        if part and part != 'none':
            k, n = part.rsplit(' ', 1)
            counts[k] = int(n)
    received = int(line.split('received ')[1].split(',')[0])
    return counts, received


def test_inbox_flood_never_raises_a_mask_nor_moves_a_robot_off_the_map(spawn, tmp_path):
    steps = 400
    start = (100.0, 100.0, 140.0, 100.0)      # in range of each other: honest shares every 10 steps
    world = World(WorldConfig(seed=2, robots=2, robot_start=start))
    top = max(world.observe(0).initial_map)   # robot 0's mask is drawn on this fixed scale
    # realtime at 40 steps/s (10 s), not lockstep: a lockstep run of two robots is over in about a
    # second, and CI on a loaded machine saw the flood scheduled for only 9 bursts in that time, so
    # the attack has to last however fast the robots are; a robot here is never under test for
    # keeping up, only for what the flood makes of its mask and its pose
    spec = SwarmSpec(controller='caepso', mode='realtime',
                     world_extra=(('join_timeout', 60.0), ('realtime_rate', 40.0)),
                     robot_extra=(('mask_period', 2), ('mask_scale', top), ('inbox_timeout', 0.25))).with_world(
        seed=2, robots=2, robot_start=start, max_steps=steps)
    w = Watcher(clock=False)
    try:
        # a deep history (depth is not part of QoS matching): the robot's latched depth-1 writer
        # with a KEEP_LAST 1 reader here would lose masks whenever this process spins late
        masks = w.listen(OccupancyGrid, '/robot_0/mask', QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        procs = start_swarm(spawn, spec, tmp_path, only=('robot_0', 'robot_1'))
        w.wait_matched(['/robot_0/mask'])            # before the run starts: no mask is missed
        flood = spawn(flood_cmd('inbox', 2), name='flood')
        helpers.wait_for_output(flood, 'hostile_flood: matched', timeout=60)   # it reaches robot 0's inbox
        procs.update(start_swarm(spawn, spec, tmp_path, only=('world',)))
        rc = wait_exit(procs, 180, spin=w.spin)
        assert rc == {n: 0 for n in procs}, {n: procs[n].output()[-2000:] for n, c in rc.items() if c}
        # the flood ends on the run's done observation, read behind its own flood on a loaded
        # machine (CI saw it still running 20 s after the world)
        assert wait_exit({'flood': flood}, 60) == {'flood': 0}, flood.output()
        w.spin(0.5)
    finally:
        w.close()
    summary, events, pos = read_run(tmp_path)
    assert summary['ended'] == 'done' and summary['steps_run'] == steps
    # the flood attacked through the run: it followed the steps and sent several messages a step
    # (a burst every 10 ms and one per step seen: about 100 a second). Not "every step": it follows
    # /robot_0/observation through a KEEP_LAST reader, and a flood slowed by a loaded machine skips
    # steps there (and may take the run's done message before the last ones), which says nothing
    # about the robot under attack
    sent = int(flood.output().split('inbox: ')[1].split(' ')[0])
    last = int(flood.output().split('last step seen ')[1].split()[0])
    assert sent >= steps and last >= steps // 4, flood.output()
    dropped, received = dropped_counts(procs['robot_0'].output(), 0)
    # what it received beyond the radio's deliveries (to both robots) was the flood; the far-future,
    # replayed, own-id and 255-hop messages and those beyond the announced inbox_count are counted
    assert received > summary['radio']['delivered'], (received, summary['radio'])
    assert dropped.get('invalid', 0) > 0 and dropped.get('stale', 0) > 0 and dropped.get('excess', 0) > 0, dropped
    assert sum(dropped.values()) + received >= sent * 0.5, (dropped, received, sent)
    # the robots stay on the map whatever personal best they were told
    assert (pos >= 0).all() and (pos < 500).all()
    # robot 0's mask, on a fixed scale, never rises in any cell
    grids = sorted(masks, key=lambda g: (g.header.stamp.sec, g.header.stamp.nanosec))
    # a realtime robot skips the observations that come while it waits for announced inbox
    # messages a flood pushed out (inbox_timeout): most masks, not all
    assert len(grids) >= steps // 2 * 0.5, (len(grids), procs['robot_0'].output()[-1500:])
    data = np.array([list(g.data) for g in grids])
    assert data.min() >= 0 and data.max() <= 100
    rises = np.argwhere(np.diff(data, axis=0) > 0)
    assert not len(rises), f'mask cells rose: (mask, cell) {rises[:10].tolist()}'
    assert (data[-1] < data[0]).any(), 'the mask never changed: a trivial check'


def test_outbox_attack_is_refused_and_the_mission_is_the_in_process_one(spawn, tmp_path):
    steps, robots = 400, 3
    # a lockstep timeout beyond the test's own (180 s): a late robot changes the run, and under the
    # flood on a loaded machine a step can wait tens of seconds; this test is about the hostile
    # messages, so lateness must be impossible, not merely unlikely
    spec = SwarmSpec(controller='caepso',
                     world_extra=(('join_timeout', 60.0), ('lockstep_timeout', 1000.0))).with_world(
        seed=1, robots=robots, max_steps=steps)
    procs = start_swarm(spawn, spec, tmp_path, only=('world',))
    # 20 bursts a second (360 messages/s) and one per step: more than the world's command readers
    # keep (KEEP_LAST 10) between two takes, so honest commands are pushed out of the history;
    # the world asks a robot again for a missing answer (docs/SECURITY.md), so the run
    # must still be the in-process one
    flood = spawn(flood_cmd('outbox', robots, period=0.05), name='flood')
    # the robots only once the flood reaches the world and the radio (the world steps only when
    # they have joined): a short run could otherwise end before discovery lets the flood in
    helpers.wait_for_output(flood, 'hostile_flood: matched', timeout=60)
    procs.update(start_swarm(spawn, spec, tmp_path, only=tuple(f'robot_{i}' for i in range(robots))))
    rc = wait_exit(procs, 180)
    assert rc == {n: 0 for n in procs}, {n: procs[n].output()[-2000:] for n, c in rc.items() if c}
    assert wait_exit({'flood': flood}, 20) == {'flood': 0}, flood.output()
    summary, events, pos = read_run(tmp_path)
    assert summary['ended'] == 'done' and summary['steps_run'] == steps
    radio = summary['radio']
    assert radio['rejected_spoofed'] > 0 and radio['rejected_stale'] > 0 and radio['rejected_malformed'] > 0, radio
    assert summary['rejected']['command'] > 0 and summary['ignored']['command_stale'] > 0, summary
    _, rec = run_inprocess(spec)
    assert events == rec.event_dicts(), 'a hostile message changed the run'
    assert np.array_equal(pos, np.asarray(rec.positions))
