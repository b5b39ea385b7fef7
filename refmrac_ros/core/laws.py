"""Adaptive laws of the unified framework (Section 5) and their discretisation.

All laws use the same ``epsilon = e + rho xi``, ``zeta = W_m[omega]``,
``xi`` and ``m^2 = 1 + zeta^T zeta + xi^2`` as the paper.

Gradient (the paper's eqs. (3.10)-(3.11), (4.19)-(4.20); the default)
    dtheta/dt = -sign[k_p] Gamma zeta epsilon / m^2,   drho/dt = -gamma xi epsilon / m^2.

Normalised least squares (Ioannou and Sun 1996, Sec. 4.3.6 "least-squares
algorithms", pure LS with covariance resetting and LS with bounded-gain
forgetting; Tao 2003, Sec. 3.3)
    dtheta/dt = -sign[k_p] kappa P zeta epsilon / m^2,   dP/dt = -kappa^2 P zeta zeta^T P / m^2 (+ beta P),
    P(t_r^+) = P(0) when zeta^T P zeta <= reset zeta^T P(0) zeta (covariance resetting),
    beta > 0 only while trace P < P_max (bounded forgetting).
The regressor is ``rho zeta``: ``epsilon = rho* (theta - theta*)^T zeta +
(rho - rho*) xi``, so ``kappa = max(|rho|, 0.1 |rho(0)|)`` stands for ``|k_p|``
(without it the law would run |k_p| times, 0.023 on the aircraft, too slowly).
``rho`` keeps the gradient law.  ``P(0) = P0_scale diag(theta_i(0)^2)`` gives
each parameter a prior of its own size, so the law does not depend on the
units ``theta`` is written in, which the gradient law with ``Gamma = gamma_0 I``
does (``theta*`` of the aircraft spans 1 to 1e4).  The resetting test is taken
along the current regressor because directions the input never excites keep
``P(0)``: a test on ``lambda_min(P)`` would never fire, and pure least squares
converges only as ``1/t``.

Discretisation (sample period ``h``)
    Least squares uses the matrix-inversion-lemma step of the normalised law,

        D = m^2 + h kappa^2 zeta^T P zeta,
        theta <- theta - h sign[k_p] kappa P zeta epsilon / D,
        P     <- P - h kappa^2 (P zeta)(P zeta)^T / D,

    which keeps ``P`` symmetric positive definite for every ``h`` and ``P``
    (forward Euler on ``dP/dt`` does not: it diverged within 60 s with
    ``P(0) = 1e5 I``).  The gradient law is forward Euler where that is
    inside its stability bound and the implicit step beyond it:

        theta <- theta - h sign[k_p] Gamma zeta epsilon / (m^2 + h k_bar zeta^T Gamma zeta)
                                       if h k_bar lambda_max(Gamma) > 1,
        rho   <- rho - h gamma xi epsilon / (m^2 + h gamma xi^2)      if h gamma > 1,

    with ``k_bar >= |k_p|`` a known bound (default ``2 |rho(0)|``).  The
    implicit step contracts the estimation error along ``zeta`` by a factor
    in ``(1 - |k_p|/k_bar, 1]`` for any gain, so no gain can make the law
    itself diverge; within the bound the paper's Euler step is kept, so the
    shipped scenarios are unchanged bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from refmrac_ros.core import kernels
from refmrac_ros.core.robust import non_negative
from refmrac_ros.errors import ConfigError

LAWS = ("gradient", "least_squares")


@dataclass(frozen=True)
class AdaptiveLaw:
    """Which adaptive law, with its settings (see the module docstring).

    Parameters
    ----------
    kind : {"gradient", "least_squares"}
    P0 : float or sequence of float, shape (n_theta,)
        Least squares: ``P(0) = P0 I`` or ``diag(P0)``; also the reset value.
        Ignored when ``P0_scale > 0``.
    P0_scale : float
        Least squares: ``P(0) = P0_scale diag(theta_i(0)^2)`` (each parameter
        gets a prior of its own size, so the law does not depend on the units
        ``theta`` is written in); 0 = use ``P0``.
    reset : float
        Least squares: reset ``P`` to ``P(0)`` when the gain along the current
        regressor, ``zeta^T P zeta``, has fallen below ``reset`` times
        ``zeta^T P(0) zeta``; 0 = never.
    forgetting : float
        Least squares: forgetting rate ``beta`` (1/s), active while
        ``trace P < P_max_factor trace P(0)``; 0 = off.
    P_max_factor : float
        Bound on ``trace P`` for the forgetting, relative to ``trace P(0)``.
    k_bar : float
        Bound on ``|k_p|`` for the gradient step; 0 = ``2 |rho(0)|``.
    """

    kind: str = "gradient"
    P0: object = 1.0
    P0_scale: float = 0.0
    reset: float = 0.0
    forgetting: float = 0.0
    P_max_factor: float = 1.0
    k_bar: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in LAWS:
            raise ConfigError("law", f"must be one of {', '.join(LAWS)}, got {self.kind!r:.40}")
        for name in ("P0_scale", "reset", "forgetting", "P_max_factor", "k_bar"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or v > 1e12:
                raise ConfigError(name, f"must be a non-negative finite number, got {v!r:.40}")
            object.__setattr__(self, name, non_negative(v, name))
        if self.reset >= 1.0:
            raise ConfigError("reset", f"must be below 1 (a fraction of the gain under P(0)), got {self.reset:g}")
        if self.forgetting and self.P_max_factor < 1.0:
            raise ConfigError("P_max_factor", "must be at least 1 (trace P may grow back to trace P(0))")
        if self.forgetting > 1e3:
            raise ConfigError("forgetting", f"must be at most 1000 per second, got {self.forgetting:g}")

    def covariance(self, theta0: np.ndarray, rho0: float) -> np.ndarray:
        """``P(0)`` of ``[theta; rho]``, shape (n_theta + 1, n_theta + 1), symmetric positive definite."""
        vt0 = np.append(np.asarray(theta0, dtype=float).reshape(-1), float(rho0))
        n1 = vt0.size
        if self.P0_scale > 0:
            return np.diag(self.P0_scale * scaled_diagonal(vt0))
        p = np.asarray(self.P0, dtype=float)
        if p.ndim == 0:
            p = np.full(n1, float(p))
        if p.shape != (n1,):
            raise ConfigError("P0", f"must be one value or n_theta + 1 = {n1} values (theta, then rho), "
                                  f"got {p.size}")
        if not (np.all(np.isfinite(p)) and np.all(p > 0) and np.all(p <= 1e30)):
            raise ConfigError("P0", "entries must be positive, finite and at most 1e30")
        return np.diag(p)

    def fill(self, mods: np.ndarray, h: float, Gam: np.ndarray, gamma: float, rho0: float, P0: np.ndarray) -> None:
        """Write the law's entries of the kernel's ``mods`` vector."""
        ls = self.kind == "least_squares"
        mods[kernels.M_LAW] = 1.0 if ls else 0.0
        k_bar = self.k_bar or 2.0 * abs(rho0)
        mods[kernels.M_KBAR] = k_bar if (not ls and h * k_bar * float(np.max(np.linalg.eigvalsh(Gam))) > 1.0) else 0.0
        mods[kernels.M_RHO_IMPLICIT] = 1.0 if h * gamma > 1.0 else 0.0
        mods[kernels.M_GAMMA_DIAGONAL] = 1.0 if np.count_nonzero(Gam - np.diag(np.diag(Gam))) == 0 else 0.0
        if ls:
            mods[kernels.M_RESET] = self.reset
            mods[kernels.M_FORGET] = self.forgetting
            mods[kernels.M_PMAX] = self.P_max_factor * float(np.trace(P0))
            mods[kernels.M_KAPPA_MIN] = 0.1 * abs(rho0)

    def as_dict(self) -> dict:
        """The settings as plain data (for summaries and node parameters)."""
        p = np.asarray(self.P0, dtype=float)
        return {"kind": self.kind, "P0": float(p) if p.ndim == 0 else p.tolist(), "P0_scale": self.P0_scale,
                "reset": self.reset, "forgetting": self.forgetting, "P_max_factor": self.P_max_factor,
                "k_bar": self.k_bar}


def scaled_diagonal(theta0: np.ndarray) -> np.ndarray:
    """``theta_i(0)^2``, floored at ``1e-12 max_i theta_i(0)^2`` (and at 1e-12) so no entry is zero.

    The diagonal of the per-parameter scalings: ``P(0)`` of least squares and
    ``Gamma: {scaled: g}`` of the gradient law.
    """
    t2 = np.asarray(theta0, dtype=float).reshape(-1) ** 2
    return np.maximum(t2, max(1e-12 * float(np.max(t2, initial=0.0)), 1e-12))


def scaled_gain(theta0: np.ndarray, g: float) -> np.ndarray:
    """``Gamma = g diag(theta_i(0)^2) / mean_i theta_i(0)^2``, shape (n_theta,): per-parameter gain scaling.

    The mean gain stays ``g``; each parameter's share follows its size, so a
    parameter of 1e4 is not corrected 1e4 times more slowly, relative to its
    size, than one of 1.
    """
    d = scaled_diagonal(theta0)
    return g * d / float(np.mean(d))


#: Defaults of ``P0: {prior: ..., noise: ...}``: the initial estimates may be 20 % off;
#: the measurements are clean (1e-7 rad is the simulator's rounding, not a sensor).
DEFAULT_PRIOR = 0.03
DEFAULT_NOISE = 1e-7
#: Bound on the prior scale: beyond it ``P(0)`` only adds rounding error.
MAX_PRIOR_SCALE = 1e12


def prior_scale(prior: float, noise: float, h: float) -> float:
    """``P0_scale = prior^2 / (noise^2 h)``, capped at :data:`MAX_PRIOR_SCALE`.

    The Bayesian reading of least squares: ``P`` is the covariance of the
    estimate divided by the noise intensity.  A prior standard deviation of
    ``prior |theta_i(0)|`` against measurement noise of standard deviation
    ``noise`` (rad) per sample of period ``h`` (s) gives
    ``P(0) = prior^2 diag(theta_i(0)^2) / (noise^2 h)``.  Overstating the
    noise only slows adaptation; understating it lets the first seconds,
    when the signals are still small, fit the noise (docs/adaptive_laws.md).
    """
    return float(min(prior * prior / (noise * noise * h), MAX_PRIOR_SCALE))


#: The paper's law.
GRADIENT = AdaptiveLaw()
#: Least squares: pure (no resetting, no forgetting); ``P0_scale`` is set from the rate by the config.
LEAST_SQUARES = AdaptiveLaw("least_squares", P0_scale=prior_scale(DEFAULT_PRIOR, DEFAULT_NOISE, 0.01))
