"""The recorder node's parameters, checked without ROS (and without the control maths).

Kept apart from :mod:`refmrac_ros.params` so that the recorder's process
imports neither the core nor numba: it starts in about a third of the time.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from refmrac_ros.errors import ConfigError
from refmrac_ros.validators import integer, number


@dataclass(frozen=True)
class RecorderSettings:
    """The recorder node's checked parameters."""

    output: str
    compression: str
    chunk_size: int
    flush_period: float
    discovery_period: float
    metadata: dict
    time_base: str = "receive"
    clock_topics: tuple[str, ...] = ("/clock",)


#: What the recorder's log times are: the wall clock at receipt, or the run's sim time (rosbag2 under use_sim_time).
TIME_BASES = ("receive", "sim")


def recorder_settings(p: dict, compressions) -> RecorderSettings:
    """``output``, ``compression`` (one of ``compressions``), ``chunk_size``, periods and ``metadata``."""
    out = p.get("output")
    if not isinstance(out, str) or not out:
        raise ConfigError("output", "parameter is required (path of the .mcap file)")
    comp = p.get("compression")
    if comp not in compressions:
        raise ConfigError("compression", f"must be one of {', '.join(compressions)}, got {comp!r:.40}")
    chunk = integer(p.get("chunk_size"), "chunk_size", 1024, 1 << 30, "2^30")
    flush = number(p.get("flush_period"), "flush_period", positive=True, hi=60.0)
    disc = number(p.get("discovery_period"), "discovery_period", positive=True, hi=60.0)
    try:
        meta = json.loads(p.get("metadata", "{}"))
        if not isinstance(meta, dict):
            raise ValueError
    except (TypeError, ValueError):
        raise ConfigError("metadata", "must be a JSON object") from None
    base = p.get("time_base", "receive")
    if base not in TIME_BASES:
        raise ConfigError("time_base", f"must be one of {', '.join(TIME_BASES)}, got {base!r:.40}")
    clocks = tuple(t for t in (p.get("clock_topics") or []) if t)
    if base == "sim" and not clocks:
        raise ConfigError("clock_topics", "time_base sim needs the run's clock topics (e.g. ['/clock'])")
    bad = next((t for t in clocks if not isinstance(t, str) or not t.startswith("/")), None)
    if bad is not None:
        raise ConfigError("clock_topics", f"must be absolute topic names like /clock, got {bad!r:.40}")
    return RecorderSettings(out, comp, chunk, flush, disc, meta, base, clocks)
