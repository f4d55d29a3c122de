"""What the world, the robots and the tools share: the step protocol and its messages.

protocol     the dataclasses of one step (Observation, Command, KnowledgeShare, Help, ...)
packed_cells a share's mask cells read from its bytes, kept as arrays (PackedCells)
conversions  every caepso_msgs message to and from those dataclasses (and the CDR byte paths);
             the codes a .msg defines, read from the generated classes (msg_constants)
validation   the checks of anything another process sent (one line of reason, never raise)
qos          the QoS profiles of every swarm topic, chosen once for writer and reader
grid         the map's areas and the 5 x 5 perception window
rng          seeded generators, one per (run seed, stream, entity)
joinkey      the configuration key a robot joins with (what the world checks it against)
params       ROS parameters declared from a dataclass, with descriptors
entry        rclpy start-up and shutdown of a node's process (one clear line on bad parameters)
spin         the one spin-until-the-end loop of every executable, and its teardown
files        atomic writes: a reader sees the old file or the whole new one, never a partial one

No module here imports world_sim or caepso_ros: both depend on this package, neither on the
other (launch_scripts/test/test_import_graph.py keeps it so).
"""
