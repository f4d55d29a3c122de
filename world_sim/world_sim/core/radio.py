"""The simulated radio between robots (SPEC 4.2 d, docs/DESIGN.md step 3). Pure: no ROS.

Robots never talk to each other directly: every peer message goes through the radio, which decides
who hears it (range R_c), whether a copy is lost, and when it arrives. Because it is the single
place that does this, the in-process engine and the ROS engine deliver exactly the same messages on
the same steps, whatever order DDS brings them in.

Rules:
- A message of step t from robot s reaches every OTHER robot r with |x_s(t) - x_r(t)| <= comm_range
  (100.0 px in range, 101 px not), positions taken before the move of step t.
- Each (message, receiver) copy in range is lost with probability radio_loss; the draws come from
  make_rng(seed, RADIO) in the order (sender_id, seq, receiver_id), and only when radio_loss > 0,
  so a lossless run draws nothing and a lossy one is reproducible.
- A kept copy is delivered for step t + 1 + radio_delay, with delivery_step set. All receivers of
  one message share one new frozen instance (dataclasses.replace): it is immutable, and a copy per
  receiver would cost a replace() per copy on the hot path for nothing.
- The radio checks what only it can check: the claimed sender_id must be the robot whose outbox the
  message came in on (else rejected_spoofed) and the message must be stamped with the current step
  (else rejected_stale). Field validation is caepso_common.validation's job; its verdicts are counted
  here through reject().
"""
from dataclasses import replace

from caepso_common import protocol
from caepso_common import rng as rng_mod

REJECT_REASONS = ('spoofed', 'malformed', 'stale')


class Radio:
    """Range filter, loss, delay and counters of peer messages. See the module docstring."""

    def __init__(self, config):
        self.config = config
        self._range2 = float(config.comm_range) ** 2
        self._loss = float(config.radio_loss)
        self._delay = int(config.radio_delay)
        self._rng = rng_mod.make_rng(config.seed, rng_mod.RADIO)
        self._queue = {}            # delivery_step -> {receiver_id: [messages]}
        self._requests_seen = set()  # (origin_id, request_seq)
        self._acks_seen = set()      # (origin_id, request_seq, helper_id)
        # sent: messages accepted for routing; delivered: copies handed out by deliveries();
        # expired: copies whose step was never asked for (a caller that skipped a step).
        self.counters = {'sent': 0, 'delivered': 0, 'out_of_range': 0, 'lost': 0,
                         'rejected_spoofed': 0, 'rejected_malformed': 0, 'rejected_stale': 0,
                         'expired': 0}

    def reject(self, reason):
        """Count a message refused before routing (reason in REJECT_REASONS)."""
        if reason not in REJECT_REASONS:
            raise ValueError(f'unknown reject reason {reason!r}: one of {", ".join(REJECT_REASONS)}')
        self.counters['rejected_' + reason] += 1

    def route(self, step, outbox, positions):
        """Queue the copies of the messages sent at `step`.

        outbox: iterable of (outbox_robot_id, message), message a KnowledgeShare or Help;
        positions: {robot_id: (x, y)} at `step` (world.positions() before the move).
        Returns the radio events of the step: help_request (first send by its origin; robot_id =
        origin, other_id = request_seq), help_ack (first sighting; robot_id = origin, other_id =
        helper), knowledge_share (robot_id = sender, other_id = copies kept).
        """
        accepted = []
        for n, (outbox_id, msg) in enumerate(outbox):
            if not isinstance(msg, (protocol.KnowledgeShare, protocol.Help)):
                self.reject('malformed')
            elif msg.sender_id != outbox_id:
                self.reject('spoofed')
            elif msg.step != step:
                self.reject('stale')
            elif msg.sender_id not in positions:
                self.reject('malformed')     # a sender the world does not know
            else:
                accepted.append((msg.sender_id, msg.seq, n, msg))
        accepted.sort(key=lambda m: m[:3])    # the loss draw order; n keeps duplicates stable
        receivers = sorted(positions)
        due = step + 1 + self._delay
        box = None
        events = []
        c = self.counters
        for sender, _, _, msg in accepted:
            c['sent'] += 1
            sx, sy = positions[sender]
            copy = None
            kept = 0
            for rid in receivers:
                if rid == sender:
                    continue
                rx, ry = positions[rid]
                if (rx - sx) ** 2 + (ry - sy) ** 2 > self._range2:
                    c['out_of_range'] += 1
                    continue
                if self._loss > 0.0 and self._rng.random() < self._loss:
                    c['lost'] += 1
                    continue
                if copy is None:
                    copy = replace(msg, delivery_step=due)
                if box is None:
                    box = self._queue.setdefault(due, {})
                box.setdefault(rid, []).append(copy)
                kept += 1
            ev = self._event(step, msg, kept, sx, sy)
            if ev is not None:
                events.append(ev)
        return events

    def _event(self, step, msg, kept, x, y):
        if isinstance(msg, protocol.KnowledgeShare):
            return protocol.Event(step, 'knowledge_share', msg.sender_id, kept, float(x), float(y))
        if msg.kind == protocol.HELP_REQUEST:
            key = (msg.origin_id, msg.request_seq)
            if msg.sender_id == msg.origin_id and key not in self._requests_seen:
                self._requests_seen.add(key)
                return protocol.Event(step, 'help_request', msg.origin_id, msg.request_seq,
                                      float(x), float(y))
        elif msg.kind == protocol.HELP_ACK:
            key = (msg.origin_id, msg.request_seq, msg.helper_id)
            if key not in self._acks_seen:
                self._acks_seen.add(key)
                return protocol.Event(step, 'help_ack', msg.origin_id, msg.helper_id,
                                      float(x), float(y))
        return None

    def inbox_count(self, robot_id, step):
        """Number of copies the radio will deliver to robot_id for `step`."""
        return len(self._queue.get(step, {}).get(robot_id, ()))

    def deliveries(self, step):
        """Pop the copies due at `step`: {robot_id: [messages sorted by protocol.inbox_key]}.
        Robots with nothing due are absent. Copies due at an earlier, never-asked step are
        dropped and counted as expired."""
        for old in [s for s in self._queue if s < step]:
            self.counters['expired'] += sum(len(v) for v in self._queue.pop(old).values())
        box = self._queue.pop(step, {})
        for rid, msgs in box.items():
            msgs.sort(key=protocol.inbox_key)
            self.counters['delivered'] += len(msgs)
        return box

    def pending(self):
        """Copies queued and not yet delivered (all steps)."""
        return sum(len(v) for box in self._queue.values() for v in box.values())
