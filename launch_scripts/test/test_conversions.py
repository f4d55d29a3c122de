"""The fast message building of the ros engine gives the messages rclpy's own path gives.

- observation_to_cdr (the bytes the world publishes): rclpy reads them as exactly the observation.
- observation_from_cdr (the robot's reader) and command_to_cdr (its writer): what rclpy reads and
  writes, bit for bit; bytes laid out otherwise give None (the robot then takes rclpy's path).
- knowledge_to_cdr / knowledge_from_cdr (a share as CDR bytes, read and written with numpy): the
  bytes rclpy serializes are read as rclpy reads them, the bytes written are read by rclpy as the
  share, with every value bit for bit; bytes that are not a share laid out as expected give None
  (the nodes then take rclpy's path), never another share.
No ROS graph is needed: rclpy's serialization runs without a context.
"""
import math
import random
import struct
from dataclasses import replace

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from caepso_msgs import msg as msgs
from caepso_common import conversions
from caepso_common import protocol
from world_sim.core.config import WorldConfig
from world_sim.core.world import World

STEP_NS = 100_000_000


def observations(seed=3):
    world = World(WorldConfig(seed=seed))
    first = [world.observe(i, 0) for i in world.robot_ids]
    assert first[0].initial_map, 'step 0 carries the initial map'
    rng = random.Random(seed)
    out = list(first)
    for n in range(60):
        o = first[n % len(first)]
        out.append(replace(o, step=rng.randrange(1, 20000), run_steps=rng.choice((0, 20000, 2 ** 32 - 1)),
                           initial_map=o.initial_map if n % 7 == 0 else (),
                           x=o.x + rng.random(), vx=rng.uniform(-1, 1), vy=-0.0, collided=n % 3 == 0,
                           inbox_count=rng.randrange(12), done=n % 11 == 0,
                           rescued_ids=tuple(rng.randrange(15) for _ in range(n % 4)),
                           detections=tuple(protocol.Detection(kind=rng.randrange(2), id=rng.randrange(60),
                                                               x=rng.random() * 500, y=rng.random() * 500,
                                                               survivor_type=rng.randrange(2),
                                                               elimination_step=rng.randrange(20000))
                                            for _ in range(n % 3))))
    return out


def test_observation_bytes_read_back_as_the_observation():
    """observation_to_cdr's bytes (what the world publishes) are the length rclpy serializes and
    rclpy reads them as the observation, float for float; so does observation_to_msg's message."""
    from launch_scripts.bags.types import typestore
    store = typestore()
    for obs in observations():
        ours = conversions.observation_to_cdr(obs, STEP_NS)
        theirs = serialize_message(conversions.observation_to_msg(obs, STEP_NS))
        # the payload rclpy's publish puts on the wire ends with the last field; serialize_message
        # may add up to 8 spare bytes (an empty float64[] sized as if aligned to 8, which moves the
        # 8-aligned rng_seed after it by 8 more)
        assert len(theirs) - 8 <= len(ours) <= len(theirs)
        # a bag of the world's observations reads back (rosbags refuses 4 or more spare bytes)
        assert store.deserialize_cdr(ours, 'caepso_msgs/msg/Observation').step == obs.step
        back = conversions.observation_from_msg(deserialize_message(ours, msgs.Observation))
        assert back == obs
        assert [struct.pack('<d', v) for v in (back.x, back.y, back.vx, back.vy) + back.window_credit] == \
            [struct.pack('<d', v) for v in (obs.x, obs.y, obs.vx, obs.vy) + obs.window_credit]
        assert conversions.observation_from_msg(deserialize_message(theirs, msgs.Observation)) == obs
        head = deserialize_message(ours, msgs.Observation).header
        assert (head.stamp.sec * 10**9 + head.stamp.nanosec, head.frame_id) == (obs.step * STEP_NS, conversions.FRAME)
        cdr = conversions.observation_to_cdr(obs, STEP_NS, done=True)
        done = conversions.observation_from_msg(deserialize_message(cdr, msgs.Observation))
        assert done == replace(obs, done=True)


def damaged(good, rng, copies=300):
    """copies of the bytes good with one to three bytes each set at random."""
    for _ in range(copies):
        data = bytearray(good)
        for _ in range(rng.randrange(1, 4)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        yield bytes(data)


def rclpy_observation(data):
    return conversions.observation_from_msg(deserialize_message(data, msgs.Observation))


def obs_bits(o):
    """An observation with its floats as their bits (so that -0.0 and 0.0 differ)."""
    f = lambda v: struct.pack('<d', v)  # noqa: E731
    return (o.step, o.robot_id, o.robot_type, f(o.x), f(o.y), f(o.vx), f(o.vy), o.area_row, o.area_col,
            tuple(map(f, o.window_credit)), tuple(map(f, o.window_obstacle_share)),
            tuple((d.kind, d.id, f(d.x), f(d.y), d.survivor_type, d.elimination_step) for d in o.detections),
            o.collided, o.rescued_ids, o.inbox_count, tuple(map(f, o.initial_map)), o.done, o.rng_seed, o.run_steps)


def test_observation_bytes_are_read_by_the_robot_as_rclpy_reads_them():
    """observation_from_cdr (the robot's reader) on the world's bytes and on rclpy's: the
    observation rclpy's own path gives, bit for bit, whatever the frame id."""
    for n, obs in enumerate(observations()):
        msg = conversions.observation_to_msg(obs, STEP_NS)
        if n % 5 == 0:
            msg.header.frame_id = 'another_frame' if n % 2 else ''
        for data in (conversions.observation_to_cdr(obs, STEP_NS), serialize_message(msg)):
            ours = conversions.observation_from_cdr(data)
            assert ours is not None
            assert ours == rclpy_observation(data) == obs
            assert obs_bits(ours) == obs_bits(obs)


def test_observation_bytes_not_as_expected_give_none_or_what_rclpy_reads():
    rng = random.Random(13)
    samples = [o for o in observations(5) if o.detections or o.initial_map][:6]
    for obs in samples:
        good = conversions.observation_to_cdr(obs, STEP_NS)
        assert conversions.observation_from_cdr(good[:-1]) is None
        assert conversions.observation_from_cdr(good + b'\0' * 12) is None
        assert conversions.observation_from_cdr(b'\x01\x00' + good[2:]) is None     # big-endian CDR
        assert conversions.observation_from_cdr(good[:40]) is None
        for data in damaged(good, rng):
            ours = conversions.observation_from_cdr(data)
            if ours is None:
                continue
            assert obs_bits(ours) == obs_bits(rclpy_observation(data))
    assert conversions.observation_from_cdr(b'') is None


def test_command_bytes_written_by_the_robot_are_what_rclpy_serializes():
    """command_to_cdr (the robot's writer): the length rclpy serializes, and rclpy reads the bytes as
    the command, its outbox count and its failure."""
    rng = random.Random(6)
    for n in range(200):
        cmd = random_command(rng)
        if n % 3 == 0:
            cmd = replace(cmd, area_choice=None)
        outbox = rng.randrange(5)
        failure = rng.choice(['', 'robot 3 at step 7: controller failed (ValueError: x)', 'é ü'])
        ours = conversions.command_to_cdr(cmd, STEP_NS, outbox, failure)
        msg = conversions.command_to_msg(cmd, STEP_NS, outbox)
        msg.failure = failure
        assert len(ours) == len(serialize_message(msg))
        assert rclpy_command(ours) == (cmd, outbox, failure)
        back = deserialize_message(ours, msgs.RobotCommand)
        assert (back.header.stamp.sec * 10**9 + back.header.stamp.nanosec, back.header.frame_id) == \
            (cmd.step * STEP_NS, conversions.FRAME)
        assert struct.pack('<2d', back.velocity.x, back.velocity.y) == struct.pack('<2d', cmd.vx, cmd.vy)


def random_share(rng, n):
    cells = tuple(protocol.MaskCell(index=rng.randrange(625), flag=rng.randrange(5),
                                    value=rng.choice([0.0, -0.0, rng.random() * 50.0, -1.5, 1e300, 5e-324]))
                  for _ in range(n))
    return protocol.KnowledgeShare(step=rng.randrange(20000), sender_id=rng.randrange(-1, 50),
                                   seq=rng.randrange(2 ** 32), expertness=rng.random() * 100 - 20,
                                   best_x=rng.random() * 500, best_y=rng.random() * 500,
                                   best_fitness=rng.random(), cells=cells, delivery_step=rng.randrange(20001))


def bits(k):
    """Every value of a share, floats as their bits (so that -0.0 and 0.0 differ)."""
    f = lambda v: struct.pack('<d', v)  # noqa: E731
    return (k.step, k.sender_id, k.seq, f(k.expertness), f(k.best_x), f(k.best_y), f(k.best_fitness),
            k.delivery_step, tuple((c.index, f(c.value), c.flag) for c in k.cells))


@pytest.mark.parametrize('n', [0, 1, 2, 3, 8, 70, 625])
def test_share_cdr_matches_rclpy_both_ways(n):
    from launch_scripts.bags.types import typestore
    store = typestore()
    rng = random.Random(n)
    for _ in range(20):
        k = random_share(rng, n)
        theirs = serialize_message(conversions.knowledge_to_msg(k, STEP_NS))
        ours = conversions.knowledge_to_cdr(k, STEP_NS)
        assert len(ours) == len(theirs)
        assert store.deserialize_cdr(ours, 'caepso_msgs/msg/KnowledgeShare').seq == k.seq   # bags read it
        assert bits(conversions.knowledge_from_msg(deserialize_message(ours, msgs.KnowledgeShare))) == bits(k)
        assert bits(conversions.knowledge_from_cdr(theirs)) == bits(k)
        assert bits(conversions.knowledge_from_cdr(ours)) == bits(k)
        # the header rclpy reads from our bytes: the stamp of the share's step, frame map
        head = deserialize_message(ours, msgs.KnowledgeShare).header
        assert (head.stamp.sec * 10**9 + head.stamp.nanosec, head.frame_id) == (k.step * STEP_NS, conversions.FRAME)


def test_share_with_another_frame_id_is_read_as_rclpy_reads_it():
    k = random_share(random.Random(5), 9)
    for frame in ('', 'm', 'odom', 'a_much_longer_frame_name'):
        msg = conversions.knowledge_to_msg(k, STEP_NS)
        msg.header.frame_id = frame
        assert bits(conversions.knowledge_from_cdr(serialize_message(msg))) == bits(k)


def test_bytes_that_are_not_such_a_share_give_none_or_what_rclpy_reads():
    """Cut, extended, re-encoded or random bytes: None, or (where the layout still holds) exactly
    what rclpy's deserialization reads from them."""
    rng = random.Random(11)
    good = conversions.knowledge_to_cdr(random_share(rng, 30), STEP_NS)
    assert conversions.knowledge_from_cdr(good[:-1]) is None
    assert conversions.knowledge_from_cdr(good + b'\0' * 8) is None
    assert conversions.knowledge_from_cdr(b'\x01\x00' + good[2:]) is None        # big-endian CDR
    assert conversions.knowledge_from_cdr(b'') is None
    assert conversions.knowledge_from_cdr(good[:20]) is None
    bad_frame = bytearray(good)
    bad_frame[16] = 0xff                                                      # frame id not UTF-8
    assert conversions.knowledge_from_cdr(bytes(bad_frame)) is None
    huge = bytearray(good)
    struct.pack_into('<I', huge, 76, 10 ** 9)                                 # a cell count beyond the bytes
    assert conversions.knowledge_from_cdr(bytes(huge)) is None
    for data in damaged(good, rng):
        ours = conversions.knowledge_from_cdr(data)
        if ours is None:
            continue
        theirs = conversions.knowledge_from_msg(deserialize_message(data, msgs.KnowledgeShare))
        assert bits(ours) == bits(theirs)


@pytest.mark.parametrize('n', [1, 2, 70, 400, 625])
def test_a_share_read_from_bytes_is_forwarded_and_judged_as_its_cells(n):
    """The radio forwards a share read from bytes (its cells kept as arrays, PackedCells) without
    making cell objects: the bytes it writes are those knowledge_to_cdr makes of the same share
    with MaskCell objects, delivery step included; and the share is judged as the share with
    MaskCell objects, the same verdict and the same reason (random shares: unknown flags, negative
    and huge values, repeated indices, unknown senders)."""
    from caepso_common.packed_cells import PackedCells
    from caepso_common.validation import check_peer
    rng = random.Random(100 + n)
    verdicts = set()
    for _ in range(40):
        k = random_share(rng, n)
        if rng.random() < 0.7:       # valid cells (distinct indices, known flags), or one defect
            cells = [protocol.MaskCell(i, rng.random() * 9, rng.choice((1, 2, 3, 4)))
                     for i in rng.sample(range(625), n)]
            j, defect = rng.randrange(n), rng.choice(['none', 'twice', 'flag', 'nan', 'negative', 'inf'])
            if defect == 'twice' and n > 1:
                cells[j] = replace(cells[j], index=cells[j - 1].index)
            elif defect == 'flag':
                cells[j] = replace(cells[j], flag=rng.choice((0, 5, 255)))
            elif defect in ('nan', 'negative', 'inf'):
                cells[j] = replace(cells[j], value={'nan': math.nan, 'negative': -0.5, 'inf': math.inf}[defect])
            k = replace(k, sender_id=rng.randrange(5), cells=tuple(cells))
        read = conversions.knowledge_from_cdr(conversions.knowledge_to_cdr(k, STEP_NS))
        assert type(read.cells) is PackedCells and bits(read) == bits(k)
        if not any(math.isnan(c.value) for c in k.cells):      # NaN equals nothing, itself included
            assert read == k and hash(read) == hash(k)
        routed = replace(read, delivery_step=k.step + 1)
        assert conversions.knowledge_to_cdr(routed, STEP_NS) == conversions.knowledge_to_cdr(
            replace(k, delivery_step=k.step + 1), STEP_NS)
        for robots, grid in ((5, 25), (50, 25), (5, 20)):
            why = check_peer(read, robots, 500, grid)
            assert why == check_peer(k, robots, 500, grid)
            verdicts.add(why is None)
    assert verdicts == {True, False}


def random_command(rng):
    choice = (protocol.AreaChoice(from_row=rng.randrange(25), from_col=rng.randrange(25), direction=rng.randrange(9),
                                  positive=rng.random() < 0.5) if rng.random() < 0.5 else None)
    return protocol.Command(step=rng.randrange(20000), robot_id=rng.randrange(-1, 50), vx=rng.uniform(-1, 1),
                            vy=rng.choice([0.0, -0.0, rng.uniform(-1, 1)]), behaviour=rng.randrange(5),
                            target_row=rng.randrange(-1, 25), target_col=rng.randrange(-1, 25), area_choice=choice,
                            reward=rng.random() * 10, total_reward=rng.random() * 1e4, total_punishment=-rng.random(),
                            expertness=rng.random() * 100)


def rclpy_command(data):
    msg = deserialize_message(data, msgs.RobotCommand)
    return conversions.command_from_msg(msg), msg.outbox_count, msg.failure


def test_command_bytes_are_read_as_rclpy_reads_them():
    rng = random.Random(4)
    for n in range(200):
        cmd = random_command(rng)
        msg = conversions.command_to_msg(cmd, STEP_NS, rng.randrange(5))
        msg.failure = rng.choice(['', '', 'robot 3 at step 7: controller failed (ValueError: x)', 'é ü'])
        if n % 10 == 0:      # more than one choice: the world reads the first, as command_from_msg
            msg.area_choices = list(msg.area_choices) + [msgs.AreaChoice(from_row=1, from_col=2, direction=3)]
        if n % 7 == 0:
            msg.header.frame_id = 'another_frame'
        data = serialize_message(msg)
        ours = conversions.command_from_cdr(data)
        assert ours is not None
        assert ours == rclpy_command(data)
        assert struct.pack('<4d', ours[0].vx, ours[0].vy, ours[0].reward, ours[0].expertness) == \
            struct.pack('<4d', cmd.vx, cmd.vy, cmd.reward, cmd.expertness)


def test_command_bytes_not_as_expected_give_none_or_what_rclpy_reads():
    rng = random.Random(9)
    msg = conversions.command_to_msg(random_command(rng), STEP_NS, 1)
    msg.failure = 'x'
    good = serialize_message(msg)
    assert conversions.command_from_cdr(good[:-1]) is None
    assert conversions.command_from_cdr(good + b'\0' * 8) is None
    assert conversions.command_from_cdr(b'\x01\x00' + good[2:]) is None
    assert conversions.command_from_cdr(b'') is None
    for data in damaged(good, rng, 500):
        ours = conversions.command_from_cdr(data)
        if ours is None:
            continue
        assert ours == rclpy_command(data)


def test_share_check_of_whole_shares_gives_the_cell_loops_verdicts(monkeypatch):
    """validation._cells_ok (a whole share at a time) only ever says "nothing wrong" where the cell
    loop finds nothing wrong: every verdict and reason of check_peer is the loop's."""
    from caepso_common import validation
    rng = random.Random(21)
    odd_values = [float('nan'), float('inf'), -1e-300, -0.0, True, 3, 10 ** 400, '1.0', None, 2.5]
    odd_indices = [-1, 625, 700, 3.0, True, '4', None, 10 ** 30]
    odd_flags = [0, 5, 1.0, True, '1', None, 255]
    shares = []
    for n in range(400):
        k = random_share(rng, rng.choice([0, 1, 5, 60, 400]))
        k = replace(k, sender_id=rng.randrange(5), best_x=rng.random() * 500, best_y=rng.random() * 500,
                    cells=tuple(replace(c, value=abs(c.value), flag=rng.randrange(1, 5)) for c in k.cells))
        # unique indices, as an honest share has them; then one fault of one kind, or none
        cells = [replace(c, index=i) for i, c in zip(rng.sample(range(625), len(k.cells)), k.cells)]
        if cells and n % 5:
            j = rng.randrange(len(cells))
            fault = n % 4
            if fault == 0:
                cells[j] = protocol.MaskCell(rng.choice(odd_indices), cells[j].value, cells[j].flag)
            elif fault == 1:
                cells[j] = protocol.MaskCell(cells[j].index, rng.choice(odd_values), cells[j].flag)
            elif fault == 2:
                cells[j] = protocol.MaskCell(cells[j].index, cells[j].value, rng.choice(odd_flags))
            else:
                cells[j] = protocol.MaskCell(cells[rng.randrange(len(cells))].index, cells[j].value, cells[j].flag)
        shares.append(replace(k, cells=tuple(cells)))

    def verdict(k):
        try:
            return validation.check_peer(k, 5, 500, 25)
        except Exception as e:   # the nodes take a raising check as unreadable: the same must raise
            return type(e)
    fast = [verdict(k) for k in shares]
    monkeypatch.setattr(validation, '_cells_ok', lambda cells, max_cells: False)
    loop = [verdict(k) for k in shares]
    assert fast == loop
    assert sum(v is None for v in loop) > 50 and sum(v is not None for v in loop) > 50
