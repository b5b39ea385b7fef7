"""QoS profiles as rosbag2 stores them (``offered_qos_profiles``) and reads them back."""

from __future__ import annotations

import yaml

#: rmw's "infinite" duration as rosbag2 writes it.
INFINITE = {"sec": 9223372036, "nsec": 854775807}


def _duration(d) -> dict:
    ns = getattr(d, "nanoseconds", None)
    if ns is None or ns <= 0 or ns >= 9223372036854775807:
        return dict(INFINITE)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def offered_qos_yaml(profiles) -> str:
    """YAML list of rclpy ``QoSProfile``s with rmw's integer enums, as rosbag2 writes it."""
    out = []
    for q in profiles:
        out.append({
            "history": int(q.history.value), "depth": int(q.depth),
            "reliability": int(q.reliability.value), "durability": int(q.durability.value),
            "deadline": _duration(q.deadline), "lifespan": _duration(q.lifespan),
            "liveliness": int(q.liveliness.value), "liveliness_lease_duration": _duration(q.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions),
        })
    return yaml.safe_dump(out, sort_keys=False).rstrip("\n")


def parse_offered(text: str) -> list[dict]:
    """The profiles of an ``offered_qos_profiles`` string (empty list if none)."""
    try:
        data = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return data if isinstance(data, list) else []
