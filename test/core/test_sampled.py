"""The sampled-data design (``controller.design: sampled``, docs/sampled_design.md).

Leaders unlike the follower (other orders, poles, zeros, relative degrees),
several rates, errors at the samples and between them.  Thresholds are the
figures measured when the design was written, with a margin; the docs
table (``./scripts/bench sampled``) shows the measured values.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import yaml
from helpers import refmrac_run

from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core.aircraft import aircraft
from refmrac_ros.core.controller import AdaptiveController, build_filter_bank, sampled_loop_radius
from refmrac_ros.core.design import nominal_design
from refmrac_ros.core.laws import GRADIENT, default_law
from refmrac_ros.core.lti import StateSpace, poly_from_roots
from refmrac_ros.core.random_models import random_leader_follower
from refmrac_ros.core.reference import Reference
from refmrac_ros.core.sampled import MAX_U_COUPLING, check_rate, held_input_floor
from refmrac_ros.core.simulate import simulate
from refmrac_ros.core.systems import Leader, Plant
from refmrac_ros.errors import AssumptionError, ConfigError

#: The second-order leader of the issue (no zeros, DC gain 1) and its input.
UNLIKE = StateSpace.from_arrays([[0.0, 1.0], [-6.1379, -4.9549]], [0.0, 1.0], [6.1379, 0.0])
SINE = Reference("sine", (0.1, 0.4, 0.0))
TWO_SINES = Reference("sum", (), (Reference("sine", (1.0, 0.4, 0.0)), Reference("sine", (0.5, 0.7, 0.3))))


def closed_loop(plant, leader, design, rate, *, ref=TWO_SINES, T=100.0, adaptive=False, scale=1.0, gain=500.0,
                scheme=None, law=GRADIENT):
    """Simulate follower ``plant`` behind ``leader`` (no loop of its own) with nominal gains times ``scale``.

    ``design`` ``"ramp"`` is ``design: sampled`` with ``u_hold: ramp``.
    """
    design, u_hold = ("sampled", "ramp") if design == "ramp" else (design, "zoh")
    n_star = plant.relative_degree
    scheme = scheme or ("of_ym" if leader.n >= 2 else "of_xm")
    P_m = poly_from_roots([-1.0] * n_star)
    Lam = poly_from_roots([-2.0] * (plant.n - 1)) if plant.n >= 2 else None
    Lam_e = poly_from_roots([-2.0] * (leader.n - 1)) if leader.n >= 2 else None
    nd = nominal_design(scheme, plant, leader, P_m, Lam, Lam_e)
    c = AdaptiveController(scheme=scheme, n=plant.n, n_m=leader.n, P_m=P_m, rate=rate, Gamma=gain, gamma=gain,
                           sign_kp=int(np.sign(nd.rho)), theta0=scale * nd.theta, rho0=scale * nd.rho, Lambda=Lam,
                           Lambda_e=Lam_e, hold="foh", adaptive=adaptive, design=design, law=law, u_hold=u_hold)
    r = simulate(Leader(leader, np.zeros(leader.n), ref, 1 / rate), Plant(plant, 1 / rate, u_hold=u_hold), c,
                 int(T * rate), between=10)
    return r


def floor(r, t_from):
    """Worst error at and between the samples after ``t_from``, relative to max |y_m|."""
    return max(r.max_abs_e(t_from), r.max_abs_e_between(t_from)) / float(np.max(np.abs(r.y_m)))


def random_case(seed: int):
    """The aircraft follower every third case, else a random one; a random leader unlike it."""
    rng = np.random.default_rng(seed)
    return random_leader_follower(rng, aircraft() if seed % 3 == 0 else None)


SEEDS = list(range(12))


@pytest.fixture(scope="module")
def nominal_floors():
    """Relative floors (after 50 s of 100 s) of both designs and the ramp hold, nominal gains, at 10 and 100 Hz."""
    rows = {}
    for seed in SEEDS:
        plant, leader = random_case(seed)
        rows[seed] = (plant, leader, {(d, rate): floor(closed_loop(plant, leader, d, rate), 50.0)
                                      for d in ("continuous", "sampled", "ramp") for rate in (10, 100)})
    return rows


def test_random_cases_cover_orders_relative_degrees_and_followers(nominal_floors):
    leaders = [(lead.n, lead.relative_degree, plant.relative_degree) for plant, lead, _ in nominal_floors.values()]
    assert {n for n, _, _ in leaders} >= {1, 2, 3, 4, 5, 6}
    assert any(rel > ns for _, rel, ns in leaders) and any(rel == ns for _, rel, ns in leaders)
    assert {ns for _, _, ns in leaders} >= {1, 2, 3}


def test_nominal_floor_is_100_times_below_the_continuous_design_at_100_hz(nominal_floors):
    for seed, (plant, _leader, f) in nominal_floors.items():
        assert f["sampled", 100] * 100 <= f["continuous", 100], (seed, f)
        if plant.relative_degree >= 2:
            # the target; measured 9.5e-10 .. 8.6e-8 of max |y_m| for n* >= 2
            assert f["sampled", 100] < 1e-6, (seed, f)
        else:
            assert f["sampled", 100] < 1e-4, (seed, f)      # n* = 1: O(h^2), measured <= 2.5e-5


def test_nominal_floor_at_10_hz(nominal_floors):
    for seed, (plant, _leader, f) in nominal_floors.items():
        if plant.relative_degree >= 2:
            # the target 1e-4 (measured 2.5e-6 .. 7.3e-5) and 100x below the continuous design
            # (measured 478x .. 10,000x)
            assert f["sampled", 10] < 1e-4, (seed, f)
            assert f["sampled", 10] * 100 <= f["continuous", 10], (seed, f)
        else:
            # n* = 1: O(h^2) whatever the held input (held_input_floor); measured 21x .. 58x
            assert f["sampled", 10] * 15 <= f["continuous", 10], (seed, f)
            assert f["sampled", 10] < 5e-3, (seed, f)


def test_the_ramp_hold_meets_the_floor_targets_on_every_case(nominal_floors):
    """With ``u_hold: ramp``: below 1e-4 of max |y_m| at 10 Hz and 1e-6 at 100 Hz, and 100 times or more below the
    continuous design, on every case: ``n* = 1`` included, where no held input can, and behind first-order
    leaders, where the kernel removes the slope jumps of ``x_m`` and ``y`` (measured: 6.5e-5 and 5.2e-8 at worst,
    439x or more below the continuous design at 10 Hz).
    """
    for seed, (_plant, _leader, f) in nominal_floors.items():
        assert f["ramp", 10] < 1e-4 and f["ramp", 100] < 1e-6, (seed, f)
        assert f["ramp", 10] * 100 <= f["continuous", 10] and f["ramp", 100] * 100 <= f["continuous", 100], (seed, f)
    assert sum(lead.n == 1 and plant.relative_degree == 1 for plant, lead, _ in nominal_floors.values()) >= 2


@pytest.mark.parametrize("m", [2, 3, 4])
def test_the_held_input_floor_is_chebyshevs_least_maximum(m):
    # Of the polynomials c s^m + (lower degrees) on [0, h], the shifted Chebyshev polynomial has the least
    # max |.|, 2 |c| (h/4)^m; moving its lower coefficients only raises it (equioscillation).
    h, c = 0.1, 3.0
    s = np.linspace(0.0, h, 4001)
    cheb = c * 2 * (h / 4) ** m * np.polynomial.chebyshev.Chebyshev.basis(m)(2 * s / h - 1)
    assert np.polynomial.polynomial.polyfit(s, cheb, m)[m] == pytest.approx(c)
    least = held_input_floor(k_p=-0.5, slope=-2 * c * math.factorial(m), h=h, n_star=m - 1)
    assert np.max(np.abs(cheb)) == pytest.approx(least, rel=1e-6)
    rng = np.random.default_rng(m)
    for _ in range(200):
        lower = np.polynomial.polynomial.polyval(s, rng.normal(0, 0.3 * least, m) / h ** np.arange(m))
        assert np.max(np.abs(cheb + lower)) >= least * (1 - 1e-9)


# n* = 1: measured 1.1x to 1.3x the bound behind the second-order leader (seed 8), 18x to 26x behind the
# first-order ones (seeds 2, 11: their y_m's slope jumps too); an O(h) floor would be 100x more.
# n* = 2: measured 2.4x to 15x (the parabola and the extrapolated u of the first design gave 50x to 260x).
@pytest.mark.parametrize("n_star, most", [(1, 30.0), (2, 20.0)])
def test_no_held_input_beats_the_floor_and_the_sampled_design_comes_near_it(n_star, most):
    """An O(h^(n*+1)) floor is what any input held over each period leaves (held_input_floor)."""
    seen = 0
    for seed in SEEDS:
        plant, leader = random_case(seed)
        if plant.relative_degree != n_star:
            continue
        seen += 1
        for rate in (10, 100):
            r = closed_loop(plant, leader, "sampled", rate)
            slope = float(np.max(np.abs(np.diff(np.asarray(r.u).ravel()[50 * rate:])))) * rate
            bound = held_input_floor(plant.markov(n_star - 1), slope, 1.0 / rate, n_star)
            bound /= float(np.max(np.abs(r.y_m)))
            f = floor(r, 50.0)
            assert 0.8 * bound <= f <= most * bound, (seed, rate, f, bound)
            assert floor(closed_loop(plant, leader, "continuous", rate), 50.0) >= 0.8 * bound
    assert seen >= 2


def test_floor_falls_as_h_cubed_for_output_feedback_and_h_squared_for_state_feedback():
    plant = aircraft()
    e = {(s, rate): floor(closed_loop(plant, UNLIKE, "sampled", rate, ref=SINE, scheme=s), 50.0)
         for s in ("of_ym", "sf_xm") for rate in (100, 1000)}
    assert 500 < e["of_ym", 100] / e["of_ym", 1000] < 2000     # y has relative degree 2: O(h^3)
    assert 70 < e["sf_xm", 100] / e["sf_xm", 1000] < 140       # x has relative degree 1: O(h^2)
    cont = floor(closed_loop(plant, UNLIKE, "continuous", 100, ref=SINE), 50.0)
    assert 5e-3 < cont < 2e-2                                  # the 1.0e-3 rad of 0.097: O(h)
    assert e["of_ym", 100] < 1e-7                              # 3.0e-8 measured


def test_adaptive_floor_on_the_unlike_leader():
    """From 1.1 theta* with Gamma = gamma = 500: the issue's example (the continuous design: 5.4e-3 rad)."""
    plant = aircraft()
    s = closed_loop(plant, UNLIKE, "sampled", 100, ref=SINE, T=600.0, adaptive=True, scale=1.1)
    c = closed_loop(plant, UNLIKE, "continuous", 100, ref=SINE, T=600.0, adaptive=True, scale=1.1)
    assert floor(s, 540.0) < 1e-6               # the target 1e-5; 1.2e-7 measured
    assert floor(c, 540.0) > 3e-2               # 5.6e-2: the estimates are biased by the hold
    assert np.all(np.isfinite(s.theta))


def test_least_squares_reaches_the_adaptive_floor_on_random_leaders(nominal_floors):
    """From 1.1 theta*, 600 s at 100 Hz, last 60 s: below 1e-5 of max |y_m| where the nominal floor allows
    (the n* = 1 followers have an O(h^2) nominal floor), and within 1.5x of the nominal floor everywhere
    (or 5e-8).
    """
    for seed in SEEDS:
        plant, leader, floors = nominal_floors[seed]
        r = closed_loop(plant, leader, "sampled", 100, T=600.0, adaptive=True, scale=1.1, law=default_law("least_squares", 0.01))
        a, n = floor(r, 540.0), floors[("sampled", 100)]
        # + 1e-7: below it the adaptation transient still decays at 600 s (seed 9 halves its error from 600 to
        # 1,200 s, its nominal floor 1e-8), 100 times below the 1e-5.
        assert a < 1.5 * n + 1e-7, (seed, a, n)
        if n < 5e-6:
            assert a < 1e-5, (seed, a, n)


@pytest.mark.parametrize("seed", [0, 3, 6])
def test_adaptation_keeps_the_sampled_floor_from_theta_star(seed):
    """theta* is an equilibrium of the laws in the sampled design (the hold does not bias epsilon)."""
    plant, leader = random_case(seed)
    nominal = floor(closed_loop(plant, leader, "sampled", 100, T=300.0), 240.0)
    adaptive = floor(closed_loop(plant, leader, "sampled", 100, T=300.0, adaptive=True, gain=5.0), 240.0)
    cont = floor(closed_loop(plant, leader, "continuous", 100, T=300.0, adaptive=True, gain=5.0), 240.0)
    assert adaptive < 3 * nominal + 1e-7, (nominal, adaptive)
    assert adaptive * 100 < cont, (adaptive, cont)


@pytest.mark.parametrize("fig", ["fig1", "fig2", "fig3", "fig4"])
def test_paper_figures_track_at_least_as_well_with_the_sampled_design(fig):
    """Figures 2-4: the sampled design's error over 90-100 s is below the continuous design's.  Figure 1 (leader =
    follower, a constant input): the error left is the adaptation transient, and the paper's law itself (the
    continuous design at 10 kHz) ends 0.27 % above the continuous design at 100 Hz, whose hold happens to lower
    it; the sampled design is at the law's value up to the O(h) of the adaptive law's forward-Euler step, which
    both designs take (0.10 % at 100 Hz, 0.012 % at 1 kHz).
    """
    def error(s):
        r = simulate(s.make_leader(), s.make_plant(), s.make_controller(), s.steps, between=10)
        return max(r.max_abs_e(90.0), r.max_abs_e_between(90.0))

    sc = load_scenario(f"config/{fig}.yaml")
    errs = {d: error(dataclasses.replace(sc, controller_design=d)) for d in ("continuous", "sampled")}
    if fig != "fig1":
        assert errs["sampled"] <= errs["continuous"], errs
        return
    def at(rate, design):
        return error(scenario_from_dict(dict(sc.raw, rate=rate, controller=dict(sc.raw["controller"], design=design))))
    law = at(10_000.0, "continuous")
    assert law > 1.002 * errs["continuous"], (law, errs)
    assert abs(errs["sampled"] - law) < 1.5e-3 * law, (law, errs)
    assert abs(at(1000.0, "sampled") - law) < 2e-4 * law, law


@pytest.mark.parametrize("scale", [0.9, 1.1])
@pytest.mark.parametrize("rate", [20.0, 50.0, 100.0])
def test_bounded_and_converging_from_0_9_and_1_1_theta_star(scale, rate):
    # The aircraft, Figures 1-4 inputs
    for fig in ("fig1", "fig2", "fig3", "fig4"):
        sc = load_scenario(f"config/{fig}.yaml")
        raw = dict(sc.raw, rate=rate)
        raw["controller"] = dict(raw["controller"], design="sampled", theta0={"nominal_scale": scale},
                                 rho0={"nominal_scale": scale})
        s = scenario_from_dict(raw)
        r = simulate(s.make_leader(), s.make_plant(), s.make_controller(), s.steps)
        assert np.all(np.isfinite(r.u)) and r.max_abs_e() < 0.1, fig
        assert r.max_abs_e(90.0) < 0.05 * r.max_abs_e(0.0, 10.0), fig
    # Random leaders unlike the follower (paper gains)
    for seed in (0, 3, 5):
        plant, leader = random_case(seed)
        r = closed_loop(plant, leader, "sampled", rate, adaptive=True, scale=scale, gain=5.0)
        assert np.all(np.isfinite(r.u)), seed
        assert r.max_abs_e(90.0) < 0.5 * r.max_abs_e(0.0, 10.0), seed


def test_random_per_component_starts_on_figure_2():
    """+-1 % and +-3 % per component, 20 seeds each: bounded where the continuous design is, and no larger than it
    wherever the paper's law allows.  The error over 90-100 s is the gradient law's transient; where the sampled
    design ends above the continuous design (seeds 1 and 3, by 0.09 to 0.33 %), the continuous design at 10 kHz,
    its own limit as h -> 0, ends above its 100 Hz run too, by about as much: the 100 Hz hold happens to lower it.
    """
    sc = load_scenario("config/fig2.yaml")
    fast = scenario_from_dict(dict(sc.raw, rate=10_000.0))

    def error(scenario, th0, design):
        s = dataclasses.replace(scenario, theta0=th0, controller_design=design)
        r = simulate(s.make_leader(), s.make_plant(), s.make_controller(), s.steps)
        return r.max_abs_e(90.0) if np.all(np.isfinite(r.u)) else np.inf

    above = []
    for pct in (0.01, 0.03):
        for seed in range(20):
            rng = np.random.default_rng(seed)
            th0 = sc.design.theta * (1 + rng.uniform(-pct, pct, sc.design.theta.size))
            e = {d: error(sc, th0, d) for d in ("continuous", "sampled")}
            if np.isfinite(e["continuous"]):
                assert np.isfinite(e["sampled"]), (pct, seed)
            if e["sampled"] > e["continuous"]:
                law = error(fast, th0, "continuous")
                assert law > e["continuous"], (pct, seed, e, law)
                assert abs(e["sampled"] - law) < 3e-4 * law, (pct, seed, e, law)
                above.append(seed)
    assert len(above) <= 4, above


def test_sampled_bank_runs_the_same_kernel_with_a_few_history_states():
    cont = build_filter_bank("of_ym", 4, 4, [1, 2, 1], 0.01, [1, 6, 12, 8], [1, 6, 12, 8], "foh")
    samp = build_filter_bank("of_ym", 4, 4, [1, 2, 1], 0.01, [1, 6, 12, 8], [1, 6, 12, 8], "foh", design="sampled",
                             basis="companion")
    # The continuous design's filters (one block per channel: u, v, u_m, y, y_m) less the filter of v, 1/P_m: the
    # sampled design's W_m[u] is the output of the filter of u, 1/(Lambda P_m) [u] (Lambda(d/dt) z_1).
    keep = np.r_[0:5, 7:cont.A.shape[0]]
    assert np.array_equal(samp.A, cont.A[np.ix_(keep, keep)]) and np.array_equal(samp.B, cont.B[keep])
    N = samp.A.shape[0]
    # s_{k-2}, s_{k-3} of y, y_m while the step predicts; s_{k-1} (with u_{k-1}, u_m(k-1)) is the step's previous
    # signal vector, which the regressor reads itself, and the history shifts after it
    assert samp.Phi.shape[0] - N == 2 * 2 and samp.late and samp.Dp[:, [0, 2, 3, 4]].any(axis=0).all()
    assert samp.n_theta == cont.n_theta and samp.names == cont.names
    # zeta and W_m[u] are exact samples of the continuous filters in both designs (in the continuous design's
    # coordinates; test_the_regressor_basis_... for the sampled design's own)
    assert np.array_equal(samp.Cz[:, :N], cont.Cz[:, keep]) and not cont.Cz[:, 5:7].any()
    assert np.array_equal(samp.cv[:N], np.r_[8.0, 12.0, 6.0, 1.0, np.zeros(N - 4)])   # (s+2)^3 of the u block
    assert not samp.Dw[:, 1].any()              # v is unknown when u is computed
    # omega_hat depends on the u_k it sets (held over the coming period) by O(h): the kernel solves for it
    assert 0 < np.max(np.abs(samp.Dw[:, 0])) < 0.05 and not cont.Dw[:, 0].any()


@pytest.mark.parametrize("u_hold", ["zoh", "ramp"])
def test_the_sampled_designs_w_m_of_u_is_that_of_the_applied_u_under_an_override(u_hold):
    """W_m[u] in xi is the output of the filter of u: the held (or ramped) u applied, also while a safe value
    overrides the computed one (step 5 of the derivation: epsilon is then linear in theta - theta*).
    """
    from refmrac_ros.core.kernels import D_U, D_V, D_WV
    from refmrac_ros.core.lti import companion, ramp
    sc = load_scenario("config/fig1.yaml")
    c = dataclasses.replace(sc, controller_design="sampled", u_hold=u_hold).make_controller()
    F, g = companion(c.P_m)                      # W_m(s) = 1 / P_m(s), DC gain 1
    Phi, Gam, Gam1 = ramp(F, g[:, None], c.h)     # held: Gam; the ramp's rise: Gam1
    w = np.zeros(F.shape[0])
    applied_u, overridden, gaps = 0.0, 0.0, []
    for k in range(400):
        t = k * c.h
        meas = np.zeros(c.meas.size)
        meas[:3] = [np.sin(0.3 * t), 0.1 * np.sin(0.5 * t), 0.1 * np.sin(0.4 * t)]
        override = 0.5 if k % 4 == 3 else None
        c.step_raw(meas, adapt=False, override=override)
        gaps.append(abs(c.diag[D_WV] - w[0]))
        # the filter of u saw the last u applied over the last period (with the ramp: its rise, the last state)
        u_k = c.diag[D_U]
        w = Phi @ w + Gam[:, 0] * u_k + Gam1[:, 0] * (c.z[-1] if u_hold == "ramp" else 0.0)
        applied_u = max(applied_u, abs(u_k))
        overridden = max(overridden, abs(c.diag[D_V] - u_k))
    assert max(gaps) < 1e-9 * applied_u, (max(gaps), applied_u)
    # the computed u is far from the applied one at the overrides: a W_m of the computed u would not pass
    assert overridden > 0.5 * applied_u > 0, (overridden, applied_u)


def _product_columns(bank):
    """Columns the kernel's four products touch, summed over their slices (kernels._sliced), and the copies."""
    from refmrac_ros.core import kernels
    nz = bank.nz
    cols = 0
    for p in (kernels.P_Z, kernels.P_W, kernels.P_CZ, kernels.P_CV):
        o = int(nz[p])
        for g in range(nz[o]):
            _, _, q0, q1, q2, q3 = nz[o + 1 + 6 * g:o + 7 + 6 * g]
            cols += int(q1 - q0 + q3 - q2)
    o = int(nz[kernels.N_COPY])
    return cols, int(nz[o:o + 3].sum())


@pytest.mark.parametrize("fig", ["fig1", "fig3"])
def test_the_regressor_basis_computes_the_same_signals_with_the_continuous_designs_columns(fig):
    """In the regressor basis (core.sampled.regressor_basis) the sampled design's products touch fewer columns
    than the continuous design's (Figure 1: 92 against 96; 108 in the continuous design's coordinates), and u, e, theta
    are those of the companion coordinates up to rounding, adapting from theta(0) = 1.1 theta*.
    """
    sc = load_scenario(f"config/{fig}.yaml").with_overrides(duration=20.0)
    cont = sc.make_controller().bank
    s = dataclasses.replace(sc, controller_design="sampled")
    runs, columns = {}, {}
    for basis in ("regressor", "companion"):
        c = s.make_controller()
        c.bank = build_filter_bank(c.scheme, c.n, c.n_m, c.P_m, c.h, c.Lambda, c.Lambda_e, c.hold, c.diff_tau,
                                   "sampled", basis=basis)
        columns[basis] = _product_columns(c.bank)
        runs[basis] = simulate(s.make_leader(), s.make_plant(), c, s.steps, between=4)
    assert columns["regressor"][0] < _product_columns(cont)[0] < columns["companion"][0]
    assert columns["regressor"][1] == columns["companion"][1] == 4           # the history: copies, not products
    a, b = runs["regressor"], runs["companion"]
    scale = np.max(np.abs(b.u))
    assert np.max(np.abs(a.u - b.u)) < 1e-11 * scale
    assert np.max(np.abs(a.theta - b.theta)) < 1e-11 * np.max(np.abs(b.theta))
    assert np.max(np.abs(a.e_between - b.e_between)) < 1e-12 and np.max(np.abs(a.e - b.e)) < 1e-12


@pytest.mark.parametrize("root, wm_state", [(-2.0, True), (-1.1, False)])
def test_the_filter_of_u_takes_w_m_of_u_as_a_state_unless_that_basis_is_ill_conditioned(root, wm_state):
    """W_m[u] = 1/P_m [u] is a coordinate of the filter of u in place of z_1, so W_m[u] is one state, as long as
    that change of basis has a Skeel condition number of at most MAX_WM_BASIS_CONDITION: with Lambda = (s + 1.1)^3
    against P_m = (s + 1)^2, z_1 = zeta_1 would be read back from terms far larger than itself, and the block keeps
    z_1.  W_m[u], zeta and u are the same signals either way (against the companion coordinates, on the same
    measurements).
    """
    from refmrac_ros.core.kernels import D_U, D_WV
    from refmrac_ros.core.sampled import MAX_WM_BASIS_CONDITION, skeel_condition
    raw = load_scenario("config/fig1.yaml").raw
    sc = scenario_from_dict(dict(raw, controller=dict(raw["controller"], design="sampled",
                                                      Lambda={"roots": [root] * 3})))
    ctl = {basis: sc.make_controller() for basis in ("regressor", "companion")}
    c = ctl["companion"]
    c.bank = build_filter_bank(c.scheme, c.n, c.n_m, c.P_m, c.h, c.Lambda, c.Lambda_e, c.hold, c.diff_tau,
                               "sampled", basis="companion")
    bank, comp = ctl["regressor"].bank, c.bank
    assert (np.count_nonzero(bank.cv) == 1) == wm_state
    if wm_state:
        assert bank.cv[np.flatnonzero(bank.cv)[0]] == 1.0
    # the change of basis's condition number against the bound, from the companion filter of u (its first 5
    # states): 55 and 1.8e3 (Skeel's; 31 for both with z_1)
    rows = np.vstack([comp.Cw[:3, :5], comp.cv[:5], np.eye(5)[1]])
    assert (skeel_condition(rows) <= MAX_WM_BASIS_CONDITION) == wm_state
    assert skeel_condition(rows) == pytest.approx(55.2 if wm_state else 1.80e3, rel=0.01)
    scaled = np.diag([3.0, 1e-3, 1.0, 7.0, 0.5]) @ rows                  # the coordinates scaled: the same number
    assert skeel_condition(scaled) == pytest.approx(skeel_condition(rows), rel=1e-9)
    assert skeel_condition(np.vstack([rows[:4], rows[3]])) == math.inf    # a singular change of basis
    out = {basis: [] for basis in ctl}
    for k in range(300):
        t = k * c.h
        meas = np.zeros(c.meas.size)
        meas[:3] = [np.sin(0.3 * t), 0.1 * np.sin(0.5 * t), 0.1 * np.sin(0.4 * t)]
        for basis, cc in ctl.items():
            cc.step_raw(meas, adapt=False)
            out[basis].append(np.r_[cc.diag[D_WV], cc.diag[D_U], cc.zeta])
    a, b = np.array(out["regressor"]), np.array(out["companion"])
    assert np.max(np.abs(a - b)) < 1e-11 * np.max(np.abs(b)), np.max(np.abs(a - b)) / np.max(np.abs(b))


def _sampled_controller(theta_scale=1.0):
    plant = aircraft()
    P_m, Lam = poly_from_roots([-1.0, -1.0]), poly_from_roots([-2.0] * 3)
    Lam_e = poly_from_roots([-2.0])
    nd = nominal_design("of_ym", plant, UNLIKE, P_m, Lam, Lam_e)
    return AdaptiveController(scheme="of_ym", n=4, n_m=2, P_m=P_m, rate=10, Gamma=1.0, gamma=1.0,
                              sign_kp=int(np.sign(nd.rho)), theta0=theta_scale * nd.theta, rho0=nd.rho, Lambda=Lam,
                              Lambda_e=Lam_e, hold="foh", adaptive=False, design="sampled")


def test_the_control_solves_its_own_prediction():
    """u_k = theta^T omega_hat(u_k): the prediction over the coming period holds the u it gives."""
    c = _sampled_controller()
    d = c.bank.Dw[:, 0]
    assert 0.01 < abs(c.theta @ d) < 0.2              # O(h): -0.041 at 10 Hz
    rng = np.random.default_rng(0)
    for _ in range(20):
        u = c.step(y=rng.normal(0, 0.1), y_m=rng.normal(0, 0.1), u_m=rng.normal(0, 1.0))
        assert u == pytest.approx(c.theta @ c.omega, rel=1e-12, abs=1e-15)
        assert c.s_prev[0] == u                       # and that u is what the filters see as held


def test_far_from_theta_star_the_last_u_stands_in_for_the_coming_one():
    """theta^T d >= MAX_U_COUPLING: no division by 1 - theta^T d near zero; omega_hat holds u_{k-1}."""
    c = _sampled_controller()
    du0 = float(c.theta @ c.bank.Dw[:, 0])
    c.theta *= 0.9 / du0                              # theta^T d = 0.9, past MAX_U_COUPLING (0.5)
    assert c.theta @ c.bank.Dw[:, 0] == pytest.approx(0.9) and MAX_U_COUPLING == 0.5
    rng = np.random.default_rng(1)
    for _ in range(20):
        u_prev = c.s_prev[0]
        u = c.step(y=rng.normal(0, 0.1), y_m=rng.normal(0, 0.1), u_m=rng.normal(0, 1.0))
        assert np.isfinite(u)
        omega_0 = c.omega - c.bank.Dw[:, 0] * u_prev
        assert u == pytest.approx(c.theta @ omega_0 + 0.9 * u_prev, rel=1e-9, abs=1e-12)


def test_rate_too_low_for_the_filters_is_a_one_line_error():
    A = np.diag([-2.0, -30.0])
    check_rate(A, 1 / 100)
    with pytest.raises(AssumptionError) as exc:
        check_rate(A, 1 / 20)
    msg = str(exc.value)
    assert "\n" not in msg and "60 Hz" in msg and "rate" in msg
    raw = yaml.safe_load(open("config/fig2.yaml"))
    raw["rate"] = 2.0
    raw["controller"]["design"] = "sampled"
    with pytest.raises(AssumptionError) as exc:      # the sampled design's counterpart of an assumption
        scenario_from_dict(raw)
    assert exc.value.field == "rate" and "design: sampled needs rate >= 4 Hz" in str(exc.value)
    raw["controller"]["design"] = "discrete"
    with pytest.raises(ConfigError) as exc:
        scenario_from_dict(raw)
    assert str(exc.value).startswith("controller.design:")


def test_a_rate_at_which_the_followers_sampled_loop_is_unstable_is_refused():
    """The loop check at theta* (spectral radius of the follower's sampled closed loop) against a run."""
    raw = yaml.safe_load(open("test/corpus/configs/design_sampled_loop_unstable.yaml"))
    with pytest.raises(AssumptionError) as exc:
        scenario_from_dict(raw)
    msg = str(exc.value)
    assert exc.value.field == "rate" and "\n" not in msg
    assert "spectral radius 1.03" in msg and "rate >= 6.25 Hz or design: continuous" in msg
    raw["controller"]["design"] = "continuous"
    cont = scenario_from_dict(raw)
    assert sampled_loop_radius(cont.make_controller(), cont.plant) < 0.85
    bounded = simulate(cont.make_leader(), cont.make_plant(), cont.make_controller(), cont.steps)
    # What the check prevents: the same scenario run with the check bypassed diverges.
    samp = dataclasses.replace(cont, controller_design="sampled")
    assert sampled_loop_radius(samp.make_controller(), samp.plant) > 1.0
    r = simulate(samp.make_leader(), samp.make_plant(), samp.make_controller(), samp.steps)
    assert r.max_abs_e(50.0) > 100 * bounded.max_abs_e(50.0)
    raw["controller"]["design"], raw["rate"] = "sampled", 6.25
    ok = scenario_from_dict(raw)
    assert sampled_loop_radius(ok.make_controller(), ok.plant) < 1.0
    r = simulate(ok.make_leader(), ok.make_plant(), ok.make_controller(), ok.steps)
    assert r.max_abs_e(50.0) < bounded.max_abs_e(50.0)


def test_the_loop_check_covers_every_plant_of_the_run():
    """A change to that follower (plant.changes) is checked with its own theta*, and named."""
    bad = yaml.safe_load(open("test/corpus/configs/design_sampled_loop_unstable.yaml"))
    raw = yaml.safe_load(open("test/corpus/configs/design_sampled_loop_unstable.yaml"))
    raw["plant"]["c"] = [1.68, 4.28, 3.6, 1.0]        # zeros -1, -1.2, -1.4: radius 0.94 at 5 Hz
    sc = scenario_from_dict(raw)
    assert sampled_loop_radius(sc.make_controller(), sc.plant) < 1.0
    raw["plant"]["changes"] = [{"at": 10.0, "c": bad["plant"]["c"]}]
    with pytest.raises(AssumptionError) as exc:
        scenario_from_dict(raw)
    assert exc.value.field == "rate" and "after plant.changes[0] unstable (spectral radius 1.03" in str(exc.value)


def test_the_loop_radius_is_the_kernels_own_linear_map():
    """Below 1 and near exp(-h a) of the slowest closed-loop pole of the continuous loop (Lambda Z_p P_m)."""
    sc = load_scenario("config/unlike_leader.yaml")
    for rate in (20.0, 100.0):
        c = dataclasses.replace(sc, rate=rate).make_controller()
        radius = sampled_loop_radius(c, sc.plant)
        slowest = np.max(np.exp(np.roots(np.polymul(np.polymul(sc.Lambda, sc.plant.transfer_function().Z), sc.P_m)).real / rate))
        assert radius == pytest.approx(slowest, abs=5e-3), rate


def test_every_shipped_scenario_is_valid_with_the_sampled_design():
    from pathlib import Path

    for cfg in sorted(Path("config").glob("*.yaml")):
        if cfg.name.endswith(".params.yaml"):
            continue
        raw = yaml.safe_load(cfg.read_text())
        if "followers" in raw:
            continue                  # formations: test_config.py::test_shipped_formations_track
        raw["controller"]["design"] = "sampled"
        sc = scenario_from_dict(raw)
        r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
        assert np.all(np.isfinite(r.u)), cfg.name


def test_refmrac_sim_reports_the_error_between_samples(tmp_path, capsys):
    from refmrac_ros.cli import run_cli
    from refmrac_ros.cli.sim import main

    assert run_cli("refmrac-sim", main, ["config/unlike_leader.yaml", "--duration", "60", "--out",
                                         str(tmp_path / "s")]) == 0
    out = capsys.readouterr().out
    assert "sampled design" in out and "between samples" in out and "Nyquist part of u" in out
    assert run_cli("refmrac-sim", main, ["config/unlike_leader.yaml", "--between", "1", "--out",
                                         str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--between" in err


@pytest.mark.ros
def test_wall_mode_runs_the_sampled_design(tmp_path):
    """3 s of config/unlike_leader.yaml on wall time: the nodes take `design` and track."""
    p = refmrac_run(["config/unlike_leader.yaml", "--clock", "wall", "--duration", "3", "--out", tmp_path / "w",
                     "--no-record"], timeout=120)
    params = yaml.safe_load((tmp_path / "w" / "params.yaml").read_text())
    assert params["controller"]["ros__parameters"]["design"] == "sampled"
    sc = load_scenario("config/unlike_leader.yaml").with_overrides(duration=3.0)
    ref = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    # wall timing is not deterministic; the error stays the size of the offline run's transient
    final = float(p.stdout.split("final max |e|")[1].split()[0])
    assert final < 3 * ref.max_abs_e(0.0) + 1e-3


@pytest.mark.ros
def test_wall_mode_runs_the_ramp_hold(tmp_path):
    """2 s of config/unlike_leader.yaml with u_hold: ramp on wall time: controller and follower both take the hold,
    the follower applies the slope it receives, and the error stays the size of the offline run's.
    """
    raw = yaml.safe_load(open("config/unlike_leader.yaml"))
    raw["controller"]["u_hold"] = "ramp"
    cfg = tmp_path / "ramp.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    p = refmrac_run([str(cfg), "--clock", "wall", "--duration", "2", "--out", tmp_path / "w", "--no-record"],
                    timeout=120)
    params = yaml.safe_load((tmp_path / "w" / "params.yaml").read_text())
    assert params["controller"]["ros__parameters"]["u_hold"] == "ramp"
    assert params["follower"]["ros__parameters"]["u_hold"] == "ramp"
    sc = load_scenario(cfg).with_overrides(duration=2.0)
    ref = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    assert ref.u_slope is not None
    final = float(p.stdout.split("final max |e|")[1].split()[0])
    assert final < 3 * ref.max_abs_e(0.0) + 1e-3
