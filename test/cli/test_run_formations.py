"""Formations through the nodes (issue #14): tracking, bit-for-bit equivalence, report, compose, wall mode, faults.

The shipped star runs as processes, the shipped chain with ``--compose``
(one container): both 100 s in sim mode, recorded, and shared by the
tests below. Sim mode must give the offline formation simulator's numbers
bit for bit either way.
"""

import copy
import json
import os
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
import yaml
from helpers import ROOT, node_of_run, refmrac_run, tool

from refmrac_ros.config import formation_from_dict, load_config
from refmrac_ros.core.formation import simulate_formation
from refmrac_ros.core.simulate import simulate
from refmrac_ros.record.mcapio import open_log
from refmrac_ros.report.report import read_series

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

SHIPPED = {"star": ("config/formation_star.yaml", []), "chain": ("config/formation_chain.yaml", ["--compose"])}
SHIPPED_S = 100.0


@pytest.fixture(scope="module")
def shipped_runs(tmp_path_factory):
    """``{kind: (folder, process)}``: the shipped star (processes) and chain (--compose), 100 s, sim mode, recorded.

    100 s of the shipped 200 s: every follower has settled below the bounds asserted (the slowest, f4,
    to 4.1e-4 rad over the last 10 s against 5e-4), and the suite saves half a minute.
    """
    from concurrent.futures import ThreadPoolExecutor

    def run(kind: str):
        cfg, extra = SHIPPED[kind]
        d = tmp_path_factory.mktemp(kind)
        return d, refmrac_run([cfg, "--clock", "sim", "--duration", str(SHIPPED_S), "--out", str(d), *extra],
                              timeout=400, check=False)

    # Both at once, each on its own domain: the star's processes wait on each other for much of each sample.
    with ThreadPoolExecutor(len(SHIPPED)) as pool:
        return dict(zip(SHIPPED, pool.map(run, SHIPPED), strict=True))


@pytest.fixture(scope="module")
def offline():
    """The offline formation simulator's result of each shipped formation."""
    out = {}
    for kind, (cfg, _) in SHIPPED.items():
        fm = load_config(cfg)
        fm = fm.with_overrides(duration=SHIPPED_S)
        out[kind] = (fm, simulate_formation(fm.make_leader(), fm.make_followers(), fm.steps))
    return out


def _ok(run):
    d, p = run
    assert p.returncode == 0, p.stderr[-3000:]
    return d


@pytest.mark.parametrize("kind", SHIPPED)
def test_shipped_formations_track_through_the_nodes(shipped_runs, kind):
    d = _ok(shipped_runs[kind])
    summary = json.loads((d / "summary.json").read_text())
    report = json.loads((d / "report.json").read_text())
    n = 3 if kind == "star" else 4
    assert summary["scheme"] == "formation" and len(summary["followers"]) == n
    assert summary["samples"] == round(SHIPPED_S * 100) and summary["real_time_factor"] > 0
    for name, f in summary["followers"].items():
        first = report["followers"][name]["max_abs_e_first_window"]
        assert f["status"] == "completed" and f["samples"] == round(SHIPPED_S * 100)
        assert f["max_abs_e_last_window"] < 5e-4, (name, f)
        assert f["max_abs_e_last_window"] < first / 20, (name, f, first)
        # The run's figure is the report's, from the log (no noise here: measured = true error).
        assert report["followers"][name]["max_abs_e_last_window"] == pytest.approx(f["max_abs_e_last_window"],
                                                                                  rel=1e-9)
    assert summary["missing"] == {} and summary["counters"]["frozen"] == 0


@pytest.mark.parametrize("kind", SHIPPED)
def test_sim_mode_equals_the_offline_formation_bit_for_bit(shipped_runs, offline, kind):
    d = _ok(shipped_runs[kind])
    fm, r = offline[kind]
    log = open_log(d / "run.mcap")
    for name in r.order:
        u = read_series(log, f"/{name}/u")
        y = read_series(log, f"/{name}/signals")
        diag = read_series(log, f"/{name}/diagnostics")
        theta = diag.values[:, diag.names.index("frozen") + 1:]
        assert np.array_equal(u.channel("u"), r.u[name]), name
        assert np.array_equal(y.channel("y")[:fm.steps], r.y[name]), name
        # The diagnostics carry theta after sample k's update, the simulator's arrays before it.
        assert np.array_equal(theta[:-1], r.theta[name][1:]), name
    lead = read_series(log, "/leader/signals")
    assert np.array_equal(lead.channel("y_m")[:fm.steps], r.y_m)


def test_formation_report_from_the_log_and_compare(shipped_runs, tmp_path):
    chain = _ok(shipped_runs["chain"])
    star = _ok(shipped_runs["star"])
    p = tool("refmrac-report", str(chain / "run.mcap"), "--out", str(tmp_path / "rep"))
    assert p.returncode == 0, p.stderr
    rep = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert (tmp_path / "rep" / "formation.png").stat().st_size > 10_000
    f = rep["followers"]
    assert list(f) == ["f1", "f2", "f3", "f4"] and f["f3"]["tracks"] == "f2"
    assert "l2_ratio_to_tracked" not in f["f1"]
    for name in ("f2", "f3", "f4"):   # string amplification along the chain
        assert f[name]["l2_ratio_to_tracked"] > 0 and f[name]["peak_ratio_to_tracked"] > 0
    assert "L2 ratio" in p.stdout and "f4" in p.stdout
    # refmrac-compare takes formation logs: one row per follower.
    p = tool("refmrac-compare", str(star), str(chain), "--out", str(tmp_path / "cmp"))
    assert p.returncode == 0, p.stderr
    cmp = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    labels = [r["label"] for r in cmp["runs"]]
    assert labels == ["formation_star:f2", "formation_star:f3", "formation_star:f4", "formation_chain:f1",
                      "formation_chain:f2", "formation_chain:f3", "formation_chain:f4"]
    row = next(r for r in cmp["runs"] if r["label"] == "formation_chain:f4")
    assert row["max_abs_e_last_window"] == pytest.approx(f["f4"]["max_abs_e_last_window"], rel=1e-9)


def _formation_of_one(fig: str = "config/fig1.yaml") -> dict:
    raw = yaml.safe_load((ROOT / fig).read_text())
    raw["followers"] = [{"name": "f1", "tracks": "leader", "plant": raw.pop("plant")}]
    return raw


def test_a_formation_of_one_through_the_nodes_equals_the_one_follower_run(figure_runs, tmp_path):
    cfg = tmp_path / "one.yaml"
    cfg.write_text(yaml.safe_dump(_formation_of_one()))
    d = tmp_path / "run"
    refmrac_run([cfg, "--clock", "sim", "--out", d, "--duration", "10", "--compose"])
    log = open_log(d / "run.mcap")
    u = read_series(log, "/f1/u").channel("u")
    assert u.size == 1000
    # Today's one-follower run of the same scenario (Figure 1's shared run), over the same samples ...
    fig1, _ = figure_runs["fig1"]
    u_run = read_series(open_log(fig1 / "run.mcap"), "/controller/u").channel("u")[:1000]
    assert np.array_equal(u, u_run)
    # ... and the offline simulator.
    sc = load_config(ROOT / "config/fig1.yaml").with_overrides(duration=10.0)
    assert np.array_equal(u, simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps).u)


def test_wall_mode_star_tracks_in_real_time(tmp_path):
    # 6 s of the shipped star on the wall clock: every follower steps every period with the same
    # staleness rules as one follower.  A loaded machine may bridge a few late periods, and a stall
    # longer than the backlog (3 periods) drops a sample unused: CI once saw one missed, lost and stale
    # each on f4, and a clean clone's suite 13 stale on f3 (2.2 %) while the rest of the machine was busy.
    # 5 % at most: a storm (a clock or a queue gone wrong) makes most periods late.
    d = tmp_path / "w"
    p = refmrac_run(["config/formation_star.yaml", "--clock", "wall", "--duration", "6", "--out", d,
                     "--rt-priority", "20", "--no-record"], timeout=120)
    s = json.loads((d / "summary.json").read_text())
    assert s["clock"] == "wall" and 0.5 < s["real_time_factor"] < 1.5
    for name, f in s["followers"].items():
        c = f["counters"]
        assert f["samples"] == 600, (name, f)
        assert c["missed"] <= 30 and c["lost"] <= 30 and c["stale"] <= 30, (name, c)
        assert np.isfinite(f["max_abs_e"]) and f["max_abs_e"] < 0.1, (name, f)
    assert "f4" in p.stdout


# -- faults ------------------------------------------------------------------------------

def _short_chain(tmp_path, duration: float) -> str:
    """The shipped chain without f4 (three followers), ``duration`` s."""
    raw = yaml.safe_load((ROOT / "config/formation_chain.yaml").read_text())
    raw["followers"] = raw["followers"][:3]
    raw["duration"] = duration
    formation_from_dict(copy.deepcopy(raw))
    cfg = tmp_path / "chain3.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    return str(cfg)


def _kill_when_running(d, key: str, samples: int = 300):
    """SIGKILL node ``key`` of the run into ``d`` once every sample node has started and ``samples`` are logged."""
    def kill():
        pid = node_of_run(d, key, timeout=120, started=("leader", "f1/follower", "f2/follower", "f3/follower"))
        time.sleep(samples / 100 / 4)      # a few hundred samples into the run (it runs at several x real time)
        os.kill(pid, signal.SIGKILL)
    t = threading.Thread(target=kill, daemon=True)
    t.start()
    return t


def _orphans(d) -> list[str]:
    return subprocess.run(["pgrep", "-f", f"{d}/params.yaml"], capture_output=True, text=True).stdout.split()


def test_killing_a_chain_follower_stops_the_run_with_its_name(tmp_path):
    cfg = _short_chain(tmp_path, 60.0)
    d = tmp_path / "run"
    killer = _kill_when_running(d, "f2/follower")
    p = refmrac_run([cfg, "--clock", "sim", "--out", d], timeout=240, check=False)
    killer.join(timeout=10)
    assert p.returncode == 1, p.stderr[-2000:]
    err = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(err) == 1 and "node 'f2/follower' was killed by signal 9 before the run ended" in err[0], err
    assert not _orphans(d)


def test_keep_going_holds_the_followers_behind_and_finishes_the_others(tmp_path):
    cfg = _short_chain(tmp_path, 60.0)
    d = tmp_path / "run"
    killer = _kill_when_running(d, "f2/follower")
    p = refmrac_run([cfg, "--clock", "sim", "--out", d, "--keep-going"], timeout=240, check=False)
    killer.join(timeout=10)
    assert p.returncode == 1, p.stderr[-2000:]        # as make -k: the others finished, the run still failed
    assert "follower f2 was lost (f2/follower was killed by signal 9 at sample" in p.stderr
    assert "Traceback" not in p.stderr
    s = json.loads((d / "summary.json").read_text())
    f = s["followers"]
    assert f["f1"]["status"] == "completed" and f["f1"]["samples"] == 6000 and f["f1"]["counters"]["frozen"] == 0
    assert f["f2"]["status"].startswith("lost: f2/follower was killed by signal 9")
    held = f["f3"]
    assert held["samples"] == 6000 and held["status"].startswith("completed, holding its output")
    assert 0 < held["counters"]["frozen"] < 6000 and held["counters"]["stale"] == held["counters"]["frozen"]
    # The log is complete for every node that lived, and finished (the report read it).
    assert s["missing"] == {}
    log = open_log(d / "run.mcap")
    assert log.counts["/f1/u"] == 6000 and log.counts["/f3/u"] == 6000 and log.counts["/leader/signals"] >= 6000
    u3 = read_series(log, "/f3/u").channel("u")
    diag3 = read_series(log, "/f3/diagnostics")
    frozen = diag3.channel("frozen")
    first = int(np.argmax(frozen > 0))
    assert np.all(u3[first:] == u3[first])          # held from the loss on
    theta = diag3.values[:, diag3.names.index("frozen") + 1:]
    assert np.array_equal(theta[first], theta[-1])   # and no adaptation
    assert (d / "report.json").exists()
    assert not _orphans(d)


def test_more_processes_than_discovery_finds_asks_for_compose(tmp_path, capsys):
    from refmrac_ros.bench.formations import formation
    from refmrac_ros.cli import run_cli
    from refmrac_ros.cli.run import main

    cfg = tmp_path / "star16.yaml"
    cfg.write_text(yaml.safe_dump(formation("star", 16, 5.0).raw))
    assert run_cli("refmrac-run", main, [str(cfg), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("refmrac-run: error: --compose: this run needs 35 DDS participants (34 nodes, a process "
                          "each, the orchestrator, the probes), more than the 32") and err.count("\n") == 1, err
    assert not (tmp_path / "run").exists()
