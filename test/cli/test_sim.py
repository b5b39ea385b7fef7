"""The refmrac-sim console script: outputs, and one-line errors for user mistakes."""

import json
import shutil
import subprocess


def test_sim_writes_summary_and_plots(tmp_path):
    exe = shutil.which("refmrac-sim")
    assert exe, "refmrac-sim is not installed on PATH"
    out = tmp_path / "run"
    p = subprocess.run([exe, "config/fig1.yaml", "--duration", "20", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["steps"] == 2000 and s["scheme"] == "of_ym"
    assert s["metrics"]["max_abs_e_last_window"] < s["metrics"]["max_abs_e_first_window"]
    for f in ("summary.txt", "trajectories.npz", "tracking.png", "estimates.png"):
        assert (out / f).stat().st_size > 0
    assert (out / "tracking.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # 20 s of Figure 1 never settles to 1e-4: said in words, not "nan s"; the speed says what it measures.
    assert "nan" not in p.stdout and "settling to 1e-4    not within the run" in p.stdout
    assert "steps/s (the loop, kernels loaded beforehand)" in p.stdout


def test_sim_bad_config_is_one_line_exit_2(tmp_path, capsys):
    from refmrac_ros.cli import run_cli
    from refmrac_ros.cli.sim import main

    bad = tmp_path / "bad.yaml"
    bad.write_text((open("config/fig1.yaml").read()).replace("rate: 100.0", "rate: -3"))
    assert run_cli("refmrac-sim", main, [str(bad), "--out", str(tmp_path / "o")]) == 2     # in-process: same entry
    err = capsys.readouterr().err
    assert err.strip().count("\n") == 0 and "Traceback" not in err
    assert err.startswith("refmrac-sim: error: ") and "rate" in err and "positive" in err
    assert not (tmp_path / "o").exists()
