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
   x_m`` are interpolated by the cubic through the last four samples
   (not the straight line of the first-order hold), and the filters
   ``dz/dt = A z + B s(t)`` are integrated exactly under it.  The held
   signals ``u``, ``u_m`` stay exact zero-order holds.
2. **Regressor for the control.**  The control applied over
   ``[t_k, t_k + h)`` is ``u_k = theta^T omega_hat_k`` with

   ``omega_hat_k = mean_{[t_k, t_k + h]} omega - (h/12) (omega'(t_k + h/2) - omega'(t_k - h/2))``

   (the mean by Simpson's rule, ``omega'`` the slope inside a period)
   evaluated on the regressor predicted over the coming period and
   reconstructed over the last one: measured signals follow their
   cubic, ``u_m`` is held (as the leader holds it), and ``u`` is the
   ``u_k`` being set.  ``omega_hat_k`` is affine in ``u_k``
   (``omega_0 + d u_k``, ``d = O(h)``), so the kernel solves
   ``u_k = theta^T omega_0 / (1 - theta^T d)`` exactly.  This weight makes the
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

Everything is a linear map of the filter-bank state (with ``u_k`` solved
from the one affine equation), so the sampled design is a :class:`FilterBank`
of the same kernel: a few more states for the sample history (and none for
``W_m[u]``, a row of the filter of ``u``), fewer terms in its products in the
regressor basis (:func:`regressor_basis`, ``W_m[u]`` one of its states), 1.01
of the continuous design's steps/s on Figure 1 (``./scripts/bench sim``).
:func:`refmrac_ros.core.controller.check_sampled_loop` refuses a rate at which
the follower's loop under it is unstable.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from refmrac_ros.core.kernels import MAX_U_COUPLING  # noqa: F401  (re-exported: the kernel's bound on theta^T d)
from refmrac_ros.core.lti import expm
from refmrac_ros.errors import AssumptionError

#: Sample period times the fastest filter pole above which the parabolic
#: interpolation and prediction are no longer accurate (see :func:`check_rate`).
MAX_H_POLE = 0.5
#: Degree of the polynomial through the last samples of the measured signals, by whether they all
#: have a continuous slope: the cubic through four samples for ``y`` and ``y_m`` behind a follower of
#: ``n* >= 2`` (the parabola left a floor 2 to 30 times higher at 10 Hz); the parabola where a slope
#: jumps at every sample (``y`` for ``n* = 1``; ``x``, ``x_m``, ``y_0`` always): there a higher degree
#: gains nothing (the floor is O(h^2)) and with the cubic two random loops of 150 diverged at 5 Hz,
#: one up to 8 Hz (docs/sampled_design.md).
MEASURED_DEGREE = {"smooth": 3, "slope_jumps": 2}


def polynomial_input_response(A: np.ndarray, B: np.ndarray, tau: float,
                              degree: int = 2) -> tuple[np.ndarray, list[np.ndarray]]:
    """Exact response of ``dz/dt = A z + B w(t)`` to a polynomial input over ``tau``.

    With ``w(t) = sum_j w_j t^j / j!`` (``j = 0 .. degree``) on ``[0, tau]``,
    ``z(tau) = Phi z(0) + sum_j E_j w_j``, read off one matrix exponential of
    the augmented generator (Van Loan).  ``tau < 0`` runs it backwards.

    Returns
    -------
    Phi : ndarray, shape (N, N)
    E : list of ``degree + 1`` ndarrays, shape (N, m)
    """
    N, m = B.shape
    K = degree + 1
    M = np.zeros((N + K * m, N + K * m))
    M[:N, :N] = A
    M[:N, N:N + m] = B
    for j in range(K - 1):
        M[N + j * m:N + (j + 1) * m, N + (j + 1) * m:N + (j + 2) * m] = np.eye(m)
    E = expm(M * tau)
    return E[:N, :N], [E[:N, N + j * m:N + (j + 1) * m] for j in range(K)]


def taylor_weights(nodes: np.ndarray | list[float], h: float) -> np.ndarray:
    """Derivatives at ``t = 0`` of the polynomial through samples at ``t_i = nodes_i h``.

    Returns ``W`` of shape (K, K) with ``w_j = sum_i W[j, i] s_i`` the ``j``-th
    derivative of the interpolating polynomial of degree ``K - 1``.
    """
    t = np.asarray(nodes, dtype=float) * h
    V = np.array([[ti ** j / math.factorial(j) for j in range(len(t))] for ti in t])
    return np.linalg.inv(V)


def check_rate(A: np.ndarray, h: float) -> None:
    """Refuse a sample period too long for the polynomial interpolation of the filters.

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


@dataclasses.dataclass(frozen=True)
class _Layout:
    """Where the sample history sits in the augmented state (see :func:`sampled_matrices`)."""

    N: int            # filter states
    m: int            # measured channels
    H: tuple          # H[i]: first index of s_{k-1-i}[measured] after the update, i = 0 .. degree - 1 (late: s_{k-2-i})
    U1: int           # u_{k-1} (late: -1, read from s_{k-1})
    UM1: int          # u_m(k-1) (late: -1)
    Na: int           # size of the augmented state
    R: int = -1       # the ramp's rise delta_{k-1} (ramp hold only; -1: none)
    Q: tuple = ()     # ((w, i0), ...): I_w(k-1), ..., I_w(k-p), the integrals of the input w over the last periods
    late: bool = False  # the history shifted after the prediction, which reads s_{k-1} itself (held design)


def sampled_matrices(A: np.ndarray, B: np.ndarray, Cw: np.ndarray, Dw: np.ndarray, h: float,
                     measured: list[int], held: list[int], ch_u: int, ch_um: int, degree: int = 3,
                     ramp: bool = False, ch_v: int | None = None, kinks: tuple = ()) -> dict:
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
        The control channel (the value being set, held over the coming period).
    ch_um : int
        The leader's input channel (held by the leader; its last value is kept).
    degree : int
        Degree of the polynomial through the last ``degree + 1`` samples of the measured channels
        (:data:`MEASURED_DEGREE`).
    ramp : bool
        The ramp hold ``u(t) = u_k + delta_k (t - t_k) / h`` (:func:`ramp_maps`); ``ch_v``, the channel
        of ``v``, then ramps with ``u``.
    kinks : tuple of (int, int)
        Ramp hold only: ``(c, w)`` for each measured channel ``c`` whose slope jumps at the samples by
        ``kappa_c`` times the jump of the held or ramped input ``w`` (``ch_u`` or ``ch_um``), ``kappa_c``
        known only at run time (:func:`kink_maps`).  The integrals of each such ``w`` over the last
        ``p`` periods become states.

    Returns
    -------
    dict with ``Phi, G0, G1`` (update of the augmented state), ``Cw, Dw, Dp`` (``omega_hat = Cw aug + Dw s_k
    + Dp s_{k-1}``, affine in ``u_k`` through the column ``Dw[:, ch_u]``; with the ramp, :func:`ramp_maps`),
    ``N``, ``Na`` and ``late``; with ``kinks``, ``Ku`` and ``Kp`` of :func:`kink_maps` (integral states
    before ``R``).

    The held design (``ramp`` false) keeps ``p - 1`` samples of each measured channel,
    ``[z, s_{k-2}[measured], ..., s_{k-p}[measured]]`` while the step predicts, and no held input: the
    prediction reads ``s_{k-1}`` (``u_{k-1}``, ``u_m(k-1)`` and the measured signals) from the step's previous
    signal vector, and the kernel shifts the history after it (``late``: the rows of the history copy one
    entry, as :func:`refmrac_ros.core.controller.copy_rows` finds them, applied in place).  The ramp hold keeps
    ``[z, s_{k-1}[measured], ..., s_{k-p}[measured], u_{k-1}, u_m(k-1)]``, shifted with the update, and
    ``delta_{k-1}`` last, at index ``R``; its ``Dp`` is zero.
    """
    check_rate(A, h)
    if ramp and ch_v is None:
        raise ValueError("the ramp hold needs the channel of v (it ramps with u)")
    if kinks and not ramp:
        raise ValueError("slope jumps are removed under the ramp hold only")
    N, ns = B.shape
    m = len(measured)
    p = int(degree)
    if ramp:
        H = tuple(N + i * m for i in range(p))
        inputs_w = sorted({w for _, w in kinks})
        Q = tuple((w, N + p * m + 2 + i * p) for i, w in enumerate(inputs_w))
        Na0 = N + p * m + 2 + p * len(inputs_w)
        lay = _Layout(N=N, m=m, H=H, U1=N + p * m, UM1=N + p * m + 1, Na=Na0 + 1, R=Na0, Q=Q)
    else:
        lay = _Layout(N=N, m=m, H=tuple(N + i * m for i in range(p - 1)), U1=-1, UM1=-1, Na=N + (p - 1) * m,
                      late=True)
    Na, H = lay.Na, lay.H
    meas = np.asarray(measured, dtype=int)
    Phi = np.zeros((Na, Na))
    G0 = np.zeros((Na, ns))
    G1 = np.zeros((Na, ns))

    # 1. Update over [t_{k-1}, t_k] under the polynomial through s_{k-p}, ..., s_k
    #    (nodes h, 0, -h, ..., -(p-1) h from t_{k-1}); s_k and s_{k-1} are the kernel's inputs,
    #    older samples come from the history of the previous state (H[i] holds s_{k-2-i} then).
    P, E = polynomial_input_response(A, B, h, p)
    Phi[:N, :N] = P
    for c in held:
        G0[:N, c] = E[0][:, c]
    W = taylor_weights([1.0] + [-float(i) for i in range(p)], h)
    for i in range(p + 1):
        coef = sum(W[j, i] * E[j][:, meas] for j in range(p + 1))
        if i == 0:
            G1[:N, meas] = coef
        elif i == 1:
            G0[:N, meas] += coef
        else:
            Phi[:N, H[i - 2]:H[i - 2] + m] = coef
    # History shifts: H[0] <- s_{k-1}, H[i] <- old H[i-1]; U1 <- u_{k-1}, UM1 <- u_m(k-1) (late: after the
    # prediction, which reads the history before the shift and s_{k-1} itself).
    if H:
        G0[H[0] + np.arange(m), meas] = 1.0
    for i in range(1, len(H)):
        Phi[H[i]:H[i] + m, H[i - 1]:H[i - 1] + m] = np.eye(m)
    if not lay.late:
        G0[lay.U1, ch_u] = 1.0
        G0[lay.UM1, ch_um] = 1.0
    ramped: list[int] = [] if ch_v is None or not ramp else [ch_u, ch_v]   # u and v ramp (W_m sees the applied u)
    if ramp:
        # The last period's ramp: slope delta_{k-1} / h on u and v (E[1]: the response to a unit slope).
        # Row R carries delta_{k-1} over the update; the kernel then overwrites it with delta_k.
        Phi[:N, lay.R] = E[1][:, ramped].sum(axis=1) / h
        Phi[lay.R, lay.R] = 1.0
    for w, q0 in lay.Q:
        # I_w(k-1) = int of w over [t_{k-1}, t_k]: h w_{k-1}, plus delta_{k-1} h / 2 on the ramped u; then shift.
        G0[q0, w] = h
        if w == ch_u:
            Phi[q0, lay.R] = h / 2.0
        for i in range(1, p):
            Phi[q0 + i, q0 + i - 1] = 1.0

    # 2. omega_hat_k of (S1) as a linear map of the state just updated; see _regressor_map.
    ctx = dict(A=A, B=B, Cw=Cw, Dw=Dw, h=h, meas=meas, held=[c for c in held if c != ch_u], ch_u=ch_u,
               ch_um=ch_um, lay=lay, W=taylor_weights([-float(i) for i in range(p + 1)], h))
    if ramp:
        Cw_r, Dw_r = ramp_maps(ctx, ramped)
        Ku, Kp = kink_maps(ctx, kinks, ramped[-1])
        return {"Phi": Phi, "G0": G0, "G1": G1, "Cw": Cw_r, "Dw": Dw_r, "Dp": np.zeros_like(Dw_r), "N": N, "Na": Na,
                "late": False, "Ku": Ku, "Kp": Kp}
    Cw_hat = np.zeros((Cw.shape[0], Na))
    Dw_hat = np.zeros_like(Dw)
    Dp_hat = np.zeros_like(Dw)
    # Mean over the coming period (Simpson: exact for the cubic part of v), then the slope correction
    # -(h/12) (v'(m_k) - v'(m_{k-1})) at the mid-points of this and the last period.
    for weight, tau, derivative in ((1.0 / 6, 0.0, False), (4.0 / 6, h / 2, False), (1.0 / 6, h, False),
                                    (-h / 12, h / 2, True), (h / 12, -h / 2, True)):
        Cm, Dm, Pm = _regressor_map(ctx, tau, derivative)
        Cw_hat += weight * Cm
        Dw_hat += weight * Dm
        Dp_hat += weight * Pm
    # Dw_hat[:, ch_u] = d: the kernel solves u_k = theta^T (omega_hat|_{u_k = 0} + d u_k) for u_k.
    return {"Phi": Phi, "G0": G0, "G1": G1, "Cw": Cw_hat, "Dw": Dw_hat, "Dp": Dp_hat, "N": N, "Na": Na, "late": True}


#: 3-point Gauss-Legendre nodes and weights on [-1, 1]: exact for polynomials of degree 5.
GAUSS_X = (-math.sqrt(3.0 / 5.0), 0.0, math.sqrt(3.0 / 5.0))
GAUSS_W = (5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0)


def ramp_maps(ctx: dict, ramped: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """The ramp hold's regressor maps: the mean and the first moment of ``omega`` over the coming period.

    With ``u(t) = u_k + delta_k (t - t_k) / h`` on ``[t_k, t_k + h)``, ``omega(t_k + tau)`` is affine in
    the state, ``u_k`` and ``delta_k``.  The kernel sets ``(u_k, delta_k)`` so that the ramp has the mean
    and the first moment of ``v = theta^T omega`` predicted over the period (docs/sampled_design.md,
    "The ramp hold"):

        u_k + delta_k / 2 = theta^T omega_bar,      delta_k = theta^T omega_1,

    ``omega_bar = (1/h) int_0^h omega`` and ``omega_1 = (12/h^2) int_0^h (tau - h/2) omega`` (a ramp's
    own first moment, scaled so that it is its rise ``delta``), both by 3-point Gauss-Legendre (exact for
    the quintic).  Rows ``0 .. n_theta - 1`` of the returned ``Cw``, ``Dw`` are ``omega_bar`` and rows
    ``n_theta .. 2 n_theta - 1`` are ``omega_1``, as ``Cw aug + Dw s`` with the columns of ``u`` and
    ``v`` in ``Dw`` the coefficients of ``u_k`` and of ``delta_k`` (``v`` itself never enters ``omega``;
    the kernel keeps ``s[v] = 0`` while it predicts).

    Returns
    -------
    Cw : ndarray, shape (2 n_theta, Na)
    Dw : ndarray, shape (2 n_theta, n_s)
    """
    A, B, Cw, Dw, h, lay = ctx["A"], ctx["B"], ctx["Cw"], ctx["Dw"], ctx["h"], ctx["lay"]
    ch_v = ramped[-1]
    nt = Cw.shape[0]
    Cw_r = np.zeros((2 * nt, lay.Na))
    Dw_r = np.zeros((2 * nt, Dw.shape[1]))
    unit = np.zeros(B.shape[1])
    unit[ramped] = 1.0
    for x, w in zip(GAUSS_X, GAUSS_W, strict=True):
        tau = h * (x + 1.0) / 2.0
        Cm, Dm, _ = _regressor_map(ctx, tau, derivative=False)    # u held at u_k: Dm[:, ch_u] is its weight
        _, E = polynomial_input_response(A, B, tau, 1)
        rise = (Cw @ (E[1] @ unit) + Dw @ unit * tau) / h        # per unit delta_k: slope delta_k / h
        Dm = Dm.copy()
        Dm[:, ch_v] = rise
        wm = w / 2.0                                            # weight of the mean (weights sum to 1)
        w1 = 12.0 * (w * h / 2.0) * (tau - h / 2.0) / h ** 2    # the ramp's own moment is delta h^2 / 12
        Cw_r[:nt] += wm * Cm
        Dw_r[:nt] += wm * Dm
        Cw_r[nt:] += w1 * Cm
        Dw_r[nt:] += w1 * Dm
    return Cw_r, Dw_r


def kink_maps(ctx: dict, kinks: tuple, ch_v: int) -> tuple[np.ndarray, np.ndarray]:
    """Per unit ``kappa``: the corrections that remove a measured signal's slope jumps (docs, "The slope jumps").

    A measured ``s_c`` of relative degree 1 to an input ``w`` that jumps at the samples (``y`` to ``u``
    for ``n* = 1``, ``x_m`` to ``u_m``) has ``s_c = g_c + kappa_c W``, ``W(t) = int_{t_j}^t w`` from the
    last sample ``t_j``, and ``g_c`` without the slope jumps.  The polynomial then goes through the
    samples of ``g_c = s_c - kappa_c W`` and ``kappa_c W`` (known exactly inside every period: ``w`` is
    held, or the ramp) is added back, in the update of the filters and in the prediction.  Both are
    affine in ``kappa_c``, which only the run knows (``rho``, or a fit); these are the terms per unit
    ``kappa_c``.  ``W`` at the past samples comes from the integral states ``I_w``.

    Returns
    -------
    Ku : ndarray, shape (n_k, Na, Na + n_s)
        The update's correction on ``[aug_{k-1}, s_{k-1}]`` (rows of the filter states only).
    Kp : ndarray, shape (n_k, 2 n_theta, Na + n_s)
        The mean and moment rows' correction on ``[aug_k, s_k]``; the columns of ``u`` and ``v`` are
        coefficients of ``u_k`` and ``delta_k``, as in :func:`ramp_maps`.
    """
    A, B, Cw, Dw, h, lay = ctx["A"], ctx["B"], ctx["Cw"], ctx["Dw"], ctx["h"], ctx["lay"]
    ch_u = ctx["ch_u"]
    N, Na, ns, nt = lay.N, lay.Na, B.shape[1], Cw.shape[0]
    p = ctx["W"].shape[0] - 1
    q_of = dict(lay.Q)
    Ku = np.zeros((len(kinks), Na, Na + ns))
    Kp = np.zeros((len(kinks), 2 * nt, Na + ns))
    _, E = polynomial_input_response(A, B, h, p)
    W_up = taylor_weights([1.0] + [-float(i) for i in range(p)], h)   # the update's nodes t_k, ..., t_{k-p}, from t_{k-1}
    for kk, (c, w) in enumerate(kinks):
        q0 = q_of[w]
        U = Ku[kk]
        coef = [sum(W_up[j, i] * E[j][:, c] for j in range(p + 1)) for i in range(p + 1)]
        # W from t_{k-1}: at t_k it is I_w(k-1) = h w_{k-1} (+ delta_{k-1} h / 2); at t_{k-i}, i >= 2,
        # -(I_w(k-2) + ... + I_w(k-i)), the integral states before this update.
        U[:N, Na + w] += -h * coef[0] + E[1][:, c]
        if w == ch_u:
            U[:N, lay.R] += -h / 2.0 * coef[0] + E[2][:, c] / h
        for i in range(2, p + 1):
            for q in range(i - 1):
                U[:N, q0 + q] += coef[i]
        for x, wg in zip(GAUSS_X, GAUSS_W, strict=True):
            tau = h * (x + 1.0) / 2.0
            _, Et = polynomial_input_response(A, B, tau, p)
            basis = [tau ** j / math.factorial(j) for j in range(p + 1)]
            row = np.zeros((nt, Na + ns))
            # W from t_k: 0 at t_k, -(I_w(k-1) + ... + I_w(k-i)) at t_{k-i} (the integral states after the update).
            for i in range(1, p + 1):
                zc = sum(ctx["W"][j, i] * Et[j][:, c] for j in range(p + 1))
                dc = sum(ctx["W"][j, i] * basis[j] for j in range(p + 1))
                for q in range(i):
                    row[:, q0 + q] += Cw @ zc + Dw[:, c] * dc
            # kappa W over the coming period: w_k tau (+ delta_k tau^2 / (2 h) on the ramp)
            row[:, Na + w] += Cw @ Et[1][:, c] + Dw[:, c] * tau
            if w == ch_u:
                row[:, Na + ch_v] += (Cw @ Et[2][:, c] + Dw[:, c] * tau * tau / 2.0) / h
            Kp[kk, :nt] += wg / 2.0 * row
            Kp[kk, nt:] += 12.0 * (wg * h / 2.0) * (tau - h / 2.0) / h ** 2 * row
    return Ku, Kp


def _regressor_map(ctx: dict, tau: float, derivative: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``omega(t_k + tau)`` (or its time derivative) as ``C aug_k + D s_k + D_p s_{k-1}``.

    Measured channels follow the polynomial through ``s_{k-p}, ..., s_k``;
    for ``tau >= 0`` the held channels take their values over the coming
    period (``u_k`` itself, which the kernel solves for, and ``u_m(k)``),
    for ``tau < 0`` those of the last period (``u_{k-1}``, ``u_m(k-1)``).
    The layout (``ctx["lay"]``) says where ``s_{k-1}`` and the older samples are: in the history of
    ``aug_k``, or (``late``) ``s_{k-1}`` in the step's previous signal vector and the older ones in the
    history before its shift.
    """
    A, B, Cw, Dw = ctx["A"], ctx["B"], ctx["Cw"], ctx["Dw"]
    meas, lay, W = ctx["meas"], ctx["lay"], ctx["W"]
    N, Na, m, H = lay.N, lay.Na, lay.m, lay.H
    ch_u, ch_um = ctx["ch_u"], ctx["ch_um"]
    ns = B.shape[1]
    p = W.shape[0] - 1
    P, E = polynomial_input_response(A, B, tau, p)
    # channel -> (weight of s_k, {aug index: weight}, weight of s_{k-1})
    held_map: dict[int, tuple[float, dict[int, float], float]] = {c: (1.0, {}, 0.0) for c in ctx["held"]}
    if tau >= 0:
        held_map[ch_u] = (1.0, {}, 0.0)      # u_k itself: the kernel solves u_k = theta^T omega_hat(u_k)
    elif lay.late:
        held_map[ch_u] = (0.0, {}, 1.0)
        held_map[ch_um] = (0.0, {}, 1.0)
    else:
        held_map[ch_u] = (0.0, {lay.U1: 1.0}, 0.0)
        held_map[ch_um] = (0.0, {lay.UM1: 1.0}, 0.0)
    # s_{k-i} of the measured channels, i >= 1: the previous signal vector (late, i = 1) or a history block
    older = {i: (H[i - 2] if lay.late else H[i - 1]) for i in range(1, p + 1) if not (lay.late and i == 1)}

    def inputs(d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ``d``-th time derivative of ``s(t_k + tau)`` as ``Sd s_k + Sa aug_k + Sp s_{k-1}`` (held: slope 0)."""
        Sd = np.zeros((ns, ns))
        Sa = np.zeros((ns, Na))
        Sp = np.zeros((ns, ns))
        if d == 0:
            for c, (wk, aug, wp) in held_map.items():
                Sd[c, c] += wk
                Sp[c, c] += wp
                for j, wj in aug.items():
                    Sa[c, j] += wj
        basis = [tau ** (j - d) / math.factorial(j - d) if j >= d else 0.0 for j in range(p + 1)]
        for ii, c in enumerate(meas):
            for i in range(p + 1):
                val = sum(W[j, i] * basis[j] for j in range(p + 1))
                if i == 0:
                    Sd[c, c] = val
                elif i in older:
                    Sa[c, older[i] + ii] = val
                else:
                    Sp[c, c] = val
        return Sd, Sa, Sp

    # State z(t_k + tau) = Za aug_k + Zs s_k + Zp s_{k-1} (Za includes P z_k).
    Zs = np.zeros((N, ns))
    Za = np.zeros((N, Na))
    Zp = np.zeros((N, ns))
    Za[:, :N] = P
    for c, (wk, aug, wp) in held_map.items():
        Zs[:, c] += wk * E[0][:, c]
        Zp[:, c] += wp * E[0][:, c]
        for j, wj in aug.items():
            Za[:, j] += wj * E[0][:, c]
    for i in range(p + 1):
        coef = sum(W[j, i] * E[j][:, meas] for j in range(p + 1))
        if i == 0:
            Zs[:, meas] += coef
        elif i in older:
            Za[:, older[i]:older[i] + m] += coef
        else:
            Zp[:, meas] += coef
    Sd, Sa, Sp = inputs(0)
    if not derivative:
        return Cw @ Za + Dw @ Sa, Cw @ Zs + Dw @ Sd, Cw @ Zp + Dw @ Sp
    # d omega / dt = Cw (A z + B s) + Dw ds/dt; held channels have zero slope inside a period.
    Sd_dot, Sa_dot, Sp_dot = inputs(1)
    return (Cw @ (A @ Za + B @ Sa) + Dw @ Sa_dot, Cw @ (A @ Zs + B @ Sd) + Dw @ Sd_dot,
            Cw @ (A @ Zp + B @ Sp) + Dw @ Sp_dot)


#: The largest condition number of a filter block's change of basis (:func:`regressor_basis`); a block above it
#: keeps its companion coordinates.
MAX_BASIS_CONDITION = 1e6
#: The largest Skeel condition number (:func:`skeel_condition`) of the filter of ``u``'s change of basis with
#: ``W_m[u]`` for a coordinate (:func:`regressor_basis`); above it the block keeps ``z_1``.  Its ``zeta_1 = z_1``
#: is then read back from the other coordinates, a sum that can be larger than itself when ``Lambda`` and ``P_m``
#: have roots close together, so the rounding of ``zeta`` grows with that number (Figure 1: 55 against 31 with
#: ``z_1``, ``u`` the same to 3e-15 of its size; with ``Lambda = (s + 1.1)^3`` against ``P_m = (s + 1)^2``, 1.8e3).
MAX_WM_BASIS_CONDITION = 1e3


def skeel_condition(T: np.ndarray) -> float:
    """``max_i (|T^-1| |T| 1)_i``: how far the rounding of values in the coordinates ``z' = T z`` can grow when
    ``z = T^-1 z'`` is read back (Skeel's condition number; unlike ``cond(T)`` it does not change when the rows of
    ``T``, the new coordinates, are scaled); infinite for a singular ``T``.
    """
    try:
        Ti = np.linalg.inv(T)
    except np.linalg.LinAlgError:
        return math.inf
    return float(np.max(np.abs(Ti) @ np.abs(T) @ np.ones(T.shape[0])))


def regressor_basis(Cw: np.ndarray, blocks: list[tuple[int, int, list[int]]], n_star: int, Na: int,
                    wm: tuple[int, np.ndarray] | None = None) -> np.ndarray:
    """The change of basis ``z' = T z`` that makes each filter block's regressor entries states of their own.

    A block of the continuous bank realises ``1 / (Lambda(s) P_m(s))`` of one signal in companion form,
    ``z_1, ..., z_d`` with ``z_{i+1} = dz_i/dt`` and ``d = deg Lambda + n*``.  Its regressor entries
    ``omega_j = s^(j-1) / Lambda(s)`` of the signal are ``P_m(d/dt) z_j``, rows of ``Cw`` banded over
    ``n* + 1`` states, and ``zeta_j = W_m[omega_j] = z_j``.  The entries span an invariant subspace of
    the block: ``d omega_j / dt = omega_(j+1)`` and ``Lambda(d/dt) omega_1`` is the signal.  In the
    coordinates ``[omega_1, ..., omega_(d - n*), z_1, ..., z_n*]`` the prediction of ``omega`` over the
    coming period (what the sampled design's regressor rows compute) therefore reads the block's
    ``deg Lambda`` regressor states instead of all ``d`` of its states, and the update of those states
    reads only them.  Every quantity the kernel computes is the same up to rounding.

    The block whose states give ``W_m[u]`` (``wm``: the sampled design's filter of ``u``, docs/sampled_design.md,
    step 4) takes ``W_m[u]`` for its coordinate ``z_1`` (``[omega_1, ..., omega_(d - n*), W_m[u], z_2, ..., z_n*]``;
    a basis when ``Lambda`` and ``P_m`` are coprime, that is when its condition number is finite), so that ``W_m[u]``
    is one state instead of a sum over ``deg Lambda + 1`` of them (Figure 1: ``W_m[u]`` 1 column instead of 4,
    ``zeta`` 20 instead of 19), as long as that basis's Skeel condition number is at most
    :data:`MAX_WM_BASIS_CONDITION`.

    Parameters
    ----------
    Cw : ndarray, shape (n_theta, N)
        The continuous regressor map ``omega = Cw z + Dw s``.
    blocks : list of (offset, size, rows)
        Each filter block's first state, its size ``d``, and the rows of ``Cw`` that filter its signal.
    n_star : int
        Degree of ``P_m``.
    Na : int
        States of the sampled bank (``N`` filter states, then the sample history, left as they are).
    wm : (offset, cv), optional
        The first state of the block that gives ``W_m[u] = cv z``, and ``cv`` over that block's states, shape
        ``(d,)``.

    Returns
    -------
    ndarray, shape (Na, Na)
        ``T``, block diagonal; the identity on a block with no regressor rows, or whose rows do not make
        a basis with condition number at most :data:`MAX_BASIS_CONDITION`.
    """
    T = np.eye(Na)
    for off, d, rows in blocks:
        if not rows or len(rows) != d - n_star:
            continue
        Tb = np.vstack([Cw[rows, off:off + d], np.eye(d)[:n_star]])
        if wm is not None and wm[0] == off:
            Tw = Tb.copy()
            Tw[d - n_star] = wm[1]
            if skeel_condition(Tw) <= MAX_WM_BASIS_CONDITION:
                Tb = Tw
        if np.linalg.cond(Tb) <= MAX_BASIS_CONDITION:
            T[off:off + d, off:off + d] = Tb
    return T


def similar(L: np.ndarray, M: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``L M R`` with the entries below their own rounding bound set to exact zeros.

    A change of basis that makes a map sparse in exact arithmetic leaves rounding residue where the zeros
    are (1e-22 against entries of order 1); the kernel would multiply it out.  An entry no larger than
    ``16 n eps (|L| |M| |R|)`` (``n``: the inner dimension) cannot be told from zero in the computed product.
    """
    out = L @ M @ R
    bound = 16 * max(M.shape) * np.finfo(float).eps * (np.abs(L) @ np.abs(M) @ np.abs(R))
    out[np.abs(out) <= bound] = 0.0
    return out


def in_basis(T: np.ndarray, m: dict, Cz: np.ndarray, cv: np.ndarray) -> tuple[dict, np.ndarray, np.ndarray]:
    """The sampled bank ``m`` of :func:`sampled_matrices` (with ``Cz``, ``cv`` padded to its states) in the
    coordinates ``z' = T z`` (:func:`regressor_basis`): ``Phi' = T Phi T^-1``, ``G' = T G``, ``C' = C T^-1``,
    and the slope-jump corrections ``Ku``, ``Kp`` likewise (their columns of the state by ``T^-1``).
    """
    Ti = np.linalg.inv(T)
    Na = T.shape[0]
    ns = m["G0"].shape[1]
    right = np.eye(Na + ns)
    right[:Na, :Na] = Ti
    out = dict(m, Phi=similar(T, m["Phi"], Ti), G0=similar(T, m["G0"], np.eye(ns)),
               G1=similar(T, m["G1"], np.eye(ns)), Cw=similar(np.eye(m["Cw"].shape[0]), m["Cw"], Ti))
    if "Ku" in m:
        out["Ku"] = np.array([similar(T, K, right) for K in m["Ku"]]).reshape(m["Ku"].shape)
        out["Kp"] = np.array([similar(np.eye(K.shape[0]), K, right) for K in m["Kp"]]).reshape(m["Kp"].shape)
    return out, similar(np.eye(Cz.shape[0]), Cz, Ti), similar(np.eye(1), cv[None, :], Ti)[0]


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
