"""A sweep folder belongs to one sweep (issue #40): fingerprints, locks, no-follow writes, lost workers, Dask timeouts.

Each test reproduces a finding of the third reliability round as written and checks what the sweep does now.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pyarrow.parquet as pq
import pytest
import yaml
from helpers import ROOT

from refmrac_ros.cli import run_cli
from refmrac_ros.cli.sweep import main
from refmrac_ros.files import ResultFolder
from refmrac_ros.sweep.spec import sweep_from_dict
from refmrac_ros.sweep.table import ResultTable, fingerprint, write_sweep_record

#: 12 runs of Figure 1, 2 s each.
SMALL = {"name": "small", "base": str(ROOT / "config/fig1.yaml"), "seed": 5, "runs": 6, "set": {"duration": 2.0},
         "vary": {"controller.Gamma": {"grid": [1.0, 5.0]}, "controller.gamma": {"uniform": [1.0, 5.0]}},
         "success": "max_abs_e_last_window <= 1e-1"}


def _write(d, raw, name="sweep.yaml"):
    p = d / name
    p.write_text(yaml.safe_dump(raw, sort_keys=False))
    return p


def _sweep(args, capsys=None):
    rc = run_cli("refmrac-sweep", main, [str(a) for a in args] + ["--quiet", "--no-plots"])
    err = capsys.readouterr().err if capsys is not None else ""
    return rc, err


def _one_line(rc, err):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    return rc == 2 and len(lines) == 1 and "Traceback" not in err


def _partial(out, raw, rows=3):
    """A killed sweep's folder: its sweep.json and one part of ``rows`` finished rows, no table."""
    spec = sweep_from_dict(raw)
    fp = fingerprint(spec.portable())
    out.mkdir(parents=True, exist_ok=True)
    write_sweep_record(out, spec.name, fp, spec.total)
    from refmrac_ros.sweep.runner import run_case

    t = ResultTable(out, spec.columns(), fp)
    t.add([run_case(spec, i)[0] for i in range(rows)])
    t.flush()
    return spec


def test_resume_after_editing_the_sweep_file_is_refused_and_the_table_kept(tmp_path, capsys):
    f = _write(tmp_path, SMALL)
    _partial(tmp_path / "o", SMALL)
    edited = dict(SMALL, vary=dict(SMALL["vary"], **{"controller.Gamma": {"grid": [100.0, 200.0]}}))
    rc, err = _sweep([_write(tmp_path, edited, "edited.yaml"), "--out", tmp_path / "o", "--resume"], capsys)
    assert _one_line(rc, err) and "holds another sweep (small, fingerprint" in err, err
    assert not (tmp_path / "o" / "results.parquet").exists()
    rc, err = _sweep([f, "--out", tmp_path / "o", "--resume", "--workers", "1"], capsys)   # its own file completes it
    assert rc == 0, err
    t = pq.read_table(tmp_path / "o" / "results.parquet").to_pydict()
    assert t["run"] == list(range(12)) and set(t["v.controller.Gamma"]) == {1.0, 5.0}


def test_resume_with_another_sweep_file_is_refused(tmp_path, capsys):
    _partial(tmp_path / "o", SMALL)
    other = {"name": "sweepb", "base": str(ROOT / "config/fig2.yaml"), "seed": 9, "runs": 3,
             "set": {"duration": 1.0}, "vary": {"controller.gamma": {"grid": [2.0, 3.0]}},
             "success": "max_abs_e_last_window <= 1e-1"}
    rc, err = _sweep([_write(tmp_path, other, "b.yaml"), "--out", tmp_path / "o", "--resume"], capsys)
    assert _one_line(rc, err) and "holds another sweep (small" in err and "not sweepb" in err, err


def test_leftover_parts_are_refused_without_resume(tmp_path, capsys):
    f = _write(tmp_path, SMALL)
    _partial(tmp_path / "o", SMALL)
    rc, err = _sweep([f, "--out", tmp_path / "o"], capsys)                 # the same sweep: says --resume
    assert _one_line(rc, err) and "holds this sweep's results" in err and "--resume" in err, err
    other = dict(SMALL, name="other", seed=6)
    rc, err = _sweep([_write(tmp_path, other, "b.yaml"), "--out", tmp_path / "o"], capsys)   # another: refused
    assert _one_line(rc, err) and "holds earlier results (parts, sweep.json); use --overwrite" in err, err
    rc, err = _sweep([_write(tmp_path, other, "b.yaml"), "--out", tmp_path / "o", "--overwrite", "--workers", "1"],
                     capsys)
    assert rc == 0, err
    t = pq.read_table(tmp_path / "o" / "results.parquet")
    assert t.num_rows == 12 and json.loads((tmp_path / "o" / "sweep.json").read_text())["name"] == "other"


def test_a_part_of_another_sweep_in_the_folder_is_never_merged(tmp_path, capsys):
    f = _write(tmp_path, SMALL)
    spec = _partial(tmp_path / "o", SMALL)
    foreign = ResultTable(tmp_path / "o", spec.columns(), "0" * 64)      # another fingerprint, planted
    foreign._n = 50
    foreign.add([{"run": 7, "seed": 0, "status": "ok"}])
    foreign.flush()
    rc, err = _sweep([f, "--out", tmp_path / "o", "--resume", "--workers", "1"], capsys)
    assert _one_line(rc, err) and "belongs to another sweep" in err, err


def test_two_sweeps_cannot_write_one_folder_at_once(tmp_path, capsys):
    f = _write(tmp_path, SMALL)
    with ResultFolder(tmp_path / "o"):                 # as a running sweep holds it
        rc, err = _sweep([f, "--out", tmp_path / "o"], capsys)
        assert _one_line(rc, err) and "is in use by another run" in err, err
    assert not (tmp_path / "o" / "results.parquet").exists()


def test_planted_symlinks_at_the_table_and_parts_are_never_written_through(tmp_path, capsys):
    f = _write(tmp_path, SMALL)
    victim = tmp_path / "victim"
    victim.write_text("keep me")
    spec = _partial(tmp_path / "o", SMALL)
    (tmp_path / "o" / "results.parquet.tmp").symlink_to(victim)
    rc, err = _sweep([f, "--out", tmp_path / "o", "--resume", "--workers", "1"], capsys)
    assert rc == 0, err
    assert victim.read_text() == "keep me"
    table = tmp_path / "o" / "results.parquet"
    assert table.is_file() and not table.is_symlink() and pq.read_table(table).num_rows == spec.total
    assert not (tmp_path / "o" / "results.parquet.tmp").exists()
    # out/parts as a symlink: one line, nothing written where it points
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = tmp_path / "p"
    out.mkdir()
    (out / "parts").symlink_to(elsewhere)
    rc, err = _sweep([f, "--out", out, "--overwrite", "--workers", "1"], capsys)
    assert rc == 0 and list(elsewhere.iterdir()) == [], err      # --overwrite unlinked the link, never followed it


def test_the_parts_folder_as_a_symlink_is_one_line(tmp_path):
    from refmrac_ros.errors import OutputError

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "parts").symlink_to(elsewhere)
    with pytest.raises(OutputError, match="not the sweep's parts folder; not written through"):
        ResultTable(tmp_path, {"run": "int"}, "f")
    assert list(elsewhere.iterdir()) == []


def test_a_recorded_run_is_never_replaced_by_a_sweep_or_a_simulation(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.mcap").write_bytes(b"log")
    (run / "summary.json").write_text('{"run_id": "r1"}\n')
    rc, err = _sweep([_write(tmp_path, SMALL), "--out", run], capsys)
    assert _one_line(rc, err) and "holds earlier results (run.mcap, summary.json); use --overwrite" in err, err
    from refmrac_ros.cli.sim import main as sim

    rc = run_cli("refmrac-sim", sim, ["config/fig1.yaml", "--duration", "1", "--out", str(run)])
    err = capsys.readouterr().err
    assert _one_line(rc, err) and "holds earlier results (run.mcap, summary.json)" in err, err
    assert (run / "summary.json").read_text() == '{"run_id": "r1"}\n'


def test_only_twice_and_only_out_of_range(tmp_path, capsys):
    f = _write(tmp_path, SMALL)
    rc, err = _sweep([f, "--out", tmp_path / "o", "--only", "99"], capsys)
    assert _one_line(rc, err) and not (tmp_path / "o").exists()          # refused: nothing left behind
    assert _sweep([f, "--out", tmp_path / "o", "--only", "3"], capsys)[0] == 0
    row = (tmp_path / "o" / "run-3" / "row.json").read_text()
    rc, err = _sweep([f, "--out", tmp_path / "o", "--only", "3"], capsys)
    assert _one_line(rc, err) and "holds earlier results" in err, err
    assert (tmp_path / "o" / "run-3" / "row.json").read_text() == row
    assert _sweep([f, "--out", tmp_path / "o", "--only", "3", "--overwrite"], capsys)[0] == 0


def test_a_killed_pool_worker_is_replaced_and_every_row_kept(tmp_path):
    raw = dict(SMALL, name="killed", runs=80, set={"duration": 1.0})
    f = _write(tmp_path, raw)
    p = subprocess.Popen([sys.executable, "-m", "refmrac_ros.cli.sweep", str(f), "--workers", "2", "--out",
                          str(tmp_path / "o"), "--quiet", "--no-plots"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    killed = None
    deadline = time.monotonic() + 120
    while killed is None and time.monotonic() < deadline and p.poll() is None:
        kids = subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True, text=True).stdout.split()
        workers = [int(k) for k in kids]
        if len(workers) >= 2 and (tmp_path / "o" / "parts").is_dir():
            os.kill(workers[0], signal.SIGKILL)
            killed = workers[0]
        time.sleep(0.05)
    out, err = p.communicate(timeout=300)
    assert killed is not None, "no worker to kill"
    assert p.returncode == 0 and "Traceback" not in err, err
    t = pq.read_table(tmp_path / "o" / "results.parquet").to_pydict()
    assert t["run"] == list(range(160))


def _server(reply: bytes | None):
    """A TCP server on 127.0.0.1 that accepts and then says ``reply`` (None: nothing, ever)."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(8)
    conns = []

    def serve():
        while True:
            try:
                c, _ = s.accept()
            except OSError:
                return
            conns.append(c)
            if reply is not None:
                try:
                    c.sendall(reply)
                except OSError:
                    pass
    threading.Thread(target=serve, daemon=True).start()
    return s, conns


@pytest.mark.parametrize("reply", [None, b"\xff" * 64 + b"junk" * 100], ids=["silent", "junk"])
def test_a_scheduler_that_never_answers_or_answers_junk_is_one_line_in_bounded_time(reply):
    """The findings: a --scheduler that accepts and never answers hung past 120 s; one that answers junk gave a
    traceback ("Unable to allocate 3.07 EiB"). Both are one line (ConfigError) within the handshake timeout.
    """
    pytest.importorskip("distributed")
    from refmrac_ros.errors import ConfigError
    from refmrac_ros.sweep.engines import DaskEngine

    s, conns = _server(reply)
    port = s.getsockname()[1]
    t0 = time.monotonic()
    try:
        with pytest.raises(ConfigError, match="--scheduler: cannot reach the Dask scheduler at tcp://127.0.0.1"):
            DaskEngine(f"tcp://127.0.0.1:{port}", timeout=2.0)
    finally:
        s.close()
        for c in conns:
            c.close()
    assert time.monotonic() - t0 < 30                     # 2 s for the handshake, with margin for a loaded machine


def test_an_unreachable_scheduler_leaves_no_folder(tmp_path, capsys):
    s, conns = _server(None)
    port = s.getsockname()[1]
    try:
        rc, err = _sweep([_write(tmp_path, SMALL), "--scheduler", f"tcp://127.0.0.1:{port}", "--scheduler-timeout",
                          "1", "--out", tmp_path / "o"], capsys)
    finally:
        s.close()
        for c in conns:
            c.close()
    assert _one_line(rc, err) and "cannot reach the Dask scheduler" in err, err
    assert not (tmp_path / "o").exists()


def test_a_run_that_ends_far_off_its_leader_is_unstable_not_ok():
    """The finding: a run ending at an error of thousands of rad was ``ok`` (``diverged`` starts at 1e6 max |y_m|).
    A frozen controller with its reference gain at -2 theta_3* ends at about 3 max |y_m|: ``unstable``, never a
    success, with the threshold in the reason.
    """
    from refmrac_ros.config import load_scenario
    from refmrac_ros.sweep.runner import UNSTABLE_FACTOR, run_case

    n = load_scenario(ROOT / "config/fig1.yaml").design.theta.size
    raw = {"name": "u", "base": str(ROOT / "config/fig1.yaml"), "runs": 1,
           "set": {"duration": 20.0, "controller.adaptive": False},
           "vary": {"controller.theta0": {"grid": [{"nominal_scale": 1.0}, {"nominal_scale": [1.0] * (n - 1) + [-2.0]}]}},
           "success": "max_abs_e_last_window <= 10"}
    spec = sweep_from_dict(raw)
    good, bad = (run_case(spec, i)[0] for i in (0, 1))
    assert good["status"] == "ok" and good["success"]
    assert bad["status"] == "unstable" and not bad["success"], bad
    assert bad["max_abs_e_last_window"] > UNSTABLE_FACTOR * bad["y_m_peak"]
    assert f"beyond {UNSTABLE_FACTOR:g} max |y_m|" in bad["reason"]
