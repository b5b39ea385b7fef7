"""Offline closed-loop simulation of the Section 6 study and of all four schemes."""

import numpy as np
import pytest

from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core.schemes import SCHEMES
from refmrac_ros.core.simulate import simulate

FIGS = ("fig1", "fig2", "fig3", "fig4")


def run(fig, **over):
    sc = load_scenario(f"config/{fig}.yaml")
    if over:
        sc = sc.with_overrides(**over)
    return sc, simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)


@pytest.fixture(scope="module")
def section6():
    return {fig: run(fig)[1] for fig in FIGS}


def test_leader_settles_near_minus_0p2985_rad(section6):
    r = section6["fig1"]
    assert r.y_m[-1] == pytest.approx(-0.2985, abs=2e-4)
    assert np.ptp(r.y_m[-1000:]) < 1e-4  # settled


@pytest.mark.parametrize("fig", FIGS)
def test_section6_tracking(section6, fig):
    r = section6[fig]
    assert r.steps == 10_000 and r.t[-1] == pytest.approx(99.99)
    first, last = r.max_abs_e(0, 10), r.max_abs_e(90)
    assert np.all(np.isfinite(r.u))
    assert first > 5e-3           # a real transient from theta(0) = 1.1 theta*
    assert last < first / 100     # and it is adapted away
    # Measured (100 Hz, FOH of sampled signals): fig1 2.4e-5, fig2 5.6e-5,
    # fig3 4.3e-5, fig4 1.38e-4 rad.  Figure 4's three-sine input excites
    # the slowest directions of theta, and its error is still falling at
    # 100 s (3.6e-5 at 300 s); the 1e-4 bound holds for Figures 1-3.
    bound = 1.5e-4 if fig == "fig4" else 1e-4
    assert last < bound


def test_figure4_error_keeps_falling():
    # Over whole periods of the three-sine input (2 pi / 0.1 = 62.8 s) the
    # peak error falls every period (measured 3.3e-2, 3.0e-4, 1.05e-4, 6.3e-5)
    # and is below 1e-4 from the fourth period on.
    _, r = run("fig4", duration=260.0)
    P = 2 * np.pi / 0.1
    w = [r.max_abs_e(k * P, (k + 1) * P) for k in range(4)]
    assert w[0] > w[1] > w[2] > w[3]
    assert w[3] < 1e-4


@pytest.mark.parametrize("scheme", SCHEMES)
def test_every_scheme_tracks_on_the_aircraft(scheme):
    """With the paper's gradient law (Gamma = 5) the error of the three sinusoidal inputs is still the
    adaptation transient at 100 s for all but of_ym (ratio 0.3-0.4 of the first 10 s), so that law is
    checked for a falling error only; least squares from the same start tracks every scheme to the
    discretisation floor (1e-5 for sf_ym and of_xm under the first-order hold).
    """
    for fig in FIGS:
        sc, r = run(fig, scheme=scheme)
        first, last = r.max_abs_e(0, 10), r.max_abs_e(90)
        assert np.all(np.isfinite(r.u)) and np.all(np.isfinite(r.theta))
        assert last < 0.5 * first, (fig, first, last)
        if fig == "fig1":
            assert last < 1e-4, (fig, last)
        ls = scenario_from_dict(dict(sc.raw, controller=dict(sc.raw["controller"], law="least_squares")))
        assert ls.scheme == scheme and ls.law.kind == "least_squares"
        q = simulate(ls.make_leader(), ls.make_plant(), ls.make_controller(), ls.steps)
        assert q.max_abs_e(90) < 5e-5 and q.max_abs_e(90) < first / 100, (fig, q.max_abs_e(90))


@pytest.mark.parametrize("scheme", SCHEMES)
def test_nominal_theta_tracks_with_discretised_filters(scheme):
    # With theta = theta* frozen, the only error left is the discretisation.
    sc = load_scenario("config/fig2.yaml").with_overrides(scheme=scheme, duration=50.0)
    for hold, bound in (("foh", 1e-5), ("zoh", 1e-2)):
        sc.hold = hold
        sc.theta0, sc.rho0 = sc.design.theta, sc.design.rho
        c = sc.make_controller()
        c.Gam[:] = 0.0
        c.gamma = 1e-300
        r = simulate(sc.make_leader(), sc.make_plant(), c, sc.steps)
        assert r.max_abs_e(10) < bound, (hold, r.max_abs_e(10))
        assert np.array_equal(r.theta[-1], sc.design.theta)


def step_path(sc):
    """``y`` and ``u`` of ``sc.steps`` samples run as the ROS nodes run them (Leader.step, Plant, AdaptiveController.step
    one sample at a time), and the controller after them.
    """
    leader, plant, ctrl = sc.make_leader(), sc.make_plant(), sc.make_controller()
    ys, us = [], []
    for _ in range(sc.steps):
        y_m, u_m, x_m = leader.step()
        y = plant.output()
        u = ctrl.step(y, y_m, u_m, plant.x.copy(), x_m)
        plant.advance(u, ctrl.slope)            # slope 0 under the zero-order hold
        ys.append(y)
        us.append(u)
    return ys, us, ctrl


def test_python_step_path_equals_compiled_loop():
    # The ROS nodes use Leader.step / Plant / AdaptiveController.step one
    # sample at a time; the simulator's compiled loop must give the same numbers.
    sc = load_scenario("config/fig3.yaml").with_overrides(duration=20.0)
    ref_ctrl = sc.make_controller()
    ref = simulate(sc.make_leader(), sc.make_plant(), ref_ctrl, sc.steps)
    ys, us, ctrl = step_path(sc)
    assert np.max(np.abs(np.array(ys) - ref.y)) <= 1e-12
    assert np.max(np.abs(np.array(us) - ref.u)) <= 1e-12
    assert np.max(np.abs(ctrl.theta - ref_ctrl.theta)) <= 1e-12 * np.max(np.abs(ctrl.theta))
    assert ctrl.rho[0] == pytest.approx(ref_ctrl.rho[0], rel=1e-12)


def test_first_order_leader_runs_the_views_loop():
    # A first-order model's one-entry Phi is contiguous, the others' are views: the simulator runs the loop compiled
    # for views on both (no second compilation), and that loop gives the step path's numbers.
    from refmrac_ros.core import simulate as sim

    sc = load_scenario("config/first_order_leader.yaml").with_overrides(duration=5.0)
    assert sc.make_leader().Phi.flags.c_contiguous and not sc.make_plant().Phi.flags.c_contiguous
    ref_ctrl = sc.make_controller()
    ref = simulate(sc.make_leader(), sc.make_plant(), ref_ctrl, sc.steps)
    assert all(sig[i].layout == "A" for sig in sim._loop.overloads for i in sim.PHI_ARGS)
    ys, us, ctrl = step_path(sc)
    assert np.max(np.abs(np.array(ys) - ref.y)) <= 1e-12
    assert np.max(np.abs(np.array(us) - ref.u)) <= 1e-12
    assert np.max(np.abs(ctrl.theta - ref_ctrl.theta)) <= 1e-12 * np.max(np.abs(ctrl.theta))


@pytest.mark.parametrize("design,u_hold", [("continuous", "zoh"), ("sampled", "zoh"), ("sampled", "ramp")])
@pytest.mark.parametrize("scheme", ["sf_xm", "of_ym"])
def test_packed_slices_are_the_banks_matrices(design, u_hold, scheme):
    # The kernel reads every term of its products from (nz, nzv), not from the matrices: unpacking them must give
    # each matrix back exactly, every row in one slice, and the columns of each slice ascending.
    from refmrac_ros.core import kernels
    from refmrac_ros.core.controller import SLICE, sparse_values, sparsity
    raw = load_scenario("config/fig1.yaml").raw
    sc = scenario_from_dict(dict(raw, scheme=scheme, controller=dict(raw["controller"], design=design, u_hold=u_hold)))
    b = sc.make_controller().bank
    nz, nzv, L = b.nz, b.nzv, SLICE * b.nz.size
    assert np.array_equal(nz, sparsity(b.Phi, b.G0, b.G1, b.Cw, b.Dw, b.Cz, b.cv, b.Dp, b.late))
    assert np.array_equal(nzv, sparse_values(nz, b.Phi, b.G0, b.G1, b.Cw, b.Dw, b.Cz, b.cv, b.Dp))
    # the sampled held design's regressor reads s_prev (Dp) and its history shifts after it: the update moves only the
    # filters' rows to z (the ramp hold's shifts with the update and its regressor reads no s_prev)
    late = design == "sampled" and u_hold == "zoh"
    assert b.late == late and b.Dp.any() == late and nz[kernels.N_ROWS] == (b.A.shape[0] if late else b.Phi.shape[0])
    # less the columns of u and v in G1 and Dw: they multiply s_now's u and v, which the step sets to 0 until it has
    # solved for them (it reads Dw's two columns itself, below)
    G1, Dw = b.G1.copy(), b.Dw.copy()
    G1[:, :2] = Dw[:, :2] = 0.0
    products = {kernels.P_Z: (b.Phi, b.G0, G1), kernels.P_W: (b.Cw, Dw, b.Dp) if late else (b.Cw, Dw),
                kernels.P_CZ: (b.Cz,), kernels.P_CV: (b.cv[None, :],)}
    for k, mats in products.items():
        o = int(nz[k])
        backs = [np.zeros_like(M) for M in mats]
        covered = np.zeros(mats[0].shape[0], dtype=int)
        if k == kernels.P_Z:             # the rows that copy one entry are in the copy table, in no slice
            c = int(nz[kernels.N_COPY])
            sources = np.repeat([0, 1, 2], nz[c:c + 3])       # the counts by source, then (row, index) by source
            pairs = nz[c + 3:c + 3 + 2 * sources.size].reshape(-1, 2)
            for source, (row, index) in zip(sources, pairs, strict=True):
                backs[source][row, index] = 1.0
                covered[row] += 1
            # the sampled design's history of the measured signals, of u, u_m (and the ramp's last rise): every row
            # after the filters'; no row of a filter, and none in the continuous design
            history = set(range(b.A.shape[0], b.Phi.shape[0])) if design == "sampled" else set()
            assert set(pairs[:, 0].tolist()) == history
            assert np.all(np.diff(pairs[:nz[c], 0]) < 0)      # z's copies by descending row: a shift in place
        for g in range(nz[o]):
            r0, nr, q0, q1, q2, q3 = nz[o + 1 + 6 * g:o + 7 + 6 * g]
            assert 1 <= nr <= SLICE and q1 == q2 and np.all(np.diff(nz[q0:q1]) > 0) and np.all(np.diff(nz[q2:q3]) > 0)
            covered[r0:r0 + nr] += 1
            for m, back in enumerate(backs):   # z's matrix, then the signals' (G1 after all the others)
                lo, hi, at = (q0, q1, 0) if m == 0 else (q2, q3, L if m == 2 else 0)
                for q in range(lo, hi):
                    back[r0:r0 + nr, nz[q]] = nzv[at + SLICE * q:at + SLICE * q + nr]
                    assert not nzv[at + SLICE * q + nr:at + SLICE * (q + 1)].any()   # the lanes past the slice add 0
        for M, back in zip(mats, backs, strict=True):
            assert np.array_equal(back, M), k
        assert covered.min() == covered.max() == 1, k
    # the rows with coefficients of u and of the ramp's rise: of_ym's sampled regressor filters u (sf_xm's does not)
    d_u, d_v = b.Dw[:, 0] != 0, b.Dw[:, 1] != 0
    of = scheme == "of_ym"
    assert d_u.any() == (of and design == "sampled") and d_v.any() == (of and u_hold == "ramp")
    o = nz[kernels.N_DUV]
    assert np.array_equal(nz[o + 1:o + 1 + nz[o]], np.flatnonzero(d_u | d_v))
