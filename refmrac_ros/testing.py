"""Deprecated alias of :mod:`refmrac_ros.ros.testing` (the test helpers live with the other rclpy code).

``from refmrac_ros.testing import Probe`` keeps working and warns once;
import from ``refmrac_ros.ros.testing`` instead.
"""

from __future__ import annotations

import warnings

from refmrac_ros.ros.testing import LossyRelay, Probe

__all__ = ["LossyRelay", "Probe"]

warnings.warn("refmrac_ros.testing moved to refmrac_ros.ros.testing", DeprecationWarning, stacklevel=2)
