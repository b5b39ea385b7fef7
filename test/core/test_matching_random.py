"""The nominal design beyond the aircraft: random plants and leaders of other orders.

For minimum-phase plants and stable leaders with n_m* = n* and n_m* > n*,
the nominal controller u = theta*^T omega (with the controller's own
filter bank and regressor order) makes the closed loop from r_m to y equal
W_m(s), checked as polynomial identities and on the assembled closed loop.
"""

import numpy as np
import pytest
from conftest import random_model, random_stable_roots

from refmrac_ros.core.controller import nominal_closed_loop
from refmrac_ros.core.design import alpha, nominal_design
from refmrac_ros.core.lti import a_vector_poly, adjugate_coeffs, poly_add, poly_from_roots
from refmrac_ros.core.schemes import SCHEMES

CASES = []
for seed in range(24):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    n_star = int(rng.integers(1, min(3, n) + 1))
    n_m = int(rng.integers(max(2, n_star), 6))
    nm_star = n_star if seed % 2 == 0 or n_m == n_star else n_star + 1
    CASES.append((seed, n, n_star, n_m, nm_star))


def poly_close(p, q, rtol=1e-7):
    d = poly_add(p, -np.asarray(q))
    scale = max(np.max(np.abs(p)), np.max(np.abs(q)), 1.0)
    return np.max(np.abs(d)) <= rtol * scale


def setup_case(seed, n, n_star, n_m, nm_star):
    rng = np.random.default_rng(1000 + seed)
    plant = random_model(rng, n, n_star, stable_poles=(seed % 3 != 0))  # some plants unstable
    leader = random_model(rng, n_m, nm_star)
    P_m = poly_from_roots(random_stable_roots(rng, n_star, 0.5, 2.0))
    Lam = poly_from_roots(random_stable_roots(rng, n - 1, 0.5, 3.0)) if n > 1 else np.ones(1)
    Lam_e = poly_from_roots(random_stable_roots(rng, n_m - 1, 0.5, 3.0))
    return plant, leader, P_m, Lam, Lam_e


@pytest.mark.parametrize("seed,n,n_star,n_m,nm_star", CASES)
def test_leader_parametrisation_is_P_m_G_m(seed, n, n_star, n_m, nm_star):
    plant, leader, P_m, Lam, Lam_e = setup_case(seed, n, n_star, n_m, nm_star)
    tfm = leader.transfer_function()
    N_m, D_m = tfm.numerator(), tfm.P
    a1, a2 = alpha(leader, P_m, n_star)
    # alpha_1^T adj(sI - A_m) b_m + alpha_2 D_m(s) = P_m(s) N_m(s)
    adj = adjugate_coeffs(leader.A, D_m)
    lhs = np.array([a1 @ adj[k] @ leader.b for k in range(n_m)])[::-1]
    assert poly_close(poly_add(lhs, a2 * D_m), np.polymul(P_m, N_m))
    d = nominal_design("of_ym", plant, leader, P_m, Lam, Lam_e)
    b1, b2, b20 = d.beta
    a = a_vector_poly(n_m - 2)
    Bu = poly_add(*(b1[i] * ai for i, ai in enumerate(a)))
    By = poly_add(poly_add(*(b2[i] * ai for i, ai in enumerate(a))), b20 * Lam_e)
    # beta_1^T a D_m + (beta_2^T a + beta_20 Lambda_e) N_m + alpha_2 Lambda_e D_m = P_m N_m Lambda_e
    lhs = poly_add(np.polymul(Bu, D_m), np.polymul(By, N_m), a2 * np.polymul(Lam_e, D_m))
    assert poly_close(lhs, np.polymul(np.polymul(P_m, N_m), Lam_e), rtol=1e-6)


@pytest.mark.parametrize("seed,n,n_star,n_m,nm_star", CASES)
def test_plant_loop_is_W_m(seed, n, n_star, n_m, nm_star):
    plant, leader, P_m, Lam, Lam_e = setup_case(seed, n, n_star, n_m, nm_star)
    tf = plant.transfer_function()
    assert n >= 2
    m = nominal_design("of_xm", plant, leader, P_m, Lam).matching
    a = a_vector_poly(n - 2)
    T1 = poly_add(*(m.theta_1[i] * ai for i, ai in enumerate(a)))
    T2 = poly_add(poly_add(*(m.theta_2[i] * ai for i, ai in enumerate(a))), m.theta_20 * Lam)
    # y/r = theta_3 k_p Z Lambda / ((Lambda - theta_1^T a) P - k_p Z (theta_2^T a + theta_20 Lambda)) = 1/P_m
    den = poly_add(np.polymul(poly_add(Lam, -T1), tf.P), -tf.k_p * np.polymul(tf.Z, T2))
    assert poly_close(den, m.theta_3 * tf.k_p * np.polymul(np.polymul(tf.Z, Lam), P_m), rtol=1e-6)
    d = nominal_design("sf_xm", plant, leader, P_m)
    cl = np.real(np.poly(plant.A + np.outer(plant.b, d.k_1)))
    assert poly_close(cl, np.polymul(tf.Z, P_m), rtol=1e-6)
    assert d.k_2 * tf.k_p == pytest.approx(1.0)


@pytest.mark.parametrize("scheme", SCHEMES)
@pytest.mark.parametrize("seed,n,n_star,n_m,nm_star", CASES)
def test_closed_loop_gives_y_equal_y_m(scheme, seed, n, n_star, n_m, nm_star):
    plant, leader, P_m, Lam, Lam_e = setup_case(seed, n, n_star, n_m, nm_star)
    d = nominal_design(scheme, plant, leader, P_m, Lam, Lam_e)
    A, B, C = nominal_closed_loop(scheme, plant, leader, d.theta, P_m, Lam, Lam_e)
    for s in (0.05j, 0.7j, 3.0j, 0.4 + 1.3j):
        Y = C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B)
        # transfer function from u_m: y(s) - y_m(s) = 0, i.e. y = W_m [r_m] = G_m [u_m]
        assert abs(Y[0] - Y[1]) <= 1e-7 * max(abs(Y[1]), 1e-3), (s, Y)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_closed_loop_check_detects_a_wrong_theta(scheme):
    seed, n, n_star, n_m, nm_star = CASES[3]
    plant, leader, P_m, Lam, Lam_e = setup_case(seed, n, n_star, n_m, nm_star)
    d = nominal_design(scheme, plant, leader, P_m, Lam, Lam_e)
    A, B, C = nominal_closed_loop(scheme, plant, leader, 1.01 * d.theta, P_m, Lam, Lam_e)
    Y = C @ np.linalg.solve(0.7j * np.eye(A.shape[0]) - A, B)
    assert abs(Y[0] - Y[1]) > 1e-5 * abs(Y[1])
