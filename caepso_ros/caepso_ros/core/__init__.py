"""Pure controller core of the CAEPSO robots: no rclpy, testable without ROS."""
