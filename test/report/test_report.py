"""refmrac-report on recorded runs: the same numbers as the offline simulator."""

import json

import numpy as np
import pytest
from helpers import FIGURE_RUN_S, refmrac_run

from refmrac_ros.config import load_scenario
from refmrac_ros.core.simulate import simulate
from refmrac_ros.report.metrics import tracking_metrics
from refmrac_ros.ros.topics import sample_topics

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

T = sample_topics()
SAMPLE = [T["leader"], T["follower"], T["u"], T["diagnostics"]]


def record(args):
    """A recorded run on a domain of its own."""
    return refmrac_run(args, timeout=300)


@pytest.mark.parametrize("fig", ["fig1", "fig2", "fig3", "fig4"])
def test_report_matches_offline_simulator(figure_runs, fig):
    d, p = figure_runs[fig]
    figures = ("tracking.png", "estimates.png") if fig == "fig1" else ()    # the other runs are made --no-plots
    for f in ("report.txt", "report.json", *figures):
        assert (d / f).stat().st_size > 0, f
    for f in figures:
        assert (d / f).read_bytes()[:4] == b"\x89PNG"
    assert fig == "fig1" or not (d / "tracking.png").exists()
    got = json.loads((d / "report.json").read_text())
    sc = load_scenario(f"config/{fig}.yaml").with_overrides(duration=FIGURE_RUN_S[fig])
    ctrl = sc.make_controller()
    r = simulate(sc.make_leader(), sc.make_plant(), ctrl, sc.steps)
    want = tracking_metrics(r.t, r.e)
    for k in ("max_abs_e", "max_abs_e_first_window", "max_abs_e_last_window", "rms_e"):
        assert got["tracking"][k] == pytest.approx(want[k], rel=1e-9, abs=1e-15), k
    assert got["tracking"]["settling_time_1e-3"] == pytest.approx(want["settling_time_1e-3"], abs=1e-9, nan_ok=True)
    assert np.allclose(got["theta_final"], ctrl.theta, rtol=1e-9)  # after the last update
    assert got["samples"] == sc.steps and got["rate_hz"] == pytest.approx(100.0)
    assert got["message_counts"][T["u"]] == sc.steps
    assert "report of" in p.stdout and "max |e| last 10 s" in p.stdout


@pytest.mark.parametrize("fig", ["fig1", "fig2"])
def test_summary_and_report_agree_exactly_on_every_shared_metric(figure_runs, fig):
    """One definition per figure (#17): a recorded run's summary takes the report's numbers of the log."""
    d, p = figure_runs[fig]
    s = json.loads((d / "summary.json").read_text())
    rep = json.loads((d / "report.json").read_text())
    assert s["metrics_source"] == "log"
    assert s["samples"] == rep["samples"]
    assert s["max_abs_e"] == rep["tracking"]["max_abs_e"]
    assert s["max_abs_e_last_window"] == rep["tracking"]["max_abs_e_last_window"]
    assert s["window_s"] == rep["tracking"]["window_s"]
    assert s["recorded"] == rep["message_counts"]
    # ... and the printed lines say the same figures.
    last = f"{rep['tracking']['max_abs_e_last_window']:.3e}"
    assert f"final max |e|       {last} rad" in p.stdout and f"max |e| last 10 s   {last} rad" in p.stdout
