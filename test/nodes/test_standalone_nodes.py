"""Nodes started by hand (issue #17): with ``steps`` set, each prints a start and a finish line and exits 0."""

from __future__ import annotations

import os
import subprocess
import time

import numpy as np
import pytest
from helpers import ROOT, refmrac_run

from refmrac_ros.ros.testing import Probe
from refmrac_ros.ros.topics import sample_topics

TOPICS = sample_topics()

pytestmark = pytest.mark.ros


def test_a_hand_started_trio_with_steps_exits_by_itself(domain, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_LOCALHOST_ONLY", None)
    args = ["--ros-args", "--params-file", str(ROOT / "config/fig1.params.yaml"), "-p", "steps:=200"]
    procs = {exe: subprocess.Popen([exe, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for exe in ("refmrac-leader", "refmrac-follower", "refmrac-controller")}
    try:
        outs = {exe: p.communicate(timeout=120) for exe, p in procs.items()}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
    for exe, (out, err) in outs.items():
        assert procs[exe].returncode == 0, (exe, err[-2000:])
        name = exe.removeprefix("refmrac-")
        assert f"{name}: started: wall clock at 100 Hz, 200 samples; publishes " in out, out
        assert f"{name}: finished: 200 samples in " in out, out


def _series_of_log(path, topic, channel) -> np.ndarray:
    from refmrac_ros.record.mcapio import open_log
    from refmrac_ros.ros.cdr import decode_joint_state

    out = []
    for _, _, _, d in open_log(path).messages([topic]):
        _, names, values = decode_joint_state(d)
        out.append(values[names.index(channel)])
    return np.array(out)


def test_a_hand_started_trio_started_together_runs_as_an_orchestrated_one(domain, tmp_path):
    """``refmrac-params --wait-for-start`` nodes begin on ``refmrac-start``'s common start time, in wall mode:
    each exits 0 after its steps, and ``u`` matches an orchestrated wall run's to what wall timing allows
    (its median difference within 0.5 % of its peak).

    Without the handshake each node began 100 ms after it matched its peers, and the unsynchronised
    start gave a transient of ``u`` three times the orchestrated one.
    """
    steps = 400
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_LOCALHOST_ONLY", None)
    pf = tmp_path / "trio.params.yaml"
    subprocess.run(["refmrac-params", "config/fig1.yaml", "--clock", "wall", "--steps", str(steps),
                    "--wait-for-start", "-o", str(pf)], check=True, cwd=ROOT, env=env)
    probe = Probe(domain, [TOPICS["u"], TOPICS["diagnostics"]])
    procs = {exe: subprocess.Popen([exe, "--ros-args", "--params-file", str(pf)], stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True, env=env)
             for exe in ("refmrac-leader", "refmrac-follower", "refmrac-controller")}
    try:
        start = subprocess.run(["refmrac-start", "--timeout", "60"], capture_output=True, text=True, env=env,
                               timeout=120)
        outs = {exe: p.communicate(timeout=120) for exe, p in procs.items()}
        time.sleep(0.3)
        trio_u = np.array([s[3][0] for s in probe.samples[TOPICS["u"]]])
        diag = probe.samples[TOPICS["diagnostics"]]
    finally:
        probe.close()
        for p in procs.values():
            if p.poll() is None:
                p.kill()
    assert start.returncode == 0 and "refmrac-start: started leader, follower, controller" in start.stdout, \
        start.stdout + start.stderr
    for exe, (out, err) in outs.items():
        assert procs[exe].returncode == 0 and f"finished: {steps} samples" in out, (exe, err[-2000:])
    p = refmrac_run(["config/fig1.yaml", "--clock", "wall", "--duration", str(steps / 100), "--no-plots",
                     "--out", str(tmp_path / "orchestrated")], domain)
    assert p.returncode == 0, p.stderr[-2000:]
    log = tmp_path / "orchestrated" / "run.mcap"
    orch_u = _series_of_log(log, TOPICS["u"], "u")
    orch_e = _series_of_log(log, TOPICS["diagnostics"], "e")
    names = diag[-1][2]
    trio_e = np.array([d[3][names.index("e")] for d in diag])
    # Wall mode is not lock-step: which leader sample a step takes depends on arrival times, so two
    # orchestrated runs differ too (by 0.1 % of the peak of u here, and in a period whose samples crossed
    # on a loaded machine by 5 %). Both start together, on one grid: the same transient and convergence.
    assert trio_u.size == orch_u.size == steps
    du = np.abs(trio_u - orch_u) / np.max(np.abs(orch_u))
    assert np.median(du) <= 0.005 and np.max(du) <= 0.1, (np.median(du), np.max(du))
    # 1.5: in a full suite on a loaded machine the controller's steps once ran a period late from the
    # first and took the leader's next sample throughout (e(1) ten times the orchestrated run's); the
    # peak of e was then 1.29 times the orchestrated one (1.0 on a quiet machine, two runs). Over the
    # last second that offset weighs more: 1.61 times once, with benchmarks running beside the suite.
    assert np.max(np.abs(trio_e)) <= 1.5 * np.max(np.abs(orch_e)), (np.max(np.abs(trio_e)), np.max(np.abs(orch_e)))
    assert np.max(np.abs(trio_e[-100:])) <= 2.0 * np.max(np.abs(orch_e[-100:])) + 1e-4, (trio_e[-5:], orch_e[-5:])


def test_a_follower_whose_hold_is_not_the_controllers_refuses_the_run(domain, tmp_path):
    """The controller ramps ``u`` (``u_hold: ramp``) but the follower was started with ``u_hold:=zoh``: holding
    ``u_k`` against a ramp would track with the wrong input, so the follower ends with a one-line error.
    """
    import yaml

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_LOCALHOST_ONLY", None)
    raw = yaml.safe_load(open(ROOT / "config/unlike_leader.yaml"))
    raw["controller"]["u_hold"] = "ramp"
    cfg = tmp_path / "ramp.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    pf = tmp_path / "ramp.params.yaml"
    subprocess.run(["refmrac-params", str(cfg), "--clock", "wall", "--steps", "3000", "-o", str(pf)], check=True,
                   cwd=ROOT, env=env)
    assert "u_hold: ramp" in pf.read_text()
    args = ["--ros-args", "--params-file", str(pf)]
    procs = {exe: subprocess.Popen([exe, *args, *(["-p", "u_hold:=zoh"] if exe == "refmrac-follower" else [])],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for exe in ("refmrac-leader", "refmrac-follower", "refmrac-controller")}
    try:
        out, err = procs["refmrac-follower"].communicate(timeout=120)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
            p.communicate()
    assert procs["refmrac-follower"].returncode == 2, err[-2000:]
    assert ("refmrac-follower: error: parameter u_hold: is zoh but /controller/u carries a slope (the controller's "
            "u_hold: ramp); start this follower with -p u_hold:=ramp") in err, err[-2000:]
    assert "Traceback" not in err


@pytest.mark.parametrize("exe, args", [
    ("refmrac-leader", ["--ros-args", "--params-file", "config/fig1.params.yaml"]),
    ("refmrac-controller", ["--ros-args", "--params-file", "config/fig1.params.yaml"]),
    ("refmrac-replay", ["config/fig1.yaml"]),
    ("refmrac-start", []),
])
def test_a_malformed_domain_id_is_one_line_for_every_hand_started_process(exe, args):
    """``ROS_DOMAIN_ID=abc`` (rcl takes it for 0) and, for replay and start, ``--domain-id -1`` and ``999``."""
    import shutil

    cases = [({"ROS_DOMAIN_ID": "abc"}, [], "ROS_DOMAIN_ID: must be an integer from 0 to 232")]
    if exe in ("refmrac-replay", "refmrac-start"):
        cases += [({}, ["--domain-id", "-1"], "--domain-id"), ({}, ["--domain-id", "999"], "--domain-id")]
    for env, extra, words in cases:
        p = subprocess.run([shutil.which(exe), *args, *extra], capture_output=True, text=True, timeout=60,
                           env=dict(os.environ, **env), cwd=ROOT)
        lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
        assert p.returncode == 2 and len(lines) == 1 and "Traceback" not in p.stderr, (env, extra, p.stderr)
        assert words in lines[0], lines


def test_a_hand_started_node_says_its_domain_and_warns_on_the_shared_default():
    from refmrac_ros.ros.node import domain_line

    assert domain_line("refmrac-leader", 7).endswith("ROS domain 7, discovery " +
                                                     os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"))
    assert "warning: 0 is the shared default" in domain_line("refmrac-leader", 0)


class _Monitor:
    """refmrac-start's view of the nodes: every one ready, with the statuses given."""

    def __init__(self, statuses):
        self.status, self.started = statuses, []

    def __call__(self, domain, graph, run_id):
        return self

    def spin_until(self, cond, timeout):
        return cond()

    def discovered(self, nodes):
        return True

    def start(self, at, *a):
        self.started.append(at)

    def close(self):
        pass


@pytest.mark.parametrize("statuses, words", [
    ({"leader": {"scenario_hash": "aaa"}, "follower": {"scenario_hash": "bbb"}, "controller": {"scenario_hash": "aaa"}},
     "the nodes run different scenarios (leader aaa, follower bbb, controller aaa)"),
    ({n: {"scenario_hash": "aaa", "started": "True"} for n in ("leader", "follower", "controller")},
     "leader, follower, controller started already"),
])
def test_refmrac_start_refuses_nodes_of_different_scenarios_and_a_second_start(monkeypatch, capsys, statuses, words):
    """Hand-started nodes of 100 Hz and 50 Hz scenarios started together without a word; a second refmrac-start said
    "started" again. Each is one line now, and no start message is sent.
    """
    from refmrac_ros.cli import run_cli
    from refmrac_ros.cli.start import main
    from refmrac_ros.ros import monitor

    mon = _Monitor(statuses)
    monkeypatch.setattr(monitor, "Monitor", mon)
    assert run_cli("refmrac-start", main, ["--domain-id", "5"]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1, err
    assert mon.started == []
