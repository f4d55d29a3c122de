"""PeerGate gives check_peer's verdict on every share, including the fast path that checks only the
cells a sender's share replaced since its last one that passed; PeerAdmission, both engines' rule
on peer messages, names a refused message malformed or spoofed as the radio counts it."""
from caepso_common import validation
from caepso_common.protocol import KnowledgeShare, MaskCell

from world_sim.core.peer_gate import PeerAdmission, PeerGate


def share(cells, sender=1):
    return KnowledgeShare(10, sender, 1, 0.5, 10.0, 10.0, 1.0, tuple(cells))


def test_same_length_shares_get_check_peers_verdict():
    base = [MaskCell(i, 1.0, 2) for i in range(5)]
    gate = PeerGate(5, 500, 25)
    assert gate.check(share(base)) is None
    cases = [
        base[:2] + [MaskCell(2, 0.5, 2)] + base[3:],       # a cell replaced at its place: passes
        base[:2] + [MaskCell(3, 0.5, 2)] + base[3:],       # replacing cell repeats index 3
        base[:4] + [MaskCell(4, -1.0, 2)],                 # negative value
        base[:4] + [MaskCell(4, float('nan'), 2)],         # not finite
        base[:4] + [MaskCell(4, 1.0, 99)],                 # unknown flag
        base[:4] + [MaskCell(625, 1.0, 2)],                # index off the grid
        base[:4] + [MaskCell(True, 1.0, 2)],               # not a plain cell (bool index)
        list(reversed(base)),                              # same cells, other places
        base,                                              # the tuple passed before
    ]
    for cells in cases:
        for prev_ok in (True, False):
            gate = PeerGate(5, 500, 25)
            assert gate.check(share(base)) is None
            if not prev_ok:
                gate.check(share(cases[1]))                # a rejected share in between
            msg = share(cells)
            assert gate.check(msg) == validation.check_peer(msg, 5, 500, 25), cells
    # another sender's last tuple is not this sender's
    gate = PeerGate(5, 500, 25)
    assert gate.check(share(base, sender=2)) is None
    msg = share(cases[1], sender=3)
    assert gate.check(msg) == validation.check_peer(msg, 5, 500, 25) is not None


def test_admission_says_malformed_before_spoofed():
    admission = PeerAdmission(5, 500, 25)
    good = [MaskCell(i, 1.0, 2) for i in range(5)]
    bad = good[:4] + [MaskCell(4, -1.0, 2)]
    assert admission.admit(1, share(good, sender=1)) is None
    spoofed = admission.admit(1, share(good, sender=2))
    assert spoofed.kind == 'spoofed' and spoofed.text == 'message on /robot_1/outbox claims sender 2: rejected'
    # refused by check_peer: malformed, whichever sender it names
    for sender in (1, 2, 7):
        refused = admission.admit(1, share(bad, sender=sender))
        why = validation.check_peer(share(bad, sender=sender), 5, 500, 25)
        assert refused == ('malformed', f'message on /robot_1/outbox dropped: {why}'), sender
    assert admission.admit(1, object()).kind == 'malformed'    # not a peer message at all
