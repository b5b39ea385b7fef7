"""Partial-state feedback (paper, Section 5, "Partial-State Feedback Control Designs").

A partial-state scheme measures ``y_0 = C_0 x`` (``n_0`` signals, ``(A, C_0)``
observable, ``rank C_0 = n_0``) instead of ``x`` or ``y``.  A reduced-order
observer of ``x`` from ``y_0`` turns any linear functional ``k^T x`` into
filters of ``u`` and ``y_0`` of degree ``d = n - n_0``::

    k^T x_hat = theta_u^T a(s)/Lambda(s)[u] + theta_y^T A_2(s)/Lambda(s)[y_0] + theta_0^T y_0

with ``a(s) = [1, s, ..., s^(d-1)]^T``, ``A_2(s) = [I, s I, ..., s^(d-1) I]^T``
and ``x_hat - x -> 0`` as ``exp(F t)``, ``det(sI - F) = Lambda(s)``.

* The follower's side: ``k = k_1*`` of the state-feedback matching
  (eq. (2.6)) gives ``theta_1*, theta_2*, theta_20*`` of the control law
  ``u = theta_1^T omega_1 + theta_2^T omega_2 + theta_20^T y_0 + theta_3 r``,
  ``theta_3* = k_2* = 1/k_p``; they solve the matching equation
  ``theta_1^T a_1 P + (theta_2^T A_2 + theta_20^T Lambda) Z_0 = Lambda (P - k_p theta_3 Z P_m)``
  (checked by :func:`plant_matching_residual`).
* The leader's side (the ``gamma`` expansion): ``k = alpha_1`` of
  ``r_m = alpha_1^T x_m + alpha_2 u_m`` (eq. (3.4)) with the observer of
  ``x_m`` from ``y_m0 = C_m0 x_m`` gives ``gamma_1, gamma_2, gamma_20``.

The construction (the observer's coordinates, its gain, the expansion) is
derived step by step in ``docs/partial_state.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from refmrac_ros.core.lti import StateSpace, adjugate_coeffs, as_poly, is_hurwitz_poly, poly_add, poly_of_matrix
from refmrac_ros.errors import AssumptionError, ConfigError, DimensionError

#: Relative tolerance of the rank tests and of the matching-equation residual.
RANK_RTOL = 1e-9
MATCH_RTOL = 1e-7


def check_sensors(model: StateSpace, C, name: str) -> np.ndarray:
    """``C`` (shape (n_0, n)) when ``rank C = n_0 < n`` and ``(A, C)`` is observable, else a one-line error."""
    C = np.atleast_2d(np.asarray(C, dtype=float))
    n = model.n
    if C.ndim != 2 or C.shape[1] != n or C.shape[0] == 0:
        raise DimensionError(name, f"must have rows of n = {n} entries, got shape {C.shape}")
    if not np.all(np.isfinite(C)):
        raise ConfigError(name, "entries must be finite numbers")
    n_0 = C.shape[0]
    if n_0 >= n:
        raise DimensionError(name, f"has n_0 = {n_0} rows, so it measures the whole state (n = {n}): partial "
                                   f"state needs n_0 < n (use a state-feedback or x_m scheme)")
    sv = np.linalg.svd(C, compute_uv=False)
    if sv[-1] <= RANK_RTOL * sv[0]:
        raise AssumptionError(name, f"rank {int(np.sum(sv > RANK_RTOL * sv[0]))} is below its {n_0} rows "
                                    f"(rank C = n_0 is assumed)")
    O = np.vstack([C @ np.linalg.matrix_power(model.A, i) for i in range(n)])  # noqa: E741
    so = np.linalg.svd(O / max(1.0, float(np.max(np.abs(O)))), compute_uv=False)
    if so[-1] <= RANK_RTOL * so[0] or np.sum(so > RANK_RTOL * so[0]) < n:
        raise AssumptionError(name, f"(A, {name.rsplit('.', 1)[-1]}) is not observable, so no observer of the "
                                    f"state from these signals exists")
    return C


def _complement_rows(C: np.ndarray) -> np.ndarray:
    """Rows of the identity that complete ``C`` to an invertible ``T = [C; P_2]`` (the first that raise the rank)."""
    n = C.shape[1]
    rows: list[np.ndarray] = []
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1.0
        M = np.vstack([C, *rows, e])
        if np.linalg.matrix_rank(M, tol=RANK_RTOL * np.linalg.norm(M)) == M.shape[0]:
            rows.append(e)
        if C.shape[0] + len(rows) == n:
            break
    return np.array(rows)


def places(F: np.ndarray, Lambda: np.ndarray, rtol: float = 1e-8) -> bool:
    """True when ``det(sI - F) = Lambda(s)``, by Cayley-Hamilton: ``Lambda(F) = 0`` relative to its terms.

    (Not by ``F``'s eigenvalues: those of a repeated root are only accurate to ``eps^(1/multiplicity)``.)
    """
    if not np.all(np.isfinite(F)):
        return False
    nf = float(np.linalg.norm(F, 2))
    scale = sum(abs(float(c)) * nf ** (len(Lambda) - 1 - k) for k, c in enumerate(Lambda))
    return bool(np.linalg.norm(poly_of_matrix(Lambda, F), 2) <= rtol * max(scale, 1e-300))


def _single_output_gain(A22: np.ndarray, a12: np.ndarray, Lambda: np.ndarray) -> np.ndarray | None:
    """Ackermann's ``l`` with ``det(sI - A22 + l a12^T) = Lambda`` (None when ``(A22, a12)`` is not observable)."""
    d = A22.shape[0]
    O = np.vstack([a12 @ np.linalg.matrix_power(A22, i) for i in range(d)])  # noqa: E741
    if np.linalg.cond(O) > 1e13:
        return None
    e_d = np.zeros(d)
    e_d[-1] = 1.0
    return poly_of_matrix(Lambda, A22) @ np.linalg.solve(O, e_d)


def _observer_gain(A22: np.ndarray, A12: np.ndarray, Lambda: np.ndarray) -> np.ndarray | None:
    """``L`` (d x n_0) with ``det(sI - A22 + L A12) = Lambda``, or None.

    First ``L = l v^T`` by Ackermann's formula with ``v`` the first of ``e_1 .. e_n0``, ``1`` and a few
    fixed random directions that works (every root of ``Lambda`` placed, repeated ones too; for one
    signal this is the paper's observer); then the robust multi-output placement of
    :func:`scipy.signal.place_poles` when no root of ``Lambda`` is repeated more than ``n_0`` times.
    Every candidate is checked by the characteristic polynomial it gives.
    """
    n_0 = A12.shape[0]
    rng = np.random.default_rng(0)           # a fixed draw: the design is deterministic
    candidates = [np.eye(n_0)[i] for i in range(n_0)] + [np.ones(n_0)] + [rng.normal(size=n_0) for _ in range(8)]
    for v in candidates:
        l_vec = _single_output_gain(A22, v @ A12, Lambda)
        if l_vec is not None and places(A22 - np.outer(l_vec, v) @ A12, Lambda):
            return np.outer(l_vec, v)
    roots = np.roots(Lambda)
    if n_0 > 1 and max(int(np.sum(np.abs(roots - r) < 1e-9)) for r in roots) <= n_0:
        import scipy.signal

        try:
            K = scipy.signal.place_poles(A22.T, A12.T, roots).gain_matrix
        except (ValueError, np.linalg.LinAlgError):
            return None
        if places(A22 - K.T @ A12, Lambda):
            return K.T
    return None


@dataclass(frozen=True)
class PartialStateObserver:
    """Reduced-order observer of ``x`` from ``y_0 = C_0 x`` with ``det(sI - F) = Lambda(s)``.

    Coordinates ``T x = [y_0; x_2]`` (``T = [C_0; P_2]``), observer state
    ``w = x_2_hat - L y_0``::

        w' = F w + g_u u + G_y y_0,   F = A22 - L A12,  g_u = B2 - L B1,
        G_y = F L + A21 - L A11,      x_hat = T^-1 [y_0; w + L y_0]

    Attributes
    ----------
    T : ndarray, shape (n, n)
    L : ndarray, shape (d, n_0)
    F : ndarray, shape (d, d)
    g_u : ndarray, shape (d,)
    G_y : ndarray, shape (d, n_0)
    Badj : ndarray, shape (d, d, d)
        ``(sI - F)^-1 = sum_k Badj[k] s^k / Lambda(s)``.
    """

    T: np.ndarray
    L: np.ndarray
    F: np.ndarray
    g_u: np.ndarray
    G_y: np.ndarray
    Badj: np.ndarray

    @property
    def n_0(self) -> int:
        """Number of measured signals."""
        return self.L.shape[1]

    @property
    def d(self) -> int:
        """Observer order ``n - n_0`` (the degree of ``Lambda``)."""
        return self.F.shape[0]

    def expand(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``k^T x_hat`` as filter weights: ``(theta_u (d,), theta_y (n_0 d,), theta_0 (n_0,))``.

        ``theta_y`` is power-major like ``A_2(s)``: entry ``k n_0 + i`` weighs ``s^k/Lambda [y_0,i]``.
        """
        kt = np.asarray(k, dtype=float) @ np.linalg.inv(self.T)
        a1, a2 = kt[:self.n_0], kt[self.n_0:]
        theta_u = np.array([a2 @ self.Badj[j] @ self.g_u for j in range(self.d)])
        theta_y = np.concatenate([a2 @ self.Badj[j] @ self.G_y for j in range(self.d)])
        return theta_u, theta_y, a1 + self.L.T @ a2


def partial_state_observer(model: StateSpace, C, Lambda, name: str = "C_0",
                           lambda_name: str = "Lambda") -> PartialStateObserver:
    """Design the observer of :class:`PartialStateObserver` for ``(A, b)`` and the sensors ``C``.

    The gain ``L`` comes from :func:`_observer_gain`.
    """
    C = check_sensors(model, C, name)
    n, n_0 = model.n, C.shape[0]
    d = n - n_0
    Lambda = as_poly(Lambda, lambda_name)
    if len(Lambda) - 1 != d:
        raise DimensionError(lambda_name, f"must have degree n - n_0 = {d}, got degree {len(Lambda) - 1}")
    if not is_hurwitz_poly(Lambda):
        raise ConfigError(lambda_name, "must be a stable (Hurwitz) polynomial")
    Lambda = Lambda / Lambda[0]
    T = np.vstack([C, _complement_rows(C)])
    Ti = np.linalg.inv(T)
    A_bar = T @ model.A @ Ti
    B_bar = T @ model.b
    A11, A12 = A_bar[:n_0, :n_0], A_bar[:n_0, n_0:]
    A21, A22 = A_bar[n_0:, :n_0], A_bar[n_0:, n_0:]
    B1, B2 = B_bar[:n_0], B_bar[n_0:]
    L = _observer_gain(A22, A12, Lambda)
    if L is None:
        raise AssumptionError(name, f"no observer gain places the roots of {lambda_name} (the pair "
                                    f"(A22, A12) of the observer coordinates is too ill-conditioned)")
    F = A22 - L @ A12
    g_u = B2 - L @ B1
    G_y = F @ L + A21 - L @ A11
    return PartialStateObserver(T, L, F, g_u, G_y, adjugate_coeffs(F, Lambda))


def sensor_numerators(model: StateSpace, C: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """``P(s) = det(sI - A)`` and ``Z_0(s) = C adj(sI - A) b`` (one polynomial per row of ``C``, highest power first)."""
    P = np.real(np.poly(model.A))
    adj = adjugate_coeffs(model.A, P)           # adj[k]: coefficient of s^k
    Z0 = [np.array([row @ adj[k] @ model.b for k in range(model.n)])[::-1] for row in np.atleast_2d(C)]
    return P, Z0


def _filters(theta_u, theta_y, theta_0, n_0: int, Lambda: np.ndarray, D: np.ndarray,
             Z0: list[np.ndarray]) -> np.ndarray:
    """``theta_u^T a D + (theta_y^T A_2 + theta_0^T Lambda) Z_0``: the filters' numerator over ``Lambda D``."""
    d = len(theta_u)
    out = np.polymul(np.r_[np.asarray(theta_u, float)[::-1]], D) if d else np.zeros(1)
    for i in range(n_0):
        coeff = np.array([theta_y[k * n_0 + i] for k in range(d)])[::-1] if d else np.zeros(1)
        out = poly_add(out, np.polymul(poly_add(coeff, theta_0[i] * Lambda), Z0[i]))
    return out


def _relative(residual: np.ndarray, *scale: np.ndarray) -> float:
    ref = max(max((float(np.max(np.abs(s))) for s in scale if s.size), default=1.0), 1e-300)
    return float(np.max(np.abs(residual))) / ref


def plant_matching_residual(plant: StateSpace, C_0, Lambda, P_m, theta_1, theta_2, theta_20,
                            theta_3: float) -> float:
    """Relative residual of the matching equation of Section 5::

    theta_1^T a_1 P + (theta_2^T A_2 + theta_20^T Lambda) Z_0 - Lambda (P - k_p theta_3 Z P_m)
    """
    tf = plant.transfer_function()
    Lambda = as_poly(Lambda) / as_poly(Lambda)[0]
    P, Z0 = sensor_numerators(plant, C_0)
    lhs = _filters(theta_1, theta_2, theta_20, len(Z0), Lambda, P, Z0)
    rhs = np.polymul(Lambda, poly_add(P, -tf.k_p * theta_3 * np.polymul(tf.Z, as_poly(P_m) / as_poly(P_m)[0])))
    return _relative(poly_add(lhs, -rhs), lhs, rhs)


def leader_expansion_residual(leader: StateSpace, C_m0, Lambda_e, P_m, gamma_1, gamma_2, gamma_20,
                              alpha_2: float) -> float:
    """Relative residual of ``r_m = P_m(s)[y_m]`` from ``u_m`` through the ``gamma`` expansion::

        gamma_1^T a D_m + (gamma_2^T A_2 + gamma_20^T Lambda_e) Z_m0 + alpha_2 Lambda_e D_m - Lambda_e P_m N_m

    with ``D_m = det(sI - A_m)``, ``N_m = c_m adj(sI - A_m) b_m`` and ``Z_m0 = C_m0 adj(sI - A_m) b_m``
    (zero initial state; the observer's error decays as ``exp(F t)``).
    """
    Lambda_e = as_poly(Lambda_e) / as_poly(Lambda_e)[0]
    D, Z0 = sensor_numerators(leader, C_m0)
    _, (N,) = sensor_numerators(leader, leader.c.reshape(1, -1))
    lhs = poly_add(_filters(gamma_1, gamma_2, gamma_20, len(Z0), Lambda_e, D, Z0),
                   alpha_2 * np.polymul(Lambda_e, D))
    rhs = np.polymul(Lambda_e, np.polymul(as_poly(P_m) / as_poly(P_m)[0], N))
    return _relative(poly_add(lhs, -rhs), lhs, rhs)
