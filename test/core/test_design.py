"""The paper's printed design numbers (Section 6), reproduced from A_a, b_a, c_a, k_1m."""

import numpy as np
import pytest

from refmrac_ros.core.aircraft import aircraft, k_1m
from refmrac_ros.core.design import alpha, closed_loop, nominal_design, reduced_observer
from refmrac_ros.core.lti import poly_from_roots
from refmrac_ros.core.schemes import SCHEMES

P_M = [1.0, 2.0, 1.0]            # (s+1)^2
LAMBDA = [1.0, 6.0, 12.0, 8.0]   # (s+2)^3


def assert_sig(actual, printed, digits=6):
    """Equal to ``digits`` significant digits, or to the printed last decimal."""
    actual, printed = np.asarray(actual, float), np.asarray(printed, float)
    assert actual.shape == printed.shape
    tol = np.maximum(0.5 * 10.0 ** (1 - digits) * np.abs(printed), 1e-6)
    bad = np.abs(actual - printed) > tol
    assert not bad.any(), f"differ: {actual[bad]} vs printed {printed[bad]}"


@pytest.fixture(scope="module")
def design():
    ac = aircraft()
    return nominal_design("of_ym", ac, ac, P_M, LAMBDA, LAMBDA)


def test_plant_transfer_function_from_state_space():
    # The printed G(s) has typos (0.989 s for 0.0989 s, -0.012 for -0.00116);
    # its zeros and poles, printed separately, agree with the state-space model.
    tf = aircraft().transfer_function()
    assert tf.relative_degree == 2
    assert tf.k_p == pytest.approx(-0.022966, abs=1e-12)
    assert np.allclose(np.sort(tf.zeros.real), [-0.6943, -0.0727], atol=5e-5)
    poles = sorted(tf.poles, key=lambda p: (p.real, p.imag))
    assert np.allclose(poles, [-0.6760 - 1.2846j, -0.6760 + 1.2846j, -0.0136 - 0.1752j, -0.0136 + 0.1752j], atol=5e-5)
    # printed: s^4 + 1.3791 s^3 + 2.1744 s^2 + 0.989 s + 0.0651
    assert np.allclose(tf.P, [1, 1.3791, 2.1747, 0.0989, 0.0651], atol=5e-5)
    assert np.allclose(tf.k_p * tf.Z, [-0.022966, -0.017616, -0.0011593], atol=5e-7)


def test_leader_closed_loop_matrix_and_eigenvalues():
    ac = aircraft()
    A_mc = closed_loop(ac, k_1m)
    printed = [[-0.026334, 0.123528, -10.072986, -21.282632],
               [-0.250761, -0.744713, 171.867680, -185.922279],
               [0.000088, -0.000490, -6.569400, -22.965000],
               [0, 0, 1, 0]]
    assert np.allclose(A_mc, printed, atol=5e-7)
    eig = sorted(np.linalg.eigvals(A_mc), key=lambda p: (p.real, p.imag))
    assert np.allclose(eig, [-3.2888 - 3.5045j, -3.2888 + 3.5045j, -0.6897, -0.0732], atol=5e-5)


def test_alpha(design):
    assert_sig(design.alpha_1, [0.000171, -0.00754, 1.449, 0.999666])
    assert_sig(design.alpha_2, -0.022966)


def test_reduced_order_observer(design):
    obs = design.observer
    A_bar = [[0, 0, 0, 1], [-32.169, -0.026373, 0.12687, -12.926],
             [-0.16307, -0.25009, -0.80174, 220.55], [-0.000334, 0.000171, -0.00754, -0.551]]
    assert np.allclose(obs.A_bar, A_bar, atol=1e-12)
    assert np.allclose(obs.B_bar, [0, 0.010887, -0.18577, -0.022966], atol=1e-12)
    assert_sig(obs.L_r, [3725.247701, -711.146582, 4.620887])
    assert np.allclose(np.poly(obs.F), poly_from_roots([-2, -2, -2]), atol=1e-8)
    # Theta_1* is printed as [M]^T; Theta_2* is printed as the transpose of the
    # paper's own definition G_ym = Theta_2*^T a(s) (a typo: its ^T is missing).
    M1 = [[60.879066, 85.892363, 0.010887], [-22.191198, -22.365747, -0.18577], [-0.001159, -0.017616, -0.022966]]
    assert_sig(obs.Theta_1, np.array(M1).T)
    M2 = [[-30165.099352, -37090.972425, -17494.316383], [5725.209131, 8197.711372, 3943.609017],
          [-37.032155, -47.549544, -17.899977]]
    assert_sig(obs.Theta_2.T, M2)


def test_observer_transfer_functions_are_exact():
    # (sI - F)^-1 g_u = Theta_1^T a(s) / Lambda_e(s) at a few complex points.
    ac = aircraft()
    obs = reduced_observer(ac, LAMBDA)
    for s in (0.3j, 1.0 + 2.0j, -0.5 + 0.1j):
        lhs = np.linalg.solve(s * np.eye(3) - obs.F, obs.g_u)
        rhs = obs.Theta_1.T @ np.array([1, s, s * s]) / np.polyval(LAMBDA, s)
        assert np.allclose(lhs, rhs, rtol=1e-10)
        lhs = np.linalg.solve(s * np.eye(3) - obs.F, obs.g_y)
        rhs = obs.Theta_2.T @ np.array([1, s, s * s]) / np.polyval(LAMBDA, s)
        assert np.allclose(lhs, rhs, rtol=1e-10)


PRINTED_THETA = [7.654562, 6.881398, -1.386117, -4434.189351, -5958.822119, -2550.603134, 595.409427,
                 -7.654459, -6.860858, 1.385877, 4434.169641, 5958.808248, 2550.582910, -595.408430, 0.998522]


def test_theta_star_within_0p2_percent(design):
    # The printed theta* used k_p = -0.023 (theta_3* = -43.478261 = 1/-0.023)
    # instead of c A b = -0.022966, so it is 0.15 % off; an exact match is
    # not expected.  Element-wise relative difference must stay below 0.2 %.
    rel = np.abs(design.theta / np.array(PRINTED_THETA) - 1.0)
    assert rel.max() < 2e-3, rel
    assert rel.max() > 1e-3  # and the k_p rounding really is visible
    assert design.matching.theta_3 == pytest.approx(1 / -0.022966)
    assert 1 / -0.023 == pytest.approx(-43.478261, abs=1e-6)


def test_all_schemes_have_the_paper_dimensions():
    ac = aircraft()
    n = 4
    dims = {"sf_xm": 2 * n + 1, "sf_ym": 3 * n, "of_xm": 3 * n, "of_ym": 4 * n - 1}
    for scheme in SCHEMES:
        d = nominal_design(scheme, ac, ac, P_M, LAMBDA, LAMBDA)
        assert d.theta.shape == (dims[scheme],)
        assert d.rho == pytest.approx(-0.022966)


def test_alpha_2_vanishes_when_leader_relative_degree_is_higher():
    from refmrac_ros.core.lti import StateSpace

    A = np.array([[0, 1, 0], [0, 0, 1], [-1, -3, -3.0]])
    leader = StateSpace.from_arrays(A, [0, 0, 1], [1, 0, 0])  # n_m* = 3
    a1, a2 = alpha(leader, [1, 2, 1], 2)
    assert a2 == 0.0
    assert a1.shape == (3,)
