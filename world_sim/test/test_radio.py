"""The simulated radio (world_sim.core.radio): range, loss, delay, sender and step checks, inbox order,
counters and the radio events."""
from dataclasses import replace

import pytest
from hypothesis import given, settings, strategies as st

from caepso_common import protocol
from world_sim.core.config import WorldConfig
from world_sim.core.radio import Radio


def ks(step, sender, seq=0, expertness=1.0):
    return protocol.KnowledgeShare(step, sender, seq, expertness, 0.0, 0.0, 0.0)


def help_msg(step, sender, seq=0, kind=protocol.HELP_REQUEST, origin=None, request_seq=0,
             helper=-1, hops=0):
    return protocol.Help(step, kind, sender, seq, sender if origin is None else origin,
                         request_seq, helper, 1, 1, 30.0, 30.0, -1, 9000, hops)


def radio(**kw):
    return Radio(WorldConfig(**kw))


LINE = {0: (0.0, 0.0), 1: (100.0, 0.0), 2: (101.0, 0.0), 3: (60.0, 80.0)}   # 3 is 100 from 0


def test_range_boundary_and_not_to_self():
    r = radio()
    assert r.route(5, [(0, ks(5, 0))], LINE) == [
        protocol.Event(5, 'knowledge_share', 0, 2, 0.0, 0.0)]
    assert r.inbox_count(1, 6) == 1 and r.inbox_count(3, 6) == 1     # exactly 100.0 px
    assert r.inbox_count(2, 6) == 0                                  # R_c + 1 px
    assert r.inbox_count(0, 6) == 0                                  # never to the sender
    assert r.counters['out_of_range'] == 1
    got = r.deliveries(6)
    assert sorted(got) == [1, 3]
    m = got[1][0]
    assert m.delivery_step == 6 and m.sender_id == 0 and m.step == 5
    assert r.counters['delivered'] == 2 and r.deliveries(6) == {}
    assert r.pending() == 0


def test_delivered_copy_is_a_new_instance_with_delivery_step():
    r = radio()
    msg = ks(0, 0)
    r.route(0, [(0, msg)], LINE)
    copy = r.deliveries(1)[1][0]
    assert copy is not msg and msg.delivery_step == 0 and copy.delivery_step == 1
    assert copy == protocol.KnowledgeShare(0, 0, 0, 1.0, 0.0, 0.0, 0.0, (), 1)


def test_spoofed_sender_rejected_and_counted():
    r = radio()
    r.route(3, [(1, ks(3, 0))], LINE)          # robot 1's outbox claims to be robot 0
    assert r.counters['rejected_spoofed'] == 1 and r.pending() == 0
    assert r.deliveries(4) == {}


def test_stale_step_rejected_and_counted():
    r = radio()
    r.route(3, [(0, ks(2, 0)), (0, ks(4, 0, seq=1))], LINE)
    assert r.counters['rejected_stale'] == 2 and r.pending() == 0


def test_reject_counts_reasons_from_validation():
    r = radio()
    r.reject('malformed')
    r.reject('malformed')
    r.reject('spoofed')
    assert (r.counters['rejected_malformed'], r.counters['rejected_spoofed']) == (2, 1)
    with pytest.raises(ValueError):
        r.reject('rude')
    r.route(0, [(0, 'not a message'), (7, ks(0, 7))], LINE)    # unknown type; unknown sender
    assert r.counters['rejected_malformed'] == 4


def test_loss_one_drops_everything_and_counts():
    r = radio(radio_loss=1.0)
    ev = r.route(0, [(0, ks(0, 0)), (1, ks(0, 1))], LINE)
    assert r.pending() == 0
    # in range: 0 -> {1, 3}; 1 -> {0, 2, 3} (3 is 89.4 px from 1): every copy lost
    assert r.counters['lost'] == 2 + 3 and r.counters['out_of_range'] == 1
    assert [e.other_id for e in ev] == [0, 0]


def test_loss_deterministic_for_a_seed():
    pos = {i: (float(10 * i), 0.0) for i in range(6)}

    def trial(seed):
        r = radio(seed=seed, robots=6, radio_loss=0.5)
        out = []
        for step in range(20):
            r.route(step, [(i, ks(step, i)) for i in range(6)], pos)
            got = r.deliveries(step + 1)
            out.append(tuple((k, tuple(m.sender_id for m in v)) for k, v in sorted(got.items())))
        return out, dict(r.counters)
    a, b, c = trial(3), trial(3), trial(4)
    assert a == b
    assert a != c
    n = 20 * 6 * 5
    assert a[1]['lost'] + a[1]['delivered'] == n and 0.35 * n < a[1]['lost'] < 0.65 * n


def test_loss_draws_follow_sender_seq_receiver_order_not_submit_order():
    pos = {i: (float(i), 0.0) for i in range(4)}
    msgs = [(i, ks(0, i, seq=k)) for i in range(4) for k in range(3)]
    a, b = radio(seed=8, robots=4, radio_loss=0.5), radio(seed=8, robots=4, radio_loss=0.5)
    a.route(0, msgs, pos)
    b.route(0, list(reversed(msgs)), pos)
    da, db = a.deliveries(1), b.deliveries(1)
    assert da == db and sum(len(v) for v in da.values()) > 0


def test_delay_two_delivers_at_t_plus_3():
    r = radio(radio_delay=2)
    r.route(10, [(0, ks(10, 0))], LINE)
    for s in (11, 12):
        assert r.inbox_count(1, s) == 0 and r.deliveries(s) == {}
    assert r.inbox_count(1, 13) == 1
    assert r.deliveries(13)[1][0].delivery_step == 13


def test_deliveries_sorted_by_inbox_key_regardless_of_submit_order():
    r = radio(robots=4)
    pos = {i: (float(i), 0.0) for i in range(4)}
    msgs = [(2, help_msg(0, 2, seq=1)), (3, ks(0, 3)), (2, ks(0, 2, seq=0)),
            (1, help_msg(0, 1, seq=0)), (3, help_msg(0, 3, seq=1))]
    r.route(0, msgs, pos)
    got = r.deliveries(1)[0]
    keys = [protocol.inbox_key(m) for m in got]
    assert keys == sorted(keys)
    # knowledge shares first, then help, each by sender then seq
    assert [(type(m).__name__, m.sender_id, m.seq) for m in got] == [
        ('KnowledgeShare', 2, 0), ('KnowledgeShare', 3, 0),
        ('Help', 1, 0), ('Help', 2, 1), ('Help', 3, 1)]


@settings(max_examples=50, deadline=None)
@given(st.permutations(list(range(8))))
def test_inbox_order_is_independent_of_submit_order(perm):
    pos = {i: (float(i), 0.0) for i in range(4)}
    msgs = [(i % 4, (ks if i < 4 else help_msg)(0, i % 4, seq=i // 4)) for i in range(8)]
    ref = radio(robots=4)
    ref.route(0, msgs, pos)
    r = radio(robots=4)
    r.route(0, [msgs[k] for k in perm], pos)
    assert r.deliveries(1) == ref.deliveries(1)


def test_help_events_first_request_and_acks():
    r = radio()
    ev = r.route(0, [(0, help_msg(0, 0, seq=0, request_seq=4))], LINE)
    assert [(e.kind, e.robot_id, e.other_id) for e in ev] == [('help_request', 0, 4)]
    # the origin repeating it and a robot forwarding it are not new requests
    ev = r.route(1, [(0, help_msg(1, 0, request_seq=4)),
                     (1, help_msg(1, 1, origin=0, request_seq=4, hops=1))], LINE)
    assert ev == []
    ack = help_msg(2, 3, kind=protocol.HELP_ACK, origin=0, request_seq=4, helper=3)
    ev = r.route(2, [(3, ack)], LINE)
    assert [(e.kind, e.robot_id, e.other_id, e.step) for e in ev] == [('help_ack', 0, 3, 2)]
    assert r.route(3, [(3, replace(ack, step=3))], LINE) == []   # the same ack again


def test_counts_and_expired_copies():
    r = radio()
    r.route(0, [(0, ks(0, 0))], LINE)
    r.deliveries(5)                         # step 1 was never asked for
    assert r.counters['expired'] == 2 and r.counters['delivered'] == 0
    assert r.counters['sent'] == 1
