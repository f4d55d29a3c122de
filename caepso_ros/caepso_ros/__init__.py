"""Robot side of the CAEPSO swarm: pure controllers (core) and the robot node."""
