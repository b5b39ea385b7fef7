"""Nominal-parameter design for the paper's four schemes.

These numbers (``alpha_1``, ``alpha_2``, ``L_r``, ``Theta_1*``, ``Theta_2*``,
``beta``, ``theta*``, ``k*``) need the leader's and the plant's models.  They
are for simulation set-up (``theta(0) = 1.1 theta*``) and for checks; the
adaptive controller in :mod:`refmrac_ros.core.controller` never uses them.

Equation numbers refer to ``adaptive_tracking_uncertain_reference.tex``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from refmrac_ros.core.assumptions import check_assumptions
from refmrac_ros.core.lti import (
    StateSpace,
    TransferFunction,
    a_vector_poly,
    adjugate_coeffs,
    as_poly,
    is_hurwitz_poly,
    memo_by_value,
    poly_add,
    poly_of_matrix,
)
from refmrac_ros.core.partial_state import (
    MATCH_RTOL,
    PartialStateObserver,
    leader_expansion_residual,
    partial_state_observer,
    plant_matching_residual,
)
from refmrac_ros.core.schemes import (  # noqa: F401  (re-exported: the design's vocabulary)
    BASELINES,
    CONTROLLERS,
    PARTIAL_SCHEMES,
    SCHEME_TITLES,
    SCHEMES,
    check_scheme,
    is_baseline,
    uses_leader_observer,
    uses_leader_state,
    uses_partial_state,
    uses_state_feedback,
)
from refmrac_ros.errors import AssumptionError, ConfigError, DimensionError

# ---------------------------------------------------------------------------
# Leader closed loop (Section 6, eq. (6.5))
# ---------------------------------------------------------------------------

def lqr_gain(model: StateSpace, Q, R: float) -> np.ndarray:
    """LQR gain ``k_1m`` of ``u_m = k_1m^T x_m + v_m`` (note the sign: ``k = -K``).

    Parameters
    ----------
    model : StateSpace
        Leader open-loop model ``(A_m, b_m, c_m)``.
    Q : array_like, shape (n, n)
        State weight, symmetric positive semidefinite.
    R : float
        Input weight, positive.

    Returns
    -------
    ndarray, shape (n,)
    """
    Q = np.asarray(Q, dtype=float)
    n = model.n
    if Q.shape != (n, n):
        raise DimensionError("leader.lqr.Q", f"must be {n} x {n}, got shape {Q.shape}")
    if not np.allclose(Q, Q.T) or np.min(np.linalg.eigvalsh((Q + Q.T) / 2)) < -1e-12:
        raise ConfigError("leader.lqr.Q", "must be symmetric positive semidefinite")
    if not (np.isfinite(R) and R > 0):
        raise ConfigError("leader.lqr.R", "must be a positive number")
    B = model.b.reshape(-1, 1)
    try:
        X = scipy.linalg.solve_continuous_are(model.A, B, Q, np.array([[R]]))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError("leader.lqr", f"Riccati equation has no stabilising solution ({exc})") from None
    return -(B.T @ X).ravel() / R


def closed_loop(model: StateSpace, k_1m: np.ndarray) -> np.ndarray:
    """``A_mc = A_m + b_m k_1m^T`` (Section 6)."""
    return model.A + np.outer(model.b, k_1m)


# ---------------------------------------------------------------------------
# Parametrisation of r_m(t) = P_m(s)[y_m](t) (Section 3.1, eqs. (3.4)-(3.8))
# ---------------------------------------------------------------------------

def alpha(leader: StateSpace, P_m, n_star: int) -> tuple[np.ndarray, float]:
    """``alpha_1`` and ``alpha_2`` with ``r_m = alpha_1^T x_m + alpha_2 u_m``.

    ``alpha_1^T = c_m A_m^{n*} + p_{n*-1} c_m A_m^{n*-1} + ... + p_0 c_m``
    (eq. (3.5)) and ``alpha_2 = c_m A_m^{n*-1} b_m`` (eq. (3.6)), which is
    zero when ``n_m* > n*`` (eq. (3.7)).

    Returns
    -------
    alpha_1 : ndarray, shape (n_m,)
    alpha_2 : float
    """
    P_m = as_poly(P_m, "P_m")
    if len(P_m) - 1 != n_star:
        raise DimensionError("P_m", f"must have degree n* = {n_star}, got {len(P_m) - 1}")
    if leader.relative_degree < n_star:
        raise AssumptionError(
            "leader", f"relative degree n_m* = {leader.relative_degree} < n* = {n_star} (assumption A2)"
        )
    P_m = P_m / P_m[0]
    alpha_1 = leader.c @ poly_of_matrix(P_m, leader.A)
    alpha_2 = leader.markov(n_star - 1) if leader.relative_degree == n_star else 0.0
    return alpha_1, float(alpha_2)


@dataclass(frozen=True)
class ReducedObserver:
    """Reduced-order observer of the leader state (Section 3.2, eqs. (3.24)-(3.25), Section 6).

    ``x_hat_m = Q_m [y_m; w_m + L_r y_m]`` with
    ``w_m' = F w_m + g_u u_m + g_y y_m``, ``F = A22 - L_r A12``,
    ``g_u = B2 - L_r B1`` and ``g_y = F L_r + A21 - L_r A11``, so that
    ``w_m = Theta_1*^T a(s)/Lambda_e(s) [u_m] + Theta_2*^T a(s)/Lambda_e(s) [y_m]``.

    Attributes
    ----------
    T : ndarray, shape (n_m, n_m)
        ``[c_m; P_2]`` (called ``P_m`` in Section 6); ``Q_m = T^-1``.
    L_r : ndarray, shape (n_m - 1,)
    Theta_1, Theta_2 : ndarray, shape (n_m - 1, n_m - 1)
        Row ``j`` of ``Theta^T`` holds the coefficients of ``1, s, s^2, ...``
        of the j-th entry of ``G_um(s)`` (resp. ``G_ym(s)``).
    """

    T: np.ndarray
    A_bar: np.ndarray
    B_bar: np.ndarray
    L_r: np.ndarray
    F: np.ndarray
    g_u: np.ndarray
    g_y: np.ndarray
    Theta_1: np.ndarray
    Theta_2: np.ndarray

    @property
    def Q_m(self) -> np.ndarray:
        """``Q_m = T^-1``, shape (n_m, n_m): back from the observer's coordinates."""
        return np.linalg.inv(self.T)


def reduced_observer(leader: StateSpace, Lambda_e) -> ReducedObserver:
    """Design the reduced-order observer with ``det(sI - F) = Lambda_e(s)``.

    ``P_2`` is the identity with the row of the largest ``|c_m|`` entry
    removed, which gives the paper's ``P_2 = [I_3, 0]`` for ``c_m = [0,0,0,1]``.
    ``L_r`` follows from Ackermann's formula on the pair ``(A22, A12)``.
    """
    n = leader.n
    Lambda_e = as_poly(Lambda_e, "Lambda_e")
    if n < 2:
        raise DimensionError("leader", "the y_m schemes need a leader of order n_m >= 2")
    if len(Lambda_e) - 1 != n - 1:
        raise DimensionError("Lambda_e", f"must have degree n_m - 1 = {n - 1}, got {len(Lambda_e) - 1}")
    if not is_hurwitz_poly(Lambda_e):
        raise ConfigError("Lambda_e", "must be a stable (Hurwitz) polynomial")
    if not leader.is_observable():
        raise AssumptionError("leader", "(A_m, c_m) is not observable, so no reduced-order observer exists")
    Lambda_e = Lambda_e / Lambda_e[0]
    j = int(np.argmax(np.abs(leader.c)))
    P_2 = np.delete(np.eye(n), j, axis=0)
    T = np.vstack([leader.c, P_2])
    Ti = np.linalg.inv(T)
    A_bar = T @ leader.A @ Ti
    B_bar = T @ leader.b
    A11, A12 = A_bar[0, 0], A_bar[0, 1:]
    A21, A22 = A_bar[1:, 0], A_bar[1:, 1:]
    B1, B2 = B_bar[0], B_bar[1:]
    d = n - 1
    # Ackermann for the observer pair (A22, A12): L = Lambda_e(A22) O^-1 e_d.
    O = np.vstack([A12 @ np.linalg.matrix_power(A22, i) for i in range(d)])  # noqa: E741 (the observability matrix)
    e_d = np.zeros(d)
    e_d[-1] = 1.0
    L_r = poly_of_matrix(Lambda_e, A22) @ np.linalg.solve(O, e_d)
    F = A22 - np.outer(L_r, A12)
    g_u = B2 - L_r * B1
    g_y = F @ L_r + A21 - L_r * A11
    Badj = adjugate_coeffs(F, Lambda_e)  # (sI - F)^-1 = sum_k Badj[k] s^k / Lambda_e(s)
    Theta_1 = np.column_stack([Badj[k] @ g_u for k in range(d)]).T
    Theta_2 = np.column_stack([Badj[k] @ g_y for k in range(d)]).T
    return ReducedObserver(T, A_bar, B_bar, L_r, F, g_u, g_y, Theta_1, Theta_2)


def beta(alpha_1: np.ndarray, obs: ReducedObserver) -> tuple[np.ndarray, np.ndarray, float]:
    """``beta_1``, ``beta_2``, ``beta_20`` of eq. (3.27) from ``r_m = alpha_1^T x_hat_m + alpha_2 u_m``.

    With ``[a1, a2^T] = alpha_1^T Q_m``: ``beta_1 = Theta_1* a2``,
    ``beta_2 = Theta_2* a2`` and ``beta_20 = a1 + a2^T L_r`` (Section 6).
    """
    ap = alpha_1 @ obs.Q_m
    a1, a2 = ap[0], ap[1:]
    return obs.Theta_1 @ a2, obs.Theta_2 @ a2, float(a1 + a2 @ obs.L_r)


# ---------------------------------------------------------------------------
# Plant-model matching
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class OutputMatching:
    """Solution of the matching equation (2.3): ``theta_1*, theta_2*, theta_20*, theta_3*``."""

    theta_1: np.ndarray
    theta_2: np.ndarray
    theta_20: float
    theta_3: float


def output_matching(tf: TransferFunction, Lambda, P_m) -> OutputMatching:
    """Solve ``theta_1^T a P + (theta_2^T a + theta_20 Lambda) k_p Z = Lambda (P - k_p theta_3 Z P_m)``.

    ``theta_3* = 1/k_p``; the remaining ``2n - 1`` unknowns come from the
    ``2n - 1`` coefficients of the polynomial identity (eq. (2.3)).
    """
    n = tf.n
    Lambda = as_poly(Lambda, "Lambda") / as_poly(Lambda)[0]
    P_m = as_poly(P_m, "P_m") / as_poly(P_m)[0]
    if len(Lambda) - 1 != n - 1:
        raise DimensionError("Lambda", f"must have degree n - 1 = {n - 1}, got {len(Lambda) - 1}")
    theta_3 = 1.0 / tf.k_p
    rhs = np.polymul(Lambda, poly_add(tf.P, -np.polymul(tf.Z, P_m)))
    N = 2 * n - 1  # coefficients s^0 .. s^(2n-2)

    def col(p):
        out = np.zeros(N)
        p = p[::-1]
        m = min(len(p), N)
        if np.any(np.abs(p[N:]) > 1e-9 * max(1.0, np.max(np.abs(p)))):
            raise AssumptionError("plant", "matching equation has no solution of the expected degree")
        out[:m] = p[:m]
        return out

    a = a_vector_poly(n - 2)
    cols = [col(np.polymul(ai, tf.P)) for ai in a]           # theta_1
    cols += [col(tf.k_p * np.polymul(ai, tf.Z)) for ai in a]  # theta_2
    cols.append(col(tf.k_p * np.polymul(Lambda, tf.Z)))       # theta_20
    M = np.column_stack(cols)
    r = col(rhs)
    if np.linalg.cond(M) > 1e13:
        raise AssumptionError("plant", "Z(s) and P(s) have a common factor, so the matching equation is singular")
    sol = np.linalg.solve(M, r)
    return OutputMatching(sol[: n - 1], sol[n - 1: 2 * n - 2], float(sol[-1]), float(theta_3))


def state_matching(plant: StateSpace, P_m) -> tuple[np.ndarray, float]:
    """``k_1*``, ``k_2*`` of eq. (2.6): ``c (sI - A - b k_1^T)^-1 b k_2 = 1/P_m(s)``.

    ``det(sI - A - b k_1^T) = Z(s) P_m(s)`` (Ackermann) and ``k_2* = 1/k_p``.
    """
    tf = plant.transfer_function()
    P_m = as_poly(P_m, "P_m") / as_poly(P_m)[0]
    desired = np.polymul(tf.Z, P_m)
    Cm = plant.controllability()
    e_n = np.zeros(plant.n)
    e_n[-1] = 1.0
    K = np.linalg.solve(Cm.T, e_n) @ poly_of_matrix(desired, plant.A)
    return -K, 1.0 / tf.k_p


# ---------------------------------------------------------------------------
# theta* for each scheme
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class NominalDesign:
    """``theta*`` and ``rho*`` of one scheme, with the intermediate quantities.

    Attributes
    ----------
    scheme : str
    theta : ndarray, shape (n_theta,)
        ``theta*`` in the order of the scheme's regressor ``omega``.
    rho : float
        ``rho* = k_p`` (all four schemes: ``rho* = 1/k_2* = 1/theta_3*``).
    alpha_1, alpha_2 : parametrisation of ``r_m`` (eqs. (3.5), (3.6)).
    observer : ReducedObserver or None (y_m schemes only).
    beta : (beta_1, beta_2, beta_20) or None.
    matching : OutputMatching or None (output feedback).
    k_1, k_2 : state-feedback matching gains or None.
    """

    scheme: str
    theta: np.ndarray
    rho: float
    alpha_1: np.ndarray
    alpha_2: float
    observer: ReducedObserver | None = None
    beta: tuple[np.ndarray, np.ndarray, float] | None = None
    matching: OutputMatching | None = None
    k_1: np.ndarray | None = None
    k_2: float | None = None
    #: Partial-state schemes: the observers of ``x`` from ``y_0`` and (``ps_ym0``) of ``x_m`` from ``y_m0``.
    partial: PartialStateObserver | None = None
    leader_partial: PartialStateObserver | None = None
    #: ``ps_ym0``: ``(gamma_1, gamma_2, gamma_20)`` of ``r_m = gamma_1^T omega_um + gamma_2^T omega_ym0 +
    #: gamma_20^T y_m0 + alpha_2 u_m`` (Section 5, expansion (iii)).
    gamma_expansion: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


#: Frequencies of the ``H_2`` fit: per decade, and the decades beyond the slowest and fastest root.
FIT_POINTS_PER_DECADE = 100
FIT_MARGIN_DECADES = 3
#: Relative singular value below which the fit's directions count as free (the minimum-norm solution).
FIT_RCOND = 1e-10


@memo_by_value(maxsize=64)
def _fit_matrix(kinds: tuple, num: tuple, den: tuple, P_m: tuple, Lambda_e: tuple | None):
    """The weighted responses ``W_m T_j`` (columns) and ``G_g`` of the fit, stacked as real least squares."""
    P_m_ = np.asarray(P_m)
    roots = [np.roots(P_m_), np.roots(np.asarray(den))]
    if len(num) > 1:
        roots.append(np.roots(np.asarray(num)))
    if Lambda_e is not None and len(Lambda_e) > 1:
        roots.append(np.roots(np.asarray(Lambda_e)))
    mags = np.abs(np.concatenate(roots))
    mags = mags[mags > 0]
    lo = np.log10(mags.min()) - FIT_MARGIN_DECADES if mags.size else -FIT_MARGIN_DECADES
    hi = np.log10(mags.max()) + FIT_MARGIN_DECADES if mags.size else FIT_MARGIN_DECADES
    k = max(int((hi - lo) * FIT_POINTS_PER_DECADE), 200)
    w = np.logspace(lo, hi, k)
    s = 1j * w
    # H_2 on a logarithmic grid: the integral of |.|^2 dw is the sum of |.|^2 w d(ln w)
    weight = np.sqrt(w * np.gradient(np.log(w)))
    Wm = 1.0 / np.polyval(P_m_, s)
    G = np.polyval(np.asarray(num), s) / np.polyval(np.asarray(den), s)
    Le = np.polyval(np.asarray(Lambda_e), s) if Lambda_e is not None else None
    cols = []
    for kind, power in kinds:
        if kind == "um_filt":
            t = s ** power / Le
        elif kind == "ym_filt":
            t = s ** power * G / Le
        elif kind == "ym":
            t = G
        else:                          # "um"
            t = np.ones_like(s)
        cols.append(weight * Wm * t)
    M = np.array(cols).T
    target = weight * G
    return np.vstack([M.real, M.imag]), np.concatenate([target.real, target.imag])


def fit_leader_part(kinds: list[tuple[str, int]], g: TransferFunction, P_m: np.ndarray,
                    Lambda_e: np.ndarray | None) -> np.ndarray:
    """The parametrisation ``beta`` of ``r_m = P_m(s) G_g(s)[u_m]`` on the leader's regressor that fits ``G_g`` in ``H_2``.

    ``beta`` minimises ``|| W_m(s) sum_j beta_j T_j(s) - G_g(s) ||_{H_2}`` (the error that ``theta_3* beta`` leaves,
    eq. (4.18), if the leader were ``G_g``), ``T_j`` the transfer from ``u_m`` to entry ``j``: ``kinds[j]`` is
    ``("um_filt", i)`` (``s^i / Lambda_e``), ``("ym_filt", i)`` (``s^i G_g / Lambda_e``), ``("ym", 0)``
    (``G_g``), ``("um", 0)`` (1) or ``("none", 0)`` (an entry whose meaning is the leader's coordinates: 0).
    Exact (a zero error, the minimum-norm solution) when the filters' order reaches ``G_g``'s, which needs
    no observability of any realisation; the least-squares fit otherwise (docs/adaptive_laws.md).

    Returns
    -------
    ndarray, shape (len(kinds),)
    """
    free = [k != "none" for k, _ in kinds]
    if any(k in ("um_filt", "ym_filt") for k, _ in kinds) and Lambda_e is None:
        raise DimensionError("Lambda_e", "the leader's filters need Lambda_e")
    sel = [i for i, f in enumerate(free) if f]
    beta = np.zeros(len(kinds))
    if not sel:
        return beta
    num = tuple(np.asarray(g.numerator(), float).tolist())
    M, target = _fit_matrix(tuple(kinds[i] for i in sel), num, tuple(np.asarray(g.P, float).tolist()),
                            tuple(P_m.tolist()), None if Lambda_e is None else tuple(Lambda_e.tolist()))
    scale = np.linalg.norm(M, axis=0)
    scale[scale == 0] = 1.0
    x, *_ = np.linalg.lstsq(M / scale, target, rcond=FIT_RCOND)
    beta[sel] = x / scale
    return beta


@dataclass(frozen=True)
class PlantPart:
    """The follower's part of ``theta*``, which no leader changes, and the factor of the leader's part.

    Attributes
    ----------
    theta : ndarray
        ``[theta_1*, theta_2*, theta_20*]`` (output and partial-state feedback, eqs. (2.3), (5.6)) or
        ``k_1*`` (state feedback, eq. (2.6)): the entries of ``omega`` built from ``u``, ``y``, ``y_0``, ``x``.
    factor : float
        ``theta_3* = k_2* = 1/k_p``, times the parametrisation of ``r_m`` in the leader's part.
    rho : float
        ``rho* = k_p``.
    """

    theta: np.ndarray
    factor: float
    rho: float
    matching: OutputMatching | None = None
    k_1: np.ndarray | None = None
    k_2: float | None = None
    partial: PartialStateObserver | None = None


def plant_part(scheme: str, plant: StateSpace, P_m, Lambda=None, C_0=None) -> PlantPart:
    """The follower's part of ``theta*`` for ``scheme`` (from the follower's model alone), see :class:`PlantPart`."""
    tf = plant.transfer_function()
    if uses_partial_state(scheme):
        k1, k2 = state_matching(plant, P_m)
        obs = partial_state_observer(plant, C_0, Lambda, "C_0", "Lambda")
        th1, th2, th20 = obs.expand(k1)
        res = plant_matching_residual(plant, C_0, Lambda, P_m, th1, th2, th20, k2)
        if not res < MATCH_RTOL:
            raise AssumptionError("C_0", f"the partial-state matching equation is not solved (relative residual "
                                         f"{res:.1e}); the plant is too ill-conditioned for this C_0 and Lambda")
        return PlantPart(np.r_[th1, th2, th20], k2, float(tf.k_p), k_1=k1, k_2=k2, partial=obs)
    if uses_state_feedback(scheme):
        k1, k2 = state_matching(plant, P_m)
        return PlantPart(k1, k2, float(tf.k_p), k_1=k1, k_2=k2)
    match = output_matching(tf, Lambda, P_m)
    return PlantPart(np.r_[match.theta_1, match.theta_2, match.theta_20], match.theta_3, float(tf.k_p),
                     matching=match)


@memo_by_value()
def nominal_design(scheme: str, plant: StateSpace, leader: StateSpace, P_m, Lambda=None, Lambda_e=None,
                   C_0=None, C_m0=None) -> NominalDesign:
    """Nominal parameters ``theta*`` of eqs. (3.9), (3.28), (4.3), (4.15).

    Parameters
    ----------
    scheme : {"sf_xm", "sf_ym", "of_xm", "of_ym", "of_mrac"}
        ``of_mrac``: ``theta* = [theta_1*, theta_2*, theta_20*, 1/k_p]`` of eq. (2.3).
    plant, leader : StateSpace
        Follower ``(A, b, c)`` and leader open loop ``(A_m, b_m, c_m)``;
        ``u_m`` is the leader's total input (with its own feedback).
    P_m : array_like
        Stable monic polynomial of degree ``n*`` (``W_m = 1/P_m``).
    Lambda : array_like, degree n - 1 (output feedback) or n - n_0 (partial-state feedback)
    Lambda_e : array_like, degree n_m - 1 (y_m schemes) or n_m - n_m0 (``ps_ym0``)
    C_0 : array_like, shape (n_0, n), partial-state schemes only
    C_m0 : array_like, shape (n_m0, n_m), ``ps_ym0`` only
    """
    check_assumptions(scheme, plant, leader, P_m, Lambda, Lambda_e, C_0, C_m0)
    if is_baseline(scheme):
        # u = theta_1^T omega_1 + theta_2^T omega_2 + theta_20 y + theta_3 r (eq. (2.1)), theta_3* = 1/k_p
        tf = plant.transfer_function()
        a1, a2 = alpha(leader, P_m, tf.relative_degree)
        match = output_matching(tf, Lambda, P_m)
        theta = np.r_[match.theta_1, match.theta_2, match.theta_20, match.theta_3]
        return NominalDesign(scheme, theta, float(tf.k_p), a1, a2, matching=match)
    own = plant_part(scheme, plant, P_m, Lambda, C_0)
    a1, a2 = alpha(leader, P_m, plant.relative_degree)
    obs = bet = obs_m = gam = None
    if uses_leader_state(scheme):
        leader_part = np.r_[a1, a2]
    elif uses_leader_observer(scheme) and leader.is_observable():
        obs = reduced_observer(leader, Lambda_e)
        bet = beta(a1, obs)
        leader_part = np.r_[bet[0], bet[1], bet[2], a2]
    elif uses_leader_observer(scheme):
        # A detectable leader with a mode y_m does not show (a pole cancelled by a zero): no reduced observer, but
        # its transfer function has a lower order and the parametrisation of r_m holds for it exactly.
        d = leader.n - 1
        leader_part = fit_leader_part([("um_filt", i) for i in range(d)] + [("ym_filt", i) for i in range(d)]
                                      + [("ym", 0), ("um", 0)], leader.transfer_function(), as_poly(P_m, "P_m"),
                                      as_poly(Lambda_e, "Lambda_e"))
        bet = (leader_part[:d], leader_part[d:2 * d], float(leader_part[2 * d]))
    else:
        obs_m = partial_state_observer(leader, C_m0, Lambda_e, "C_m0", "Lambda_e")
        gam = obs_m.expand(a1)
        res = leader_expansion_residual(leader, C_m0, Lambda_e, P_m, gam[0], gam[1], gam[2], a2)
        if not res < MATCH_RTOL:
            raise AssumptionError("C_m0", f"the gamma expansion of r_m does not hold (relative residual {res:.1e})")
        leader_part = np.r_[gam[0], gam[1], gam[2], a2]
    theta = np.r_[own.theta, own.factor * leader_part]
    return NominalDesign(scheme, theta, own.rho, a1, a2, obs, bet, own.matching, own.k_1, own.k_2,
                         partial=own.partial, leader_partial=obs_m, gamma_expansion=gam)
