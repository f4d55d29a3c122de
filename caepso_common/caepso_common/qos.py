"""The QoS of every swarm topic, in one place: a writer and its readers take the same profile.

Chosen on purpose (docs/INTERFACES.md "Topics" lists them per topic):
  LOCKSTEP_QOS  observations and commands: reliable, transient local, 10 deep
  PEER_QOS      peer messages (knowledge shares, help): reliable, transient local, 1000 deep
                readers; writers keep peer_writer_qos()
  LATCHED_QOS   what a late subscriber must still get (description, truth, status, maps): depth 1
  STREAM_QOS    /clock and the person-facing streams: reliable, volatile
  JOIN_WRITER_QOS  a robot's join writer: STREAM_QOS keeping its latest join or leave only
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# Per-robot lockstep topics: reliable, and transient local so that a subscriber matched a moment
# after the publish (discovery is not instantaneous) still gets the message of the current step.
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Peer messages: several per step per robot; a deep reliable history so none is dropped.
PEER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
# What a peer-message *writer* keeps (the radio's inboxes, a robot's outbox): in lockstep a writer
# publishes a step's messages only after its readers took the previous step's, so its history
# needs one or two steps of traffic, not 1000. Bounded writer histories keep a long run's memory
# flat: with 1000 the world's grew by some 80 MB over 20,000 steps as the shares grew (bench_scale).
# Depth is not part of QoS matching: readers (PEER_QOS, 1000) match these writers unchanged.
PEER_WRITER_DEPTH = 64


def peer_writer_qos(robots=0):
    """PEER_QOS for a writer: PEER_WRITER_DEPTH, or 4 per robot for a radio inbox of a large swarm
    (an honest robot sends at most 2 messages a step, so one inbox takes at most 2 per peer)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(PEER_WRITER_DEPTH, 4 * robots),
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


# Latest-value topics: a subscriber that comes late (a tool, a recorder) gets the current one.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

# Streams: every message to whoever is subscribed now; nothing kept for a late one.
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)

# A robot's join writer keeps its latest message only (a join says the same each time; a leave
# supersedes it). Fast DDS attaches a heartbeat to a sample only when the writer's history is full;
# otherwise the reader acknowledges at the next periodic heartbeat, 3 s by default. With depth 1
# the history is full from the first sample, so a leave is acknowledged in milliseconds, and a
# leaving robot's wait_for_all_acked returns then instead of at its timeout (1 s at the end of
# every run before). Readers keep STREAM_QOS: depth is not part of QoS matching.
JOIN_WRITER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
