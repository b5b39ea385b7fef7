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
import secrets
import socket
import time

from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from refmrac_ros.jsontext import json_text
from refmrac_ros.orchestration.roles import MAX_WORD, ClockEstimate, check_word, clock_estimate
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
        # nonce: this process's own words are told apart by it, not by the side's name (two sides started with
        # the same roles have the same name, and each then took the other's words for its own).
        self.me = {"run_id": run_id, "side": side, "nonce": secrets.token_hex(8), "roles": list(roles),
                   "hash": scenario_hash, "host": socket.gethostname()[:200]}
        self.other: dict | None = None        # the partner's newest /refmrac/peer message
        self.partner: str | None = None       # the partner's nonce: the first other side heard
        self.heard: float | None = None       # monotonic time of the last word from the partner
        self.pongs: list[tuple[int, int, int, int]] = []
        self.malformed = 0                    # words of this run that were not well formed: counted, ignored
        self.strangers = 0                    # well-formed words of this run from a third side: ignored
        self.stranger: dict | None = None     # the newest of them
        self._seq = 0
        self._pub = node.create_publisher(String, PEER_TOPIC, LATCHED_QOS)
        self._ping = node.create_publisher(String, PING_TOPIC, _PING_QOS)
        node.create_subscription(String, PEER_TOPIC, lambda m: self._on_word(m, "peer"), LATCHED_QOS)
        node.create_subscription(String, PING_TOPIC, lambda m: self._on_word(m, "ping"), _PING_QOS)
        self._last_beat = 0.0
        self.say("hello")

    # -- words ------------------------------------------------------------------------
    def say(self, kind: str, **extra) -> None:
        self._said = String(data=json_text(dict(self.me, kind=kind, **extra), indent=None))
        self._said_at = time.monotonic()
        self._pub.publish(self._said)

    def _on_word(self, msg, topic: str) -> None:
        now = time.time_ns()
        d = self._ours(msg.data, topic)
        if d is None:
            return
        if topic == "peer":
            self.other = d
        elif d["kind"] == "ping":
            self._send_ping("pong", to=d["side"], seq=d["seq"], t1=d["t1"], t2=now, t3=time.time_ns())
        elif d["kind"] == "pong" and d["to"] == self.me["side"]:
            self.pongs.append((d["t1"], d["t2"], d["t3"], now))

    def _ours(self, data, topic: str) -> dict | None:
        """The partner's well-formed word, or None (another run's, this process's own, malformed: counted, or a
        third side's: counted and kept in ``stranger``).
        """
        try:
            d = json.loads(data) if isinstance(data, str) and len(data) <= MAX_WORD else None
        except ValueError:
            d = None
        if not isinstance(d, dict) or d.get("run_id") != self.me["run_id"]:
            return None                       # another run's (or not a word at all): not ours to count
        if check_word(d, topic):
            self.malformed += 1
            return None
        if d["nonce"] == self.me["nonce"]:
            return None                       # this process's own
        if self.partner is None:
            self.partner = d["nonce"]
        if d["nonce"] != self.partner:        # a third side: never the run's partner, its words never the run's
            self.strangers += 1
            self.stranger = d
            return None
        self.heard = time.monotonic()
        return d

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
        self._ping.publish(String(data=json_text({"run_id": self.me["run_id"], "side": self.me["side"],
                                                  "nonce": self.me["nonce"], "kind": kind, **extra}, indent=None)))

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
