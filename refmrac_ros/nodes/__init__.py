"""The rclpy nodes: leader, follower, controller, recorder (one module each)."""
