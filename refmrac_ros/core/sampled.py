"""Sampled-data design of the unified controller: hold-compensated regressor.

``design: sampled`` keeps the continuous-time controller of Sections 3-5
(the same ``theta*``, ``P_m``, ``Lambda``, ``Lambda_e``, error equation and
adaptive laws) and changes only how the sampled implementation generates
its signals, so that the held input ``u_k`` acts on the plant as the
continuous control ``v(t) = theta^T omega(t)`` would.  The derivation, the
alternatives that were measured and rejected, and the limits are in
``docs/sampled_design.md``; this module is the construction.

Three changes against the continuous design (:func:`build_filter_bank`):

1. **Filter states.**  Between samples the measured signals ``y, y_m, x,
   x_m`` are interpolated by the parabola through the last three samples
   (not the straight line of the first-order hold), and the filters
   ``dz/dt = A z + B s(t)`` are integrated exactly under it.  The held
   signals ``u``, ``u_m`` stay exact zero-order holds.
2. **Regressor for the control.**  The control applied over
   ``[t_k, t_k + h)`` is ``u_k = theta^T omega_hat_k`` with

   ``omega_hat_k = mean_{[t_k, t_k + h]} omega - (h/12) (omega'(t_k + h/2) - omega'(t_k - h/2))``

   (the mean by Simpson's rule, ``omega'`` the slope inside a period)
   evaluated on the regressor predicted over the coming period and
   reconstructed over the last one: measured signals follow their
   parabola, ``u_m`` is held (as the leader holds it), and ``u`` is
   extrapolated linearly from ``u_{k-1}, u_{k-2}``.  This weight makes the
   piecewise-constant ``u`` act through ``W_m`` like the continuous
   ``v(t)`` up to ``O(h^3)`` even though ``u`` and ``u_m`` make the slopes
   of the filtered signals jump at every sample (derivation (S1) in the
   docs); the plain design's ``u_k = v(t_k)`` does so only to ``O(h)``.
3. **Adaptive laws.**  Unchanged, and on the *continuous* regressor:
   ``zeta_k = W_m[omega](t_k)`` and ``W_m[u](t_k)`` are exact samples of
   the continuous filters under the held ``u``, so the linear error form
   ``epsilon = rho* (theta - theta*)^T zeta + (rho - rho*) xi`` (the linear
   error form of Sections 3-5) holds for whatever ``u`` is applied.  The hold error no longer
   biases the estimates.

Everything is a linear map of the filter-bank state, so the sampled design
is a :class:`FilterBank` of the same kernel (a few more states for the
sample history, about a fifth slower than the continuous design on
Figure 1: ``./scripts/bench sim``).
"""

from __future__ import annotations

import math

import numpy as np

from refmrac_ros.core.lti import expm
from refmrac_ros.errors import AssumptionError

#: Sample period times the fastest filter pole above which the parabolic
#: interpolation and prediction are no longer accurate (see :func:`check_rate`).
MAX_H_POLE = 0.5


def polynomial_input_response(A: np.ndarray, B: np.ndarray, tau: float) -> tuple[np.ndarray, ...]:
    """Exact response of ``dz/dt = A z + B w(t)`` to a quadratic input over ``tau``.

    With ``w(t) = w0 + w1 t + w2 t^2 / 2`` on ``[0, tau]``,
    ``z(tau) = Phi z(0) + E0 w0 + E1 w1 + E2 w2``.

    Returns
    -------
    Phi, E0, E1, E2 : ndarrays, shapes (N, N), (N, m), (N, m), (N, m)
    """
    N, m = B.shape
    M = np.zeros((N + 3 * m, N + 3 * m))
    M[:N, :N] = A
    M[:N, N:N + m] = B
    M[N:N + m, N + m:N + 2 * m] = np.eye(m)
    M[N + m:N + 2 * m, N + 2 * m:] = np.eye(m)
    E = expm(M * tau)
    return E[:N, :N], E[:N, N:N + m], E[:N, N + m:N + 2 * m], E[:N, N + 2 * m:]


def check_rate(A: np.ndarray, h: float) -> None:
    """Refuse a sample period too long for the parabolic interpolation of the filters.

    The interpolation and the prediction assume the signals are smooth on
    the scale of ``h``; the filters' own poles set that scale.  Raises
    :class:`AssumptionError` naming the rate needed.
    """
    eig = np.linalg.eigvals(A) if A.size else np.zeros(0)
    fastest = float(np.max(np.abs(eig))) if eig.size else 0.0
    if fastest * h > MAX_H_POLE:
        need = fastest / MAX_H_POLE
        raise AssumptionError(
            "rate", f"design: sampled needs rate >= {need:.3g} Hz for filter poles up to {fastest:.3g} rad/s "
                    f"(h * |pole| <= {MAX_H_POLE}); raise the rate or choose slower P_m, Lambda, Lambda_e")


def sampled_matrices(A: np.ndarray, B: np.ndarray, Cw: np.ndarray, Dw: np.ndarray, h: float,
                     measured: list[int], held: list[int], ch_u: int, ch_um: int) -> dict:
    """Discrete filter bank of the sampled design (see the module docstring).

    Parameters
    ----------
    A, B : ndarrays, shapes (N, N), (N, n_s)
        Continuous filters ``dz/dt = A z + B s``.
    Cw, Dw : ndarrays, shapes (n_theta, N), (n_theta, n_s)
        Continuous regressor ``omega = Cw z + Dw s``.
    h : float
        Sample period (s).
    measured : list of int
        Channels of ``s`` that are sampled smooth signals (``y, y_m, x, x_m``).
    held : list of int
        Channels held over each period (``u, v, u_m``); ``ch_u`` among them.
    ch_u : int
        The control channel (extrapolated for the prediction).
    ch_um : int
        The leader's input channel (held by the leader; its last value is kept).

    Returns
    -------
    dict with ``Phi, G0, G1`` (update of the augmented state
    ``[z, s_{k-1}[measured], s_{k-2}[measured], u_{k-1}, u_{k-2}, u_m(k-1)]``),
    ``Cw, Dw`` (``omega_hat``) and ``N`` (the filter part's size).
    """
    check_rate(A, h)
    N, ns = B.shape
    m = len(measured)
    H1, H2, U1, U2, UM1 = N, N + m, N + 2 * m, N + 2 * m + 1, N + 2 * m + 2
    Na = N + 2 * m + 3
    meas = np.asarray(measured, dtype=int)
    Phi = np.zeros((Na, Na))
    G0 = np.zeros((Na, ns))
    G1 = np.zeros((Na, ns))

    # 1. Update over [t_{k-1}, t_k]: parabola through s_{k-2}, s_{k-1}, s_k (nodes -h, 0, h).
    P, E0, E1, E2 = polynomial_input_response(A, B, h)
    Phi[:N, :N] = P
    for c in held:
        G0[:N, c] = E0[:, c]
    Em2 = -E1[:, meas] / (2 * h) + E2[:, meas] / h ** 2      # coefficient of s_{k-2}
    Em1 = E0[:, meas] - 2 * E2[:, meas] / h ** 2             # of s_{k-1}
    Ek = E1[:, meas] / (2 * h) + E2[:, meas] / h ** 2        # of s_k
    Phi[:N, H1:H1 + m] = Em2          # H1 of the previous state holds s_{k-2}
    G0[:N, meas] += Em1
    G1[:N, meas] = Ek
    # History: H1 <- s_{k-1}, H2 <- old H1 = s_{k-2}; U1 <- u_{k-1}, U2 <- old U1 = u_{k-2}.
    G0[H1 + np.arange(m), meas] = 1.0
    Phi[H2:H2 + m, H1:H1 + m] = np.eye(m)
    G0[U1, ch_u] = 1.0
    Phi[U2, U1] = 1.0
    G0[UM1, ch_um] = 1.0

    # 2. The regressor along the parabola through s_{k-2}, s_{k-1}, s_k (nodes -2h, -h, 0 from t_k),
    # as a linear map of the state just updated; see _regressor_map.
    ctx = dict(A=A, B=B, Cw=Cw, Dw=Dw, h=h, meas=meas, held=[c for c in held if c != ch_u], ch_u=ch_u,
               ch_um=ch_um, N=N, Na=Na, H1=H1, H2=H2, U1=U1, U2=U2, UM1=UM1)
    Cw_hat = np.zeros((Cw.shape[0], Na))
    Dw_hat = np.zeros_like(Dw)
    # Mean over the coming period (Simpson: exact for the parabola's cubic part of v).
    for weight, tau in ((1.0 / 6, 0.0), (4.0 / 6, h / 2), (1.0 / 6, h)):
        Cm, Dm = _regressor_map(ctx, tau, derivative=False)
        Cw_hat += weight * Cm
        Dw_hat += weight * Dm
    # Slope correction -(h/12) (v'(m_k) - v'(m_{k-1})) at the mid-points of this and the last period.
    for weight, tau in ((-h / 12, h / 2), (h / 12, -h / 2)):
        Cm, Dm = _regressor_map(ctx, tau, derivative=True)
        Cw_hat += weight * Cm
        Dw_hat += weight * Dm
    # The kernel zeroes s_now[u] and s_now[v] before computing u; no column may use them.
    Dw_hat[:, ch_u] = 0.0
    return {"Phi": Phi, "G0": G0, "G1": G1, "Cw": Cw_hat, "Dw": Dw_hat, "N": N, "Na": Na}


def _regressor_map(ctx: dict, tau: float, derivative: bool) -> tuple[np.ndarray, np.ndarray]:
    """``omega(t_k + tau)`` (or its time derivative) as ``C aug_k + D s_k``.

    Measured channels follow the parabola through ``s_{k-2}, s_{k-1}, s_k``;
    for ``tau >= 0`` the held channels take their values over the coming
    period (``u_hat = 2 u_{k-1} - u_{k-2}``, ``u_m(k)``), for ``tau < 0``
    those of the last period (``u_{k-1}``, ``u_m(k-1)``).
    """
    A, B, Cw, Dw, h = ctx["A"], ctx["B"], ctx["Cw"], ctx["Dw"], ctx["h"]
    meas, N, Na = ctx["meas"], ctx["N"], ctx["Na"]
    H1, H2, U1, U2, UM1 = ctx["H1"], ctx["H2"], ctx["U1"], ctx["U2"], ctx["UM1"]
    ch_u, ch_um = ctx["ch_u"], ctx["ch_um"]
    ns = B.shape[1]
    m = len(meas)
    # Parabola coefficients w0, w1, w2 (value, slope, curvature at t_k) per sample s_k, s_{k-1}, s_{k-2}.
    w_now = (1.0, 3.0 / (2 * h), 1.0 / h ** 2)
    w_h1 = (0.0, -4.0 / (2 * h), -2.0 / h ** 2)
    w_h2 = (0.0, 1.0 / (2 * h), 1.0 / h ** 2)
    P, E0, E1, E2 = polynomial_input_response(A, B, tau)
    # channel -> (weight of s_k, {aug index: weight})
    held_map: dict[int, tuple[float, dict[int, float]]] = {c: (1.0, {}) for c in ctx["held"]}
    if tau >= 0:
        held_map[ch_u] = (0.0, {U1: 2.0, U2: -1.0})
    else:
        held_map[ch_u] = (0.0, {U1: 1.0})
        held_map[ch_um] = (0.0, {UM1: 1.0})

    def inputs(poly, with_held: bool) -> tuple[np.ndarray, np.ndarray]:
        """``s(t_k + tau)`` (``poly`` = 1, tau, tau^2/2) or its slope (0, 1, tau) as ``Sd s_k + Sa aug_k``."""
        Sd = np.zeros((ns, ns))
        Sa = np.zeros((ns, Na))
        if with_held:
            for c, (wk, aug) in held_map.items():
                Sd[c, c] += wk
                for j, wj in aug.items():
                    Sa[c, j] += wj
        for i, c in enumerate(meas):
            Sd[c, c] = sum(w_now[j] * poly[j] for j in range(3))
            Sa[c, H1 + i] = sum(w_h1[j] * poly[j] for j in range(3))
            Sa[c, H2 + i] = sum(w_h2[j] * poly[j] for j in range(3))
        return Sd, Sa

    # State z(t_k + tau) = Za aug_k + Zs s_k (Za includes P z_k).
    Zs = np.zeros((N, ns))
    Za = np.zeros((N, Na))
    Za[:, :N] = P
    for c, (wk, aug) in held_map.items():
        Zs[:, c] += wk * E0[:, c]
        for j, wj in aug.items():
            Za[:, j] += wj * E0[:, c]
    for j, Ej in enumerate((E0, E1, E2)):
        Zs[:, meas] += w_now[j] * Ej[:, meas]
        Za[:, H1:H1 + m] += w_h1[j] * Ej[:, meas]
        Za[:, H2:H2 + m] += w_h2[j] * Ej[:, meas]
    Sd, Sa = inputs((1.0, tau, tau * tau / 2), with_held=True)
    if not derivative:
        return Cw @ Za + Dw @ Sa, Cw @ Zs + Dw @ Sd
    # d omega / dt = Cw (A z + B s) + Dw ds/dt; held channels have zero slope inside a period.
    Sd_dot, Sa_dot = inputs((0.0, 1.0, tau), with_held=False)
    return Cw @ (A @ Za + B @ Sa) + Dw @ Sa_dot, Cw @ (A @ Zs + B @ Sd) + Dw @ Sd_dot


def held_input_floor(k_p: float, slope: float, h: float, n_star: int) -> float:
    """The least max ``|e(t)|`` over one period that *any* input held over the period leaves.

    Inside a period the tracking error obeys ``P_m(d/dt) e = k_p (u_k - w(t))``
    (``e = rho* W_m[u - theta*^T omega]``, eq. (4.8), ``rho* = k_p``, ``W_m = 1/P_m`` monic), with
    ``u_k`` held and ``w = theta*^T omega`` smooth inside the period with slope ``slope``. In the time
    ``s`` since the sample, the error's term of degree ``n* + 1`` is ``-k_p slope s^(n*+1) / (n*+1)!``
    whatever ``u_k`` and the error's state at the sample; those set only the lower degrees. No
    polynomial of degree ``m`` with leading coefficient ``c`` stays below ``2 |c| (h/4)^m`` in
    magnitude on an interval of length ``h`` (Chebyshev), so, to leading order in ``h``,

        max |e| >= 2 |k_p slope| (h/4)^(n*+1) / (n*+1)!

    A floor of ``O(h^(n*+1))``: ``O(h^2)`` for ``n* = 1`` (docs/sampled_design.md, "Limits").

    Parameters
    ----------
    k_p : float
        High-frequency gain of the follower, ``c A^(n*-1) b``.
    slope : float
        Slope of the control that tracks exactly, ``d/dt theta*^T omega`` (units of ``u`` per s).
    h : float
        Sample period (s).
    n_star : int
        Relative degree of the follower.

    Returns
    -------
    float
        The bound, in the units of ``y``.
    """
    m = n_star + 1
    return 2.0 * abs(k_p * slope) * (h / 4.0) ** m / math.factorial(m)
