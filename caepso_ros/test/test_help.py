"""Help protocol (SPEC 4.2 e, DESIGN.md): requests, acks, forwarding, duplicates, resends, helping."""
import pytest

from caepso_common.protocol import EXPLOIT, HELP, HELP_ACK, HELP_REQUEST, Help

from caepso_ros.core.base import Outbox
from caepso_ros.core.help import HelpManager
from caepso_ros.core.params import ControllerParams
from caepso_ros.core.registry import make_controller

from sim_helpers import ack, norm, obs, request, survivor, window

P = ControllerParams()


def manager(robot_id=1):
    return HelpManager(robot_id, P), Outbox(robot_id)


def test_a_request_is_broadcast_with_hops_0_and_a_deadline():
    help_manager, out = manager(0)
    out.reset(7)
    seq = help_manager.ask(7, 3, 4, 90.0, 70.0, 1, 0, out)
    (m,) = out.items
    assert isinstance(m, Help) and m.kind == HELP_REQUEST
    assert (m.step, m.sender_id, m.seq, m.origin_id, m.request_seq) == (7, 0, 0, 0, seq)
    assert (m.area_row, m.area_col, m.target_x, m.target_y, m.survivor_type) == (3, 4, 90.0, 70.0, 1)
    assert m.hops == 0 and m.helper_id == -1
    assert m.deadline_step == 7 + P.help_deadline
    out.reset(8)
    help_manager.ask(8, 3, 4, 90.0, 70.0, 1, 200, out)      # elimination in 200 steps: a sooner deadline
    assert out.items[0].deadline_step == 208


def test_a_capable_robot_that_is_not_exploiting_acknowledges_and_helps():
    help_manager, out = manager(1)
    out.reset(10)
    help_manager.receive(request(0, 5, step=9, survivor_type=0), 10, own_type=0, available=True, out=out)
    (m,) = out.items
    assert m.kind == HELP_ACK and m.origin_id == 0 and m.request_seq == 5 and m.helper_id == 1
    assert help_manager.help_target(10, 300.0, 300.0) == (100.0, 100.0)
    # within the detection radius: done
    assert help_manager.help_target(11, 103.0, 103.0) is None


@pytest.mark.parametrize('own_type,available', [(1, True), (0, False)])
def test_an_incapable_or_exploiting_robot_forwards_instead(own_type, available):
    help_manager, out = manager(1)
    out.reset(10)
    help_manager.receive(request(0, 5, hops=0, survivor_type=0), 10, own_type, available, out)
    (m,) = out.items
    assert m.kind == HELP_REQUEST and m.hops == 1 and m.sender_id == 1 and m.origin_id == 0
    assert help_manager.helping is None


def test_any_type_request_is_acknowledged_by_any_type():
    help_manager, out = manager(1)
    out.reset(10)
    help_manager.receive(request(0, 5, survivor_type=-1), 10, own_type=1, available=True, out=out)
    assert out.items[0].kind == HELP_ACK


def test_requests_are_not_forwarded_past_the_hop_limit():
    help_manager, out = manager(1)
    out.reset(10)
    help_manager.receive(request(0, 1, sender=2, hops=P.help_max_hops - 1), 10, 1, False, out)
    assert [m.hops for m in out.items] == [P.help_max_hops]
    out.reset(11)
    help_manager.receive(request(0, 2, sender=2, hops=P.help_max_hops), 11, 1, False, out)
    assert out.items == []


def test_duplicates_are_dropped_and_own_requests_ignored():
    help_manager, out = manager(1)
    out.reset(10)
    help_manager.receive(request(0, 1, sender=0), 10, 1, False, out)
    help_manager.receive(request(0, 1, sender=2, hops=1), 10, 1, False, out)   # same (origin, seq)
    assert len(out.items) == 1
    out.reset(11)
    help_manager.receive(request(1, 0, sender=2, hops=1), 11, 0, True, out)    # my own, echoed by a relay
    assert out.items == [] and help_manager.helping is None


def test_expired_requests_are_dropped():
    help_manager, out = manager(1)
    out.reset(50)
    help_manager.receive(request(0, 1, deadline=40), 50, 0, True, out)
    assert out.items == [] and help_manager.helping is None


def test_a_forwarder_forwards_the_first_ack_once():
    help_manager, out = manager(2)
    out.reset(10)
    help_manager.receive(request(0, 1, sender=0), 10, own_type=1, available=True, out=out)  # forwards
    out.reset(11)
    help_manager.receive(ack(0, 1, helper=3, sender=3), 11, 1, True, out)
    (m,) = out.items
    assert m.kind == HELP_ACK and m.helper_id == 3 and m.sender_id == 2 and m.hops == 1
    out.reset(12)
    help_manager.receive(ack(0, 1, helper=3, sender=4, hops=1), 12, 1, True, out)
    help_manager.receive(ack(0, 1, helper=4, sender=4), 12, 1, True, out)
    assert out.items == []


def test_a_robot_that_did_not_forward_does_not_relay_acks():
    help_manager, out = manager(2)
    out.reset(11)
    help_manager.receive(ack(0, 1, helper=3, sender=3), 11, 1, True, out)
    assert out.items == []


def test_origin_resends_until_the_first_ack_then_stops():
    help_manager, out = manager(0)
    out.reset(0)
    seq = help_manager.ask(0, 3, 4, 90.0, 70.0, 1, 0, out)
    sent = []
    for t in range(1, 3 * P.help_resend + 1):
        out.reset(t)
        if t == 2 * P.help_resend + 5:
            help_manager.receive(ack(0, seq, helper=3), t, 0, True, out)
        help_manager.tick(t, out)
        sent += [(t, m.request_seq) for m in out.items if m.kind == HELP_REQUEST]
    assert sent == [(P.help_resend, seq), (2 * P.help_resend, seq)]
    assert [r.seq for r in help_manager.requests if not r.acked] == []    # no request left open


def test_origin_stops_resending_after_the_deadline():
    help_manager, out = manager(0)
    out.reset(0)
    help_manager.ask(0, 3, 4, 90.0, 70.0, 1, 120, out)      # deadline 120
    n = 0
    for t in range(1, 400):
        out.reset(t)
        help_manager.tick(t, out)
        n += len(out.items)
    assert n == 2                                  # at 50 and 100 only


# ------------------------------------------------------------------------------- controllers
def test_heterogeneous_robot_asks_for_help_once_per_survivor():
    ctrl = make_controller('aepso', 0, P, 1)
    other = survivor(9, 253.0, 251.0, type=1)
    reqs = []
    for t in range(P.help_resend + 10):
        cmd = ctrl.step(obs(t, 250.5, 250.5, robot_type=0, credit=window(1.0), detections=(other,)), [])
        reqs += [m for m in cmd.outbox if isinstance(m, Help) and m.kind == HELP_REQUEST]
    # the first request, then its re-send (same request_seq), no second request for the same id
    assert [m.request_seq for m in reqs] == [0, 0]
    first = reqs[0]
    assert (first.target_x, first.target_y, first.survivor_type) == (253.0, 251.0, 1)
    assert (first.area_row, first.area_col) == (12, 12)
    assert first.step == 0 and first.sender_id == 0


def test_same_type_survivor_triggers_no_request():
    ctrl = make_controller('aepso', 0, P, 1)
    mine = survivor(9, 253.0, 251.0, type=0)
    cmd = ctrl.step(obs(0, 250.5, 250.5, robot_type=0, credit=window(1.0), detections=(mine,)), [])
    assert not [m for m in cmd.outbox if isinstance(m, Help)]


def test_a_helper_heads_to_the_target_until_within_detection_radius():
    ctrl = make_controller('aepso', 1, P, 1)
    x, y = 200.5, 100.5
    cmd = ctrl.step(obs(0, x, y, robot_id=1, credit=window(0.0)), [request(0, 0, target=(210.0, 100.5))])
    acks = [m for m in cmd.outbox if isinstance(m, Help) and m.kind == HELP_ACK]
    assert len(acks) == 1 and acks[0].helper_id == 1
    behaviours = []
    for t in range(1, 20):
        x += cmd.vx
        y += cmd.vy
        behaviours.append(cmd.behaviour)
        if cmd.behaviour == HELP:
            assert norm(cmd.vx, cmd.vy) == pytest.approx(P.vmax)
            assert cmd.vx > 0.99
        cmd = ctrl.step(obs(t, x, y, robot_id=1, credit=window(0.0)), [])
    # 9.5 px away: 4.5 steps to be within 5 px, then back to normal behaviour
    assert behaviours[:5] == [HELP] * 5
    assert HELP not in behaviours[6:]


def answers(params, deadline=1000, detections=()):
    """(kinds, hops) of the help messages an exploiting AEPSO robot sends on hearing a request."""
    ctrl = make_controller('aepso', 1, params, 1)
    cmd = ctrl.step(obs(0, 250.5, 250.5, robot_id=1, credit=window(1.0)), [])
    assert cmd.behaviour == EXPLOIT
    cmd = ctrl.step(obs(1, 250.5, 250.5, robot_id=1, credit=window(1.0), detections=detections),
                    [request(0, 0, target=(100.0, 100.0), step=0, deadline=deadline)])
    return [(m.kind, m.hops) for m in cmd.outbox if isinstance(m, Help)], cmd.behaviour


def test_an_exploiting_robot_that_can_reach_the_target_acknowledges():
    # SPEC 4.2 e [C]: the rule is on what the robot knows, not on the (inflated) area credit
    sent, behaviour = answers(P)
    assert sent == [(HELP_ACK, 0)] and behaviour == HELP


def test_a_robot_that_cannot_reach_the_target_by_the_deadline_or_is_rescuing_forwards():
    # 150 * sqrt(2) = 212 px to the target, 100 steps left at 1 px/step
    assert answers(P, deadline=101)[0] == [(HELP_REQUEST, 1)]
    own = survivor(9, 252.0, 252.0, type=0)     # a survivor of its own to rescue, detected now
    assert answers(P, detections=[own])[0] == [(HELP_REQUEST, 1)]


def test_the_first_versions_rule_an_exploiting_controller_forwards_instead_of_helping():
    # the ablation help_ack_on_evidence=false: "available" = not exploiting
    sent, behaviour = answers(ControllerParams(help_ack_on_evidence=False))
    assert sent == [(HELP_REQUEST, 1)] and behaviour == EXPLOIT


def test_hostile_help_messages_are_refused():
    ctrl = make_controller('aepso', 1, P, 1)
    bad = [request(1, 0, sender=1),                             # claims our own id
           request(0, 0, target=(100.0, 100.0), step=50)]       # from the future
    cmd = ctrl.step(obs(0, 250.5, 250.5, robot_id=1, credit=window(0.0)), bad)
    assert ctrl.rejected == 2
    assert not [m for m in cmd.outbox if isinstance(m, Help)]
