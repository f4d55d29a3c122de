"""The fast message building of the ros engine (issue 11) gives the messages rclpy's own path gives.

- observation_to_msg filling a reused message: after any earlier content, the message reads back
  (through rclpy's serialization) as exactly the observation, like a fresh one.
- knowledge_to_cdr / knowledge_from_cdr (a share as CDR bytes, read and written with numpy): the
  bytes rclpy serializes are read as rclpy reads them, the bytes written are read by rclpy as the
  share, with every value bit for bit; bytes that are not a share laid out as expected give None
  (the nodes then take rclpy's path), never another share.
No ROS graph is needed: rclpy's serialization runs without a context.
"""
import random
import struct
from dataclasses import replace

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from caepso_msgs import msg as m
from world_sim import conversions as conv
from world_sim import protocol as p
from world_sim.config import WorldConfig
from world_sim.world import World

STEP_NS = 100_000_000


def read_back(msg):
    """The observation rclpy's own deserialization makes of msg's bytes."""
    return conv.observation_from_msg(deserialize_message(serialize_message(msg), m.Observation))


def busy_observation(obs):
    return replace(obs, detections=(p.Detection(kind=0, id=3, x=1.5, y=2.25, survivor_type=1, elimination_step=9000),
                                    p.Detection(kind=1, id=7, x=400.0, y=0.125, survivor_type=0,
                                                elimination_step=0)),
                   rescued_ids=(3, 11, 2), collided=True, inbox_count=4, done=False)


def test_reused_observation_message_reads_back_as_each_observation():
    world = World(WorldConfig(seed=3))
    first = [world.observe(i, 0) for i in world.robot_ids]
    assert first[0].initial_map, 'step 0 carries the initial map'
    later = [replace(o, step=1234, initial_map=(), x=o.x + 0.1, vx=-0.5) for o in first]
    msg = None
    for obs in (busy_observation(first[0]), first[1], busy_observation(later[2]), later[3], first[4]):
        msg = conv.observation_to_msg(obs, STEP_NS, msg)
        assert read_back(msg) == obs
        fresh = conv.observation_to_msg(obs, STEP_NS)
        assert read_back(fresh) == obs
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (obs.step // 10, (obs.step % 10) * STEP_NS)


def random_share(rng, n):
    cells = tuple(p.MaskCell(index=rng.randrange(625), flag=rng.randrange(5),
                             value=rng.choice([0.0, -0.0, rng.random() * 50.0, -1.5, 1e300, 5e-324]))
                  for _ in range(n))
    return p.KnowledgeShare(step=rng.randrange(20000), sender_id=rng.randrange(-1, 50), seq=rng.randrange(2 ** 32),
                            expertness=rng.random() * 100 - 20, best_x=rng.random() * 500, best_y=rng.random() * 500,
                            best_fitness=rng.random(), cells=cells, delivery_step=rng.randrange(20001))


def bits(k):
    """Every value of a share, floats as their bits (so that -0.0 and 0.0 differ)."""
    f = lambda v: struct.pack('<d', v)  # noqa: E731
    return (k.step, k.sender_id, k.seq, f(k.expertness), f(k.best_x), f(k.best_y), f(k.best_fitness),
            k.delivery_step, tuple((c.index, f(c.value), c.flag) for c in k.cells))


@pytest.mark.parametrize('n', [0, 1, 2, 3, 8, 70, 625])
def test_share_cdr_matches_rclpy_both_ways(n):
    rng = random.Random(n)
    for _ in range(20):
        k = random_share(rng, n)
        theirs = serialize_message(conv.knowledge_to_msg(k, STEP_NS))
        ours = conv.knowledge_to_cdr(k, STEP_NS)
        assert len(ours) == len(theirs)
        assert bits(conv.knowledge_from_msg(deserialize_message(ours, m.KnowledgeShare))) == bits(k)
        assert bits(conv.knowledge_from_cdr(theirs)) == bits(k)
        assert bits(conv.knowledge_from_cdr(ours)) == bits(k)
        # the header rclpy reads from our bytes: the stamp of the share's step, frame map
        head = deserialize_message(ours, m.KnowledgeShare).header
        assert (head.stamp.sec * 10**9 + head.stamp.nanosec, head.frame_id) == (k.step * STEP_NS, conv.FRAME)


def test_share_with_another_frame_id_is_read_as_rclpy_reads_it():
    k = random_share(random.Random(5), 9)
    for frame in ('', 'm', 'odom', 'a_much_longer_frame_name'):
        msg = conv.knowledge_to_msg(k, STEP_NS)
        msg.header.frame_id = frame
        assert bits(conv.knowledge_from_cdr(serialize_message(msg))) == bits(k)


def test_bytes_that_are_not_such_a_share_give_none_or_what_rclpy_reads():
    """Cut, extended, re-encoded or random bytes: None, or (where the layout still holds) exactly
    what rclpy's deserialization reads from them."""
    rng = random.Random(11)
    good = conv.knowledge_to_cdr(random_share(rng, 30), STEP_NS)
    assert conv.knowledge_from_cdr(good[:-1]) is None
    assert conv.knowledge_from_cdr(good + b'\0' * 8) is None
    assert conv.knowledge_from_cdr(b'\x01\x00' + good[2:]) is None        # big-endian CDR
    assert conv.knowledge_from_cdr(b'') is None
    assert conv.knowledge_from_cdr(good[:20]) is None
    bad_frame = bytearray(good)
    bad_frame[16] = 0xff                                                      # frame id not UTF-8
    assert conv.knowledge_from_cdr(bytes(bad_frame)) is None
    huge = bytearray(good)
    struct.pack_into('<I', huge, 76, 10 ** 9)                                 # a cell count beyond the bytes
    assert conv.knowledge_from_cdr(bytes(huge)) is None
    for _ in range(300):
        data = bytearray(good)
        for _ in range(rng.randrange(1, 4)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        ours = conv.knowledge_from_cdr(bytes(data))
        if ours is None:
            continue
        theirs = conv.knowledge_from_msg(deserialize_message(bytes(data), m.KnowledgeShare))
        assert bits(ours) == bits(theirs)
