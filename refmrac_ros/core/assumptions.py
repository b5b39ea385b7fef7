"""Checks of the paper's assumptions (A1) and (A2) (Section 2).

Each failed check raises :class:`~refmrac_ros.errors.AssumptionError` whose
message names the quantity and what is wrong with it.
"""

from __future__ import annotations

import numpy as np

from refmrac_ros.core.lti import StateSpace, as_poly, is_hurwitz_poly, memo_by_value
from refmrac_ros.core.partial_state import check_sensors
from refmrac_ros.core.schemes import (
    check_scheme,
    uses_leader_observer,
    uses_leader_partial_state,
    uses_partial_state,
    uses_state_feedback,
)
from refmrac_ros.errors import AssumptionError, ConfigError, DimensionError
from refmrac_ros.validators import show


def check_stable_poly(p, name: str, degree: int) -> np.ndarray:
    """A monic-normalised Hurwitz polynomial of the given degree, or an error."""
    p = as_poly(p, name)
    if len(p) - 1 != degree:
        raise DimensionError(name, f"must have degree {degree}, got degree {len(p) - 1}")
    if not is_hurwitz_poly(p):
        raise ConfigError(name, f"must be stable (Hurwitz); its roots are {np.round(np.roots(p), 6).tolist()}")
    return p / p[0]


def sign_of_kp(value) -> int:
    """The stated sign of the follower's high-frequency gain ``k_p``: -1 or +1 (known by (A1))."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value not in (-1, 1):
        raise ConfigError("sign_kp", f"must be -1 or +1 (the sign of k_p is assumed known), got {show(value)}")
    return int(value)


@memo_by_value(maxsize=64)     # a sweep checks the same follower thousands of times
def check_plant(plant: StateSpace, sign_kp: int | None = None, n_star: int | None = None) -> None:
    """Assumption (A1) for the follower ``(A, b, c)``."""
    if not plant.is_controllable():
        raise AssumptionError("plant", "(A, b) is not controllable")
    if not plant.is_observable():
        raise AssumptionError("plant", "(A, c) is not observable")
    tf = plant.transfer_function()
    z = tf.zeros
    if z.size and np.max(z.real) >= 0:
        raise AssumptionError(
            "plant", f"G(s) is not minimum phase: zeros {np.round(z, 6).tolist()} are not all stable (assumption A1)"
        )
    if n_star is not None and tf.relative_degree != n_star:
        raise AssumptionError("plant", f"relative degree is {tf.relative_degree}, not the stated n* = {n_star}")
    if sign_kp is not None and np.sign(tf.k_p) != sign_kp:
        raise AssumptionError("sign_kp", f"stated sign {sign_kp:+d} differs from the plant's k_p = {tf.k_p:.6g}")


@memo_by_value(maxsize=64)
def check_leader(leader: StateSpace, n_star: int, need_observer: bool) -> None:
    """Assumption (A2) for the leader ``(A_m, b_m, c_m)``."""
    nm_star = leader.relative_degree
    if nm_star < n_star:
        raise AssumptionError("leader", f"relative degree n_m* = {nm_star} is below n* = {n_star} (assumption A2)")
    if need_observer and not leader.is_detectable():
        raise AssumptionError("leader", "(A_m, c_m) is not detectable: a mode that y_m does not show is not stable "
                                        "(assumption A2)")


def check_partial_sensors(scheme: str, plant: StateSpace, leader: StateSpace, C_0=None, C_m0=None) -> tuple[int, int]:
    """``(n_0, n_m0)``: the rows of ``C_0`` and ``C_m0`` once each is given exactly when ``scheme`` uses it
    (``C_0``: the partial-state schemes; ``C_m0``: ``ps_ym0``) and passes :func:`check_sensors`.
    """
    out = []
    for C, model, name, used, what in (
            (C_0, plant, "C_0", uses_partial_state(scheme), "the partial-state schemes measure y_0 = C_0 x"),
            (C_m0, leader, "C_m0", uses_leader_partial_state(scheme), "ps_ym0 measures y_m0 = C_m0 x_m")):
        if used and C is None:
            raise ConfigError(name, f"missing required key for {scheme} ({what})")
        if C is not None and not used:
            raise ConfigError(name, f"only {what}; {scheme} does not")
        out.append(0 if C is None else check_sensors(model, C, name).shape[0])
    return out[0], out[1]


def check_assumptions(scheme: str, plant: StateSpace, leader: StateSpace, P_m, Lambda=None, Lambda_e=None,
                      C_0=None, C_m0=None) -> None:
    """All checks needed before a nominal design or a controller of ``scheme``.

    ``C_0`` and ``C_m0`` are the partial-state sensors (``ps_*`` schemes, ``ps_ym0``); refused elsewhere.
    """
    check_scheme(scheme)
    check_plant(plant)
    n_star = plant.relative_degree
    check_stable_poly(P_m, "P_m", n_star)
    check_leader(leader, n_star, need_observer=uses_leader_observer(scheme))
    n_0, n_m0 = check_partial_sensors(scheme, plant, leader, C_0, C_m0)
    if n_0:
        check_stable_poly(Lambda, "Lambda", plant.n - n_0)
    if n_m0:
        check_stable_poly(Lambda_e, "Lambda_e", leader.n - n_m0)
    if not uses_state_feedback(scheme) and not uses_partial_state(scheme):
        if plant.n < 2:
            raise DimensionError("plant", "output feedback needs a plant of order n >= 2")
        check_stable_poly(Lambda, "Lambda", plant.n - 1)
    if uses_leader_observer(scheme):
        if leader.n < 2:
            raise DimensionError("leader", "the y_m schemes need a leader of order n_m >= 2")
        check_stable_poly(Lambda_e, "Lambda_e", leader.n - 1)
