"""The node set under real-world conditions: the same numbers as the simulator, truth recorded, compared."""

import json
import shutil
import subprocess

import numpy as np
import pytest
import yaml
from helpers import refmrac_run

from refmrac_ros.config import load_scenario
from refmrac_ros.core.simulate import simulate
from refmrac_ros.record.mcapio import open_log
from refmrac_ros.report.report import read_series, report
from refmrac_ros.ros.topics import sample_topics

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

T = sample_topics()
CONDITIONS = {
    "plant": {"noise": {"std": 1.0e-3, "seed": 7},
              "input_disturbance": {"sum": [{"sine": {"amplitude": 0.02, "frequency": 2.0}},
                                            {"noise": {"std": 0.01, "bandwidth": 5.0, "seed": 3}}]},
              "changes": [{"at": 6.0, "b_scale": 0.5}]},
    "leader": {"noise": {"std": 1.0e-4, "seed": 9}},
    "controller": {"robust": {"projection": {"theta_max": 2.0e4, "rho_min": 5.0e-3}, "dead_zone": 2.0e-5}},
}


def run_sim(cfg, out):
    """``refmrac-run cfg --clock sim`` on a domain of its own (recorded into ``out``)."""
    refmrac_run([cfg, "--clock", "sim", "--out", out])


@pytest.fixture(scope="module")
def disturbed_run(tmp_path_factory):
    """One sim-mode run of Figure 2 for 12 s with every condition on (recorded)."""
    tmp = tmp_path_factory.mktemp("conditions")
    raw = yaml.safe_load(open("config/fig2.yaml"))
    raw.update(name="disturbed", duration=12.0)
    for part, extra in CONDITIONS.items():
        raw[part].update(extra)
    cfg = tmp / "disturbed.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    run_sim(cfg, tmp / "run")
    return load_scenario(cfg), tmp / "run", tmp


def test_nodes_equal_the_simulator_bit_for_bit_under_every_condition(disturbed_run):
    sc, out, _ = disturbed_run
    ref = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    log = open_log(out / "run.mcap")
    N = sc.steps
    got = {
        "y published": (read_series(log, T["follower"]).channel("y"), ref.y_meas),
        "y true": (read_series(log, T["truth"]).channel("y"), ref.y),
        "d": (read_series(log, T["truth"]).channel("d"), ref.d),
        "y_m published": (read_series(log, T["leader"]).channel("y_m"), ref.y_m_meas),
        "y_m true": (read_series(log, T["leader_truth"]).channel("y_m"), ref.y_m),
        "u": (read_series(log, T["u"]).channel("u"), ref.u),
    }
    for name, (nodes, sim) in got.items():
        assert nodes.size >= N, name
        assert np.array_equal(nodes[:N], sim), name
    # diagnostics carry theta after this sample's update; the simulator records the theta used
    theta = read_series(log, T["diagnostics"]).values[:N, -ref.theta.shape[1]:]
    assert np.array_equal(theta[:-1], ref.theta[1:])


def test_report_uses_the_true_error(disturbed_run):
    sc, out, _ = disturbed_run
    ref = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    rep = report(out / "run.mcap", None, plots=False)
    m = rep.metrics
    assert m["error_source"].startswith("true")
    assert m["tracking"]["max_abs_e"] == pytest.approx(ref.max_abs_e(), rel=1e-12)
    measured = ref.y_meas - ref.y_m_meas
    assert m["tracking_measured"]["max_abs_e"] == pytest.approx(float(np.max(np.abs(measured))), rel=1e-12)
    assert m["tracking_measured"]["max_abs_e"] != m["tracking"]["max_abs_e"]


def test_compare_puts_a_log_and_simulator_runs_side_by_side(disturbed_run):
    sc, out, tmp = disturbed_run
    sim_a = tmp / "sim-fig2"
    p = subprocess.run([shutil.which("refmrac-sim"), "config/fig2.yaml", "--duration", "12", "--out", str(sim_a)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    cmp = tmp / "cmp"
    p = subprocess.run([shutil.which("refmrac-compare"), str(out), str(sim_a), "--label", "disturbed",
                        "--label", "ideal", "--after", "6", "--out", str(cmp)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert "disturbed" in p.stdout and "ideal" in p.stdout
    rows = json.loads((cmp / "compare.json").read_text())["runs"]
    assert [r["label"] for r in rows] == ["disturbed", "ideal"]
    ideal = simulate(*(lambda s: (s.make_leader(), s.make_plant(), s.make_controller()))(
        load_scenario("config/fig2.yaml").with_overrides(duration=12.0)), 1200)
    assert rows[1]["max_abs_e_after"] == pytest.approx(ideal.max_abs_e(6.0), rel=1e-12)
    assert rows[0]["max_abs_e_after"] > rows[1]["max_abs_e_after"]
    for png in ("compare_e.png", "compare_theta.png"):
        assert (cmp / png).stat().st_size > 10_000


@pytest.mark.parametrize("args,msg", [
    (["nowhere"], "no such file or folder"),
    (["config"], "holds neither run.mcap nor trajectories.npz"),
    (["config/fig1.yaml"], "must be a .mcap log"),
    (["runs", "--label", "a", "--label", "b"], "labels for 1 runs"),
])
def test_compare_bad_input_is_one_line(tmp_path, args, msg):
    p = subprocess.run([shutil.which("refmrac-compare"), *args, "--out", str(tmp_path / "c")], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and msg in lines[0], p.stderr
    assert not (tmp_path / "c").exists()


def test_baseline_runs_as_a_node_and_equals_the_simulator(tmp_path):
    """The fifth controller choice through the nodes (5 s, sim mode, recorded)."""
    from refmrac_ros.bench.conditions import variant

    raw = variant("fig2", duration=5.0, scheme="of_mrac", diff_tau=0.05, name="baseline").raw
    cfg = tmp_path / "baseline.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    run_sim(cfg, tmp_path / "run")
    sc = load_scenario(cfg)
    ref = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    log = open_log(tmp_path / "run" / "run.mcap")
    assert np.array_equal(read_series(log, T["u"]).channel("u")[:sc.steps], ref.u)
    diag = read_series(log, T["diagnostics"])
    assert diag.names[-8:] == ["theta_1.0", "theta_1.1", "theta_1.2", "theta_2.0", "theta_2.1", "theta_2.2",
                               "theta_20", "theta_3"]


def _nodes_equal_simulator(config, name, tmp_path, duration=8.0, controller=None):
    """Run ``config`` (its ``controller`` entries updated) for ``duration`` s through the nodes (sim mode); y, y_m,
    u (and the ramp's slope), theta equal the simulator's.
    """
    raw = yaml.safe_load(open(config))
    raw.update(name=name, duration=duration)
    raw["controller"].update(controller or {})
    cfg = tmp_path / f"{name}.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    run_sim(cfg, tmp_path / "run")
    sc = load_scenario(cfg)
    ref = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    log = open_log(tmp_path / "run" / "run.mcap")
    N = sc.steps
    for what, nodes, sim in (("y", read_series(log, T["follower"]).channel("y"), ref.y),
                             ("y_m", read_series(log, T["leader"]).channel("y_m"), ref.y_m),
                             ("u", read_series(log, T["u"]).channel("u"), ref.u),
                             *([("u_slope", read_series(log, T["u"]).channel("u_slope"), ref.u_slope)]
                               if ref.u_slope is not None else [])):
        assert nodes.size >= N, what
        assert np.array_equal(nodes[:N], sim), what
    theta = read_series(log, T["diagnostics"]).values[:N, -ref.theta.shape[1]:]
    assert np.array_equal(theta[:-1], ref.theta[1:])
    return sc


def test_sampled_design_through_the_nodes_equals_the_simulator_bit_for_bit(tmp_path):
    """config/unlike_leader.yaml (design: sampled, of_ym), 8 s in sim mode, recorded."""
    sc = _nodes_equal_simulator("config/unlike_leader.yaml", "unlike-nodes", tmp_path)
    assert sc.controller_design == "sampled"


def test_the_ramp_hold_through_the_nodes_equals_the_simulator_bit_for_bit(tmp_path):
    """config/first_order_leader.yaml (u_hold: ramp), 6 s at 10 Hz: the controller sends u and its slope, the follower
    applies both, and the controller node also fits the leader and removes the slope jumps of x_m and y (the
    kernel's leader fit and its corrections), as the simulator does.
    """
    sc = _nodes_equal_simulator("config/first_order_leader.yaml", "ramp-nodes", tmp_path, duration=6.0)
    assert sc.u_hold == "ramp" and sc.make_controller().bank.kinks.shape[0] == 2


def test_least_squares_through_the_nodes_equals_the_simulator_bit_for_bit(tmp_path):
    """config/unknown_leader_20_fig2.yaml (least squares from the follower's own model), 8 s in sim mode."""
    sc = _nodes_equal_simulator("config/unknown_leader_20_fig2.yaml", "ls-nodes", tmp_path)
    assert sc.law.kind == "least_squares"


def test_the_defaults_on_a_drawn_leader_of_another_order_through_the_nodes_equal_the_simulator(tmp_path):
    """A leader drawn by config/sweeps/unknown_leaders.yaml of an order other than the follower's, the scenario
    naming neither design, law nor start (the defaults from {nominal_of: follower}), 8 s in sim mode.
    """
    from refmrac_ros.sweep.runner import case
    from refmrac_ros.sweep.spec import load_sweep

    spec = load_sweep("config/sweeps/unknown_leaders.yaml")
    n = spec.runs_per_point
    draws = (case(spec, 2 * n + i) for i in range(n))        # the grid's third point: 100 Hz
    raw = next(c.raw for c in draws if len(c.raw["leader"]["A"]) != 4)
    assert raw["rate"] == 100.0
    assert not {"design", "law", "theta0", "rho0"} & set(raw["controller"])
    cfg = tmp_path / "drawn.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    sc = _nodes_equal_simulator(cfg, "drawn-nodes", tmp_path)
    assert (sc.law.kind, sc.controller_design) == ("least_squares", "sampled") and sc.leader.n != sc.plant.n
