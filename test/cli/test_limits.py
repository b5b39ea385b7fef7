"""Limits checked up front: one line and exit 2 before anything starts, never a run that cannot fit."""

import random

import numpy as np
import pytest

from refmrac_ros.cli import run_cli
from refmrac_ros.errors import ConfigError
from refmrac_ros.orchestration.budget import check_log_fits, check_sim_fits
from refmrac_ros.params import clock_of, controller_node_settings


@pytest.mark.parametrize("args, field", [
    (["--start-offset", "nan"], "--start-offset"), (["--rate", "inf"], "--rate"), (["--rate", "0"], "--rate"),
    (["--clock", "1e9"], "--clock"), (["--clock", "nan"], "--clock"), (["--delay", "-1"], "--delay"),
    (["--wait-subscribers", "-3"], "--wait-subscribers"),
])
def test_replay_arguments_that_would_never_end_are_refused(tmp_path, capsys, args, field):
    from refmrac_ros.cli.replay import main

    rc = run_cli("refmrac-replay", main, [str(tmp_path / "run.mcap"), *args])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith(f"refmrac-replay: error: {field}: ") and err.count("\n") == 1, err


def test_refmrac_sim_refuses_what_would_not_fit(capsys):
    from refmrac_ros.cli.sim import main

    assert run_cli("refmrac-sim", main, ["config/fig1.yaml", "--between", "5000"]) == 2
    assert "--between: must be 0 (off) or 2 to 1000" in capsys.readouterr().err
    assert run_cli("refmrac-sim", main, ["config/fig1.yaml", "--rate", "100000", "--duration", "1000"]) == 2
    assert "samples is above the limit of 10,000,000" in capsys.readouterr().err


def test_memory_and_disk_estimates_refuse_a_run_that_cannot_fit(tmp_path):
    with pytest.raises(ConfigError, match="needs up to .* MiB, but .* free"):
        check_log_fits(10**13, tmp_path / "new" / "run")
    assert check_log_fits(10_000, tmp_path) > 0
    with pytest.raises(ConfigError, match="more than half the .* available"):
        check_sim_fits(10**12, 30, 10)
    assert check_sim_fits(10_000, 30, 10) > 0


def test_node_windows_and_wall_rates_are_bounded():
    assert controller_node_settings({"metrics_window": 10.0}, rate=100.0).metrics_window == 10.0
    with pytest.raises(ConfigError, match="metrics_window: must be .*at most 10"):
        controller_node_settings({"metrics_window": 20.0}, rate=100_000.0)      # 2e6 samples
    assert clock_of({"clock": "wall", "rate": 1000.0}) == "wall"
    assert clock_of({"clock": "sim", "rate": 100_000.0}) == "sim"
    with pytest.raises(ConfigError, match="wall mode runs at most 2000 Hz"):
        clock_of({"clock": "wall", "rate": 100_000.0})


def test_compare_refuses_malformed_and_oversized_trajectory_files(tmp_path, capsys, monkeypatch):
    from refmrac_ros.cli.compare import main
    from refmrac_ros.report import compare

    junk = tmp_path / "junk" / "trajectories.npz"
    junk.parent.mkdir()
    junk.write_bytes(random.Random(2).randbytes(3000))
    good = tmp_path / "good" / "trajectories.npz"
    good.parent.mkdir()
    n = 500
    np.savez_compressed(good, t=np.arange(n) * 0.01, e=np.zeros(n), theta=np.zeros((n, 3)), rho=np.ones(n))
    assert run_cli("refmrac-compare", main, [str(junk.parent), str(good.parent), "--no-plots",
                                             "--out", str(tmp_path / "c")]) == 2
    assert "not an npz archive" in capsys.readouterr().err
    monkeypatch.setattr(compare, "MAX_NPZ_BYTES", 1000)        # as if it unpacked to gigabytes
    assert run_cli("refmrac-compare", main, [str(good.parent), str(good.parent), "--no-plots",
                                             "--out", str(tmp_path / "c")]) == 2
    assert "unpacks to" in capsys.readouterr().err
