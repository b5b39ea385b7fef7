"""The realistic start (refmrac_ros.core.start): a leader of any order from what a user knows.

The checks do not come from the fit's own arithmetic: the assembled closed loop of the follower, the
controller's filter bank and ``theta(0)`` (``nominal_closed_loop``) gives the tracking error's transfer
function, and the fit's optimality is checked with an adaptive quadrature of the frequency axis.
"""

import numpy as np
import pytest
import scipy.integrate
import yaml
from conftest import random_model

from refmrac_ros.config import scenario_from_dict
from refmrac_ros.core.aircraft import aircraft
from refmrac_ros.core.controller import nominal_closed_loop, plant_part_mask
from refmrac_ros.core.design import nominal_design
from refmrac_ros.core.lti import StateSpace, poly_from_roots, transfer_function_of
from refmrac_ros.core.simulate import simulate
from refmrac_ros.core.start import assumed_start
from refmrac_ros.errors import AssumptionError, RefmracError


def _with_hidden_modes(model: StateSpace, n_m: int, rng) -> StateSpace:
    """``model`` as a realisation of order ``n_m``: stable modes that ``c`` does not see, in random coordinates."""
    k = n_m - model.n
    A = np.zeros((n_m, n_m))
    A[:model.n, :model.n] = model.A
    A[model.n:, model.n:] = np.diag(-rng.uniform(0.5, 3.0, k))
    A[model.n:, :model.n] = rng.normal(size=(k, model.n))      # driven by the model's states, never seen
    b = np.r_[model.b, rng.normal(size=k)]
    c = np.r_[model.c, np.zeros(k)]
    T = rng.normal(size=(n_m, n_m)) + 3 * np.eye(n_m)
    Ti = np.linalg.inv(T)
    return StateSpace.from_arrays(T @ A @ Ti, T @ b, c @ Ti)


def _error_response(scheme, plant, leader, theta, P_m, Lam, Lam_e, s):
    A, B, C = nominal_closed_loop(scheme, plant, leader, theta, P_m, Lam, Lam_e)
    Y = C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B)
    return Y[0] - Y[1], Y[1]


@pytest.mark.parametrize("scheme", ["of_ym", "sf_ym"])
@pytest.mark.parametrize("seed", range(6))
def test_the_start_is_exact_for_a_leader_like_the_follower_of_a_higher_order(scheme, seed):
    """``n_m >= n``: with ``theta(0)`` the closed loop behind a leader equal to the follower (a realisation of order
    ``n_m``) has ``y = y_m``: the transfer from ``u_m`` to ``e`` is zero.
    """
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 5))
    plant = random_model(rng, n, int(rng.integers(1, n + 1)))
    n_m = n + int(rng.integers(0, 3))
    P_m = poly_from_roots([-1.0] * plant.relative_degree)
    Lam, Lam_e = poly_from_roots([-2.0] * (n - 1)), poly_from_roots([-1.5] * (n_m - 1))
    theta0, rho0 = assumed_start(scheme, plant, plant.transfer_function(), n_m, P_m, Lam, Lam_e)
    assert rho0 == pytest.approx(plant.transfer_function().k_p)
    leader = _with_hidden_modes(plant, n_m, rng) if n_m > n else plant
    for s in (0.05j, 0.7j, 3.0j, 0.4 + 1.3j, 10.0j):
        e, y_m = _error_response(scheme, plant, leader, theta0, P_m, Lam, Lam_e, s)
        assert abs(e) <= 1e-6 * max(abs(y_m), 1e-6), (s, e, y_m)


def test_below_the_followers_order_the_start_is_the_best_fit_in_h2():
    """``n_m < n`` (a second-order leader part behind the fourth-order aircraft): the start's error
    ``W_m sum_j beta_j T_j - G`` is orthogonal, in ``L_2`` of the frequency axis, to every ``W_m T_j`` (the normal
    equations of the fit), by an adaptive quadrature independent of the fit's grid; and it beats the leader part
    of zeros and small random changes of its own.
    """
    plant = aircraft()
    P_m, Lam, Lam_e = poly_from_roots([-1, -1]), poly_from_roots([-2] * 3), poly_from_roots([-2.0])
    theta0, _ = assumed_start("of_ym", plant, plant, 2, P_m, Lam, Lam_e)
    own = plant_part_mask("of_ym", 4, 2)
    tf = plant.transfer_function()
    beta = theta0[~own] * tf.k_p                 # theta_3* = 1/k_p times the parametrisation of r_m
    G = lambda w: tf(1j * w)                   # noqa: E731
    Wm = lambda w: 1.0 / np.polyval(P_m, 1j * w)   # noqa: E731
    Le = lambda w: np.polyval(Lam_e, 1j * w)   # noqa: E731
    T = [lambda w: 1.0 / Le(w), lambda w: G(w) / Le(w), G, lambda w: 1.0]

    def err(b, w):
        return Wm(w) * sum(bj * t(w) for bj, t in zip(b, T, strict=True)) - G(w)

    def h2(b):
        return scipy.integrate.quad(lambda w: abs(err(b, w)) ** 2, 0, np.inf, limit=400)[0]

    for t in T:
        g = scipy.integrate.quad(lambda w, t=t: (np.conj(err(beta, w)) * Wm(w) * t(w)).real, 0, np.inf, limit=400)[0]
        norm_t = scipy.integrate.quad(lambda w, t=t: abs(Wm(w) * t(w)) ** 2, 0, np.inf, limit=400)[0]
        scale = np.sqrt(h2(beta) * norm_t)
        assert abs(g) < 1e-3 * scale
    best = h2(beta)
    assert best < 0.5 * h2(np.zeros(4))
    rng = np.random.default_rng(0)
    for _ in range(5):
        assert best < h2(beta * (1 + 0.01 * rng.normal(size=4)))


def _fig2(**controller):
    """Figure 2's scenario naming neither design, law nor start: the defaults, from the realistic start."""
    raw = yaml.safe_load(open("config/fig2.yaml"))
    for key in ("design", "law", "theta0", "rho0"):
        raw["controller"].pop(key)
    raw["controller"].update(controller)
    return raw


def _leader(num, den, order_name="leader"):
    tf = transfer_function_of(num, den)
    n = len(tf.P) - 1
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1] = -tf.P[::-1][:-1]
    c = np.zeros(n)
    c[:len(tf.Z)] = tf.k_p * tf.Z[::-1]
    return {"A": A.tolist(), "b": [0.0] * (n - 1) + [1.0], "c": c.tolist(), "k_1m": [0.0] * n,
            "reference": {"preset": "fig2"}}


@pytest.mark.parametrize("num, den", [([2.0], [1.0, 1.6, 0.8]),                               # order 2
                                      ([0.5, 0.4], [1.0, 2.1, 1.9, 0.7, 0.1]),                # 4, n_m* = 3
                                      ([1.0, 1.0], [1.0, 3.0, 3.6, 2.2, 0.7, 0.1, 0.006])])   # order 6
def test_nominal_of_follower_starts_any_order_and_the_defaults_converge(num, den):
    """The issue's refusal (a leader of another order than the follower's) is gone, and from that start the
    defaults bring the error below 1e-6 of max |y_m| within 100 s.
    """
    raw = _fig2()
    raw["leader"] = _leader(num, den)
    n_m = len(den) - 1
    raw["controller"]["Lambda_e"] = {"roots": [-2.0] * (n_m - 1)}
    sc = scenario_from_dict(raw)
    assert sc.theta0.size == 7 + 2 * n_m
    r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    assert r.max_abs_e(90.0) < 1e-6 * np.max(np.abs(r.y_m))


def test_a_guessed_leader_as_a_transfer_function_or_a_model_is_its_nominal_design():
    """``nominal_of: {num, den}`` equal to the true leader gives its ``theta*`` (through the fit), and ``{A, b, c}``
    its nominal design exactly; a guess of another order is fitted, not refused.
    """
    num, den = [2.0], [1.0, 1.6, 0.8]
    raw = _fig2()
    raw["leader"] = _leader(num, den)
    raw["controller"]["Lambda_e"] = {"roots": [-2.0]}
    raw["controller"]["theta0"] = {"nominal_of": {"num": num, "den": den}}
    sc = scenario_from_dict(raw)
    assert np.allclose(sc.theta0, sc.design.theta, rtol=1e-6, atol=1e-8 * np.max(np.abs(sc.design.theta)))
    raw["controller"]["theta0"] = {"nominal_of": {k: raw["leader"][k] for k in ("A", "b", "c")}}
    assert np.array_equal(scenario_from_dict(raw).theta0, sc.design.theta)
    raw["controller"]["theta0"] = {"nominal_of": {"num": [1.0], "den": [1.0, 3.0, 3.0, 1.0]}}
    assert scenario_from_dict(raw).theta0.size == sc.theta0.size


@pytest.mark.parametrize("guess, words", [
    ({"num": [1.0, 2.0], "den": [1.0, 3.0, 2.0]}, "relative degree 1 is below the follower's n* = 2 (assumption A2)"),
    ({"num": [1.0, 2.0, 1.0], "den": [1.0, 3.0, 2.0]}, "strictly proper"),
    ({"num": [0.0], "den": [1.0, 3.0, 2.0]}, "must not be zero"),
    ({"num": [1.0]}, "missing required key"),
    ({"num": [1.0], "den": [1.0, 1.0], "model": "aircraft"}, "not both"),
    ("leader", "must be follower, a model"),
])
def test_a_guess_that_breaks_an_assumption_is_one_line_naming_it(guess, words):
    raw = _fig2(theta0={"nominal_of": guess})
    with pytest.raises(RefmracError) as exc:
        scenario_from_dict(raw)
    msg = str(exc.value)
    assert msg.startswith("controller.theta0.nominal_of") and words in msg and "\n" not in msg, msg


@pytest.mark.parametrize("scheme", ["of_xm", "sf_xm"])
def test_the_x_m_schemes_start_a_leader_of_another_order_from_u_m_alone(scheme):
    """Without the leader's coordinates its ``x_m`` entries start at zero; the ``u_m`` entry is fitted."""
    raw = _fig2()
    raw["scheme"] = scheme
    raw["leader"] = _leader([2.0], [1.0, 1.6, 0.8])
    raw["controller"].pop("Lambda_e")
    sc = scenario_from_dict(raw)
    own = plant_part_mask(scheme, 4, 2)
    assert np.all(sc.theta0[~own][:2] == 0.0) and sc.theta0[~own][2] != 0.0


def test_a_leader_with_a_hidden_stable_mode_is_tracked_and_one_with_a_hidden_unstable_mode_refused():
    """(A2) asks a detectable leader: a pole that a zero cancels leaves ``y_m`` of a lower order, and its ``theta*``
    (from the transfer function) gives ``y = y_m``; a hidden unstable mode is one line.
    """
    plant = aircraft()
    base = StateSpace.from_arrays([[0.0, 1.0], [-0.8, -1.6]], [0.0, 1.0], [2.0, 0.0])
    rng = np.random.default_rng(4)
    leader = _with_hidden_modes(base, 4, rng)
    assert not leader.is_observable() and leader.is_detectable()
    P_m, Lam = poly_from_roots([-1, -1]), poly_from_roots([-2] * 3)
    d = nominal_design("of_ym", plant, leader, P_m, Lam, Lam)
    for s in (0.05j, 0.7j, 3.0j):
        e, y_m = _error_response("of_ym", plant, leader, d.theta, P_m, Lam, Lam, s)
        assert abs(e) <= 1e-6 * abs(y_m)
    A = np.array(leader.A)
    w, V = np.linalg.eig(A)
    k = int(np.argmin([abs(np.array(leader.c) @ V[:, i]) for i in range(4)]))   # the hidden mode
    unstable = StateSpace.from_arrays(np.real(V @ np.diag(np.where(np.arange(4) == k, 0.5, w)) @ np.linalg.inv(V)),
                                      leader.b, leader.c)
    with pytest.raises(AssumptionError) as exc:
        nominal_design("of_ym", plant, unstable, P_m, Lam, Lam)
    assert exc.value.field == "leader" and "not detectable" in str(exc.value) and "assumption A2" in str(exc.value)
