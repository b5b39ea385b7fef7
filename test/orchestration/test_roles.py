"""A run split across hosts, without the hosts: roles, the scenario hash, the clock estimate, the words
between the two sides (issue #18; the runs themselves are test_hosts.py).
"""

from __future__ import annotations

import json
import types

import pytest

from refmrac_ros.errors import ConfigError
from refmrac_ros.orchestration.roles import ROLES, clock_estimate, parse_roles, scenario_hash, side_name


def test_roles_default_to_every_node_and_come_in_one_order():
    assert parse_roles(None, record=True) == ROLES
    assert parse_roles(None, record=False) == ("leader", "follower", "controller")
    assert parse_roles(" recorder, controller ,follower", record=True) == ("follower", "controller", "recorder")
    assert side_name(parse_roles("recorder,follower,controller", True)) == "follower_controller_recorder"


@pytest.mark.parametrize("text, what", [("leader,pilot", "comma-separated subset"), (",", "comma-separated subset"),
                                        ("leader,leader", "names a role twice"),
                                        ("recorder", "recorder with --no-record")])
def test_bad_roles_are_one_line_errors_naming_the_option(text, what):
    with pytest.raises(ConfigError) as exc:
        parse_roles(text, record=text != "recorder")
    assert str(exc.value).startswith("--roles") and what in str(exc.value) and "\n" not in str(exc.value)


def _params(**controller) -> dict:
    node = {"rate": 100.0, "clock": "sim", "run_id": "a", "output": "/x/run.mcap", "orchestrated": True}
    return {"leader": {"ros__parameters": dict(node)},
            "controller": {"ros__parameters": {**node, "Gamma": 5.0, **controller}},
            "recorder": {"ros__parameters": {"output": "/x/run.mcap"}}}


def test_the_scenario_hash_sees_what_the_nodes_compute_and_not_what_is_each_sides_own():
    h = scenario_hash(_params())
    assert len(h) == 16 and h == scenario_hash(_params())
    mine = _params()
    for name in ("leader", "controller"):
        mine[name]["ros__parameters"].update(run_id="b", output="/elsewhere/run.mcap", orchestrated=False)
    mine["recorder"]["ros__parameters"]["output"] = "/y.mcap"
    assert scenario_hash(mine) == h                       # paths, run id, how started: each side's own
    assert scenario_hash(_params(Gamma=500.0)) != h       # another gain: another run
    other_rate = _params()
    other_rate["leader"]["ros__parameters"]["rate"] = 50.0
    assert scenario_hash(other_rate) != h


def test_the_clock_offset_is_ntps_from_the_ping_with_the_shortest_round_trip():
    # The other clock is 500 ms ahead. Ping 1: 2 ms out, 1 ms back (round trip 3 ms, offset error +0.5 ms);
    # ping 2: 10 ms each way, answered after 1 ms (round trip 20 ms, no error but slower); ping 3 the fastest.
    off = 500_000_000
    ms = 1_000_000
    pings = [(0, 2 * ms + off, 2 * ms + off, 3 * ms),
             (100 * ms, 110 * ms + off, 111 * ms + off, 121 * ms),
             (200 * ms, 200 * ms + ms // 2 + off, 201 * ms + off, 201 * ms + ms // 4)]
    est = clock_estimate(pings)
    assert est.pings == 3 and est.round_trip_ns == 3 * ms // 4      # the third: 0.5 ms out, 0.25 ms back
    assert est.offset_ns == off + ms // 8                              # half the asymmetry: +0.125 ms
    assert est.one_way_ns == 3 * ms // 8
    with pytest.raises(ValueError, match="no ping came back"):
        clock_estimate([])


class _FakePeer:
    """The other side's words as ``Peer`` keeps them: ``kinds`` said one per spin, then silent."""

    def __init__(self, heard: bool, kinds: list[str], lost_after: int = 10**9) -> None:
        self.other = {"kind": "hello"} if heard else None
        self.said: list[tuple[str, dict]] = []
        self.kinds, self.spins, self.lost_after = list(kinds), 0, lost_after

    def say(self, kind: str, **extra) -> None:
        self.said.append((kind, extra))

    def kind(self) -> str:
        return (self.other or {}).get("kind", "")

    def lost(self) -> bool:
        return self.spins >= self.lost_after

    def beat(self) -> None:
        pass

    def spin(self, timeout: float) -> None:
        self.spins += 1
        if self.kinds:
            self.other = {"kind": self.kinds.pop(0)}


def _tell(peer: _FakePeer, kind: str, interrupted=None, **extra) -> None:
    from refmrac_ros.cli.run import Orchestrator

    me = types.SimpleNamespace(peer=peer, interrupted=interrupted)
    Orchestrator._tell_other_side(me, types.SimpleNamespace(spin=peer.spin), kind, **extra)


@pytest.mark.ros          # imports the orchestrator (rclpy), starts nothing
def test_a_side_that_stops_stays_until_the_other_side_has_heard_it():
    # The other side saw this side's word only on the fourth spin, and answers abort: then this side leaves.
    p = _FakePeer(True, ["hello", "hello", "hello", "abort", "hello"])
    _tell(p, "abort", why="refusing to start: another scenario")
    assert p.said == [("abort", {"why": "refusing to start: another scenario"})] and p.spins == 4
    # done is answered with done
    p = _FakePeer(True, ["go", "done"])
    _tell(p, "done", samples=3000)
    assert p.said == [("done", {"samples": 3000})] and p.spins == 2


@pytest.mark.ros          # imports the orchestrator (rclpy), starts nothing
def test_a_side_leaves_at_once_when_nobody_can_hear_it():
    never = _FakePeer(False, [])
    _tell(never, "abort", why="x")                         # the other side never heard from: nobody to wait for
    assert never.said == [("abort", {"why": "x"})] and never.spins == 0
    gone = _FakePeer(True, [], lost_after=3)
    _tell(gone, "done")                                    # the other side is lost: no answer will come
    assert gone.spins == 3
    stopped = _FakePeer(True, [])
    _tell(stopped, "done", interrupted=2)                  # Ctrl-C
    assert stopped.spins == 0


_GOOD_PEER = {"run_id": "r", "side": "leader", "nonce": "a1", "roles": ["leader"], "hash": "h", "host": "x",
              "kind": "hello"}


@pytest.mark.parametrize("word, why", [
    ('{"run_id": "r", "side": "leader", "nonce": "n", "kind": "ping", "t1": 5}', "field 'seq' missing"),
    ('{"run_id": "r", "side": "leader", "nonce": "n", "kind": "pong", "to": "x", "seq": 1, "t1": 1, "t2": "soon", '
     '"t3": 1}', "field 't2' missing or not a valid int"),
    ('{"run_id": "r", "side": "leader", "nonce": "n", "kind": "ping", "seq": 1, "t1": 1e400}', "field 't1'"),
    ('{"run_id": "r", "side": "leader", "nonce": "n", "kind": "ping", "seq": true, "t1": 1}', "field 'seq'"),
    ('{"run_id": "r", "side": "leader", "nonce": "n", "kind": "reboot"}', "unknown kind"),
    ('{"run_id": "r", "side": "leader", "nonce": "n", "kind": "beat", "extra": 1}', "unknown field 'extra'"),
    ("[1, 2]", "not a JSON object"),
    ("{", "not JSON"),
    ("x" * 20000, "at most 16 kB"),
])
def test_malformed_ping_words_are_refused_with_a_reason(word, why):
    from refmrac_ros.orchestration.roles import read_word

    d, reason = read_word(word, "ping")
    assert d is None and why in reason, reason


@pytest.mark.parametrize("change, why", [
    ({"roles": ["leader", "pilot"]}, "field 'roles'"), ({"roles": "leader"}, "field 'roles'"),
    ({"hash": 5}, "field 'hash'"), ({"kind": "go", "start_ns": 1, "offset_ns": 0}, "field 'one_way_ns'"),
    ({"kind": "done", "samples": "all"}, "field 'samples'"), ({"nonce": None}, "field 'nonce'"),
])
def test_malformed_peer_words_are_refused_and_well_formed_ones_read(change, why):
    from refmrac_ros.orchestration.roles import read_word

    assert read_word(json.dumps(_GOOD_PEER), "peer") == (_GOOD_PEER, "")
    d, reason = read_word(json.dumps(dict(_GOOD_PEER, **change)), "peer")
    assert d is None and why in reason, reason


class _FakeNode:
    def __init__(self):
        self.sent = []

    def create_publisher(self, *a, **k):
        return types.SimpleNamespace(publish=lambda m: self.sent.append(m.data))

    def create_subscription(self, *a, **k):
        return None


@pytest.mark.ros          # imports std_msgs and rclpy.qos, starts nothing
def test_a_side_hears_only_its_partner_counts_malformed_words_and_knows_a_twin_of_its_roles():
    """Words of this run: malformed ones counted and ignored (a ping without seq crashed both sides); the first
    other side heard is the partner and a third side's words never count as its (a third side's refusal stopped
    the pair); a side with the same roles is another process, not this one (it waited 131 s, unheard).
    """
    from std_msgs.msg import String

    from refmrac_ros.ros.peer import Peer

    node = _FakeNode()
    me = Peer(node, "r", "leader", ("leader",), "h")
    twin = dict(json.loads(node.sent[0]), nonce="b2")                      # the same roles, another process
    me._on_word(String(data='{"run_id": "r", "side": "x", "nonce": "n", "kind": "ping", "t1": 5}'), "ping")
    me._on_word(String(data='{"run_id": "r", "kind": "pong", "t2": "x"}'), "ping")
    me._on_word(String(data=node.sent[0]), "peer")                         # its own word: not heard
    assert me.malformed == 2 and me.other is None and me.heard is None
    me._on_word(String(data=json.dumps(twin)), "peer")
    assert me.other == twin and me.partner == "b2"
    assert "both sides run leader" in me.disagreement(("leader", "follower", "controller"))
    third = dict(twin, nonce="c3", kind="refuse", why="refusing to start: both sides run leader")
    me._on_word(String(data=json.dumps(third)), "peer")
    assert me.other == twin and me.strangers == 1 and me.kind() == "hello"
    me._on_word(String(data='{"run_id": "other-run", "kind": "beat"}'), "ping")      # another run's: not counted
    assert me.malformed == 2
