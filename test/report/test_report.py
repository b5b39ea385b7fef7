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
    want_s = want["settling_time_1e-3"]            # (JSON has no NaN: a run that never settles is null)
    assert got["tracking"]["settling_time_1e-3"] == (None if want_s != want_s else pytest.approx(want_s, abs=1e-9))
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


def _synthetic_log(path, run_id: str, n: int, foreign: int = 0, formation: bool = False):
    """A run log of ``n`` samples of run ``run_id`` (y_m = sin, y = 0.9 y_m, theta constant), and ``foreign``
    samples of another run on every sample topic, interleaved, with wildly wrong values (a replayed log).
    """
    from refmrac_ros.names import sample_topics
    from refmrac_ros.nodes.controller import DIAG_HEAD
    from refmrac_ros.record.mcapio import RUN_METADATA, RunWriter
    from refmrac_ros.ros.cdr import JointStateCodec

    w = RunWriter(path, compression="none", flush_period=1e9)
    t = sample_topics()
    names = {"leader": ["y_m", "u_m"], "follower": ["y"], "u": ["u"], "diagnostics": DIAG_HEAD + ["theta_3"]}
    for k in names:
        w.add_channel(t[k], "sensor_msgs/msg/JointState", "")
    w.add_metadata(RUN_METADATA, {"scenario": "synthetic", "scheme": "of_ym", "clock": "sim", "rate_hz": "100.0",
                                  "run_id": run_id})
    ours = {k: JointStateCodec(v, run_id) for k, v in names.items()}
    theirs = {k: JointStateCodec(v, "other-run") for k, v in names.items()}

    def values(k, y_m, y):
        return {"leader": [y_m, 0.0], "follower": [y], "u": [0.0],
                "diagnostics": [y - y_m, 0, 0, 1, -0.02, 0, 0, 0, 0, 0, 0, 0, 0, 2.0]}[k]
    for i in range(n):
        st = 10_000_000 * i
        y_m = float(np.sin(0.01 * i))
        for k in names:
            w.add(t[k], st, ours[k].encode(st, values(k, y_m, 0.9 * y_m)), st)
            if i < foreign:
                w.add(t[k], st + 1, theirs[k].encode(st, values(k, 50.0, -50.0)), st + 1)
    w.close()
    return path


def test_a_report_counts_only_its_runs_samples_and_says_how_many_foreign_it_saw(tmp_path):
    """A log replayed into a live run's domain: the recorder logs the foreign samples, the report leaves them out
    (by the run id in every sample's frame_id), counts them, and gives the clean log's numbers.
    """
    from refmrac_ros.report.report import report

    clean = report(_synthetic_log(tmp_path / "clean.mcap", "run-a", 3000), None, plots=False).metrics
    mixed = report(_synthetic_log(tmp_path / "mixed.mcap", "run-a", 3000, foreign=233), None, plots=False).metrics
    assert mixed["samples"] == clean["samples"] == 3000
    assert json.dumps(mixed["tracking"]) == json.dumps(clean["tracking"])      # (NaN == NaN as text)
    assert mixed["foreign_samples"] == {"/controller/diagnostics": 233, "/controller/u": 233, "/follower/signals": 233,
                                        "/leader/signals": 233}
    assert "foreign samples     932 of other runs, left out" in report(tmp_path / "mixed.mcap", None, plots=False).text()


def test_every_json_the_package_writes_is_standard_json(tmp_path):
    """NaN and infinity become null (RFC 8259), read back by a strict parser; a report of a run that never settles
    and a summary with an undefined metric included.
    """
    from refmrac_ros.jsontext import json_text
    from refmrac_ros.report.report import report

    def strict(text):
        def no(c):
            raise ValueError(f"non-standard constant {c}")
        return json.loads(text, parse_constant=no)

    assert strict(json_text({"a": float("nan"), "b": [np.inf, np.float64(-np.inf), np.array([1.0, np.nan])],
                             "c": np.int64(3)})) == {"a": None, "b": [None, None, [1.0, None]], "c": 3}
    report(_synthetic_log(tmp_path / "run.mcap", "r", 200), tmp_path / "rep", plots=False)
    got = strict((tmp_path / "rep" / "report.json").read_text())
    assert got["tracking"]["settling_time_1e-3"] is None          # never settles: NaN before, null now


def _formation_log(path, jitter_ns: int, silent: tuple[str, ...] = ()):
    """A star of two followers (f1, f2 track the leader): y_i = y_m exactly at each sample index; each member stamps
    its samples ``jitter_ns`` apart from the others, as wall mode does (0: sim mode's shared stamps).
    """
    from refmrac_ros.names import sample_topics
    from refmrac_ros.nodes.controller import DIAG_HEAD
    from refmrac_ros.record.mcapio import RUN_METADATA, RunWriter
    from refmrac_ros.ros.cdr import JointStateCodec

    w = RunWriter(path, compression="none", flush_period=1e9)
    lead = sample_topics()["leader"]
    topics = {"leader": (lead, ["y_m", "u_m"], 0)}
    for j, name in enumerate(("f1", "f2"), start=1):
        t = sample_topics(follower_ns=f"/{name}", controller_ns=f"/{name}")
        topics[f"{name}:y"] = (t["follower"], ["y"], j * jitter_ns)
        topics[f"{name}:d"] = (t["diagnostics"], DIAG_HEAD + ["theta_3"], (j + 0.5) * jitter_ns)
    for topic, _, _ in topics.values():
        w.add_channel(topic, "sensor_msgs/msg/JointState", "")
    w.add_metadata(RUN_METADATA, {"scenario": "star", "clock": "wall", "rate_hz": "100.0", "run_id": "r",
                                  "followers": json.dumps({"f1": {"tracks": "leader", "scheme": "of_ym"},
                                                           "f2": {"tracks": "leader", "scheme": "of_ym"}})})
    codecs = {k: JointStateCodec(names, "r") for k, (_, names, _) in topics.items()}
    for i in range(1000):
        y_m = float(np.sin(0.01 * i))
        for k, (topic, names, off) in topics.items():
            if k.split(":")[0] in silent:
                continue
            st = 10_000_000 * i + int(off)
            vals = [y_m, 0.0] if k == "leader" else [y_m] if k.endswith(":y") else [0.0] * (len(names) - 1) + [1.0]
            w.add(topic, st, codecs[k].encode(st, vals), st)
    w.close()
    return path


def test_a_wall_mode_formation_is_reported_pairing_each_sample_with_the_latest_of_its_reference(tmp_path):
    """Wall mode: no two members share a stamp (the finding: "no sample with both its output and its reference's").
    Each controller sample is paired with the latest sample of each member within one period, so the report
    exists and its error is the sim-mode report's.
    """
    from refmrac_ros.report.report import report

    sim = report(_formation_log(tmp_path / "sim.mcap", 0), None, plots=False).metrics
    wall = report(_formation_log(tmp_path / "wall.mcap", 1_000_000), None, plots=False).metrics
    for name in ("f1", "f2"):
        assert sim["followers"][name]["max_abs_e"] == 0.0
        assert wall["followers"][name]["max_abs_e"] == pytest.approx(0.0, abs=1e-12)
    assert wall["samples"] == sim["samples"] == 1000        # each controller's 1000, though on stamps of their own


def test_a_formation_member_lost_before_its_first_sample_is_named_not_a_failed_report(tmp_path):
    """--keep-going with f2 killed before its first sample: the report said "no samples on /f2/signals" and the run
    exited 2; now f2 is reported as without samples and the others' numbers stand (the run then exits 1 naming it).
    """
    from refmrac_ros.report.report import report

    rep = report(_formation_log(tmp_path / "run.mcap", 0, silent=("f2",)), tmp_path / "rep", plots=True)
    m = rep.metrics["followers"]
    assert m["f1"]["max_abs_e"] == 0.0 and m["f1"]["samples"] == 1000
    assert m["f2"]["samples"] == 0 and m["f2"]["status"].startswith("no samples")
    assert "f2" in rep.text() and (tmp_path / "rep" / "formation.png").stat().st_size > 0
