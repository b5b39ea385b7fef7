"""MCAP logs of runs: message definitions, writing, reading, recovery (ROS-free)."""
