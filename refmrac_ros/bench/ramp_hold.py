"""Study: a ramp hold on ``u`` for the sampled design (a prototype; not yet in the kernel or the nodes).

Usage: ``scripts/bench ramp [--quick]``.  Prints Markdown tables (docs/sampled_design.md,
"A ramp hold"); every number comes from the runs made here (deterministic, offline).

The product's sampled design holds ``u_k`` over each period (zero-order hold), and for a
follower of relative degree ``n* = 1`` no held input gets below the ``O(h^2)`` floor of
:func:`refmrac_ros.core.sampled.held_input_floor`.  This prototype asks what a *ramp* hold,
``u(t) = u_k + sigma_k (t - t_k)`` on ``[t_k, t_k + h)`` (a generalised first-order hold; the
follower would apply the slope ``sigma_k`` it receives with ``u_k``), does on the same cases:

* the filters of ``omega`` integrate the ramp exactly, and the measured signals under the
  polynomial through their last ``p + 1`` samples (as :mod:`refmrac_ros.core.sampled` does);
* ``u_k`` and ``sigma_k`` match the mean and the first moment of the continuous control
  ``v(t) = theta^T omega(t)`` predicted over the coming period (3-point Gauss-Legendre), where
  ``omega`` is affine in ``(u_k, sigma_k)``: one 2 x 2 solve per sample;
* the adaptive laws are the kernel's own (:func:`refmrac_ros.core.kernels._adapt`) on
  ``zeta_k = W_m[omega](t_k)``, exact under the ramp.

It is plain numpy, one sample at a time, for measuring only: the product keeps one
implementation of the maths, in the kernels.
"""

from __future__ import annotations

import math

import numpy as np

from refmrac_ros.bench import study_main
from refmrac_ros.bench.sampled import SINE, TWO_SINES, UNLIKE, controller, random_case, rel, run, study_scheme
from refmrac_ros.core import kernels
from refmrac_ros.core.aircraft import aircraft
from refmrac_ros.core.controller import CH_U, CH_UM, CH_V
from refmrac_ros.core.laws import DEFAULT_NOISE, DEFAULT_PRIOR, AdaptiveLaw, prior_scale
from refmrac_ros.core.lti import StateSpace, zoh
from refmrac_ros.core.reference import Reference
from refmrac_ros.core.sampled import polynomial_input_response, taylor_weights
from refmrac_ros.core.systems import Leader

#: 3-point Gauss-Legendre nodes and weights on [-1, 1]: exact for polynomials of degree 5.
GL_X = np.array([-math.sqrt(3.0 / 5.0), 0.0, math.sqrt(3.0 / 5.0)])
GL_W = np.array([5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0])


def ramp_run(plant: StateSpace, leader: StateSpace, rate: float, *, ref: Reference = TWO_SINES, T: float = 100.0,
             p: int = 3, ramp: bool = True, adaptive: bool = False, scale: float = 1.0,
             law: AdaptiveLaw | None = None, t_from: float = 50.0, between: int = 10, gain: float = 500.0,
             scheme: str | None = None, jumps: list[float] | None = None) -> float:
    """Worst ``|y - y_m|`` after ``t_from`` (at the samples and at ``between - 1`` instants inside
    every period), relative to max ``|y_m|``, of the study's controller (:func:`controller`) with a
    ramp hold on ``u`` (``ramp=False``: the held ``u_k`` from the mean alone, for comparison).

    ``p`` is the degree of the polynomial through the last samples of the measured signals.  ``jumps``, if
    given, receives ``|u_k - (u_{k-1} + sigma_{k-1} h)|`` after ``t_from``: how far the ramp jumps at each sample.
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
        if k >= 1:
            w = inputs(np.array(history if len(history) == p + 1 else [history[1]] * (p + 1)),
                       W_update, u_prev, sig_prev, um_prev)
            z = P_h @ z + sum(E_h[j] @ w[:, j] for j in range(K))
        w0 = inputs(S, W_predict, 0.0, 0.0, u_m)
        om0 = np.array([Cw @ (P @ z + sum(E[j] @ w0[:, j] for j in range(K))) + Dw @ (w0 @ bq)
                        for (P, E), bq in zip(at_q, basis, strict=True)])
        v0, vu, vs = om0 @ theta, om_u @ theta, om_s @ theta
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
        lead.advance(u_m)
        u_prev, sig_prev, um_prev = u_k, sig, u_m
    return float(np.max(worst[int(t_from * rate):])) / y_m_max


def _cases(quick: bool) -> list[tuple[str, StateSpace, StateSpace, Reference]]:
    seeds = range(6 if quick else 18)
    return [("example", aircraft(), UNLIKE, SINE)] + [(f"random {s}", *random_case(s), TWO_SINES) for s in seeds]


def _f(v: float) -> str:
    return f"{v:.1e}" if np.isfinite(v) else "diverged"


def nominal_table(quick: bool) -> list[str]:
    """Nominal floors (``theta*``) of the three implementations; every ``n* = 1`` case, then a summary."""
    out = ["### Nominal floors: zero-order hold against the ramp", "",
           "Nominal `theta*`; worst of at / between the samples (9 instants inside every period) over the last "
           "50 s of 100 s, relative to max |y_m|. \"held\": the product's sampled design; \"ramp p\": the "
           "prototype with the polynomial of degree p through the measured samples. `of_xm` is the scheme behind "
           "a first-order leader (its measured `x_m` jumps in slope at every sample).", "",
           "| case | n* | scheme | rate | continuous | held | ramp 2 | ramp 3 | continuous / ramp 3 |",
           "|---|---|---|---|---|---|---|---|---|"]
    summary: dict[tuple[int, int], list[tuple[float, float, float]]] = {}
    for name, plant, lead, ref in _cases(quick):
        scheme = study_scheme(lead)
        for rate in (10, 100):
            fc = max(rel(run(plant, lead, "continuous", rate, ref=ref), 50))
            fs = max(rel(run(plant, lead, "sampled", rate, ref=ref), 50))
            r2 = ramp_run(plant, lead, rate, ref=ref, p=2)
            r3 = ramp_run(plant, lead, rate, ref=ref, p=3)
            summary.setdefault((plant.relative_degree, rate), []).append((fs, r3, fc / r3))
            if plant.relative_degree == 1 or name == "example":
                out.append(f"| {name} | {plant.relative_degree} | {scheme} | {rate} Hz | {_f(fc)} | {_f(fs)} | "
                           f"{_f(r2)} | {_f(r3)} | {fc / r3:,.0f}x |")
    out += ["", "All cases by the follower's relative degree (worst held, worst ramp 3, least continuous / ramp 3, "
            "number of cases): " + "; ".join(
                f"`n* = {ns}` at {rate} Hz: {max(a for a, _, _ in v):.1e}, {max(b for _, b, _ in v):.1e}, "
                f"{min(q for _, _, q in v):,.0f}x ({len(v)})" for (ns, rate), v in sorted(summary.items())) + "."]
    return out


def adaptive_table(quick: bool) -> list[str]:
    """Least squares from ``1.1 theta*`` at 100 Hz, 600 s: the ``n* = 1`` cases behind leaders of order >= 2."""
    rate = 100
    T = 200.0 if quick else 600.0
    law = AdaptiveLaw("least_squares", P0_scale=prior_scale(DEFAULT_PRIOR, DEFAULT_NOISE, 1.0 / rate))
    out = [f"### Adaptive at {rate} Hz: least squares from `1.1 theta*`", "",
           f"`law: least_squares` with the default settings; worst of at / between the samples over the last 60 s "
           f"of {T:.0f} s, relative to max |y_m|.", "",
           "| case | n* | held | ramp 3 | held / ramp 3 |", "|---|---|---|---|---|"]
    for name, plant, lead, ref in _cases(quick):
        if lead.n < 2 or (plant.relative_degree != 1 and name != "example"):
            continue
        fs = max(rel(run(plant, lead, "sampled", rate, ref=ref, T=T, adaptive=True, scale=1.1, law=law), T - 60))
        r3 = ramp_run(plant, lead, rate, ref=ref, T=T, p=3, adaptive=True, scale=1.1, law=law, t_from=T - 60)
        out.append(f"| {name} | {plant.relative_degree} | {_f(fs)} | {_f(r3)} | {fs / r3:,.0f}x |")
    return out


def schemes_table(quick: bool) -> list[str]:
    """The four schemes on the example and on an ``n* = 1`` case: nominal floors, held against the ramp."""
    cases = [c for c in _cases(quick) if c[0] in ("example", "random 5")]
    out = ["### The four schemes", "",
           "Nominal `theta*`, as above; the example (the aircraft, `n* = 2`, behind the issue's second-order leader) "
           "and random 5 (`n* = 1`, third-order leader).", "",
           "| case | scheme | rate | continuous | held | ramp 3 | largest jump of the ramp at a sample |",
           "|---|---|---|---|---|---|---|"]
    for name, plant, lead, ref in cases:
        for scheme in ("sf_xm", "sf_ym", "of_xm", "of_ym"):
            for rate in (10, 100):
                fc = max(rel(run(plant, lead, "continuous", rate, ref=ref, scheme=scheme), 50))
                fs = max(rel(run(plant, lead, "sampled", rate, ref=ref, scheme=scheme), 50))
                jumps: list[float] = []
                r3 = ramp_run(plant, lead, rate, ref=ref, p=3, scheme=scheme, jumps=jumps)
                out.append(f"| {name} | {scheme} | {rate} Hz | {_f(fc)} | {_f(fs)} | {_f(r3)} | {max(jumps):.1e} |")
    return out


def start_table(quick: bool) -> list[str]:
    """From ``0.9 theta*`` and ``1.1 theta*`` with the gradient law: bounded, and against the held design."""
    T = 100.0 if quick else 300.0
    cases = [c for c in _cases(quick) if c[0] in ("example", "random 5")]
    out = ["### Off `theta*` at the start", "",
           f"The gradient law, `Gamma = gamma = 500`, from `scale theta*`; worst of at / between the samples over the "
           f"last 60 s of {T:.0f} s, relative to max |y_m| (the adaptation transient, for both holds).", "",
           "| case | rate | scale | held | ramp 3 |", "|---|---|---|---|---|"]
    for name, plant, lead, ref in cases:
        for rate in (20, 50, 100):
            for scale in (0.9, 1.1):
                fs = max(rel(run(plant, lead, "sampled", rate, ref=ref, T=T, adaptive=True, scale=scale), T - 60))
                r3 = ramp_run(plant, lead, rate, ref=ref, p=3, T=T, adaptive=True, scale=scale, t_from=T - 60)
                out.append(f"| {name} | {rate} Hz | {scale} | {_f(fs)} | {_f(r3)} |")
    return out


def coarse_table(quick: bool) -> list[str]:
    """Is the ramp's loop bounded at coarse rates? Nominal, the ``n* = 1`` cases."""
    rates = (5, 6, 8) if not quick else (5,)
    out = ["### Coarse rates", "",
           "Nominal `theta*`, 100 s; the ramp 3 prototype's floor (as above) on the `n* = 1` cases, "
           "\"diverged\" when not finite or above 1e6.", "",
           "| case | " + " | ".join(f"{r} Hz" for r in rates) + " |", "|---|" + "---|" * len(rates)]
    for name, plant, lead, ref in _cases(quick):
        if plant.relative_degree != 1:
            continue
        out.append(f"| {name} | " + " | ".join(_f(ramp_run(plant, lead, r, ref=ref, p=3)) for r in rates) + " |")
    return out


def main(argv=None) -> int:
    return study_main("ramp", __doc__, [nominal_table, schemes_table, adaptive_table, start_table, coarse_table], argv,
                      quick_help="fewer cases, shorter adaptive runs")


if __name__ == "__main__":
    raise SystemExit(main())
