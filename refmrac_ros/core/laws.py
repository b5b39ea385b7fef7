"""Adaptive laws of the unified framework (Section 5) and their discretisation (docs/adaptive_laws.md).

Both laws use the paper's estimation error ``epsilon = e + rho xi`` (4.17), ``zeta = W_m[omega]``,
``xi = theta^T zeta - W_m[theta^T omega]`` and ``m^2 = 1 + zeta^T zeta + xi^2``.

Gradient (the paper's eqs. (3.10)-(3.11), (4.19)-(4.20))
    dtheta/dt = -sign[k_p] Gamma zeta epsilon / m^2,   drho/dt = -gamma xi epsilon / m^2,

    by forward Euler where that is inside its stability bound and the implicit step beyond it:

        theta <- theta - h sign[k_p] Gamma zeta epsilon / (m^2 + h k_bar zeta^T Gamma zeta)
                                       if h k_bar lambda_max(Gamma) > 1,
        rho   <- rho - h gamma xi epsilon / (m^2 + h gamma xi^2)      if h gamma > 1,

    with ``k_bar >= |k_p|`` a known bound (default ``2 |rho(0)|``): the implicit step contracts the
    estimation error along ``zeta`` for any gain.  Within the bound the paper's Euler step is kept.

Normalised least squares (the default; Ioannou and Sun 1996, Sec. 4.3.6; Goodwin and Sin 1984, Ch. 3)
    The error equation (4.16) is linear in ``beta* = [rho* theta*; rho*]``:

        e = phi^T beta*,   phi = [-zeta; W_m[u]],   W_m[u] = theta^T zeta - xi,

    and the paper's ``epsilon = e + rho xi`` is exactly the prediction error ``e - phi^T beta`` of
    ``beta = [rho theta; rho]``.  One sample is exact recursive least squares with the measurement
    variance ``m^2 / h`` (the normalised law's ``d beta/dt = P phi epsilon / m^2``,
    ``dP/dt = -P phi phi^T P / m^2`` over one period),

        K = P phi / (m^2/h + phi^T P phi),   beta <- beta + K epsilon,   P <- P - K phi^T P,

    with ``P`` held as Bierman's ``U D U^T`` factors, so it stays symmetric positive definite
    whatever its range (the plain update loses definiteness when the prior is many orders above
    the data, and the loop then diverges); then ``rho`` is projected in ``P``'s metric onto
    ``sign[k_p] rho >= rho_min`` (a known bound on ``|k_p|``; default :data:`RHO_FLOOR` ``|rho(0)|``)
    and ``theta = beta_theta / rho``.  Optional: covariance resetting (``P = P(0)`` when the gain
    along ``phi`` falls below ``reset`` times its value under ``P(0)``) and bounded forgetting
    (``D <- (1 + h beta) D`` while ``trace P < P_max``).

The prior ``P(0)`` (:func:`prior_diagonal`)
    ``P(0) = P0_scale diag(d)`` on ``beta``: the follower's entries and ``rho`` are known from the
    follower's model, each to a relative ``prior`` (``d_i = beta_i(0)^2``); the leader's entries
    are not (``d_i = (leader_factor r)^2``, ``r`` the RMS size of the follower's entries).  With one
    relative prior for all, the start's leader part (a guess) gets a narrow prior, and the
    data, in which the follower's and the leader's filtered signals are nearly collinear, are
    explained by moving the follower's own loop, which then diverges (docs/adaptive_laws.md).
    ``P0_scale = prior^2 / (noise^2 h)`` (capped at :data:`MAX_PRIOR_SCALE`) is the Bayesian
    reading of least squares: ``P`` is the estimate's covariance over the noise intensity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from refmrac_ros.core import kernels
from refmrac_ros.core.robust import non_negative
from refmrac_ros.errors import ConfigError
from refmrac_ros.validators import choice

LAWS = ("gradient", "least_squares")
#: ``Gamma = PAPER_GAIN I`` and ``gamma = PAPER_GAIN`` of the gradient law where a scenario gives none (Section 6).
PAPER_GAIN = 5.0


@dataclass(frozen=True)
class AdaptiveLaw:
    """Which adaptive law, with its settings (see the module docstring).

    Parameters
    ----------
    kind : {"gradient", "least_squares"}
    P0 : float or sequence of float, shape (n_theta + 1,)
        Least squares: ``P(0) = P0 I`` or ``diag(P0)`` on ``beta = [rho theta; rho]``; also the reset
        value.  Ignored when ``P0_scale > 0``.
    P0_scale : float
        Least squares: ``P(0) = P0_scale diag(d)`` (:func:`prior_diagonal`); 0 = use ``P0``.
    reset : float
        Least squares: reset ``P`` to ``P(0)`` when the gain along the current regressor,
        ``phi^T P phi``, has fallen below ``reset`` times ``phi^T P(0) phi``; 0 = never.
    forgetting : float
        Least squares: forgetting rate ``beta`` (1/s), active while
        ``trace P < P_max_factor trace P(0)``; 0 = off.
    P_max_factor : float
        Bound on ``trace P`` for the forgetting, relative to ``trace P(0)``.
    k_bar : float
        Bound on ``|k_p|`` for the gradient step; 0 = ``2 |rho(0)|``.
    leader_factor : float
        Least squares: the prior of the leader's entries of ``theta`` in units of ``r``, the RMS size
        of the follower's, over the follower's relative prior (:func:`prior_diagonal`); 0 = each entry
        its own size, as the follower's.
    noise_offset : float
        Least squares: ``c`` of the measurement variance ``(m^2 + c) / h`` (:func:`noise_offset`).
    """

    kind: str = "gradient"
    P0: object = 1.0
    P0_scale: float = 0.0
    reset: float = 0.0
    forgetting: float = 0.0
    P_max_factor: float = 1.0
    k_bar: float = 0.0
    leader_factor: float = 0.0
    noise_offset: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in LAWS:
            raise ConfigError("law", f"must be one of {', '.join(LAWS)}, got {self.kind!r:.40}")
        for name in ("P0_scale", "reset", "forgetting", "P_max_factor", "k_bar", "leader_factor", "noise_offset"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or v > (1e30 if name == "noise_offset" else 1e12):
                raise ConfigError(name, f"must be a non-negative finite number, got {v!r:.40}")
            object.__setattr__(self, name, non_negative(v, name))
        if self.reset >= 1.0:
            raise ConfigError("reset", f"must be below 1 (a fraction of the gain under P(0)), got {self.reset:g}")
        if self.forgetting and self.P_max_factor < 1.0:
            raise ConfigError("P_max_factor", "must be at least 1 (trace P may grow back to trace P(0))")
        if self.forgetting > 1e3:
            raise ConfigError("forgetting", f"must be at most 1000 per second, got {self.forgetting:g}")

    def prior_factors(self, theta0: np.ndarray, rho0: float, plant_mask: np.ndarray | None = None) -> np.ndarray:
        """``P(0)`` of ``beta = [rho theta; rho]`` as the kernel holds it (UD factors, :func:`covariance_of`).

        With ``P0_scale > 0``: independent priors on ``theta`` and ``rho`` (:func:`prior_diagonal`, times
        ``P0_scale``; ``plant_mask`` marks the follower's entries of ``theta``, None: all of them), carried to
        ``beta`` by its Jacobian at the start, ``[[rho(0) I, theta(0)], [0, 1]]``: ``U`` has ``theta(0)`` in its
        last column and ``D = P0_scale [rho(0)^2 d_theta, d_rho]`` (a change of ``rho`` alone leaves ``theta``).
        Otherwise ``P0`` (one value or a list) is ``diag P(0)`` of ``beta``.
        """
        th0 = np.asarray(theta0, dtype=float).reshape(-1)
        n1 = th0.size + 1
        if self.P0_scale > 0:
            mask = np.ones(n1 - 1, dtype=bool) if plant_mask is None else np.asarray(plant_mask, dtype=bool)
            if mask.shape != (n1 - 1,):
                raise ConfigError("P0", f"the follower's entries must mark n_theta = {n1 - 1} values, got {mask.size}")
            d = self.P0_scale * prior_diagonal(np.append(th0, float(rho0)), mask, self.leader_factor)
            out = np.zeros((n1, n1))
            out[np.diag_indices(n1)] = np.append(float(rho0) ** 2 * d[:-1], d[-1])
            out[:-1, -1] = th0
            return out
        p = np.asarray(self.P0, dtype=float)
        if p.ndim == 0:
            p = np.full(n1, float(p))
        if p.shape != (n1,):
            raise ConfigError("P0", f"must be one value or n_theta + 1 = {n1} values (theta, then rho), "
                                  f"got {p.size}")
        if not (np.all(np.isfinite(p)) and np.all(p > 0) and np.all(p <= 1e30)):
            raise ConfigError("P0", "entries must be positive, finite and at most 1e30")
        return np.diag(p)

    def covariance(self, theta0: np.ndarray, rho0: float, plant_mask: np.ndarray | None = None) -> np.ndarray:
        """``P(0)`` of ``beta = [rho theta; rho]``, shape (n_theta + 1, n_theta + 1) (:meth:`prior_factors`)."""
        return covariance_of(self.prior_factors(theta0, rho0, plant_mask))

    def fill(self, mods: np.ndarray, h: float, Gam: np.ndarray, gamma: float, rho0: float, P0: np.ndarray) -> None:
        """Write the law's entries of the kernel's ``mods`` vector (``P0``: :meth:`prior_factors`)."""
        ls = self.kind == "least_squares"
        mods[kernels.M_LAW] = 1.0 if ls else 0.0
        k_bar = self.k_bar or 2.0 * abs(rho0)
        mods[kernels.M_KBAR] = k_bar if (not ls and h * k_bar * float(np.max(np.linalg.eigvalsh(Gam))) > 1.0) else 0.0
        mods[kernels.M_RHO_IMPLICIT] = 1.0 if h * gamma > 1.0 else 0.0
        mods[kernels.M_GAMMA_DIAGONAL] = 1.0 if np.count_nonzero(Gam - np.diag(np.diag(Gam))) == 0 else 0.0
        if ls:
            mods[kernels.M_RESET] = self.reset
            mods[kernels.M_FORGET] = self.forgetting
            mods[kernels.M_PMAX] = self.P_max_factor * float(np.trace(covariance_of(P0)))
            mods[kernels.M_LS_OFFSET] = self.noise_offset
        if mods[kernels.M_RHO_MIN] == 0.0:     # rho stays on the known side of zero under every law
            mods[kernels.M_RHO_MIN] = RHO_FLOOR * abs(rho0)

    def as_dict(self) -> dict:
        """The settings as plain data (for summaries and node parameters)."""
        p = np.asarray(self.P0, dtype=float)
        return {"kind": self.kind, "P0": float(p) if p.ndim == 0 else p.tolist(), "P0_scale": self.P0_scale,
                "reset": self.reset, "forgetting": self.forgetting, "P_max_factor": self.P_max_factor,
                "k_bar": self.k_bar, "leader_factor": self.leader_factor, "noise_offset": self.noise_offset}


def scaled_diagonal(theta0: np.ndarray) -> np.ndarray:
    """``theta_i(0)^2``, floored at ``1e-12 max_i theta_i(0)^2`` (and at 1e-12) so no entry is zero.

    The diagonal of the per-parameter scalings: ``P(0)`` of least squares and
    ``Gamma: {scaled: g}`` of the gradient law.
    """
    t2 = np.asarray(theta0, dtype=float).reshape(-1) ** 2
    return np.maximum(t2, max(1e-12 * float(np.max(t2, initial=0.0)), 1e-12))


def prior_diagonal(vt0: np.ndarray, plant_mask: np.ndarray, leader_factor: float) -> np.ndarray:
    """The prior variances ``d`` of ``vartheta(0) = [theta(0); rho(0)]``, before ``P0_scale``.

    The follower's entries (``plant_mask``) and ``rho`` get ``vartheta_i(0)^2``, each its own size; a zero
    entry gets the smallest nonzero one's (``1 / rho(0)^2``, the size of ``theta_3* = 1/k_p``, when all are
    zero), so that it adapts.  The leader's entries get ``(leader_factor r)^2``, ``r`` the RMS size of the
    follower's entries of ``theta(0)`` (``1 / |rho(0)|`` when they are all zero): a prior as broad for every
    entry, independent of the start, which knows nothing of the leader (0: the follower's rule for them too).
    """
    vt0 = np.asarray(vt0, dtype=float).reshape(-1)
    own = np.append(np.asarray(plant_mask, dtype=bool), True)
    sq = vt0 * vt0
    rho2 = max(sq[-1], 1e-300)
    mine = sq[:-1][own[:-1]]
    nonzero = mine[mine > 0.0]
    floor = float(np.min(nonzero)) if nonzero.size else 1.0 / rho2
    r2 = float(np.mean(mine)) if nonzero.size else 1.0 / rho2
    d = np.maximum(sq, floor)
    d[-1] = rho2
    if leader_factor > 0.0:
        d[~own] = leader_factor * leader_factor * r2
    return d


def scaled_gain(theta0: np.ndarray, g: float) -> np.ndarray:
    """``Gamma = g diag(theta_i(0)^2) / mean_i theta_i(0)^2``, shape (n_theta,): per-parameter gain scaling.

    The mean gain stays ``g``; each parameter's share follows its size, so a
    parameter of 1e4 is not corrected 1e4 times more slowly, relative to its
    size, than one of 1.
    """
    d = scaled_diagonal(theta0)
    return g * d / float(np.mean(d))


#: Defaults of ``P0: {prior: ..., noise: ...}``: the follower's estimates a few per cent off (its model is nominal);
#: the measurements are clean (1e-7 rad is the simulator's rounding, not a sensor).
DEFAULT_PRIOR = 0.03
DEFAULT_NOISE = 1e-7
#: Default of ``P0: {leader_prior: ...}``: the leader's entries' prior standard deviation in units of the RMS size of
#: the follower's entries; so broad that the data decide them from the first samples.
DEFAULT_LEADER_PRIOR = 1.0
#: Bound on the prior scale: beyond it ``P(0)`` only adds rounding error.
MAX_PRIOR_SCALE = 1e12
#: The relative error ``delta`` of the error equation that least squares assumes per unit of ``m^2`` (the sampled
#: design's discretisation and rounding): with the default prior at 100 Hz its scale is the cap above.
RELATIVE_ERROR = 3e-7
#: ``rho`` is held at ``sign[k_p] rho >= RHO_FLOOR |rho(0)|`` unless ``robust.projection.rho_min`` says
#: otherwise: a known lower bound on ``|k_p|`` (Tao 2003, Ch. 3), here that ``k_p`` is known within a factor 10.
RHO_FLOOR = 0.1


def prior_scale(prior: float, h: float) -> float:
    """``P0_scale = prior^2 / (delta^2 h)``, capped at :data:`MAX_PRIOR_SCALE` (``delta`` = :data:`RELATIVE_ERROR`).

    The Bayesian reading of least squares: with the measurement variance ``(m^2 + c) / h`` of the step, ``P``
    is the estimate's covariance over ``delta^2``, the variance of the error equation's residual per unit
    of ``m^2`` (discretisation and rounding, in proportion to the signals).  A prior standard deviation of
    ``prior |theta_i(0)|`` gives ``P(0) = prior^2 diag(theta_i(0)^2) / (delta^2 h)``.
    """
    return float(min(prior * prior / (RELATIVE_ERROR * RELATIVE_ERROR * h), MAX_PRIOR_SCALE))


def noise_offset(noise: float) -> float:
    """``c = (noise / delta)^2`` of the measurement variance ``(m^2 + c) / h``: measurement noise of standard
    deviation ``noise`` (units of ``y``) on top of the relative error ``delta`` (0 for clean data,
    ``noise <= DEFAULT_NOISE``).  Small signals (``m^2 << c``) are then weighed against the noise, large ones
    against ``delta``: the law is as fast, relative to the signals, for a leader of any size.
    """
    return float((noise / RELATIVE_ERROR) ** 2) if noise > DEFAULT_NOISE else 0.0


def least_squares(h: float, noise: float = DEFAULT_NOISE, prior: float | None = None,
                  leader_prior: float | None = None) -> AdaptiveLaw:
    """Pure least squares (no resetting, no forgetting) at sample period ``h`` (s), measurement noise ``noise``,
    the follower's relative ``prior`` and the leader's ``leader_prior`` (defaults :data:`DEFAULT_PRIOR`,
    :data:`DEFAULT_LEADER_PRIOR`): ``P0: {prior, leader_prior, noise}`` of a scenario.
    """
    prior = DEFAULT_PRIOR if prior is None else prior
    leader_prior = DEFAULT_LEADER_PRIOR if leader_prior is None else leader_prior
    return AdaptiveLaw("least_squares", P0_scale=prior_scale(prior, h), leader_factor=leader_prior / prior,
                       noise_offset=noise_offset(noise))


def default_law(kind: str, h: float, noise: float = DEFAULT_NOISE) -> AdaptiveLaw:
    """The law ``kind`` with its default settings at sample period ``h`` (s) and measurement noise ``noise``
    (the gradient law: the paper's; least squares: :func:`least_squares`).
    """
    if kind == "gradient":
        return GRADIENT
    choice(kind, "law", LAWS)
    return least_squares(h, noise)


#: The law of a scenario or controller that names none: least squares, which adapts to an unknown leader of any
#: order from the realistic start (docs/adaptive_laws.md, "Defaults"); the paper's figures name ``gradient``.
DEFAULT_LAW = "least_squares"
#: The paper's law.
GRADIENT = AdaptiveLaw()


def covariance_of(P_ud: np.ndarray) -> np.ndarray:
    """The covariance ``P = U D U^T`` of the least-squares state as the kernel holds it (``D`` on the diagonal,
    ``U`` unit upper triangular in the strict upper triangle), shape (n_theta + 1, n_theta + 1).
    """
    P_ud = np.asarray(P_ud, dtype=float)
    U = np.triu(P_ud, 1) + np.eye(P_ud.shape[0])
    return (U * np.diag(P_ud)) @ U.T


def ud_factors(P: np.ndarray) -> np.ndarray:
    """A symmetric positive definite ``P`` as the kernel holds it (the inverse of :func:`covariance_of`)."""
    P = np.asarray(P, dtype=float)
    n = P.shape[0]
    J = np.eye(n)[::-1]            # P = U D U^T from the Cholesky factor of the reversed matrix
    L = np.linalg.cholesky(J @ P @ J)
    G = J @ L @ J                  # upper triangular, P = G G^T
    d = np.diag(G) ** 2
    out = np.triu(G / np.diag(G), 1)
    out[np.diag_indices(n)] = d
    return out
