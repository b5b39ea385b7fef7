"""Adaptive laws (refmrac_ros.core.laws): least squares, per-parameter scaling, the step bound, a realistic start."""

import dataclasses

import numpy as np
import pytest
import yaml

from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core import kernels
from refmrac_ros.core.controller import plant_part_mask
from refmrac_ros.core.design import nominal_design
from refmrac_ros.core.laws import (
    DEFAULT_LEADER_PRIOR,
    DEFAULT_PRIOR,
    RELATIVE_ERROR,
    AdaptiveLaw,
    covariance_of,
    default_law,
    least_squares,
    scaled_gain,
    ud_factors,
)
from refmrac_ros.core.simulate import simulate
from refmrac_ros.errors import ConfigError


def _mods(law, nt, h=0.01, Gam=None, gamma=5.0, rho0=-0.02, P0=None):
    m = np.zeros(kernels.N_MODS)
    law.fill(m, h, np.eye(nt) * 5.0 if Gam is None else Gam, gamma, rho0, P0 if P0 is not None else np.eye(nt))
    return m


def test_least_squares_step_is_recursive_least_squares_on_the_linear_parametrisation():
    """One kernel step, against the textbook update computed here in the information form:
    ``P+ = (P^-1 + h phi phi^T / m^2)^-1`` and ``beta+ = beta + h P+ phi epsilon / m^2`` with
    ``phi = [-zeta; theta^T zeta - xi]`` and ``beta = [rho theta; rho]`` (docs/adaptive_laws.md).
    """
    rng = np.random.default_rng(0)
    nt, h, sgn, rho = 6, 0.01, -1.0, -0.3
    A = rng.normal(size=(nt + 1, nt + 1))
    P = A @ A.T + np.eye(nt + 1)
    P0 = np.diag(np.diag(P))
    theta, zeta = rng.normal(size=nt), rng.normal(size=nt) * 10
    eps, xi = 0.7, 0.2
    m2 = 1.0 + zeta @ zeta + xi * xi
    mods = _mods(AdaptiveLaw("least_squares"), nt, h=h, rho0=rho, P0=P0)
    th, r, Pk = theta.copy(), np.array([rho]), ud_factors(P)
    kernels._adapt(th, r, zeta, eps, xi, m2, np.eye(nt), Pk, P0, 5.0, sgn, h, mods, np.empty(4 * (nt + 1)))
    phi = np.append(-zeta, theta @ zeta - xi)
    P_ref = np.linalg.inv(np.linalg.inv(P) + h * np.outer(phi, phi) / m2)
    assert np.allclose(covariance_of(Pk), P_ref, rtol=1e-9, atol=1e-12)
    assert np.all(np.diag(Pk) > 0)
    beta = np.append(rho * theta, rho) + h * P_ref @ phi * eps / m2
    assert np.allclose(th, beta[:nt] / beta[nt], rtol=1e-10)
    assert r[0] == pytest.approx(beta[nt], rel=1e-12)


def test_epsilon_is_the_prediction_error_of_the_linear_parametrisation():
    """The paper's ``epsilon = e + rho xi`` equals ``e - phi^T beta`` for ``beta = [rho theta; rho]``."""
    rng = np.random.default_rng(5)
    theta, zeta, rho, e, xi = rng.normal(size=7), rng.normal(size=7), -0.4, 0.3, 0.8
    phi = np.append(-zeta, theta @ zeta - xi)
    assert e + rho * xi == pytest.approx(e - phi @ np.append(rho * theta, rho), rel=1e-12)


def test_least_squares_estimate_never_moves_away_from_the_truth_on_exact_data():
    """On data of the linear model ``e = phi^T beta*`` the Lyapunov function ``(beta - beta*)^T P^-1 (beta - beta*)``
    falls at every step, from a start 100 times the truth in size, with regressors over 12 decades.
    """
    rng = np.random.default_rng(3)
    nt, h = 8, 0.01
    beta_s = np.append(rng.normal(size=nt), -0.5)
    theta, rho = 100 * rng.normal(size=nt), np.array([-50.0])
    P0 = np.diag(10.0 ** rng.uniform(-2, 10, nt + 1))
    P = P0.copy()
    mods = _mods(AdaptiveLaw("least_squares"), nt, h=h, rho0=-50.0, P0=P0)
    mods[kernels.M_RHO_MIN] = 0.01
    V = np.inf
    for _ in range(300):
        zeta = rng.normal(size=nt) * 10.0 ** rng.uniform(-6, 6)
        wv = rng.normal() * 10.0 ** rng.uniform(-6, 6)
        phi = np.append(-zeta, wv)
        e = phi @ beta_s
        xi = theta @ zeta - wv
        kernels._adapt(theta, rho, zeta, e + rho[0] * xi, xi, 1.0 + zeta @ zeta + xi * xi, np.eye(nt), P, P0, 5.0,
                       -1.0, h, mods, np.empty(4 * (nt + 1)))
        bt = np.append(rho[0] * theta, rho[0]) - beta_s
        V_new = bt @ np.linalg.solve(covariance_of(P), bt)
        assert V_new <= V * (1 + 1e-6)
        V = V_new


def test_rho_is_projected_onto_the_side_of_sign_kp_in_the_covariance_metric():
    """A step that would flip ``rho`` ends at ``sign[k_p] rho = rho_min``, moved along ``P e_rho``."""
    nt = 3
    P0 = np.eye(nt + 1)
    P = P0.copy()
    P[0, nt] = 0.5                  # U couples theta_0 with rho
    mods = _mods(AdaptiveLaw("least_squares"), nt, rho0=-1.0, P0=P0)
    assert mods[kernels.M_RHO_MIN] == pytest.approx(0.1)    # the default floor, |rho(0)| / 10
    theta, rho = np.ones(nt), np.array([-1.0])
    zeta = np.zeros(nt)
    xi = -1.0                       # W_m[u] = 1: the error pushes rho up through zero
    kernels._adapt(theta, rho, zeta, 50.0 + rho[0] * xi, xi, 2.0, np.eye(nt), P, P0, 5.0, -1.0, 1.0, mods,
                   np.empty(4 * (nt + 1)))
    assert rho[0] == pytest.approx(-0.1)
    assert np.all(np.isfinite(theta))


@pytest.mark.parametrize("law", ["gradient", "least_squares"])
def test_rho_keeps_the_sign_of_kp_from_a_start_of_zeros(law):
    """Every law from ``theta(0) = 0`` adapts, and ``rho`` stays on the side of ``sign[k_p]`` (docs/adaptive_laws.md)."""
    raw = _fig2(theta0=[0.0] * 15, rho0=-0.1, law=law, design="sampled")
    raw["duration"] = 60.0
    sc = scenario_from_dict(raw)
    r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    assert np.all(np.isfinite(r.u)) and np.all(r.rho < 0)
    assert np.linalg.norm(r.theta[-1]) > 1.0          # it adapted away from zero
    if law == "least_squares":
        assert r.max_abs_e(50.0) < 1e-3 * np.max(np.abs(r.y_m))


def test_covariance_stays_positive_definite_for_any_step():
    """Priors over 12 decades, regressors over 6, 10,000 steps: the factors stay positive and finite."""
    rng = np.random.default_rng(1)
    nt = 15
    P0 = np.diag(10.0 ** rng.uniform(0, 12, nt + 1))
    P = P0.copy()
    mods = _mods(AdaptiveLaw("least_squares"), nt, P0=P0, rho0=-1.0)
    theta, rho = np.zeros(nt), np.array([-1.0])
    for _ in range(10_000):
        zeta = rng.normal(size=nt) * 10.0 ** rng.uniform(-3, 3)
        m2 = 1.0 + zeta @ zeta
        kernels._adapt(theta, rho, zeta, rng.normal(), 0.0, m2, np.eye(nt), P, P0, 5.0, -1.0, 0.01, mods,
                       np.empty(4 * (nt + 1)))
    assert np.all(np.isfinite(P)) and np.all(np.diag(P) > 0)
    assert np.min(np.linalg.eigvalsh(covariance_of(P))) > 0
    assert np.all(np.isfinite(theta)) and np.isfinite(rho[0])


def test_covariance_resetting_fires_along_the_regressor():
    nt = 4
    P0 = np.eye(nt + 1) * 100.0
    zeta = np.array([1.0, 0.0, 0.0, 0.0])
    mods = _mods(AdaptiveLaw("least_squares", reset=0.1), nt, P0=P0, rho0=-1.0)
    P = P0.copy()
    P[0, 0] = 1.0                   # the gain along e_1 has shrunk to 1 % of P(0)
    kernels._adapt(np.zeros(nt), np.array([-1.0]), zeta, 0.1, 0.0, 2.0, np.eye(nt), P, P0, 5.0, -1.0, 0.01, mods,
                       np.empty(4 * (nt + 1)))
    assert np.array_equal(P, P0)
    P = P0.copy()
    P[1, 1] = 1.0                   # shrunk along another direction: no reset
    kernels._adapt(np.zeros(nt), np.array([-1.0]), zeta, 0.1, 0.0, 2.0, np.eye(nt), P, P0, 5.0, -1.0, 0.01, mods,
                       np.empty(4 * (nt + 1)))
    assert P[1, 1] == 1.0 and P[0, 0] < 100.0


def test_bounded_forgetting_stops_at_the_trace_bound():
    nt = 3
    P0 = np.eye(nt + 1)
    law = AdaptiveLaw("least_squares", forgetting=1.0, P_max_factor=2.0)
    mods = _mods(law, nt, P0=P0, rho0=-1.0)
    P = P0.copy()
    zeta = np.zeros(nt)             # no excitation: forgetting alone
    for _ in range(2000):
        kernels._adapt(np.zeros(nt), np.array([-1.0]), zeta, 0.0, 0.0, 1.0, np.eye(nt), P, P0, 5.0, -1.0, 0.01, mods,
                       np.empty(4 * (nt + 1)))
    assert 2.0 * np.trace(P0) <= np.trace(P) <= 2.0 * np.trace(P0) * 1.011


def test_scaled_gain_keeps_the_mean_and_follows_the_sizes():
    th = np.array([1.0, -10.0, 1e4, 0.0])
    G = scaled_gain(th, 50.0)
    assert G.mean() == pytest.approx(50.0)
    assert G[2] / G[1] == pytest.approx(1e6)
    assert G[3] > 0


def _fig2(**controller):
    raw = yaml.safe_load(open("config/fig2.yaml"))
    raw["controller"].update(controller)
    return raw


@pytest.mark.parametrize("controller, field", [
    ({"law": "newton"}, "controller.law:"),
    ({"law": {"least_squares": {"reset": 1.5}}}, "controller.law.least_squares.reset:"),
    ({"law": {"least_squares": {"P0": -1.0}}}, "controller.law.least_squares.P0:"),
    ({"law": {"least_squares": {"P0": {"scaled": 0}}}}, "controller.law.least_squares.P0.scaled:"),
    ({"law": {"least_squares": {"P0": [1.0, 2.0]}}}, "controller.law:"),
    ({"law": {"least_squares": {"step": 1}}}, "controller.law.least_squares.step:"),
    ({"law": {"gradient": {"P0": 1}}}, "controller.law.gradient.P0:"),
    ({"law": {"gradient": {}, "least_squares": {}}}, "controller.law:"),
    ({"theta0": {"nominal_of": "leader"}}, "controller.theta0.nominal_of:"),
    ({"Gamma": {"scaled": -1}}, "controller.Gamma.scaled:"),
])
def test_bad_law_settings_are_one_line_errors(controller, field):
    with pytest.raises(ConfigError) as exc:
        scenario_from_dict(_fig2(**controller))
    assert str(exc.value).startswith(field), str(exc.value)
    assert "\n" not in str(exc.value)


def test_nominal_of_follower_is_the_design_for_a_leader_like_the_follower():
    sc = load_scenario("config/unknown_leader_20_fig2.yaml")
    own = nominal_design(sc.scheme, sc.plant, sc.plant, sc.P_m, sc.Lambda, sc.Lambda_e)
    assert np.array_equal(sc.theta0, own.theta) and sc.rho0 == own.rho
    assert not np.allclose(sc.theta0, sc.design.theta, rtol=1e-3)   # the true leader is another
    assert sc.law == least_squares(sc.h, prior=0.2)


def test_scaled_gamma_in_a_scenario():
    sc = scenario_from_dict(_fig2(Gamma={"scaled": 500.0}))
    assert np.array_equal(sc.Gamma, scaled_gain(sc.theta0, 500.0))


def test_the_paper_figures_name_the_papers_law_and_design():
    """Figures 1-4 name ``law: gradient`` and ``design: continuous``; every branch of the kernel is the paper's law
    but the floor on ``rho`` (|rho(0)| / 10, which their runs never reach: the golden file holds bit for bit).
    """
    for fig in ("fig1", "fig2", "fig3", "fig4"):
        sc = load_scenario(f"config/{fig}.yaml")
        c = sc.make_controller()
        assert c.law.kind == "gradient" and c.design == "continuous"
        law_mods = np.delete(c.mods, [kernels.M_GAMMA_DIAGONAL, kernels.M_RHO_MIN])
        assert np.all(law_mods == 0.0)
        assert c.mods[kernels.M_GAMMA_DIAGONAL] == 1.0     # Gamma = gamma I: the gradient step's short form
        assert c.mods[kernels.M_RHO_MIN] == pytest.approx(0.1 * abs(sc.rho0))


def test_a_scenario_that_names_neither_gets_least_squares_and_the_sampled_design():
    raw = _fig2()
    for key in ("design", "law", "theta0", "rho0", "Gamma", "gamma"):
        raw["controller"].pop(key)
    sc = scenario_from_dict(raw)
    c = sc.make_controller()
    assert c.law == default_law("least_squares", sc.h) == least_squares(sc.h)
    assert c.design == "sampled" == sc.controller_design
    own = scenario_from_dict(_fig2(theta0={"nominal_of": "follower"}, rho0={"nominal_of": "follower"}))
    assert np.array_equal(sc.theta0, own.theta0) and sc.rho0 == own.rho0     # the realistic start
    assert c.law.leader_factor == pytest.approx(DEFAULT_LEADER_PRIOR / DEFAULT_PRIOR)


def test_diagonal_gamma_short_form_gives_the_full_products_numbers():
    """The gradient step with ``Gamma`` declared diagonal equals the full ``Gamma`` product, bit for bit."""
    runs = []
    for diagonal in (1.0, 0.0):
        sc = load_scenario("config/fig2.yaml")
        leader, plant, c = sc.make_leader(), sc.make_plant(), sc.make_controller()
        c.mods[kernels.M_GAMMA_DIAGONAL] = diagonal
        runs.append(simulate(leader, plant, c, 2000))
    assert np.array_equal(runs[0].theta, runs[1].theta) and np.array_equal(runs[0].u, runs[1].u)
    assert not np.array_equal(runs[0].theta[-1], runs[0].theta[0])        # it adapted


def test_a_full_gamma_takes_the_full_product():
    sc = scenario_from_dict(_fig2())
    nt = sc.theta0.size
    G = np.eye(nt) * 500.0
    G[0, 1] = G[1, 0] = 10.0
    c = scenario_from_dict(_fig2(Gamma=G.tolist())).make_controller()
    assert c.mods[kernels.M_GAMMA_DIAGONAL] == 0.0


# ---------------------------------------------------------------------------
# Closed loop: the unknown-leader scenarios (config/unknown_leader_*.yaml)
# ---------------------------------------------------------------------------

def _run(sc, T=None, **controller):
    if T is not None or controller:
        raw = dict(sc.raw)
        raw["controller"] = dict(raw["controller"], **controller)
        if T is not None:
            raw["duration"] = float(T)
        sc = scenario_from_dict(raw)
    return sc, simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)


@pytest.mark.parametrize("pct, by", [(5, 30.0), (10, 30.0), (20, 60.0)])
@pytest.mark.parametrize("fig", [1, 2, 3, 4])
def test_least_squares_from_the_followers_own_model_tracks_an_unknown_leader(fig, pct, by):
    """Below 1e-4 rad by 30 s (+-5, 10 %) or 60 s (+-20 %), and it stays there."""
    sc = load_scenario(f"config/unknown_leader_{pct}_fig{fig}.yaml")
    _, r = _run(sc, T=by + 20.0)
    assert r.max_abs_e(by) < 1e-4
    _, g = _run(sc, T=by + 20.0, law="gradient")      # the paper's law from the same start
    assert r.max_abs_e(by) < g.max_abs_e(by)


@pytest.fixture(scope="module")
def settled():
    """300 s of each +-20 % scenario with least squares and with the nominal controller of that leader."""
    out = {}
    for fig in (1, 2, 3, 4):
        sc = load_scenario(f"config/unknown_leader_20_fig{fig}.yaml")
        _, r = _run(sc)
        c = dataclasses.replace(sc, theta0=sc.design.theta, rho0=sc.design.rho, adaptive=False)
        n = simulate(c.make_leader(), c.make_plant(), c.make_controller(), c.steps)
        out[fig] = (r.max_abs_e(290.0), n.max_abs_e(290.0))
    return out


@pytest.mark.parametrize("fig", [2, 3, 4])
def test_least_squares_settles_within_twice_the_nominal_controller(settled, fig):
    """+ 3e-9 rad: the sampled design's nominal error is 1e-11 to 1e-10 rad here, below what least squares
    reaches in 300 s (1e-9 rad measured, still falling: 1e-10 on Figure 2 after 1,200 s).
    """
    adaptive, nominal = settled[fig]
    assert adaptive <= 2.0 * nominal + 3e-9, (adaptive, nominal)


def test_least_squares_on_a_constant_input_settles_far_below_the_target(settled):
    """Figure 1 (a step): the nominal error decays to rounding (1e-14); the adaptive one reaches 1e-9."""
    adaptive, nominal = settled[1]
    assert adaptive < 1e-8 and nominal < 1e-12


def test_random_per_component_starts_least_squares_beats_the_gradient_law_tenfold():
    """+-3 % per component of theta* (20 seeds), Figure 2 at 100 Hz: all bounded, median 10x below."""
    sc = load_scenario("config/fig2.yaml")
    th = sc.design.theta
    e = {"gradient": [], "least_squares": []}
    for seed in range(20):
        th0 = th * (1 + np.random.default_rng(seed).uniform(-0.03, 0.03, th.size))
        for law in e:
            s = dataclasses.replace(sc, theta0=th0, rho0=sc.design.rho, law=scenario_from_dict(
                dict(sc.raw, controller=dict(sc.raw["controller"], law=law))).law, controller_design="sampled")
            r = simulate(s.make_leader(), s.make_plant(), s.make_controller(), s.steps)
            assert np.all(np.isfinite(r.u)) and np.max(np.abs(r.e)) < 1.0
            e[law].append(r.max_abs_e(90.0))
    assert np.median(e["least_squares"]) * 10 <= np.median(e["gradient"])


@pytest.mark.parametrize("fig", [2, 3])
def test_noise_least_squares_tracks_better_than_the_gradient_law_and_keeps_the_followers_loop(fig):
    """Noise 1e-3 rad on y, +-20 % leader, 600 s, default settings (they take the declared noise): true error after
    100 s at most 2x the gradient law's, the follower's entries within 5 % of where they were at 100 s (the leader's
    move along what the input does not excite, docs/adaptive_laws.md), P positive definite and below P(0).
    """
    raw = yaml.safe_load(open(f"config/unknown_leader_20_fig{fig}.yaml"))
    raw.update(duration=600.0)
    raw["plant"]["noise"] = {"std": 1.0e-3, "seed": 7}
    raw["controller"]["law"] = "least_squares"
    sc = scenario_from_dict(raw)
    assert sc.law == least_squares(sc.h, 1.0e-3)
    assert sc.law.noise_offset == pytest.approx((1.0e-3 / RELATIVE_ERROR) ** 2)
    c = sc.make_controller()
    r = simulate(sc.make_leader(), sc.make_plant(), c, sc.steps)
    _, g = _run(sc, law="gradient")
    assert np.all(np.isfinite(r.theta))
    assert r.max_abs_e(100.0) <= 2.0 * g.max_abs_e(100.0)
    k = int(100 * sc.rate)
    own = plant_part_mask(sc.scheme, sc.plant.n, sc.leader.n)
    assert np.linalg.norm(r.theta[-1][own] - r.theta[k][own]) < 0.05 * np.linalg.norm(r.theta[k][own])
    assert np.max(np.linalg.norm(r.theta, axis=1)) < 2.0 * np.linalg.norm(sc.theta0)
    assert np.min(np.linalg.eigvalsh(c.covariance)) > 0
    assert np.trace(c.covariance) <= np.trace(covariance_of(c.P0))


@pytest.mark.parametrize("gain", [5000.0, 5.0e6])
def test_gradient_gains_beyond_the_step_bound_stay_bounded(gain):
    """The issue's Gamma = gamma = 5000 case (it diverged with forward Euler), and 1000 times more."""
    sc = load_scenario("config/unknown_leader_20_fig2.yaml")
    sc, r = _run(sc, T=100.0, law="gradient", Gamma=gain, gamma=gain)
    c = sc.make_controller()
    assert c.mods[kernels.M_KBAR] > 0 and c.mods[kernels.M_RHO_IMPLICIT] == 1.0
    assert np.all(np.isfinite(r.u)) and np.max(np.abs(r.e)) < 0.05


def test_within_the_step_bound_the_gradient_law_is_forward_euler():
    c = load_scenario("config/fig2.yaml").make_controller()
    assert c.mods[kernels.M_KBAR] == 0 and c.mods[kernels.M_RHO_IMPLICIT] == 0


def test_least_squares_works_with_the_robust_modifications_and_the_continuous_design():
    sc = load_scenario("config/unknown_leader_20_fig2.yaml")
    th = float(np.linalg.norm(sc.theta0))
    robust = {"projection": {"theta_max": 1.2 * th, "rho_min": 0.01, "rho_max": 0.05},
              "sigma": {"sigma0": 0.1, "M0": 1.1 * th, "M0_rho": 0.04}, "dead_zone": 1.0e-7}
    for design in ("continuous", "sampled"):
        _, r = _run(sc, T=60.0, robust=robust, design=design)
        assert np.all(np.isfinite(r.u)) and r.max_abs_e(50.0) < 1e-4, design
        assert np.all(np.linalg.norm(r.theta, axis=1) <= 1.2 * th * (1 + 1e-9))


def test_refmrac_sim_runs_a_least_squares_scenario(tmp_path, capsys):
    from refmrac_ros.cli import run_cli
    from refmrac_ros.cli.sim import main

    rc = run_cli("refmrac-sim", main, ["config/unknown_leader_20_fig2.yaml", "--duration", "30", "--out",
                                       str(tmp_path / "s"), "--between", "0"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert "least_squares" in out.out and (tmp_path / "s" / "tracking.png").exists()


@pytest.mark.parametrize("settings", [{"forgetting": 0.05, "P_max_factor": 1.0}, {"reset": 0.01}])
def test_resetting_and_forgetting_keep_p_bounded_under_noise(settings):
    raw = yaml.safe_load(open("config/unknown_leader_20_fig2.yaml"))
    raw.update(duration=300.0)
    raw["plant"]["noise"] = {"std": 1.0e-3, "seed": 7}
    raw["controller"]["law"] = {"least_squares": settings}
    sc = scenario_from_dict(raw)
    c = sc.make_controller()
    ctrl_P = []
    L, Pl = sc.make_leader(), sc.make_plant()
    for _ in range(30):
        r = simulate(L, Pl, c, sc.steps // 30)
        assert np.all(np.isfinite(r.u))
        ctrl_P.append(np.trace(c.covariance))
        assert np.min(np.linalg.eigvalsh(c.covariance)) > 0
    assert max(ctrl_P) <= np.trace(covariance_of(c.P0)) * (1 + 0.01 * settings.get("forgetting", 0.0)) * (1 + 1e-12)


def test_least_squares_runs_the_traditional_mrac_baseline():
    """of_mrac (differentiated y_m) with least squares; the differentiator's error counts as noise."""
    from refmrac_ros.bench.conditions import variant

    for design in ("continuous", "sampled"):
        raw = variant("fig2", duration=100.0, scheme="of_mrac", diff_tau=0.05, name="baseline").raw
        raw["controller"] = dict(raw["controller"], design=design)
        grad = scenario_from_dict(raw)
        raw["controller"]["law"] = {"least_squares": {"P0": {"noise": 1.0e-3}}}
        ls = scenario_from_dict(raw)
        g, r = (simulate(s.make_leader(), s.make_plant(), s.make_controller(), s.steps) for s in (grad, ls))
        assert np.all(np.isfinite(r.u)) and r.max_abs_e() < 2.0 * g.max_abs_e()
        assert r.max_abs_e(90.0) < g.max_abs_e(90.0)
