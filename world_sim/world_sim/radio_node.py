"""The `radio` node: carries peer messages from robots' outboxes to the inboxes of robots in range.

It runs in the world's process (world_process.main) because routing needs the true positions of the
robots at the step a message was sent, which only the world has. What it decides is the pure
radio's (radio.Radio) and the world's swarm step (swarm_step.SwarmStep); this node reads outbox
topics, admits each message by the rule the in-process engine applies too (PeerAdmission) and
hands it to the world node, and publishes the deliveries of each step on
/robot_<i>/inbox/{knowledge,help} and /radio/stats.
"""
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from caepso_msgs import msg as msgs

from caepso_common import conversions
from caepso_common.protocol import KnowledgeShare
from caepso_common.qos import LATCHED_QOS, PEER_QOS, peer_writer_qos

from .core.peer_gate import PeerAdmission
from .log_limit import warn_limited


def _as_is(message):
    return message


class RadioNode(Node):
    """The radio's topics (see the module docstring) for the robots of config; step_ns is the sim
    time of a step, deliver(robot_id, message) hands an admitted message to the world node, and run
    is the run under way (a WorldRun, set by the world node for each run)."""

    def __init__(self, config, step_ns, deliver, **kwargs):
        super().__init__('radio', **kwargs)
        self.step_ns, self.deliver = step_ns, deliver
        self.run = None
        self.robots = config.robots
        # both engines' rule on peer messages (positions and cells are checked against the map)
        self.admission = PeerAdmission(self.robots, config.size, config.grid)
        self.pub_inbox_knowledge, self.pub_inbox_help = {}, {}
        self.sub_outbox_knowledge, self.sub_outbox_help = {}, {}
        inbox_qos = peer_writer_qos(self.robots)
        for i in range(config.robots):
            ns = f'/robot_{i}'
            self.pub_inbox_knowledge[i] = self.create_publisher(msgs.KnowledgeShare, f'{ns}/inbox/knowledge',
                                                                inbox_qos)
            self.pub_inbox_help[i] = self.create_publisher(msgs.Help, f'{ns}/inbox/help', inbox_qos)
            self.sub_outbox_knowledge[i] = self.create_subscription(
                msgs.KnowledgeShare, f'{ns}/outbox/knowledge',
                lambda data, i=i: self._on_knowledge_raw(i, data), PEER_QOS, raw=True)
            self.sub_outbox_help[i] = self.create_subscription(
                msgs.Help, f'{ns}/outbox/help',
                lambda msg, i=i: self._on_outbox(i, msg, conversions.help_from_msg), PEER_QOS)
        self.pub_stats = self.create_publisher(msgs.RadioStats, '/radio/stats', LATCHED_QOS)

    def robot_matched(self, robot_id):
        """Whether robot robot_id's inbox readers and outbox writers are matched with this node."""
        i = robot_id
        return (self.pub_inbox_knowledge[i].get_subscription_count() > 0
                and self.pub_inbox_help[i].get_subscription_count() > 0
                and self.sub_outbox_knowledge[i].get_publisher_count() > 0
                and self.sub_outbox_help[i].get_publisher_count() > 0)

    def _on_knowledge_raw(self, robot_id, data):
        """As the world node's commands (command_reader.read_command_bytes): another robot's sender
        id or a past step is refused from the first bytes (a flood's KnowledgeShare of 70 cells
        takes about 1 ms to deserialize)."""
        run = self.run
        if run.running and run.mode == 'lockstep':
            head = conversions.peek_after_header(data, '<IIi')
            if head is not None:
                step, _, sender = head
                if 0 <= sender < self.robots and sender != robot_id:
                    run.radio.reject('spoofed')
                    warn_limited(self, f'message on /robot_{robot_id}/outbox claims sender {sender}: rejected')
                    return
                if sender == robot_id and step < run.world.step:
                    run.radio.reject('stale')
                    return
        # read with numpy (conversions.knowledge_from_cdr: a large share costs a tenth of
        # rclpy's take); anything it does not recognise takes rclpy's path, as before
        message = conversions.knowledge_from_cdr(data)
        if message is not None:
            self._on_outbox(robot_id, message, _as_is)
            return
        try:
            msg = deserialize_message(data, msgs.KnowledgeShare)
        except Exception as e:  # never die on a peer's message
            self.run.radio.reject('malformed')
            warn_limited(self, f'message on /robot_{robot_id}/outbox dropped: unreadable ({type(e).__name__})')
            return
        self._on_outbox(robot_id, msg, conversions.knowledge_from_msg)

    def _on_outbox(self, robot_id, msg, convert):
        try:
            message = convert(msg)
        except Exception as e:  # never die on a peer's message
            self.run.radio.reject('malformed')
            warn_limited(self, f'message on /robot_{robot_id}/outbox dropped: unreadable ({e})')
            return
        refused = self.admission.admit(robot_id, message)
        if refused is not None:
            self.run.radio.reject(refused.kind)
            warn_limited(self, refused.text)
            return
        self.deliver(robot_id, message)

    def publish_inboxes(self, deliveries):
        """Publish the radio's deliveries of a step, each on its receiver's inbox topic."""
        step_ns = self.step_ns
        # the radio delivers one copy object to every receiver in range (Radio.route): it is
        # converted once, not once per receiver; a share goes as the CDR bytes rclpy would make
        # of it (conversions.knowledge_to_cdr), without a Python message per mask cell
        built = {}
        for i in sorted(deliveries):
            for message in deliveries[i]:
                share = isinstance(message, KnowledgeShare)
                msg = built.get(id(message))
                if msg is None:
                    msg = built[id(message)] = (conversions.knowledge_to_cdr(message, step_ns) if share
                                                else conversions.help_to_msg(message, step_ns))
                (self.pub_inbox_knowledge if share else self.pub_inbox_help)[i].publish(msg)

    def publish_stats(self, step):
        """Publish the radio's counters (latched /radio/stats)."""
        self.pub_stats.publish(conversions.radio_stats_to_msg(self.run.radio.counters, step, self.step_ns))
