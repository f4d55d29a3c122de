"""World simulator of the CAEPSO swarm: a pure model (no rclpy) and thin ROS nodes."""
