"""refmrac_ros: model reference adaptive control of a follower tracking an unknown leader."""

__version__ = "0.1.0"
