"""Faults at run time: lost and late messages, stale inputs, dying nodes, isolation."""

import json
import os
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest
from helpers import node_of_run, shm_files_of, wall_runs_at_once

from refmrac_ros.cli.run import Orchestrator
from refmrac_ros.config import load_scenario
from refmrac_ros.record.mcapio import IncompleteLogError, open_log
from refmrac_ros.ros.testing import LossyRelay, Probe
from refmrac_ros.ros.topics import sample_topics

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

T = sample_topics()


def run_wall(domain, tmp_path, sc, extra, relay, probe, during=None):
    """A wall-mode run with ``relay`` in the loop; returns (summary, channel names, diagnostics rows)."""
    try:
        orch = Orchestrator(sc, "wall", tmp_path, domain_id=domain, record=False, progress=False,
                            params_extra=extra)
        if during is not None:
            during.start()
        s = orch.run()
        time.sleep(0.3)
        diag = probe.samples[T["diagnostics"]]
    finally:
        relay.close()
        probe.close()
    return s, diag[0][2], np.array([d[3] for d in diag])


def test_tracking_converges_through_a_lossy_relay(domain, tmp_path):
    # Leader -> controller, follower -> controller and controller -> follower all
    # go through a relay that drops 10 % of the messages and delays 5 % by 15 ms.
    L = sample_topics("/lossy/leader", "/lossy/follower", "/lossy/controller")
    relay = LossyRelay(domain, [(T["leader"], L["leader"]), (T["follower"], L["follower"]), (T["u"], L["u"])],
                       drop=0.10, delay_p=0.05, delay_s=0.015)
    probe = Probe(domain, [T["diagnostics"]])
    sc = load_scenario("config/fig1.yaml").with_overrides(duration=30.0)
    extra = {"controller": {"leader_ns": "/lossy/leader", "follower_ns": "/lossy/follower"},
             "follower": {"controller_ns": "/lossy/controller"}}
    s, names, v = run_wall(domain, tmp_path, sc, extra, relay, probe)
    e = v[:, names.index("e")]
    assert relay.counts["dropped"] > 0.07 * sum(relay.counts.values())
    assert s.counters["lost"] > 20 and s.counters["stale"] > 20      # the faults were seen (lost, bridged)
    assert np.all(np.isfinite(v))
    w = [np.max(np.abs(e[i:i + 1000])) for i in (0, 1000, 2000)]
    # Measured: 1.6e-2 .. 2.5e-2, 6e-3 .. 1e-2, 4e-3 .. 5.6e-3 rad in 0-10, 10-20, 20-30 s
    # (lossless wall mode: about 2e-3 at 30 s); the drops leave a small residual.
    assert w[0] > w[1] and w[0] > w[2] and w[2] < w[0] / 2 and w[2] < 1e-2, w   # tracking still converges



def test_stale_input_gives_safe_output_and_resumes(domain, tmp_path):
    # The leader's samples stop coming for 1 s (relay drops everything in that
    # window): the controller must go to its safe output, say so, and resume.
    L = sample_topics("/gap/leader", "/follower", "/controller")
    relay = LossyRelay(domain, [(T["leader"], L["leader"])], drop=0.0, delay_p=0.0)
    probe = Probe(domain, [T["diagnostics"], T["u"]])
    sc = load_scenario("config/fig1.yaml").with_overrides(duration=8.0)
    extra = {"controller": {"leader_ns": "/gap/leader"}}

    import threading

    def gap():
        # 1.5 s into the run (counted in the controller's samples, so a slow start does not matter)
        deadline = time.monotonic() + 120
        while len(probe._raw[T["diagnostics"]]) < 150 and time.monotonic() < deadline:
            time.sleep(0.01)
        relay.drop = 1.0
        time.sleep(1.0)
        relay.drop = 0.0

    s, names, v = run_wall(domain, tmp_path, sc, extra, relay, probe, threading.Thread(target=gap, daemon=True))
    stale = v[:, names.index("stale")]
    frozen = v[:, names.index("frozen")]
    theta = v[:, names.index("frozen") + 1:]
    u = v[:, names.index("u")]
    # About 1 s at 100 Hz minus the 5-period bound; a loaded host stretches the gap (128 seen).
    assert 80 <= s.counters["stale"] <= 250
    during = np.flatnonzero(np.diff(stale) > 0) + 1
    runs = np.split(during, np.flatnonzero(np.diff(during) > 1) + 1)
    gap = max(runs, key=len)                               # the 1 s gap (jitter may add a few lone ones)
    assert len(gap) >= 80
    assert np.all(np.diff(u[gap]) == 0)                    # safe output: the last good u, held
    assert np.all(theta[gap] == theta[gap[0] - 1])         # adaptation frozen
    after = gap[-1] + 50
    # resumed by itself (a loaded machine may still bridge a lone late period or two)
    assert stale[-1] - stale[after] <= 3 and frozen[-1] - frozen[after] <= 3
    assert np.any(theta[-1] != theta[after])              # and adapts again
    logs = (tmp_path / "logs" / "controller.log").read_text()
    assert "leader stale" in logs


VICTIMS = ["leader", "follower", "controller", "recorder"]


@pytest.fixture(scope="module")
def killed_runs(tmp_path_factory):
    """Four wall-mode runs at once, each on a domain of its own, one node of each killed with SIGKILL.

    ``{victim: (exit status, stderr, run folder, processes left)}``. At once because each run is
    mostly waiting on the wall clock; the kill comes 2.5 s after the nodes started the run.
    """
    base = tmp_path_factory.mktemp("killed")
    with wall_runs_at_once(base, VICTIMS, ["config/fig1.yaml", "--clock", "wall", "--duration", "60",
                                           "--quiet"]) as procs:
        pids = {v: node_of_run(base / v, v, timeout=120) for v in VICTIMS}
        time.sleep(2.5)      # >= 2 s of samples in every run (the first started no later than the last)
        segments = {}
        for v in VICTIMS:
            segments[v] = {n for n in shm_files_of(pids[v]) if not n.startswith("fastrtps_port")}
            os.kill(pids[v], signal.SIGKILL)
        errs = {v: procs[v].communicate(timeout=90)[1] for v in VICTIMS}
    time.sleep(0.5)
    return {v: (procs[v].returncode, errs[v], base / v,
                subprocess.run(["pgrep", "-f", str(base / v)], capture_output=True, text=True).stdout.split(),
                segments[v])
            for v in VICTIMS}


@pytest.mark.parametrize("victim", VICTIMS)
def test_killing_any_node_stops_the_run_cleanly(killed_runs, victim):
    rc, err, out, left, segments = killed_runs[victim]
    assert rc == 1, err
    assert f"node '{victim}' was killed by signal 9" in err and err.strip().count("\n") == 0, err
    assert left == []                                            # no orphan
    assert segments and not [n for n in segments if os.path.exists(f"/dev/shm/{n}")]  # nor its shared memory
    if victim == "recorder":
        with pytest.raises(IncompleteLogError):
            open_log(out / "run.mcap")                          # killed writer: says how to recover
        from refmrac_ros.record.mcapio import recover

        log, _ = recover(out / "run.mcap", out / "fixed.mcap")
        assert sum(log.counts.values()) > 500
    else:
        log = open_log(out / "run.mcap")                         # finished by the recorder on SIGINT
        assert log.complete and log.counts[T["u"]] > 200


def test_two_runs_at_once_do_not_see_each_other(tmp_path):
    """Both shells export the same ROS_DOMAIN_ID (common ROS practice): each run still gets a domain of its own."""
    from refmrac_ros.orchestration.domains import lease_domain

    probe_lease = lease_domain()            # an id no other run holds right now, exported to both
    exported = str(probe_lease.domain_id)
    probe_lease.close()
    env = {k: v for k, v in os.environ.items() if k != "REFMRAC_DOMAIN_HELD"} | {"ROS_DOMAIN_ID": exported}
    procs = [subprocess.Popen([shutil.which("refmrac-run"), "config/fig1.yaml", "--clock", "wall", "--duration", "3",
                               "--out", str(tmp_path / f"r{i}"), "--no-plots"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env)
             for i in range(2)]
    errs = []
    for p in procs:
        _, err = p.communicate(timeout=120)
        errs.append(err)
        assert p.returncode == 0, err[-2000:]
    s = [json.loads((tmp_path / f"r{i}" / "summary.json").read_text()) for i in range(2)]
    assert s[0]["domain_id"] != s[1]["domain_id"] and exported in {str(x["domain_id"]) for x in s}
    assert sum(f"ROS_DOMAIN_ID={exported} is held by another refmrac run" in e for e in errs) == 1, errs
    for x in s:   # each its own numbers: a mixed run reads about 0.6 rad here, a clean one 6e-3 on a quiet
        assert x["max_abs_e_last_window"] < 0.3, x      # machine and up to 0.15 with 8 wall-clock nodes on 2 busy cores
    for i in range(2):
        counts = open_log(tmp_path / f"r{i}" / "run.mcap").counts
        # exactly one run's samples: a run that saw the other's would have two publishers' worth
        assert counts[T["leader"]] == s[i]["published"][T["leader"]] == 300
        assert counts["/refmrac/start"] == 1


@pytest.mark.parametrize("says_why_after", [0, 3, None])
def test_a_recorder_that_exits_is_reported_by_the_reason_it_gave_even_when_it_comes_after_the_exit(tmp_path, monkeypatch,
                                                                                                  says_why_after):
    # The recorder puts its failure (a full disk ...) on /diagnostics, then exits with status 1; the orchestrator can
    # see the exit first. It waits for the reason (here: ``says_why_after`` spins of its monitor; None: never).
    from types import SimpleNamespace

    from refmrac_ros.cli import run
    from refmrac_ros.orchestration.children import Child
    from refmrac_ros.orchestration.domains import RunError
    from refmrac_ros.ros.monitor import Monitor

    monkeypatch.setattr(run, "RECORDER_STATUS_WAIT_S", 0.5)        # the wait a reason that never comes costs
    orch = Orchestrator(load_scenario("config/fig1.yaml"), "sim", tmp_path / "run", record=True, progress=False)
    log = tmp_path / "recorder.log"
    log.write_text("recorder: writing\n")
    orch.children = [Child("recorder", SimpleNamespace(poll=lambda: 1), log)]
    mon = SimpleNamespace(status={"recorder": {}}, spins=0)

    def spin(timeout):
        mon.spins += 1
        if says_why_after is not None and mon.spins >= says_why_after:
            mon.status["recorder"]["failure"] = "[Errno 28] No space left on device"
    mon.spin = spin
    mon.spin_until = lambda done, timeout: Monitor.spin_until(mon, done, timeout)
    with pytest.raises(RunError) as err:
        orch._check_children(mon)
    if says_why_after is None:
        assert str(err.value).startswith("node 'recorder' exited with status 1 before the run ended: recorder: writing")
    else:
        assert str(err.value) == f"recorder stopped writing the log in {tmp_path / 'run'}: [Errno 28] No space left on device"
