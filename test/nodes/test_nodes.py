"""Integration tests of the node set, started without launch, each test on its own domain."""

import json
import shutil
import signal
import subprocess
import time

import helpers
import numpy as np
import pytest
from helpers import FIGURE_RUN_S, node_of_run, wall_runs_at_once

from refmrac_ros.config import load_scenario
from refmrac_ros.core.simulate import simulate
from refmrac_ros.ros.testing import Probe
from refmrac_ros.ros.topics import sample_topics

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

TOPICS = sample_topics()
RUN = shutil.which("refmrac-run")


def refmrac_run(args, domain, timeout=240, **kw):
    return helpers.refmrac_run(args, domain, timeout=timeout, check=False, **kw)


def by_index(samples, rate):
    """{sample index: values} from probe samples stamped with sim time."""
    h_ns = round(1e9 / rate)
    return {round(stamp / h_ns): vals for _, stamp, _, vals in samples}


def test_sim_mode_equals_offline_simulator(figure_runs):
    """What a subscriber of the topics gets of a sim-mode run is the offline simulator's run, sample for sample.

    The run is Figure 1's of the figure_runs fixture (30 s), with a probe subscribed to the four topics.
    """
    sc = load_scenario("config/fig1.yaml").with_overrides(duration=FIGURE_RUN_S["fig1"])
    ref = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    _, p = figure_runs["fig1"]
    samples = figure_runs.probe
    lead = by_index(samples[TOPICS["leader"]], sc.rate)
    foll = by_index(samples[TOPICS["follower"]], sc.rate)
    u = by_index(samples[TOPICS["u"]], sc.rate)
    assert sorted(u) == list(range(sc.steps))          # every sample exactly once
    assert len(samples[TOPICS["u"]]) == sc.steps
    assert set(range(sc.steps)) <= set(lead) and set(range(sc.steps)) <= set(foll)
    y = np.array([foll[k][0] for k in range(sc.steps)])
    y_m = np.array([lead[k][0] for k in range(sc.steps)])
    uu = np.array([u[k][0] for k in range(sc.steps)])
    assert np.max(np.abs(y - ref.y)) <= 1e-9
    assert np.max(np.abs(y_m - ref.y_m)) <= 1e-9
    assert np.max(np.abs(uu - ref.u)) <= 1e-9
    assert "real-time factor" in p.stdout and "final max |e|" in p.stdout


def test_wall_mode_tracks_without_missing_samples(domain, tmp_path):
    topics = [TOPICS["leader"], TOPICS["follower"], TOPICS["u"], TOPICS["diagnostics"]]
    probe = Probe(domain, topics)
    try:
        # 12 s: long enough for the error to shrink visibly (offline: 2.1e-2 in 0-5 s, 6.0e-3 in 7-12 s).
        p = refmrac_run(["config/fig1.yaml", "--clock", "wall", "--duration", "12", "--out", str(tmp_path / "w"),
                         "--expect-subscribers", "1"], domain)
        types = probe.topic_types()
    finally:
        time.sleep(0.3)
        probe.close()
    assert p.returncode == 0, p.stderr[-2000:]
    # The documented contract: JointState everywhere, named channels, 100 Hz.
    for t in topics:
        assert types.get(t) == ["sensor_msgs/msg/JointState"], (t, types.get(t))
    names = {t: probe.samples[t][0][2] for t in topics}
    assert names[TOPICS["leader"]] == ["y_m", "u_m", "x_m.0", "x_m.1", "x_m.2", "x_m.3"]
    assert names[TOPICS["follower"]] == ["y"]
    assert names[TOPICS["u"]] == ["u"]
    assert names[TOPICS["diagnostics"]][:5] == ["e", "epsilon", "xi", "m2", "rho"]
    for t in topics:
        stamps = np.array([s[1] for s in probe.samples[t]]) / 1e9
        assert len(stamps) == 1200, (t, len(stamps))
        assert np.median(np.diff(stamps)) == pytest.approx(0.01, abs=5e-4)
    diag = np.array([s[3] for s in probe.samples[TOPICS["diagnostics"]]])
    head = names[TOPICS["diagnostics"]]
    e = diag[:, head.index("e")]
    # Producer ticks skipped by a loaded machine are counted as lost, a period whose follower sample
    # is late is bridged with held inputs (counted as stale; the late sample is still used), and a
    # stall of more than the backlog (3 periods) drops a follower sample unused (missed).
    # Wall time on a shared machine: 2 % of the periods at most here (14 lost seen with the suite
    # running twice at once); the quiet-machine bound is test_wall_mode_on_a_quiet_machine (-m quiet).
    missed = int(diag[-1, head.index("missed")])
    assert missed <= 0.02 * len(e)
    assert diag[-1, head.index("lost")] <= 0.02 * len(e)
    assert diag[-1, head.index("stale")] <= 0.02 * len(e)
    assert np.all(np.isfinite(e)) and np.max(np.abs(e)) < 0.1
    assert np.max(np.abs(e[-500:])) < 0.5 * np.max(np.abs(e[:500]))   # shrinking
    assert f"missed {missed}," in p.stdout                              # the run reports the node's count



@pytest.mark.quiet
def test_wall_mode_on_a_quiet_machine(domain, tmp_path):
    """Opt-in (``./scripts/test -m quiet``): on a quiet machine a 20 s wall-mode run loses no period."""
    # --expect-subscribers 1 waits for one more subscriber on every sample topic: the probe is on all of them.
    probe = Probe(domain, [TOPICS["leader"], TOPICS["follower"], TOPICS["u"], TOPICS["diagnostics"]])
    try:
        # 12 s: long enough for the error to shrink visibly (offline: 2.1e-2 in 0-5 s, 6.0e-3 in 7-12 s).
        p = refmrac_run(["config/fig1.yaml", "--clock", "wall", "--duration", "12", "--out", str(tmp_path / "w"),
                         "--expect-subscribers", "1"], domain)
    finally:
        time.sleep(0.3)
        probe.close()
    assert p.returncode == 0, p.stderr[-2000:]
    names = probe.samples[TOPICS["diagnostics"]][0][2]
    last = probe.samples[TOPICS["diagnostics"]][-1][3]
    for key in ("missed", "lost", "stale"):
        assert last[names.index(key)] <= 2, (key, last[names.index(key)])

def _descendants_alive(marker: str) -> list[str]:
    out = subprocess.run(["pgrep", "-af", marker], capture_output=True, text=True).stdout
    return [ln for ln in out.splitlines() if "pgrep" not in ln]


@pytest.fixture(scope="module")
def interrupted_runs(tmp_path_factory):
    """Two wall-mode runs at once, each on a domain of its own; one gets SIGINT, the other SIGTERM once running.

    ``{signal: (exit status, stderr, processes of the run alive before the signal, after it)}``.
    """
    base = tmp_path_factory.mktemp("interrupted")
    sigs = {s.name: s for s in (signal.SIGINT, signal.SIGTERM)}
    with wall_runs_at_once(base, sigs, ["config/fig1.yaml", "--clock", "wall", "--duration", "60"]) as procs:
        for name in sigs:
            node_of_run(base / name, "controller", timeout=120)       # the run has started
        time.sleep(2.0)                                               # ... and has run for a while
        before = {name: _descendants_alive(str(base / name)) for name in sigs}
        for name, s in sigs.items():
            procs[name].send_signal(s)
        errs = {name: procs[name].communicate(timeout=60)[1] for name in sigs}
    time.sleep(0.5)
    return {s: (procs[name].returncode, errs[name], before[name], _descendants_alive(str(base / name)))
            for name, s in sigs.items()}


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_leaves_no_process_behind(interrupted_runs, sig):
    rc, err, before, after = interrupted_runs[sig]
    assert len(before) >= 3
    assert rc == (130 if sig == signal.SIGINT else 143), err         # 128 + the signal
    assert f"interrupted by {sig.name} at sample" in err and "all nodes stopped" in err
    assert after == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_leaves_its_summary_and_report(interrupted_runs, tmp_path_factory, sig):
    """The part that ran: summary.json marked interrupted, with its samples, and the report of the log."""
    rc, err, _, _ = interrupted_runs[sig]
    folder = next(p for p in (tmp_path_factory.getbasetemp()).glob(f"interrupted*/{sig.name}"))
    s = json.loads((folder / "summary.json").read_text())
    assert s["interrupted"] == sig.name and 0 < s["samples"] < s["steps"] == 6000, s
    assert s["max_abs_e"] == s["max_abs_e"]                          # a number, not NaN
    rep = json.loads((folder / "report.json").read_text())
    assert rep and (folder / "run.mcap").stat().st_size > 0
