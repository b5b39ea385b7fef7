"""The rclpy nodes: leader, follower, controller, recorder (one module each)."""

import refmrac_ros.threads  # noqa: F401  (before numpy: one BLAS thread)
