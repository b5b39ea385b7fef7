"""ROS 2 adapters: QoS, message conversion, the shared node base.

Everything that imports rclpy lives here and in :mod:`refmrac_ros.nodes`.
"""
