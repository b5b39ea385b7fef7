"""Sweeps (issue #15): determinism over engines and workers, stop and resume, failures, single runs, bad input."""

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml
from helpers import ROOT, tool

from refmrac_ros.cli import run_cli
from refmrac_ros.cli.sweep import main
from refmrac_ros.sweep.spec import load_sweep, sweep_from_dict
from refmrac_ros.sweep.summary import wilson

CORPUS = sorted((ROOT / "test/corpus/sweeps").glob("*.yaml"))
PWNED = Path("/tmp/refmrac-pwned")

#: 40 runs of Figure 1, 5 s each: a grid of 2 gains, 20 draws each of gamma, the plant's A and theta(0).
SWEEP_40 = {
    "name": "forty", "base": str(ROOT / "config/fig1.yaml"), "seed": 11, "runs": 20, "set": {"duration": 5.0},
    "vary": {"controller.Gamma": {"grid": [2.0, 5.0]}, "controller.gamma": {"log_uniform": [1.0, 20.0]},
             "plant.A": {"relative": 0.05}, "controller.theta0": {"relative": 0.01}},
    "success": "max_abs_e_last_window <= 2e-2",
}


def _write(tmp_path, raw, name="sweep.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(raw, sort_keys=False))
    return p


def _sweep(args, capsys=None) -> int:
    rc = run_cli("refmrac-sweep", main, [str(a) for a in args] + ["--quiet"])
    return rc


@pytest.fixture(scope="module")
def forty(tmp_path_factory):
    """The 40-run sweep with one worker: ``(sweep file, out folder)``."""
    d = tmp_path_factory.mktemp("forty")
    f = _write(d, SWEEP_40)
    assert _sweep([f, "--workers", "1", "--out", d / "w1", "--no-plots"]) == 0
    return f, d / "w1"


def test_rows_have_the_varied_values_metrics_and_seeds(forty):
    f, out = forty
    t = pq.read_table(out / "results.parquet").to_pydict()
    assert t["run"] == list(range(40))
    assert t["v.controller.Gamma"] == [2.0] * 20 + [5.0] * 20           # the grid point is run // runs
    g = np.array(t["v.controller.gamma"])
    assert np.all((g >= 1) & (g <= 20)) and len(set(g)) == 40
    assert all(0 < d <= 0.05 for d in t["v.plant.A"])                    # largest |factor - 1| of the draw
    assert set(t["status"]) == {"ok"} and len(set(t["seed"])) == 40
    s = json.loads((out / "summary.json").read_text())
    assert s["counts"]["ok"] == 40 and s["complete"]
    assert 0 <= s["success_rate"] <= 1 and s["success_rate_ci95"][0] <= s["success_rate"] <= s["success_rate_ci95"][1]
    p = s["percentiles"]["max_abs_e_last_window"]
    assert p["p5"] <= p["p50"] <= p["p95"] <= p["p100"]
    assert len(s["worst"]) == 5


@pytest.mark.parametrize("workers", [2, 4])
def test_more_workers_give_the_same_table(forty, tmp_path, workers):
    f, one = forty
    assert _sweep([f, "--workers", str(workers), "--out", tmp_path / "w", "--no-plots"]) == 0
    assert pq.read_table(tmp_path / "w" / "results.parquet").equals(pq.read_table(one / "results.parquet"))


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_local_dask_cluster_gives_the_same_table(forty, tmp_path):
    f, one = forty
    bin_ = Path(sys.executable).parent
    port = _free_port()
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    sched = subprocess.Popen([str(bin_ / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    workers = [subprocess.Popen([str(bin_ / "dask"), "worker", f"tcp://127.0.0.1:{port}", "--host", "127.0.0.1",
                                 "--nworkers", "1", "--nthreads", "1", "--no-dashboard", "--no-nanny"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env) for _ in range(2)]
    try:
        from distributed import Client

        with Client(f"tcp://127.0.0.1:{port}", timeout=60) as c:
            c.wait_for_workers(2, timeout=60)
        assert _sweep([f, "--scheduler", f"tcp://127.0.0.1:{port}", "--out", tmp_path / "dask", "--no-plots"]) == 0
    finally:
        for p in [*workers, sched]:     # throw-away processes: no need to wait for Dask's graceful close
            p.kill()
        for p in [*workers, sched]:
            p.wait(timeout=20)
    assert pq.read_table(tmp_path / "dask" / "results.parquet").equals(pq.read_table(one / "results.parquet"))
    s = json.loads((tmp_path / "dask" / "summary.json").read_text())
    assert s["engine"] == f"dask at tcp://127.0.0.1:{port}, 2 workers"


def test_ctrl_c_keeps_the_finished_rows_and_resume_completes_the_table(tmp_path):
    raw = dict(SWEEP_40, name="long", runs=250, set={"duration": 1.0})      # 500 runs of 1 s: 5 parts
    f = _write(tmp_path, raw)
    exe = tool("which", "refmrac-sweep").stdout.strip() or "refmrac-sweep"
    # Started as a script's `cmd &` starts it, with SIGINT ignored on entry (`trap '' INT`): the sweep must
    # still stop on it. (It did not: Python raises no KeyboardInterrupt for a signal ignored at start-up;
    # found when a suite started with `nohup ... &` failed here.)
    cmd = " ".join(shlex.quote(a) for a in [exe, str(f), "--workers", "2", "--out", str(tmp_path / "cut"),
                                            "--no-plots", "--quiet"])
    p = subprocess.Popen(["sh", "-c", f"trap '' INT; exec {cmd}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    parts = tmp_path / "cut" / "parts"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(parts.glob("part-*.parquet"))) < 2:
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "interrupted" in err and f"--resume --out {tmp_path / 'cut'} completes it" in err and "Traceback" not in err
    cut = pq.read_table(tmp_path / "cut" / "results.parquet")
    assert 0 < cut.num_rows < 500
    assert _sweep([f, "--workers", "2", "--out", tmp_path / "cut", "--resume", "--no-plots"]) == 0
    assert _sweep([f, "--workers", "1", "--out", tmp_path / "whole", "--no-plots"]) == 0
    whole = pq.read_table(tmp_path / "whole" / "results.parquet")
    resumed = pq.read_table(tmp_path / "cut" / "results.parquet")
    assert resumed.equals(whole)
    runs = cut.column("run").to_pylist()               # the rows kept at the cut are the whole sweep's
    assert cut.equals(whole.take(runs))


def test_refused_and_diverged_cases_are_rows_with_reasons(tmp_path):
    raw = {"name": "refusing", "base": str(ROOT / "config/fig1.yaml"), "seed": 3, "runs": 4,
           "set": {"duration": 3.0},
           "vary": {"controller.sign_kp": {"grid": [-1, 1]},        # +1 is not the plant's sign: refused
                    "leader": {"random": {"order": [1, 3], "relative_degree": [1, 3]}}},
           "success": "max_abs_e_last_window <= 1e-3"}
    assert _sweep([_write(tmp_path, raw), "--workers", "1", "--out", tmp_path / "r", "--no-plots"]) == 0
    t = pq.read_table(tmp_path / "r" / "results.parquet").to_pydict()
    rows = list(zip(t["status"], t["reason"], t["v.controller.sign_kp"], t["v.leader.order"],
                    t["v.leader.relative_degree"], strict=True))
    assert len(rows) == 8
    for status, reason, sign, order, rd in rows:
        assert rd is None or 1 <= rd <= order
        if sign == 1:
            assert status == "refused" and "sign_kp" in reason, reason
        elif rd == 1:         # (A2) broken: the leader's relative degree below the aircraft's n* = 2; not drawn again
            assert status == "refused" and "relative degree" in reason, reason
        else:
            assert status == "ok", reason
    assert sum(s == "refused" for s, *_ in rows) >= 4
    # A frozen controller three times the wrong way round diverges: a row, and the sweep goes on.
    raw = {"name": "diverging", "base": str(ROOT / "config/fig1.yaml"), "seed": 3,
           "set": {"duration": 8.0, "controller.adaptive": False},
           "vary": {"controller.theta0": {"grid": [{"nominal_scale": 1.1}, {"nominal_scale": -3.0}]}},
           "success": "max_abs_e_last_window <= 1e-1"}
    assert _sweep([_write(tmp_path, raw, "d.yaml"), "--workers", "1", "--out", tmp_path / "d"]) == 0
    t = pq.read_table(tmp_path / "d" / "results.parquet").to_pydict()
    assert t["status"] == ["ok", "diverged"] and t["success"] == [True, False]
    assert "beyond 1e+06 max |y_m|" in t["reason"][1] or "non-finite" in t["reason"][1]
    assert json.loads(t["v.controller.theta0"][1]) == {"nominal_scale": -3.0}
    s = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert s["counts"] == {"ok": 1, "refused": 0, "diverged": 1, "unstable": 0, "failed": 0} and s["success_rate"] == 0.5
    assert s["worst"][0]["run"] == 1
    assert (tmp_path / "d" / "ecdf.png").exists() and (tmp_path / "d" / "worst_e.png").exists()


def test_only_reproduces_one_runs_row_exactly(forty, tmp_path):
    f, one = forty
    t = pq.read_table(one / "results.parquet").to_pylist()
    assert _sweep([f, "--only", "27", "--out", tmp_path / "o"]) == 0
    row = json.loads((tmp_path / "o" / "run-27" / "row.json").read_text())
    for k, v in t[27].items():      # (the table holds a metric that does not exist, NaN, as null)
        assert row[k] == v, k
    sc = yaml.safe_load((tmp_path / "o" / "run-27" / "scenario.yaml").read_text())
    assert sc["controller"]["Gamma"] == 5.0
    z = np.load(tmp_path / "o" / "run-27" / "trajectories.npz")
    assert np.max(np.abs(z["e"][-1000:])) == pytest.approx(row["max_abs_e_last_window"], rel=1e-12)


def test_an_existing_table_is_kept_unless_resumed(forty, capsys):
    f, one = forty
    assert _sweep([f, "--out", one]) == 2
    assert "holds this sweep's results (" in capsys.readouterr().err


@pytest.mark.parametrize("path", CORPUS, ids=lambda p: p.stem)
def test_hostile_sweep_files_are_one_line(path, tmp_path, capsys):
    first = path.read_text().splitlines()[0]
    field, reason = (s.strip() for s in first[len("# expect: "):].split("|"))
    PWNED.unlink(missing_ok=True)
    rc = run_cli("refmrac-sweep", main, [str(path), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1, err
    assert lines[0].startswith(f"refmrac-sweep: error: {field}:") or f"/{field}:" in lines[0], lines[0]
    assert reason in lines[0], lines[0]
    assert not (tmp_path / "o").exists() and not PWNED.exists()


def test_spec_rejects_bad_options(forty, capsys):
    f, _ = forty
    assert run_cli("refmrac-sweep", main, [str(f), "--workers", "0"]) == 2
    assert "--workers: must be from 1 to 256" in capsys.readouterr().err
    assert run_cli("refmrac-sweep", main, [str(f), "--runs", "9000000"]) == 2
    assert "--runs" in capsys.readouterr().err
    assert run_cli("refmrac-sweep", main, [str(f), "--only", "40", "--out", "/tmp/refmrac-none"]) == 2
    assert "--only: run 40 is not in this sweep of 40 runs" in capsys.readouterr().err


def test_the_seeds_are_the_sweep_seeds_children():
    spec = sweep_from_dict(dict(SWEEP_40))
    from refmrac_ros.sweep.runner import run_seed

    child = np.random.SeedSequence(11).spawn(40)[33]
    assert np.array_equal(run_seed(spec, 33).generate_state(4), child.generate_state(4))


def test_wilson_interval_against_published_values():
    # Wilson (1927) as in Newcombe (1998), Table I: 81 of 263 -> 0.2553 to 0.3662; 0 of 10 -> 0 to 0.2775.
    lo, hi = wilson(81, 263)
    assert (round(lo, 4), round(hi, 4)) == (0.2553, 0.3662)
    lo, hi = wilson(0, 10)
    assert lo == 0 and round(hi, 4) == 0.2775


def test_shipped_sweeps_are_valid():
    for p in sorted((ROOT / "config/sweeps").glob("*.yaml")):
        spec = load_sweep(p)
        assert spec.total >= 1 and spec.success.metric in spec.metrics, p


def test_the_sweep_corpus_size_is_the_documented_one():
    import re

    doc = (ROOT / "docs" / "reliability.md").read_text()
    assert re.search(r"hostile sweep files \(`test/corpus/sweeps/`\) \| (\d+) \|", doc)[1] == str(len(CORPUS))
    assert len(CORPUS) >= 15
