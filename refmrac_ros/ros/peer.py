"""The other side of a run split across hosts (issue #18), seen from this side's orchestrator node.

Two topics between the orchestrators, both JSON in ``std_msgs/String``:

- ``/refmrac/peer`` (latched, the newest message of each side): who this
  side is (run id, side name, roles, the hash of what it runs, host) and
  where it is (``hello``, then ``go`` with the start time, ``done``).
  Every message carries the hash, so a side that joins late still checks it.
- ``/refmrac/ping`` (reliable, not latched): pings and their answers for
  the clock offset (:func:`refmrac_ros.orchestration.roles.clock_estimate`),
  and a heartbeat every :data:`BEAT_S`, by which each side knows the other
  is there.
"""

from __future__ import annotations

import json
import socket
import time

from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from refmrac_ros.orchestration.roles import ClockEstimate, clock_estimate
from refmrac_ros.ros.topics import LATCHED_QOS

PEER_TOPIC = "/refmrac/peer"
PING_TOPIC = "/refmrac/ping"
#: Seconds between heartbeats; a side silent for :data:`LOST_AFTER_S` is lost.
BEAT_S = 0.25
LOST_AFTER_S = 3.0
#: Seconds between repeats of this side's newest /refmrac/peer message.
REPEAT_S = 1.0
_PING_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


class Peer:
    """Words between the two sides of a split run: what this side says, and what the other side said.

    Parameters
    ----------
    node : rclpy Node
        The orchestrator's node (spun by its caller).
    run_id, side, roles, scenario_hash : what this side is
    """

    def __init__(self, node, run_id: str, side: str, roles: tuple[str, ...], scenario_hash: str) -> None:
        self.node = node
        self.me = {"run_id": run_id, "side": side, "roles": list(roles), "hash": scenario_hash,
                   "host": socket.gethostname()}
        self.other: dict | None = None        # the other side's newest /refmrac/peer message
        self.heard: float | None = None       # monotonic time of the last word from the other side
        self.pongs: list[tuple[int, int, int, int]] = []
        self._seq = 0
        self._pub = node.create_publisher(String, PEER_TOPIC, LATCHED_QOS)
        self._ping = node.create_publisher(String, PING_TOPIC, _PING_QOS)
        node.create_subscription(String, PEER_TOPIC, self._on_peer, LATCHED_QOS)
        node.create_subscription(String, PING_TOPIC, self._on_ping, _PING_QOS)
        self._last_beat = 0.0
        self.say("hello")

    # -- words ------------------------------------------------------------------------
    def say(self, kind: str, **extra) -> None:
        self._said = String(data=json.dumps(dict(self.me, kind=kind, **extra)))
        self._said_at = time.monotonic()
        self._pub.publish(self._said)

    def _ours(self, data: str) -> dict | None:
        try:
            d = json.loads(data)
        except ValueError:
            return None
        if not isinstance(d, dict) or d.get("run_id") != self.me["run_id"] or d.get("side") == self.me["side"]:
            return None                       # another run's, or this side's own
        self.heard = time.monotonic()
        return d

    def _on_peer(self, msg) -> None:
        d = self._ours(msg.data)
        if d is not None:
            self.other = d

    def _on_ping(self, msg) -> None:
        now = time.time_ns()
        d = self._ours(msg.data)
        if d is None:
            return
        if d.get("kind") == "ping":
            self._send_ping("pong", to=d["side"], seq=d["seq"], t1=d["t1"], t2=now, t3=time.time_ns())
        elif d.get("kind") == "pong" and d.get("to") == self.me["side"]:
            self.pongs.append((int(d["t1"]), int(d["t2"]), int(d["t3"]), now))

    # -- what the other side is -------------------------------------------------------------
    def kind(self) -> str:
        return (self.other or {}).get("kind", "")

    def disagreement(self, every_role: tuple[str, ...]) -> str:
        """Why the two sides cannot run together ("" if they can)."""
        o = self.other
        if o is None:
            return ""
        if o.get("hash") != self.me["hash"]:
            return (f"the other side ({', '.join(o.get('roles', []))} on {o.get('host', '?')}) runs another "
                    f"scenario (hash {o.get('hash')} against {self.me['hash']} here): start both sides with the "
                    f"same scenario file, --clock, --rate and --duration")
        mine, theirs = set(self.me["roles"]), set(o.get("roles", []))
        if mine & theirs:
            return f"both sides run {', '.join(sorted(mine & theirs))}: give each role to one side"
        missing = set(every_role) - mine - theirs
        if missing:
            return f"neither side runs {', '.join(sorted(missing))}: give it to one side with --roles"
        return ""

    def lost(self) -> bool:
        """Silent for :data:`LOST_AFTER_S` after it was heard once."""
        return self.heard is not None and time.monotonic() - self.heard > LOST_AFTER_S

    # -- heartbeat and clock -----------------------------------------------------------------
    def _send_ping(self, kind: str, **extra) -> None:
        self._ping.publish(String(data=json.dumps({"run_id": self.me["run_id"], "side": self.me["side"],
                                                   "kind": kind, **extra})))

    def beat(self) -> None:
        now = time.monotonic()
        if now - self._last_beat >= BEAT_S:
            self._last_beat = now
            self._send_ping("beat")
        if now - self._said_at >= REPEAT_S:
            # Said again now and then: a reader that matched without receiving the latched copy still hears it.
            self._said_at = now
            self._pub.publish(self._said)

    def measure_clock(self, spin, pings: int = 20, timeout_s: float = 5.0) -> ClockEstimate:
        """Ping the other side ``pings`` times (``spin(timeout)`` spins this side's node meanwhile)."""
        self.pongs = []
        deadline = time.monotonic() + timeout_s
        for _ in range(pings):
            self._seq += 1
            want = len(self.pongs) + 1
            self._send_ping("ping", seq=self._seq, t1=time.time_ns())
            t_sent = time.monotonic()
            while len(self.pongs) < want and time.monotonic() - t_sent < 0.5 and time.monotonic() < deadline:
                spin(0.005)
            if time.monotonic() >= deadline:
                break
        return clock_estimate(self.pongs)
