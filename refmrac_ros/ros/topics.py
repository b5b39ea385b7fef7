"""The topic contract (documented in README.md).

Every sample is a ``sensor_msgs/msg/JointState`` whose ``header.stamp`` is
the sample's time on the publishing node's ROS clock, ``name`` holds the
channel names and ``position`` their values (SI units, radians).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Depth of the sample topics; also bounds how far the leader runs ahead in sim mode.
SAMPLE_DEPTH = 100

#: QoS of every sample topic: reliable, keep last 100, transient local (a
#: subscriber that joins a moment late still gets the first samples).
SAMPLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SAMPLE_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: QoS of the orchestrator's start message and of /clock as paced by the leader.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE)

START_TOPIC = "/refmrac/start"
CLOCK_TOPIC = "/clock"
DIAGNOSTICS_TOPIC = "/diagnostics"


def join(ns: str, name: str) -> str:
    """``/leader`` + ``y_m`` -> ``/leader/y_m``."""
    return f"{ns.rstrip('/')}/{name}" if ns not in ("", "/") else f"/{name}"


def sample_topics(leader_ns="/leader", follower_ns="/follower", controller_ns="/controller") -> dict[str, str]:
    """Topic name of every signal."""
    return {
        "y_m": join(leader_ns, "y_m"),
        "u_m": join(leader_ns, "u_m"),
        "x_m": join(leader_ns, "x_m"),
        "y": join(follower_ns, "y"),
        "x": join(follower_ns, "x"),
        "u": join(controller_ns, "u"),
        "diagnostics": join(controller_ns, "diagnostics"),
    }
