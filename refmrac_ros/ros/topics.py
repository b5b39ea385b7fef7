"""The topic contract (documented in README.md): the QoS here, the names in :mod:`refmrac_ros.names`.

Every sample is a ``sensor_msgs/msg/JointState`` whose ``header.stamp`` is
the sample's time on the publishing node's ROS clock, ``name`` holds the
channel names and ``position`` their values (SI units, radians).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from refmrac_ros.names import (  # noqa: F401  (the topic contract, re-exported)
    CLOCK_TOPIC,
    DIAGNOSTICS_TOPIC,
    LOST_TOPIC,
    START_TOPIC,
    TRUTH_CHANNELS,
    follower_channels,
    join,
    leader_channels,
    sample_topics,
)

#: Depth of the sample topics; also bounds how far the leader runs ahead in sim mode.
SAMPLE_DEPTH = 10000

#: QoS of every sample topic: reliable, keep last 10000, transient local (a
#: subscriber that joins a moment late still gets the first samples).
SAMPLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SAMPLE_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: QoS of the orchestrator's start message and of /clock as paced by the leader.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /clock as published by the follower: deep enough that a recorder keeps every tick, and transient-local
#: like the samples, so that a recorder whose reader matches the writer after the first tick still logs it
#: (seen once under load: "/clock 1 of 1001" missing; the graph showed the recorder before the writer matched it).
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SAMPLE_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /clock as the leader paces on it: only the newest tick matters.
CLOCK_PACE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE)
