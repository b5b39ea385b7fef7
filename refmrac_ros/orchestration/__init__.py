"""What a run needs outside ROS: its domain id, its child processes, its summary.

ROS-free (no rclpy): :mod:`refmrac_ros.cli.run` drives these, and the
monitor that watches the run from inside ROS is :mod:`refmrac_ros.ros.monitor`.
"""
