"""Help requests (SPEC 4.2 e; DESIGN.md "Help protocol"): requests, acks, forwarding, helping.

A robot asks for help when it detects a survivor it cannot rescue (its type differs from the
robot's), once per survivor id unless it detects the survivor again help_resend or more steps after
its last request and that request is no longer open (answered or expired) [C]; or when the area it
exploits has an elimination time shorter than the time it needs to finish the area (survivor type
-1: any robot can help) [C]. The request is a broadcast Help REQUEST (origin, request_seq, area,
target, survivor type, deadline, hops 0), re-sent with the same request_seq every help_resend steps
until an ACK reaches the origin or the deadline passes (receivers drop duplicates, so a re-send
only reaches robots new in range).

A receiver that can rescue that type, is available and is not already helping ACKs (broadcast) and
heads to the target (behaviour HELP) until it is within the detection radius of it or the deadline
has passed. Otherwise it forwards the request with hops + 1 while the received hops <
help_max_hops. Available [C], by help_ack_on_evidence: on what the robot knows (default): it is not
rescuing a survivor of its own that it detects, and it can reach the target at vmax by the
deadline; or (the ablation, a literal reading of SPEC) it is not exploiting an area, which under
illusion noise nearly every robot is, since nearly every area looks positive. Requests are dropped
as duplicates by (origin, request_seq), and when past their deadline. A robot that forwarded a
request forwards the first ACK of it once, so the ACK travels the chain back; the origin stops
re-sending at the first ACK.

Deadline [C]: step + help_deadline, or sooner, step + the elimination time left in the survivor's
area when that is positive and shorter.
"""
from caepso_common.protocol import HELP_ACK, HELP_REQUEST


class _Request:
    __slots__ = ('seq', 'row', 'col', 'tx', 'ty', 'survivor_type', 'deadline', 'last_sent', 'acked')

    def __init__(self, seq, row, col, tx, ty, survivor_type, deadline, step):
        self.seq, self.row, self.col = seq, row, col
        self.tx, self.ty = tx, ty
        self.survivor_type = survivor_type
        self.deadline = deadline
        self.last_sent = step
        self.acked = False


class HelpManager:
    """The help state of one robot. Messages go to an Outbox (base.Outbox)."""

    def __init__(self, robot_id, params):
        self.robot_id = robot_id
        self.max_hops = int(params.help_max_hops)
        self.resend = int(params.help_resend)
        self.deadline = int(params.help_deadline)
        self.r2 = float(params.detection_radius) ** 2
        self.requests = []           # own open requests, in request_seq order
        self.next_seq = 0
        self._seen = set()           # (origin, request_seq) of requests heard (membership only)
        self._forwarded = {}         # (origin, request_seq) -> ack already forwarded
        self._acked_heard = set()    # (origin, request_seq) whose ack we handled
        self._survivor_asked = {}    # survivor id -> (step, request_seq) of the last request
        self.helping = None          # (origin, request_seq, tx, ty, deadline) while heading there
        self.requests_sent = 0
        self.acks_sent = 0
        self.forwards_sent = 0

    # -- own requests ------------------------------------------------------------------------
    def ask(self, step, row, col, tx, ty, survivor_type, elimination_left, out):
        """Broadcast a new request; returns its request_seq."""
        deadline = step + self.deadline
        if elimination_left > 0 and step + elimination_left < deadline:
            deadline = step + elimination_left
        seq = self.next_seq
        self.next_seq += 1
        self.requests.append(_Request(seq, row, col, tx, ty, survivor_type, deadline, step))
        out.help(HELP_REQUEST, self.robot_id, seq, -1, row, col, tx, ty, survivor_type, deadline, 0)
        self.requests_sent += 1
        return seq

    def ask_survivor(self, step, survivor_id, row, col, sx, sy, survivor_type, elimination_left, out):
        """Request help for a detected survivor we cannot rescue (once per id, see module doc)."""
        last = self._survivor_asked.get(survivor_id)
        if last is not None:
            step0, seq = last
            if step - step0 < self.resend:
                return None
            for r in self.requests:
                if r.seq == seq and not r.acked:
                    return None             # still open: tick() re-sends it
        seq = self.ask(step, row, col, sx, sy, survivor_type, elimination_left, out)
        self._survivor_asked[survivor_id] = (step, seq)
        return seq

    def tick(self, step, out):
        """Re-send unanswered requests every `resend` steps; drop answered or expired ones."""
        if not self.requests:
            return
        keep = []
        for r in self.requests:
            if r.acked or step > r.deadline:
                continue
            if step - r.last_sent >= self.resend:
                r.last_sent = step
                out.help(HELP_REQUEST, self.robot_id, r.seq, -1, r.row, r.col, r.tx, r.ty,
                         r.survivor_type, r.deadline, 0)
                self.requests_sent += 1
            keep.append(r)
        self.requests = keep

    # -- receiving ---------------------------------------------------------------------------
    def receive(self, msg, step, own_type, available, out, reach=None):
        """Handle one Help message (already checked). available: the robot may leave what it
        does; reach: (x, y, vmax) to acknowledge only a target reachable by its deadline."""
        me = self.robot_id
        key = (msg.origin_id, msg.request_seq)
        if msg.kind == HELP_REQUEST:
            if msg.origin_id == me or key in self._seen:
                return                          # our own request echoed, or a duplicate
            self._seen.add(key)
            if msg.deadline_step < step:
                return
            can = msg.survivor_type < 0 or msg.survivor_type == own_type
            if can and reach is not None:
                x, y, vmax = reach
                dist = ((msg.target_x - x) ** 2 + (msg.target_y - y) ** 2) ** 0.5
                can = dist <= vmax * (msg.deadline_step - step)
            if can and available and self.helping is None:
                out.help(HELP_ACK, msg.origin_id, msg.request_seq, me, msg.area_row, msg.area_col,
                         msg.target_x, msg.target_y, msg.survivor_type, msg.deadline_step, 0)
                self.acks_sent += 1
                self.helping = (msg.origin_id, msg.request_seq, msg.target_x, msg.target_y,
                                msg.deadline_step)
            elif msg.hops < self.max_hops:
                out.help(HELP_REQUEST, msg.origin_id, msg.request_seq, -1, msg.area_row,
                         msg.area_col, msg.target_x, msg.target_y, msg.survivor_type,
                         msg.deadline_step, msg.hops + 1)
                self.forwards_sent += 1
                self._forwarded[key] = False
        elif msg.kind == HELP_ACK:
            if msg.helper_id == me or key in self._acked_heard:
                return
            self._acked_heard.add(key)
            if msg.origin_id == me:
                for r in self.requests:
                    if r.seq == msg.request_seq:
                        r.acked = True
                return
            if self._forwarded.get(key) is False:
                self._forwarded[key] = True
                out.help(HELP_ACK, msg.origin_id, msg.request_seq, msg.helper_id, msg.area_row,
                         msg.area_col, msg.target_x, msg.target_y, msg.survivor_type,
                         msg.deadline_step, msg.hops + 1)
                self.forwards_sent += 1

    # -- helping -------------------------------------------------------------------------------
    def help_target(self, step, x, y):
        """(tx, ty) while this robot heads to a request it acknowledged, else None."""
        h = self.helping
        if h is None:
            return None
        tx, ty, deadline = h[2], h[3], h[4]
        if step > deadline or (tx - x) ** 2 + (ty - y) ** 2 <= self.r2:
            self.helping = None
            return None
        return tx, ty
