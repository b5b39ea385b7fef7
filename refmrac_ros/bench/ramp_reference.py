"""A dense reference of the ramp hold, for measuring (the plain-numpy prototype it was first measured with).

One sample at a time, every product written out (``polynomial_input_response`` per use, a 2 x 2
``numpy.linalg.solve``), so that the compiled kernel's sparse, pre-multiplied matrices can be checked
against it to rounding (``test/core/test_ramp_hold.py``).  It also measures what the kernel does not
do: ``kinks`` removes the slope jumps of the measured signals at the samples with their *true*
coefficients (``k_p``, ``b``, ``b_m``, ``c_m b_m``; an oracle: the controller knows only ``rho``), the
study of ``scripts/bench ramp``'s "kinks" table.  The package's one implementation of the maths is
:mod:`refmrac_ros.core.sampled` and the kernels; nothing here runs in a node or in ``refmrac-sim``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import scipy.linalg

from refmrac_ros.bench.sampled import TWO_SINES, controller
from refmrac_ros.core import kernels
from refmrac_ros.core.controller import CH_U, CH_UM, CH_V, CH_Y, CH_YM
from refmrac_ros.core.laws import AdaptiveLaw
from refmrac_ros.core.lti import StateSpace, zoh
from refmrac_ros.core.reference import Reference
from refmrac_ros.core.sampled import GAUSS_W, GAUSS_X, polynomial_input_response, taylor_weights
from refmrac_ros.core.systems import Leader

#: 3-point Gauss-Legendre nodes and weights on [-1, 1] (the kernel's own: exact for polynomials of degree 5).
GL_X = np.array(GAUSS_X)
GL_W = np.array(GAUSS_W)


def ramp_run(plant: StateSpace, leader: StateSpace, rate: float, *, ref: Reference = TWO_SINES, T: float = 100.0,
             p: int = 3, ramp: bool = True, adaptive: bool = False, scale: float = 1.0,
             law: AdaptiveLaw | None = None, t_from: float = 50.0, between: int = 10, gain: float = 500.0,
             scheme: str | None = None, jumps: list[float] | None = None, kinks: str = "", estimated: bool = False) -> float:
    """Worst ``|y - y_m|`` after ``t_from`` (at the samples and at ``between - 1`` instants inside
    every period), relative to max ``|y_m|``, of the study's controller (:func:`controller`) with a
    ramp hold on ``u`` (``ramp=False``: the held ``u_k`` from the mean alone, for comparison).

    ``p`` is the degree of the polynomial through the last samples of the measured signals.  ``jumps``, if
    given, receives ``|u_k - (u_{k-1} + sigma_{k-1} h)|`` after ``t_from``: how far the ramp jumps at each sample.

    ``kinks``, a comma-separated subset of ``y, ym, x, xm``: those measured signals jump in slope at every
    sample by ``kappa`` times the jump of the input they have relative degree 1 to (``u`` for ``y`` when
    ``n* = 1`` and for ``x``; ``u_m`` for ``x_m`` and for ``y_m`` of a leader of relative degree 1).  For them the
    polynomial goes through ``s - kappa int w`` instead, and ``kappa int w`` (exactly known between the samples)
    is added back, with the true ``kappa`` of the models (an oracle).  ``estimated`` uses what a controller
    could know instead: ``rho`` for ``y`` (``rho* = k_p`` for ``n* = 1``), ``rho`` times the last entry of
    ``theta`` for ``y_m`` (``c_m b_m = k_p theta*_34`` in ``of_ym``), and for ``x_m`` the ``b_m`` of a
    recursive least-squares fit of the leader's sampled model ``x_m(k+1) = F x_m(k) + G u_m(k)``
    (``A_m = log(F) / h``, ``b_m = A_m (F - I)^{-1} G``); 0 until the fit has ``n_m + 1`` samples.
    """
    kw = {"law": law} if law is not None else {}
    c = controller(plant, leader, "continuous", rate, adaptive=adaptive, scale=scale, gain=gain, scheme=scheme, **kw)
    bank = c.bank
    A, B, Cw, Dw, Cz, cv = bank.A, bank.B, bank.Cw, bank.Dw, bank.Cz, bank.cv
    theta, rho = c.theta, c.rho
    h = 1.0 / rate
    N, ns = B.shape
    meas = [ch for ch in range(ns) if ch not in (CH_U, CH_V, CH_UM) and (B[:, ch].any() or Dw[:, ch].any())]
    K = max(p, 1) + 1                                   # Taylor terms of the inputs (the ramp needs 2)
    P_h, E_h = polynomial_input_response(A, B, h, K - 1)
    tq = h * (GL_X + 1.0) / 2.0
    wq = GL_W * h / 2.0
    at_q = [polynomial_input_response(A, B, t, K - 1) for t in tq]
    W_update = taylor_weights([1.0] + [-float(i) for i in range(p)], h)      # at t_{k-1}, from s_k .. s_{k-p}
    W_predict = taylor_weights([-float(i) for i in range(p + 1)], h)         # at t_k
    held = np.zeros(ns)
    held[[CH_U, CH_V]] = 1.0                            # v = u: W_m sees the applied ramp
    # omega(t_k + tau_q) per unit u_k and per unit sigma_k (the rest is affine in z and the samples)
    om_u = np.array([Cw @ (E[0] @ held) + Dw @ held for _, E in at_q])
    om_s = np.array([Cw @ (E[1] @ held) + Dw @ held * t for (_, E), t in zip(at_q, tq, strict=True)])
    basis = [np.array([t ** j / math.factorial(j) for j in range(K)]) for t in tq]   # the inputs at tau_q
    mom = wq * (tq - h / 2.0)                           # first-moment weights over the period
    b = plant.b.reshape(-1, 1)
    P_p, E_p = polynomial_input_response(plant.A, b, h, 1)
    inside_p = [polynomial_input_response(plant.A, b, j * h / between, 1) for j in range(1, between)]
    inside_m = [zoh(leader.A, leader.b.reshape(-1, 1), j * h / between) for j in range(1, between)]
    # the kinked channels: channel -> (kappa, the input they kink with, "u" or "um")
    which = set(kinks.split(",")) - {""}
    if which - {"y", "ym", "x", "xm"}:
        raise ValueError(f"kinks: unknown signals {sorted(which - {'y', 'ym', 'x', 'xm'})}")
    kink: dict[int, tuple[float, str]] = {}
    n, n_m = plant.n, leader.n
    if "y" in which and plant.relative_degree == 1:
        kink[CH_Y] = (float(plant.c @ plant.b), "u")
    if "ym" in which and leader.relative_degree == 1:
        kink[CH_YM] = (float(leader.c @ leader.b), "um")
    for i in range(n if "x" in which else 0):
        kink[5 + i] = (float(plant.b[i]), "u")
    for i in range(n_m if "xm" in which else 0):
        kink[5 + n + i] = (float(leader.b[i]), "um")
    kink = {ch: v for ch, v in kink.items() if ch in meas and (v[0] != 0.0 or estimated)}
    xm_ch = list(range(5 + n, 5 + n + n_m))
    fit_P = 1e6 * np.eye(n_m + 1)          # the leader's sampled model [F, G], fitted sample by sample
    fit = np.zeros((n_m, n_m + 1))
    fitted = 0

    def kappa(ch: int, true: float) -> float:
        """The coefficient the run uses: the true one, or (``estimated``) the controller's ``rho`` or the fit's."""
        if not estimated:
            return true
        if ch == CH_Y:
            return float(rho[0])
        if ch == CH_YM:
            return float(rho[0] * theta[-1])      # c_m b_m = k_p theta*_34, the direct term in u_m (of_ym)
        if ch in xm_ch:
            if fitted <= n_m:
                return 0.0
            F, G = fit[:, :n_m], fit[:, n_m]
            with warnings.catch_warnings():       # logm's notes on an early, poor or singular fit
                warnings.simplefilter("ignore")
                A_fit = np.real(scipy.linalg.logm(F)) / h
                b_fit = A_fit @ np.linalg.lstsq(F - np.eye(n_m), G, rcond=None)[0]
            value = float(b_fit[ch - 5 - n])
            return value if np.isfinite(value) else 0.0
        return true
    I_u: list[float] = []       # integrals of u over the last periods, newest first
    I_um: list[float] = []

    def wnodes(which: str, rel_prev: bool) -> np.ndarray:
        """``W = int w`` at ``t_k, t_{k-1}, ..., t_{k-p}``, from 0 at ``t_k`` (or at ``t_{k-1}`` with ``rel_prev``)."""
        integrals = I_u if which == "u" else I_um       # [t_{k-1}, t_k] first
        vals = np.concatenate([[0.0], -np.cumsum([integrals[i] if i < len(integrals) else 0.0 for i in range(p)])])
        return vals - vals[1] if rel_prev else vals

    lead = Leader(leader, np.zeros(leader.n), ref, h)
    x = np.zeros(plant.n)
    z = np.zeros(N)
    history: list[np.ndarray] = []                      # signal vectors s, newest first
    u_prev = sig_prev = um_prev = 0.0
    steps = int(T * rate)
    worst = np.zeros(steps)
    y_m_max = 0.0

    def inputs(S: np.ndarray, W: np.ndarray, u0: float, sig: float, u_m: float) -> np.ndarray:
        """Taylor coefficients (ns, K) of the inputs over a period: the ramp, the held u_m, the polynomials."""
        w = np.zeros((ns, K))
        w[[CH_U, CH_V], 0] = u0
        w[[CH_U, CH_V], 1] = sig
        w[CH_UM, 0] = u_m
        w[meas, :p + 1] = (W @ S[:, meas]).T
        return w

    for k in range(steps):
        _, y_m, u_m = lead.sample()
        y = float(plant.c @ x)
        s = np.zeros(ns)
        s[3], s[4], s[CH_UM] = y, y_m, u_m
        s[5:5 + plant.n] = x
        s[5 + plant.n:5 + plant.n + leader.n] = lead.x
        history.insert(0, s)
        del history[p + 1:]
        S = np.array(history if len(history) == p + 1 else [history[0]] * (p + 1))   # start-up: constant
        full = len(history) == p + 1
        if k >= 1:
            Su = np.array(history if full else [history[1]] * (p + 1))
            w = inputs(Su, W_update, u_prev, sig_prev, um_prev)
            if full:
                for ch, (true, by) in kink.items():   # the polynomial of s - kappa W, plus kappa W on [t_{k-1}, t_k]
                    kap = kappa(ch, true)
                    w[ch, :p + 1] = W_update @ (Su[:, ch] - kap * wnodes(by, True))
                    if by == "u":
                        w[ch, 1] += kap * u_prev
                        w[ch, 2] += kap * sig_prev
                    else:
                        w[ch, 1] += kap * um_prev
            z = P_h @ z + sum(E_h[j] @ w[:, j] for j in range(K))
        w0 = inputs(S, W_predict, 0.0, 0.0, u_m)
        om_u_k, om_s_k = om_u.copy(), om_s.copy()
        if full:
            for ch, (true, by) in kink.items():       # kappa W over the coming period: u_m(k) tau, or u_k tau + sigma tau^2/2
                kap = kappa(ch, true)
                w0[ch, :p + 1] = W_predict @ (S[:, ch] - kap * wnodes(by, False))
                if by == "um":
                    w0[ch, 1] += kap * u_m
                else:
                    e1 = np.zeros(ns)
                    e1[ch] = 1.0
                    om_u_k += kap * np.array([Cw @ (E[1] @ e1) + Dw @ e1 * t for (_, E), t in zip(at_q, tq, strict=True)])
                    om_s_k += kap * np.array([Cw @ (E[2] @ e1) + Dw @ e1 * t * t / 2
                                              for (_, E), t in zip(at_q, tq, strict=True)])
        om0 = np.array([Cw @ (P @ z + sum(E[j] @ w0[:, j] for j in range(K))) + Dw @ (w0 @ bq)
                        for (P, E), bq in zip(at_q, basis, strict=True)])
        v0, vu, vs = om0 @ theta, om_u_k @ theta, om_s_k @ theta
        mean0, mean_u, mean_s = wq @ v0 / h, wq @ vu / h, wq @ vs / h
        if ramp:
            M = np.array([[1.0 - mean_u, h / 2.0 - mean_s], [-(mom @ vu), h ** 3 / 12.0 - mom @ vs]])
            u_k, sig = np.linalg.solve(M, np.array([mean0, mom @ v0]))
        else:
            u_k, sig = mean0 / (1.0 - mean_u), 0.0
        if adaptive:
            zeta = Cz @ z
            xi = float(theta @ zeta - cv @ z)
            eps = (y - y_m) + rho[0] * xi
            m2 = 1.0 + float(zeta @ zeta) + xi * xi
            kernels._adapt(theta, rho, zeta, eps, xi, m2, c.Gam, c.P, c.P0, float(c.gamma), float(c.sign_kp),
                           h, c.mods, c.work)
        e_in = [abs(float(plant.c @ (Pb @ x + Eb[0][:, 0] * u_k + Eb[1][:, 0] * sig))
                    - float(leader.c @ (Pm @ lead.x + Gm[:, 0] * u_m)))
                for (Pb, Eb), (Pm, Gm) in zip(inside_p, inside_m, strict=True)]
        worst[k] = max([abs(y - y_m)] + e_in)
        y_m_max = max(y_m_max, abs(y_m))
        if not np.isfinite(worst[k]) or worst[k] > 1e6:
            return math.inf
        if jumps is not None and k > 0 and k >= t_from * rate:
            jumps.append(abs(u_k - (u_prev + sig_prev * h)))
        x = P_p @ x + E_p[0][:, 0] * u_k + E_p[1][:, 0] * sig
        phi = np.r_[lead.x, u_m]
        lead.advance(u_m)
        if estimated:                              # recursive least squares, one step
            P_phi = fit_P @ phi
            gain = P_phi / (1.0 + phi @ P_phi)
            fit += np.outer(lead.x - fit @ phi, gain)
            fit_P -= np.outer(gain, P_phi)
            fitted += 1
        u_prev, sig_prev, um_prev = u_k, sig, u_m
        I_u.insert(0, h * u_k + sig * h * h / 2)
        I_um.insert(0, h * u_m)
        del I_u[p + 1:], I_um[p + 1:]
    return float(np.max(worst[int(t_from * rate):])) / y_m_max
