"""Stamps (nanoseconds to and from ``builtin_interfaces/Time``) and the nodes' ``/diagnostics`` statuses."""

from __future__ import annotations

import json

from builtin_interfaces.msg import Time

NS_PER_S = 1_000_000_000


def period_ns(rate: float) -> int:
    return int(round(NS_PER_S / rate))


def set_stamp(stamp: Time, ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec


def run_statuses(msg, run_id: str) -> tuple[dict[str, dict[str, str]], int]:
    """The ``refmrac/<node>`` statuses of run ``run_id`` in a ``DiagnosticArray``, and how many were another run's.

    Returns ``{node: {key: value, ..., "_message": message}}``; statuses of another run
    (a replayed log, a second run in the domain) are only counted, never taken.
    """
    ours: dict[str, dict[str, str]] = {}
    foreign = 0
    for st in msg.status:
        if st.name.startswith("refmrac/"):
            values = {kv.key: kv.value for kv in st.values}
            if values.get("run_id", "") != run_id:
                foreign += 1
                continue
            ours[st.name.split("/", 1)[1]] = values | {"_message": st.message}
    return ours, foreign


def lost_notice(run_id: str, namespaces: list[str]) -> str:
    """The orchestrator's ``/refmrac/lost`` text: the formation members (namespaces) whose nodes died."""
    return json.dumps({"run_id": run_id, "lost": sorted(namespaces)})


def lost_of(text: str, run_id: str) -> set[str] | None:
    """The namespaces a ``/refmrac/lost`` text names for run ``run_id`` (None: another run's, or not one)."""
    try:
        d = json.loads(text)
        if d.get("run_id") != run_id or not all(isinstance(n, str) for n in d["lost"]):
            return None
        return set(d["lost"])
    except (ValueError, TypeError, KeyError, AttributeError):
        return None
