"""A run split across hosts (issue #18): which nodes run where, and what both sides must agree on.

ROS-free: the roles of a side, the hash of what it runs, and the clock
offset of the other side from an exchange of pings (as NTP computes it).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

from refmrac_ros.errors import ConfigError

#: The nodes of a one-follower run, in the order --roles names them.
ROLES = ("leader", "follower", "controller", "recorder")
#: Keys of a node's parameters that differ between the sides of one run without changing what it runs.
LOCAL_KEYS = ("output", "metadata", "start_topic", "rt_priority", "orchestrated", "wait_for_start", "run_id",
              "scenario_hash")


def parse_roles(text: str | None, record: bool) -> tuple[str, ...]:
    """The roles of this side from ``--roles`` (``None``: every one, as on one host), in ROLES order."""
    every = tuple(r for r in ROLES if record or r != "recorder")
    if text is None:
        return every
    names = [r.strip() for r in text.split(",") if r.strip()]
    bad = [r for r in names if r not in ROLES]
    if bad or not names:
        raise ConfigError("--roles", f"must be a comma-separated subset of {','.join(ROLES)}, got {text!r:.60}")
    if "recorder" in names and not record:
        raise ConfigError("--roles", "recorder with --no-record: leave one of them out")
    if len(set(names)) != len(names):
        raise ConfigError("--roles", f"names a role twice: {text!r:.60}")
    return tuple(r for r in ROLES if r in names)


def side_name(roles: tuple[str, ...]) -> str:
    """The side's name: its roles joined (``leader``, ``follower_controller_recorder``)."""
    return "_".join(roles)


def scenario_hash(params: dict) -> str:
    """A hash of what the run's nodes run (their parameters, less the keys that are each side's own).

    Both sides render the same params file from the same scenario, clock and overrides, so a
    different hash means a different scenario, clock, rate or duration on the other side.
    """
    keep = {name: {k: v for k, v in p["ros__parameters"].items() if k not in LOCAL_KEYS}
            for name, p in sorted(params.items()) if name != "recorder"}
    return hashlib.sha256(json.dumps(keep, sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class ClockEstimate:
    """The other side's clock minus this one's, from the ping with the shortest round trip.

    ``offset_ns`` as NTP computes it, ``((t2 - t1) + (t3 - t4)) / 2``; its error is at most half
    the difference of the two one-way delays. ``one_way_ns`` is half that round trip.
    """

    offset_ns: int
    one_way_ns: int
    round_trip_ns: int
    pings: int


def clock_estimate(samples: list[tuple[int, int, int, int]]) -> ClockEstimate:
    """From ``(t1, t2, t3, t4)`` of each ping: sent and received back here (t1, t4, this clock), received
    and answered there (t2, t3, the other clock).
    """
    if not samples:
        raise ValueError("no ping came back")
    best = min(samples, key=lambda s: (s[3] - s[0]) - (s[2] - s[1]))
    t1, t2, t3, t4 = best
    rtt = (t4 - t1) - (t3 - t2)
    return ClockEstimate(((t2 - t1) + (t3 - t4)) // 2, rtt // 2, rtt, len(samples))


#: The words of /refmrac/peer and /refmrac/ping, each with its fields and their kinds (``int``, ``str``, ``roles``).
PEER_KINDS = {"hello": {}, "go": {"start_ns": "int", "offset_ns": "int", "one_way_ns": "int"},
              "done": {"samples": "int"}, "abort": {"why": "str"}, "refuse": {"why": "str"}}
PING_KINDS = {"beat": {}, "ping": {"seq": "int", "t1": "int"},
              "pong": {"to": "str", "seq": "int", "t1": "int", "t2": "int", "t3": "int"}}
_COMMON = {"peer": {"run_id": "str", "side": "str", "nonce": "str", "roles": "roles", "hash": "str", "host": "str"},
           "ping": {"run_id": "str", "side": "str", "nonce": "str"}}
#: Bounds of a word's fields: text length, integer magnitude (ns: 300 years), bytes of a whole word.
MAX_TEXT = 2000
MAX_INT = 10**19
MAX_WORD = 16_384


def read_word(data, topic: str) -> tuple[dict | None, str]:
    """``(word, "")`` for a well-formed ``/refmrac/peer`` (``topic="peer"``) or ``/refmrac/ping`` word, else
    ``(None, why)``: JSON text of at most 16 kB, then :func:`check_word`.
    """
    if not isinstance(data, str) or len(data) > MAX_WORD:
        return None, "not text of at most 16 kB"
    try:
        d = json.loads(data)
    except ValueError:
        return None, "not JSON"
    why = check_word(d, topic)
    return (None, why) if why else (d, "")


def check_word(d, topic: str) -> str:
    """Why the parsed word ``d`` is not well formed ("" if it is): every field present, of its kind and within
    its bounds, and no other.

    Whoever knows the run id can still say well-formed words (docs/hosts.md): this only keeps a malformed
    word from crashing a side or from being taken for what it is not.
    """
    if not isinstance(d, dict):
        return "not a JSON object"
    kinds = PEER_KINDS if topic == "peer" else PING_KINDS
    kind = d.get("kind")
    if kind not in kinds:
        return f"unknown kind {str(kind)[:20]!r}"
    fields = dict(_COMMON[topic], **kinds[kind])
    extra = set(d) - set(fields) - {"kind"}
    if extra:
        return f"unknown field {sorted(extra)[0][:20]!r}"
    for name, what in fields.items():
        v = d.get(name)
        if what == "int":
            ok = isinstance(v, int) and not isinstance(v, bool) and abs(v) <= MAX_INT
        elif what == "str":
            ok = isinstance(v, str) and len(v) <= MAX_TEXT
        else:
            ok = isinstance(v, list) and len(v) <= len(ROLES) and all(r in ROLES for r in v)
        if not ok:
            return f"field {name!r} missing or not a valid {what}"
    return ""
