"""Partial-state feedback (paper, Section 5; issue #16): the design's identities, tracking, and the config.

The identities are checked independently of the design's own polynomial
algebra: by the frequency responses of the closed loop built from the
regressor's filters, at frequencies where nothing was fitted.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from refmrac_ros.bench.families import partial_variant
from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core.design import nominal_design
from refmrac_ros.core.lti import StateSpace, poly_from_roots
from refmrac_ros.core.partial_state import (
    leader_expansion_residual,
    partial_state_observer,
    places,
    plant_matching_residual,
)
from refmrac_ros.core.random_models import random_leader_follower, random_model, random_stable_roots
from refmrac_ros.core.schemes import PARTIAL_SCHEMES
from refmrac_ros.core.simulate import simulate
from refmrac_ros.errors import AssumptionError, RefmracError

FREQS = 1j * np.array([0.07, 0.4, 1.3, 3.7, 11.0])


def _resolvent(m: StateSpace, s: complex, C) -> np.ndarray:
    """``C (sI - A)^-1 b`` at ``s``."""
    return np.atleast_2d(C) @ np.linalg.solve(s * np.eye(m.n) - m.A, m.b)


def _filters_at(s, th_u, th_y, th_0, n_0, Lam, G0) -> complex:
    """``th_u^T a(s)/Lambda(s) + (th_y^T A_2(s)/Lambda(s) + th_0^T) G_0(s)`` (power-major ``th_y``)."""
    d = len(th_u)
    lam = np.polyval(Lam, s)
    out = sum(th_u[k] * s**k for k in range(d)) / lam
    for i in range(n_0):
        out += (sum(th_y[k * n_0 + i] * s**k for k in range(d)) / lam + th_0[i]) * G0[i]
    return complex(out)


def _random_sensors(rng, m: StateSpace, n_0: int) -> np.ndarray:
    while True:
        C = rng.normal(size=(n_0, m.n))
        O = np.vstack([C @ np.linalg.matrix_power(m.A, i) for i in range(m.n)])  # noqa: E741
        if np.linalg.matrix_rank(O) == m.n:
            return C


def _random_case(rng):
    n = int(rng.integers(2, 7))
    plant = random_model(rng, n, int(rng.integers(1, min(n, 3) + 1)))
    _, leader = random_leader_follower(rng, plant, max_leader_order=6)
    while leader.n < 2:
        _, leader = random_leader_follower(rng, plant, max_leader_order=6)
    n_0 = int(rng.integers(1, n))
    n_m0 = int(rng.integers(1, leader.n))
    return plant, leader, n_0, n_m0


@pytest.mark.parametrize("seed", range(12))
def test_nominal_partial_state_controller_makes_the_closed_loop_w_m_for_every_expansion(seed):
    """Random minimum-phase followers and random leaders unlike them, random ``C_0``, ``C_m0``."""
    rng = np.random.default_rng(100 + seed)
    plant, leader, n_0, n_m0 = _random_case(rng)
    C_0, C_m0 = _random_sensors(rng, plant, n_0), _random_sensors(rng, leader, n_m0)
    n_star = plant.relative_degree
    P_m = poly_from_roots(random_stable_roots(rng, n_star, 0.5, 3.0))
    Lam = poly_from_roots(random_stable_roots(rng, plant.n - n_0, 0.5, 4.0))
    Lam_ym = poly_from_roots([-2.0] * (leader.n - 1))
    Lam_e = poly_from_roots(random_stable_roots(rng, leader.n - n_m0, 0.5, 4.0))
    tf = plant.transfer_function()
    d = plant.n - n_0
    for scheme in PARTIAL_SCHEMES:
        kw = {"ps_xm": {}, "ps_ym": {"Lambda_e": Lam_ym}, "ps_ym0": {"Lambda_e": Lam_e, "C_m0": C_m0}}[scheme]
        des = nominal_design(scheme, plant, leader, P_m, Lambda=Lam, C_0=C_0, **kw)
        th = des.theta
        th1, th2, th20 = th[:d], th[d:d + n_0 * d], th[d + n_0 * d:d + n_0 * d + n_0]
        lead = th[d + n_0 * d + n_0:] / des.k_2          # the leader part: theta_3* times it
        assert des.k_2 == pytest.approx(1.0 / tf.k_p)
        # The polynomial identity (the matching equation of Section 5) ...
        assert plant_matching_residual(plant, C_0, Lam, P_m, th1, th2, th20, des.k_2) < 1e-7
        for s in FREQS:
            # ... and the same closed loop from r to y by frequency response: y/r = W_m = 1/P_m.
            loop = _filters_at(s, th1, th2, th20, n_0, Lam, _resolvent(plant, s, C_0).ravel())
            y_over_r = tf(s) * des.k_2 / (1.0 - loop)
            assert abs(y_over_r * np.polyval(P_m / P_m[0], s) - 1.0) < 1e-7, (scheme, s)
            # The expansion of r_m from u_m equals P_m(s) G_m(s), so y = W_m[r_m] = y_m.
            G_m = complex(_resolvent(leader, s, leader.c)[0])
            target = np.polyval(P_m / P_m[0], s) * G_m
            if scheme == "ps_xm":
                r_hat = complex(_resolvent(leader, s, lead[:leader.n])[0]) + lead[-1]
            elif scheme == "ps_ym":
                dm = leader.n - 1
                r_hat = _filters_at(s, lead[:dm], lead[dm:2 * dm], lead[2 * dm:2 * dm + 1], 1, Lam_ym, [G_m]) + lead[-1]
            else:
                de = leader.n - n_m0
                g1, g2, g20 = lead[:de], lead[de:de + n_m0 * de], lead[de + n_m0 * de:de + n_m0 * de + n_m0]
                r_hat = _filters_at(s, g1, g2, g20, n_m0, Lam_e, _resolvent(leader, s, C_m0).ravel()) + lead[-1]
                assert leader_expansion_residual(leader, C_m0, Lam_e, P_m, g1, g2, g20, des.alpha_2) < 1e-7
            assert abs(r_hat - target) <= 1e-7 * max(1.0, abs(target)), (scheme, s)


@pytest.mark.parametrize("seed", range(4))
def test_the_observer_places_lambda_and_recovers_the_state(seed):
    rng = np.random.default_rng(7 + seed)
    n = int(rng.integers(3, 7))
    m = random_model(rng, n, 1)
    n_0 = int(rng.integers(1, n))
    C = _random_sensors(rng, m, n_0)
    Lam = poly_from_roots([-1.5] * (n - n_0))                     # repeated roots: placed all the same
    obs = partial_state_observer(m, C, Lam)
    assert places(obs.F, Lam)                                     # Lambda(F) = 0 (Cayley-Hamilton)
    # x_hat - x decays like exp(F t) from any start, under any input: simulate both by Euler on a fine grid.
    x, w = rng.normal(size=n), np.zeros(n - n_0)
    h = 5e-3                                                      # 20 s: the error falls below 1e-9 of its start
    Ti = np.linalg.inv(obs.T)
    err0 = None
    for k in range(4000):
        u = np.sin(0.7 * k * h) + 0.3
        y0 = C @ x
        x_hat = Ti @ np.r_[y0, w + obs.L @ y0]
        err0 = np.linalg.norm(x_hat - x) if err0 is None else err0
        w = w + h * (obs.F @ w + obs.g_u * u + obs.G_y @ y0)
        x = x + h * (m.A @ x + m.b * u)
    x_hat = Ti @ np.r_[C @ x, w + obs.L @ (C @ x)]
    # Euler keeps the observer's identity exactly (its error obeys e+ = (I + h F) e): the error is gone.
    assert np.linalg.norm(x_hat - x) < 1e-6 * max(err0, 1.0)


def test_y_m0_equal_to_y_m_and_y_0_equal_to_y_give_the_output_feedback_design():
    sc = load_scenario("config/fig1.yaml")
    c = sc.plant.c.reshape(1, -1)
    ps = nominal_design("ps_ym0", sc.plant, sc.leader, sc.P_m, Lambda=sc.Lambda, Lambda_e=sc.Lambda_e, C_0=c,
                        C_m0=sc.leader.c.reshape(1, -1))
    of = nominal_design("of_ym", sc.plant, sc.leader, sc.P_m, Lambda=sc.Lambda, Lambda_e=sc.Lambda_e)
    assert np.allclose(ps.theta, of.theta, rtol=1e-8, atol=1e-9 * np.max(np.abs(of.theta)))


def _last10(raw_or_sc) -> float:
    sc = scenario_from_dict(raw_or_sc) if isinstance(raw_or_sc, dict) else raw_or_sc
    r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    assert np.all(np.isfinite(r.u))
    return r.max_abs_e(90)


@pytest.fixture(scope="module")
def output_feedback_figures():
    """Max |e| over the last 10 s of Figures 2-4 with output feedback: of_ym (the paper's) and of_xm."""
    return {(f, s): _last10(load_scenario(f"config/fig{f}.yaml").with_overrides(scheme=s))
            for f in (2, 3, 4) for s in ("of_ym", "of_xm")}


@pytest.mark.parametrize("scheme", PARTIAL_SCHEMES)
def test_aircraft_with_pitch_rate_and_pitch_tracks_figures_1_to_4(scheme, output_feedback_figures):
    """n_0 = 2 (q, theta), the paper's gains and 1.1 theta*: Figure 1 below 1e-4 rad over the last 10 s;
    Figures 2-4 within twice the output-feedback scheme with the same expansion of r_m (of_xm for ps_xm,
    of_ym for the y_m and y_m0 forms).
    """
    assert _last10(partial_variant(1, scheme)) < 1e-4
    ref = "of_xm" if scheme == "ps_xm" else "of_ym"
    for f in (2, 3, 4):
        got = _last10(partial_variant(f, scheme))
        assert got < 2 * output_feedback_figures[(f, ref)], (scheme, f, got, output_feedback_figures[(f, ref)])


def test_partial_state_filters_have_degree_n_minus_n_0():
    """``omega_1``, ``omega_2`` need ``n - n_0`` states per filtered signal (output feedback: ``n - 1``)."""
    ps = load_scenario("config/partial_fig1.yaml").make_controller()
    of = load_scenario("config/fig1.yaml").make_controller()
    assert ps.n_0 == 2 and ps.needs_y_0 and not ps.needs_x
    names = ps.theta_names
    assert sum(nm.startswith("theta_1.") for nm in names) == 2 and sum(nm.startswith("theta_2.") for nm in names) == 4
    assert sum(nm.startswith("theta_20") for nm in names) == 2
    assert sum(nm.startswith("theta_1.") for nm in of.theta_names) == 3
    # The realisation: a block of degree deg Lambda + deg P_m per filtered signal (u, y_0,1, y_0,2 against u, y).
    assert ps.z.size - of.z.size == 3 * (2 + 2) - 2 * (3 + 2)


@pytest.mark.parametrize("scheme", PARTIAL_SCHEMES)
def test_the_sampled_design_runs_the_partial_state_schemes(scheme):
    """``design: sampled`` (the hold-compensated regressor): Figure 1 tracks as with the continuous design."""
    raw = partial_variant(1, scheme)
    cont = _last10(raw)
    raw["controller"]["design"] = "sampled"
    assert _last10(raw) < 2 * cont and _last10(raw) < 1e-4


A_M3 = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6.0, -11.0, -6.0]]


@pytest.mark.parametrize("scheme", PARTIAL_SCHEMES)
def test_a_leader_unlike_the_follower_from_a_realistic_start_at_two_rates(scheme):
    """A third-order leader with a zero (not the aircraft, so theta* no longer gives u = u_m) from theta(0) =
    0.9 theta* with every entry off by up to 10 % more, at 50 and 200 Hz, with the sampled design: the error
    falls a thousandfold, at the samples and between them (4 points per period). The continuous design stops
    at the sampling floor of issue #10 here (about 1.4e-3 rad at 100 Hz, docs/partial_state.md).
    """
    for rate in (50.0, 200.0):
        raw = partial_variant(1, scheme)
        raw.update(rate=rate, duration=200.0)
        raw["leader"] = {"A": A_M3, "b": [0.0, 0.0, 1.0], "c": [6.0, 1.0, 0.0], "states": ["p", "v", "a"],
                         "k_1m": [0.0, 0.0, 0.0], "reference": {"sine": {"amplitude": 0.5, "frequency": 0.3}}}
        if scheme == "ps_ym0":
            raw["leader"]["C_m0"] = ["p", "v"]
            raw["controller"]["Lambda_e"] = {"roots": [-4]}
        elif scheme == "ps_ym":
            raw["controller"]["Lambda_e"] = {"roots": [-2, -2]}
        raw["controller"].update(design="sampled", Gamma=500.0)
        nt = scenario_from_dict(raw).theta0.size
        scale = 0.9 * (1 + np.random.default_rng(5).uniform(-0.1, 0.1, nt))
        raw["controller"]["theta0"] = {"nominal_scale": scale.tolist()}
        sc = scenario_from_dict(raw)
        r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps, between=4)
        first, last = r.max_abs_e(0, 20), r.max_abs_e(180)
        assert last < 1e-5 and last < first / 1000, (scheme, rate, first, last)
        assert r.max_abs_e_between(180) < 2 * last + 1e-7, (scheme, rate)


def _partial(**edits) -> dict:
    raw = yaml.safe_load(open("config/partial_fig1.yaml"))
    for path, value in edits.items():
        section, key = path.split("__")
        raw[section][key] = value
    return raw


@pytest.mark.parametrize("edits, field, reason", [
    ({"plant__C_0": ["q", "q"]}, "plant.C_0", "names a state twice"),
    ({"plant__C_0": [[0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0]]}, "plant.C_0", "n_0 < n"),
    ({"plant__C_0": "q"}, "plant.C_0", "list"),
    ({"plant__states": ["a", "b"]}, "plant.states", "n = 4 names"),
])
def test_bad_partial_state_configs_name_the_field(edits, field, reason):
    with pytest.raises(RefmracError) as exc:
        scenario_from_dict(_partial(**edits))
    assert str(exc.value).startswith(f"{field}:") and reason in str(exc.value), str(exc.value)


def test_state_names_of_an_explicit_model():
    raw = _partial()
    from refmrac_ros.core.aircraft import A_a, b_a, c_a

    raw["plant"] = {"A": A_a.tolist(), "b": b_a.tolist(), "c": c_a.tolist(), "states": ["U", "W", "Q", "TH"],
                    "C_0": ["Q", "TH"]}
    a = scenario_from_dict(raw)
    b = load_scenario("config/partial_fig1.yaml")
    assert np.array_equal(a.C_0, b.C_0) and np.array_equal(a.theta0, b.theta0)
    raw["plant"].pop("states")
    with pytest.raises(RefmracError, match="plant.C_0: names states, but the model has none"):
        scenario_from_dict(raw)


def test_a_follower_measuring_whom_the_controller_cannot_see_is_an_error():
    """A follower of order 2 measuring one state that does not see the other (unobservable)."""
    A = np.array([[-1.0, 0.0], [1.0, -2.0]])
    m = StateSpace.from_arrays(A, [1.0, 0.0], [0.0, 1.0])
    with pytest.raises(AssumptionError, match="not observable"):
        partial_state_observer(m, [[1.0, 0.0]], [1.0, 1.0])


def test_formations_refuse_what_their_nodes_cannot_carry():
    from refmrac_ros.config import formation_from_dict

    raw = yaml.safe_load(open("config/partial_fig1.yaml"))
    plant = raw.pop("plant")
    raw["followers"] = [{"name": "f1", "tracks": "leader", "plant": copy.deepcopy(plant)},
                        {"name": "f2", "tracks": "f1", "plant": copy.deepcopy(plant), "scheme": "ps_ym0"}]
    with pytest.raises(RefmracError, match=r"followers\[1\].scheme: ps_ym0 .* tracks the leader only"):
        formation_from_dict(raw)
    raw["followers"][1]["scheme"] = "ps_ym"
    fm = formation_from_dict(raw)                   # a y_m form behind a partial-state follower is fine
    assert [m.pair.n_0 for m in fm.members] == [2, 2]
