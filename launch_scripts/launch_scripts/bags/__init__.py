"""Bags of a swarm: `caepso record` writes one, `caepso report BAG` reads one offline, `caepso play
BAG` publishes one again.

  caepso record -o BAG [--topics REGEX] [--duration S] [--drain S]
  caepso report BAG [--out DIR]
  caepso play BAG ...

One module per job:
  types      rosbags' Jazzy types plus caepso_msgs; the QoS offered and subscribed with
  writer     bag_writer: a rosbag2 bag as rosbag2 Jazzy writes it
  recorder   the recorder node and record (`caepso record`)
  mcap       McapScan, the checked scan of an MCAP file, its limits and BagError
  reader     open_bag, read_metadata, Bag, is_bag (for report and play)
  report     read_bag, report (`caepso report BAG`)
  play       `caepso play BAG` (its own docstring)

`record` is what `ros2 bag record -e REGEX -o BAG` does on a machine with ROS 2 Jazzy from apt,
for machines without rosbag2 (the PyPI setup): a standard rosbag2 bag (metadata.yaml version 9,
one MCAP file) written with rosbags from the raw serialized messages (rclpy subscriptions with
raw=True, nothing is decoded or re-encoded). It polls the graph for topics matching REGEX (default
launch_scripts.swarm.swarm_topics(): every topic of a swarm) and subscribes each one, once it has
a publisher, with a QoS compatible with what its publishers offer: reliable and transient local
when they all are, so the latched /world/description and /world/ground_truth published before
the recorder started are in the bag. Each topic's offered QoS is stored in the bag (as
`ros2 bag record` stores it), so `ros2 bag play` republishes latched topics latched. Messages are
stamped with the wall time they were received (the default of `ros2 bag record`); their headers
carry the sim time of their step. It stops on Ctrl-C / SIGTERM, after --duration seconds, or
--drain seconds (for the last messages) after the run is FINISHED, and always closes the bag
properly (metadata.yaml is written last). FINISHED means what the monitor believes
(summary_from_messages: a FINISHED status confirmed by the ground truth of its step, the world's
end rule, nothing later), never one status message, which anyone on the domain can publish. The
bag is what rosbag2 Jazzy writes (bag_writer): type hashes and offered QoS in the MCAP channels,
`ros_distro: jazzy`, chunk CRCs.

What a bag holds depends on the QoS the swarm offers, as with `ros2 bag record`: the latched
world topics (depth 1) and /world/events (depth 1000) reach a recorder that subscribes late, so
the summary and the event log of a run are complete; the per-robot lockstep topics keep only 10
messages, so a recorder that subscribes late or falls behind (all cores busy with the swarm) misses
some observations; the report then takes those positions from the robots' paths where they have
them.

`report` opens a bag with reader.open_bag (every check of metadata.yaml and of each MCAP record first: a
missing, damaged or foreign bag is one BagError line, exit 2; a file cut before its footer is read
up to its last whole record and said to be truncated; a bag without metadata.yaml, as a killed
recorder leaves it, is rebuilt from its MCAP file and said to be), reads its messages by the same
checked scan, one chunk at a time, and decodes them with rosbags' types from the bag's own schemas
(no ROS running; a swarm topic's schema must be this workspace's definition), exits 0 for a
finished run and 1 (`partial:`) for a bag without one, and writes into DIR (default BAG/report):
  summary.json       the keys of the run's summary.json that topics carry (summary_from_messages)
  events.jsonl       the run's event log, line for line as the world writes it
  trajectories.npz   positions[step, robot, 2] from /robot_<i>/observation, for steps without a
                     recorded observation from the robot's latched /robot_<i>/path (a pose every
                     path_period steps), NaN where neither has one; robot_ids, robot_types,
                     obstacles, survivors, like the run's own
  trajectories.png   the trajectory figure (launch_scripts.plots), gaps drawn as straight lines
"""
