"""ROS-free numerical core: models, design, adaptive controllers, simulator.

Nothing in this subpackage imports rclpy or ROS messages.
"""
