"""Pure world model of the CAEPSO swarm: no rclpy, run by the in-process engine and the world node alike."""
