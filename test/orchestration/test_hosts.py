"""A run split across two hosts (issue #18): the leader on one, follower, controller and recorder on the other.

The hosts are network namespaces joined by a veth pair (``test/netns.py``);
DDS crosses the link with ``--discovery-range SUBNET``. Every scenario runs
in a pair of its own, all at once in two batches (wall-mode runs mostly wait
on the clock), against one single-host wall run.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT
from netns import HostPair, NamespaceError, faketime_env

from refmrac_ros.record.mcapio import open_log
from refmrac_ros.ros.cdr import decode_joint_state

pytestmark = pytest.mark.ros

WALL_S = 12.0
STEPS = round(WALL_S * 100)
DOMAIN = 42              # inside the namespaces only: no other run can see it
EXE = shutil.which("refmrac-run")
FOLLOWER_SIDE = "follower,controller,recorder"
# Late samples a loaded machine alone causes are counted, not prevented: CI's 2 shared cores gave up to 11 %
# of the periods as missed, lost or stale in this batch (332 of 3000, with no loss on the link), a quiet
# machine under 1 %. What the bounds below must catch is a storm: a leader clock 500 ms behind and not
# corrected makes every sample older than ``stale_periods`` (50 ms), so stale; 500 ms ahead, every one
# refused as beyond the 50 ms a stamp may lie ahead.
STORM = 0.25 * STEPS


def _env(extra: dict | None = None) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET", REFMRAC_DOMAIN_LOCKS=tempfile.mkdtemp())
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.update(extra or {})
    return env


class Split:
    """One run split over a host pair: ``a`` the leader's side, ``b`` the follower's."""

    def __init__(self, pair: HostPair, ws: Path, name: str, args_a: list[str], args_b: list[str] | None = None,
                 env_a: dict | None = None, peers: bool = False, roles_b: str = FOLLOWER_SIDE) -> None:
        self.pair, self.name, self.out = pair, name, ws / name
        common = ["--run-id", name, "--domain-id", str(DOMAIN), "--discovery-range", "SUBNET", "--quiet"]
        # --peers: each side also names the other's address (unicast discovery, ROS_STATIC_PEERS).
        peer_a = ["--peers", pair.addr[pair.b]] if peers else []
        peer_b = ["--peers", pair.addr[pair.a]] if peers else []
        self.a = pair.popen(pair.a, [EXE, *args_a, "--roles", "leader", "--out", str(self.out / "leader"), *common,
                                     *peer_a], _env(env_a), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
        self.b = pair.popen(pair.b, [EXE, *(args_b or args_a), "--roles", roles_b,
                                     "--out", str(self.out / "follower"), *common, *peer_b],
                            _env(), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.result: dict = {}
        self.t0 = time.monotonic()

    def wait(self, timeout: float = 240) -> dict:
        for side, p in (("b", self.b), ("a", self.a)):
            try:
                out, err = p.communicate(timeout=timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                out, err = p.communicate()
            self.result[side] = (p.returncode, out, err)
        self.result["pids"] = (self.pair.pids(self.pair.a), self.pair.pids(self.pair.b))
        self.took = time.monotonic() - self.t0
        return self.result

    def summary(self, side: str) -> dict:
        return json.loads((self.out / side / "summary.json").read_text())


def _u(log: Path) -> np.ndarray:
    return np.array([decode_joint_state(d)[2][0] for _, _, _, d in open_log(log).messages(["/controller/u"])])


def _last_status(log: Path, key: str) -> dict:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    last: dict = {}
    for _, _, _, d in open_log(log).messages(["/diagnostics"]):
        for st in deserialize_message(d, DiagnosticArray).status:
            if st.name == f"refmrac/{key}":
                last = {kv.key: kv.value for kv in st.values}
    return last


@pytest.fixture(scope="module")
def hosts(tmp_path_factory, figure_runs):
    """Every scenario's result: ``{name: Split}``, and the single-host wall run's folder under ``"reference"``."""
    from refmrac_ros.orchestration.domains import lease_domain

    ws = tmp_path_factory.mktemp("hosts")
    pairs: list[HostPair] = []
    runs: dict = {}

    def pair(tag: str, net: int) -> HostPair:
        try:
            p = HostPair(f"rf{os.getpid() % 1000}{tag}", net)
        except NamespaceError as exc:
            pytest.fail(str(exc))
        pairs.append(p)
        return p

    lease = lease_domain()
    try:
        # Batch 1: lock-step across the hosts, scenarios that disagree, a side killed mid-run.
        runs["sim"] = Split(pair("s", 11), ws, "sim", ["config/fig1.yaml", "--clock", "sim", "--duration", "30"],
                            peers=True)
        runs["mismatch"] = Split(pair("m", 12), ws, "mismatch", ["config/fig1.yaml", "--duration", "5"],
                                 ["config/fig2.yaml", "--duration", "5"])
        runs["twins"] = Split(pair("t", 17), ws, "twins", ["config/fig1.yaml", "--duration", "5"], roles_b="leader")
        wall = ["config/fig1.yaml", "--clock", "wall", "--duration", str(WALL_S)]
        runs["kill"] = Split(pair("k", 13), ws, "kill", wall)
        kill = runs["kill"]
        log = kill.out / "follower" / "logs" / "controller.log"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (log.exists() and " started" in log.read_text()):
            time.sleep(0.2)
        time.sleep(3.0)                                   # the run has started, and has run for a while
        kill.killed_at = time.monotonic()
        os.kill(kill.a.pid, signal.SIGKILL)               # the leader's host side dies: its nodes with it
        for name in ("sim", "mismatch", "twins", "kill"):
            runs[name].wait()
        # Batch 2: wall mode over a lossy link and with the leader's clock off, next to one host's run.
        lossy = pair("l", 14)
        lossy.drop(lossy.b, 5)
        runs["loss"] = Split(lossy, ws, "loss", wall)
        runs["ahead"] = Split(pair("p", 15), ws, "ahead", wall, env_a=faketime_env(+0.5))
        runs["behind"] = Split(pair("n", 16), ws, "behind", wall, env_a=faketime_env(-0.5))
        env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id), REFMRAC_DOMAIN_HELD=str(lease.domain_id))
        ref = subprocess.run([EXE, *wall, "--domain-id", str(lease.domain_id), "--quiet", "--out", str(ws / "ref")],
                             cwd=ROOT, env=env, capture_output=True, text=True, timeout=240)
        assert ref.returncode == 0, ref.stderr[-2000:]
        runs["reference"] = ws / "ref"
        runs["dropped"] = lossy.dropped(lossy.b)
        for name in ("loss", "ahead", "behind"):
            runs[name].wait()
        yield runs
    finally:
        for p in pairs:
            p.close()
        lease.close()


def _report(folder: Path) -> dict:
    return json.loads((folder / "report.json").read_text())


def test_sim_mode_across_two_hosts_equals_one_host_bit_for_bit(hosts, figure_runs):
    """(Both sides also name each other with --peers: unicast discovery next to the subnet's.)"""
    s = hosts["sim"]
    for side in ("a", "b"):
        assert s.result[side][0] == 0, s.result[side][2][-3000:]
    log = s.out / "follower" / "run.mcap"
    assert np.array_equal(_u(log), _u(figure_runs["fig1"][0] / "run.mcap"))
    counts = open_log(log).counts
    assert counts["/leader/signals"] == counts["/follower/signals"] == 3000       # every topic, both hosts'
    assert s.summary("follower")["link"]["pings"] >= 10          # the clock measured by pings
    lead = s.summary("leader")
    assert lead["roles"] == ["leader"] and lead["link"]["other_side"] == "follower_controller_recorder"
    assert abs(s.summary("follower")["link"]["clock_offset_ms"]) < 5.0           # one machine's clock


def test_sides_with_different_scenarios_refuse_to_start_with_one_line_each(hosts):
    m = hosts["mismatch"]
    for side in ("a", "b"):
        code, _, err = m.result[side]
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 1 and len(lines) == 1, err
        assert "refusing to start: the other side" in lines[0] and "runs another scenario" in lines[0], lines


def test_the_same_role_on_both_sides_is_refused_within_seconds(hosts):
    """Both sides --roles leader: they have the same side name, and each took the other's words for its own
    (131 s, then "nodes not discovered"). Each now tells the other apart and refuses at once.
    """
    m = hosts["twins"]
    for side in ("a", "b"):
        code, _, err = m.result[side]
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code == 1 and len(lines) == 1, err
        assert "refusing to start: both sides run leader" in lines[0], lines
    assert m.took < 60, m.took


def test_killing_the_leaders_host_side_leaves_the_follower_side_holding_then_a_named_error(hosts):
    k = hosts["kill"]
    code, _, err = k.result["b"]
    assert code == 1, err[-2000:]
    assert "was lost at sample" in err and "held its output, adaptation frozen" in err, err[-2000:]
    assert "was lost" in k.summary("follower")["error"]
    log = k.out / "follower" / "run.mcap"
    ctrl = _last_status(log, "controller")
    assert int(ctrl["frozen"]) > 0 and int(ctrl["stale"]) > 0, ctrl       # held, adaptation frozen
    assert open_log(log).complete                                           # the recorder finished its file
    assert k.result["pids"] == ([], []), k.result["pids"]                   # nothing left on either host


def test_wall_mode_over_a_lossy_link_tracks_and_accounts_for_every_late_sample(hosts):
    r = hosts["loss"]
    assert "counter packets" in hosts["dropped"] and " packets 0 " not in hosts["dropped"], hosts["dropped"]
    for side in ("a", "b"):
        assert r.result[side][0] == 0, r.result[side][2][-3000:]          # a log missing samples would be 1
    rep, ref = _report(r.out / "follower"), _report(hosts["reference"])
    assert rep["tracking"]["max_abs_e_last_window"] <= 2 * ref["tracking"]["max_abs_e_last_window"], \
        (rep["tracking"], ref["tracking"])
    counts = open_log(r.out / "follower" / "run.mcap").counts
    ctrl = _last_status(r.out / "follower" / "run.mcap", "controller")
    # Complete on its side: every leader sample, the dropped ones resent (reliable, deep history), and every u
    # sent. The periods before the first leader sample has crossed send none (3 once, a dropped first sample).
    assert counts["/leader/signals"] == STEPS and counts["/controller/u"] == int(ctrl["published"]), (counts, ctrl)
    assert STEPS - int(ctrl["published"]) <= STORM, ctrl
    # Every period stepped; each late or missing sample counted once, the same in the log's samples as in
    # the controller's final status (on a quiet machine a few are: 5 missed, 8 lost, 9 stale once).
    c = rep["counters"]
    assert int(ctrl["samples"]) == STEPS and rep["samples"] == int(ctrl["published"]), (rep["samples"], ctrl)
    assert all(int(ctrl[k]) == c[k] for k in ("missed", "lost", "stale", "frozen")), (ctrl, c)
    assert c["stale"] + c["lost"] + c["missed"] <= STORM, c           # counted, and no storm


@pytest.mark.parametrize("name, offset_ms", [("ahead", 500.0), ("behind", -500.0)])
def test_a_leader_clock_half_a_second_off_is_measured_and_tracked_through(hosts, name, offset_ms):
    r = hosts[name]
    for side in ("a", "b"):
        assert r.result[side][0] == 0, r.result[side][2][-3000:]
    rep, ref = _report(r.out / "follower"), _report(hosts["reference"])
    assert rep["counters"]["stale"] + rep["counters"]["rejected"] <= STORM, rep["counters"]     # no storm
    assert rep["tracking"]["max_abs_e_last_window"] <= 2 * ref["tracking"]["max_abs_e_last_window"], \
        (rep["tracking"], ref["tracking"])
    # The pings of the orchestrators and the controller's estimate from the stamps both see it.
    assert abs(r.summary("follower")["link"]["clock_offset_ms"] - offset_ms) < 10.0, r.summary("follower")["link"]
    ctrl = _last_status(r.out / "follower" / "run.mcap", "controller")
    assert abs(float(ctrl["clock_offset_ms.leader"]) - offset_ms) < 10.0, ctrl
