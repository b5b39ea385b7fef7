"""Robust modifications of the unified adaptive law (4.19)-(4.20).

The paper's laws (Section 5) assume no noise, no disturbance and a constant
plant.  With any of those, the estimates can drift even while the tracking
error stays small.  Each modification here is optional and *off by
default*; with all of them off the laws, and every result, are exactly
the paper's (bit for bit: ``test/core/test_robust.py`` checks it).

Notation (Section 4.2): ``epsilon = e + rho xi`` (4.17), the normaliser
``m^2 = 1 + zeta^T zeta + xi^2``, and the unmodified laws

    dtheta/dt = -sign[k_p] Gamma zeta epsilon / m^2,
    drho/dt   = -gamma xi epsilon / m^2.

Projection
    Keeps ``theta`` in the ball ``||theta|| <= theta_max`` and ``rho`` in
    ``rho_min <= sign[k_p] rho <= rho_max`` (``rho_min > 0`` is the margin
    that keeps ``rho`` on the known side of zero).  On the boundary, the
    component of the update that points out of the set is removed:

        dtheta/dt = Gamma tau - Gamma theta theta^T Gamma tau / (theta^T Gamma theta)
                    if ||theta|| >= theta_max and theta^T Gamma tau > 0,

    with ``tau`` the unmodified update direction; ``rho`` is held when its
    update points out of its interval.  After each forward-Euler step the
    estimate is put back on the set (the closest point), so discretisation
    never leaves it.  Ioannou and Sun, *Robust Adaptive Control* (1996),
    Sec. 4.4 (gradient projection) and Ch. 8 (projection as a robust
    modification); Tao, *Adaptive Control Design and Analysis* (2003),
    Ch. 3 (parameter projection, with ``rho`` kept away from zero by a
    known bound on ``|k_p|``).

Switching sigma-modification
    Adds leakage once an estimate leaves a ball that is known to contain
    its true value:

        dtheta/dt = ... - sigma_s Gamma theta,   drho/dt = ... - sigma_rho gamma rho,
        sigma_s = 0                          if ||theta|| <= M_0,
                  sigma_0 (||theta||/M_0 - 1) if M_0 < ||theta|| <= 2 M_0,
                  sigma_0                    if ||theta|| > 2 M_0,

    and ``sigma_rho`` likewise with ``|rho|`` and ``M_0,rho``.  Without
    disturbances and with ``M_0 > ||theta*||``, ``M_0,rho > |k_p|`` it does
    not change the ideal properties.  Ioannou and Sun (1996), Ch. 8
    (leakage: the switching sigma-modification); Tao (2003), Ch. 3.

Relative dead zone
    Stops adaptation while the normalised estimation error is below a
    bound ``g_0`` relative to the normaliser ``m``:

        epsilon/m^2  is replaced by  (epsilon - g_0 m sign(epsilon)) / m^2  if |epsilon| > g_0 m,
                                      0                                       otherwise.

    Ioannou and Sun (1996), Ch. 8 (dead zone; with the bound scaled by the
    normaliser ``m`` it is the relative dead zone of their robust MRAC,
    Ch. 9); Tao (2003), Ch. 3.

The citations are to chapters and sections by topic; the equations above
are the ones implemented, in this package's notation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from refmrac_ros.core import kernels
from refmrac_ros.errors import ConfigError


def non_negative(value: float, name: str) -> float:
    """``value`` as a float, or :class:`ConfigError` unless it is finite and non-negative."""
    v = float(value)
    if not (math.isfinite(v) and v >= 0):
        raise ConfigError(name, f"must be a non-negative finite number, got {value!r:.40}")
    return v


@dataclass(frozen=True)
class RobustLaw:
    """Which robust modifications the adaptive law uses (see module docstring).

    A value of 0 turns that modification off; the default is the paper's laws.

    Parameters
    ----------
    theta_max : float
        Projection radius of ``theta`` (same units as ``theta``); 0 = off.
    rho_min : float
        Projection margin: ``sign[k_p] rho >= rho_min`` (> 0); 0 = off.
    rho_max : float
        Projection bound: ``sign[k_p] rho <= rho_max``; 0 = off.
    sigma0 : float
        Switching-sigma leakage rate (1/s); 0 = off.  Needs ``M0`` and ``M0_rho``.
    M0 : float
        Switching-sigma threshold on ``||theta||`` (above ``||theta*||``).
    M0_rho : float
        Switching-sigma threshold on ``|rho|`` (above ``|k_p|``).
    dead_zone : float
        Relative dead-zone bound ``g_0`` on ``|epsilon| / m``; 0 = off.
    """

    theta_max: float = 0.0
    rho_min: float = 0.0
    rho_max: float = 0.0
    sigma0: float = 0.0
    M0: float = 0.0
    M0_rho: float = 0.0
    dead_zone: float = 0.0

    def __post_init__(self) -> None:
        for name in ("theta_max", "rho_min", "rho_max", "sigma0", "M0", "M0_rho", "dead_zone"):
            object.__setattr__(self, name, non_negative(getattr(self, name), name))
        if self.rho_max and self.rho_max <= self.rho_min:
            raise ConfigError("rho_max", f"must be above rho_min = {self.rho_min:g}, got {self.rho_max:g}")
        if self.sigma0 and not (self.M0 > 0 and self.M0_rho > 0):
            raise ConfigError("M0", "switching sigma needs positive M0 (for ||theta||) and M0_rho (for |rho|)")

    @property
    def active(self) -> bool:
        """True when any modification is on."""
        return bool(self.theta_max or self.rho_min or self.rho_max or self.sigma0 or self.dead_zone)

    @property
    def names(self) -> list[str]:
        """Short names of the modifications that are on (``projection``, ``sigma``, ``dead_zone``)."""
        out = []
        if self.theta_max or self.rho_min or self.rho_max:
            out.append("projection")
        if self.sigma0:
            out.append("sigma")
        if self.dead_zone:
            out.append("dead_zone")
        return out

    def vector(self) -> np.ndarray:
        """The kernel's ``mods`` vector (see :mod:`refmrac_ros.core.kernels`)."""
        m = np.zeros(kernels.N_MODS)
        m[kernels.M_THETA_MAX] = self.theta_max
        m[kernels.M_RHO_MIN] = self.rho_min
        m[kernels.M_RHO_MAX] = self.rho_max
        m[kernels.M_SIGMA] = self.sigma0
        m[kernels.M_SIGMA_M0] = self.M0
        m[kernels.M_SIGMA_M0_RHO] = self.M0_rho
        m[kernels.M_DEADZONE] = self.dead_zone
        return m

    def check_initial(self, theta0: np.ndarray, rho0: float, sign_kp: int) -> None:
        """The initial estimates must lie in the projection set."""
        if self.theta_max and np.linalg.norm(theta0) > self.theta_max:
            raise ConfigError("theta_max", f"||theta(0)|| = {np.linalg.norm(theta0):.6g} is outside the "
                                  f"projection ball of radius {self.theta_max:g}")
        if self.rho_min and sign_kp * rho0 < self.rho_min:
            raise ConfigError("rho_min", f"sign[k_p] rho(0) = {sign_kp * rho0:.6g} is below the margin "
                                  f"{self.rho_min:g}")
        if self.rho_max and sign_kp * rho0 > self.rho_max:
            raise ConfigError("rho_max", f"sign[k_p] rho(0) = {sign_kp * rho0:.6g} is above {self.rho_max:g}")

    def as_dict(self) -> dict:
        """The settings as plain data (for summaries and node parameters)."""
        return {k: getattr(self, k) for k in ("theta_max", "rho_min", "rho_max", "sigma0", "M0", "M0_rho",
                                               "dead_zone")}


#: The paper's laws.
PAPER = RobustLaw()
