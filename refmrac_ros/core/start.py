"""The realistic start: initial estimates a user can compute without the leader's model.

The paper's studies (Section 6) start from ``1.1 theta*`` of the true leader, which a user who does not
know the leader cannot compute.  What a user does know is the follower's (nominal) model, the chosen
``P_m``, ``Lambda``, ``Lambda_e`` and the order ``n_m`` the controller is built for.  The start
(docs/adaptive_laws.md, "A start for a leader of any order") is:

* the follower's part of ``theta*`` (``theta_1*, theta_2*, theta_20*`` or ``k_1*``), and ``rho* = k_p``,
  from the follower's model (:func:`refmrac_ros.core.design.plant_part`): no leader changes them;
* the leader's part for an *assumed* leader ``G_g(s)`` (the follower's own model, or the user's guess).
  When ``G_g`` is a state-space model of the order ``n_m`` that the controller is built for, that is
  its nominal design, exactly.  Otherwise the parametrisation of ``r_m`` that the controller's leader
  filters can express is fitted to ``r_m = P_m(s) G_g(s)[u_m]`` in the ``H_2`` norm of the error it
  would leave: with ``theta`` at the follower's part and ``theta_3* beta`` on the leader's regressor,
  eq. (4.18) gives ``e = W_m(s)[beta^T omega_L] - y_m``, so ``beta`` minimises

      || W_m(s) (sum_j beta_j T_j(s)) - G_g(s) ||_{H_2}

  where ``T_j(s)`` is the transfer from ``u_m`` to the ``j``-th entry of the leader's regressor
  (``a_i(s)/Lambda_e(s)``, ``a_i(s) G_g(s)/Lambda_e(s)``, ``G_g(s)``, ``1``) if the leader were ``G_g``.
  When ``n_m >= n_g`` the fit is exact (a zero error, the minimum-norm one of the solutions); below,
  it is the best the controller's order allows.  Entries whose meaning depends on the leader's
  coordinates (``x_m``, ``y_m0 = C_m0 x_m``) start at zero unless the guess is a state-space model of
  order ``n_m``.
"""

from __future__ import annotations

import numpy as np

from refmrac_ros.core.controller import CH_UM, CH_YM, is_leader_block, regressor_layout
from refmrac_ros.core.design import fit_leader_part, nominal_design, plant_part
from refmrac_ros.core.lti import StateSpace, TransferFunction, as_poly
from refmrac_ros.core.schemes import is_baseline
from refmrac_ros.errors import AssumptionError


def _leader_blocks(scheme, n, n_m, n_0, n_m0):
    mask_blocks = regressor_layout(scheme, n, n_m, n_0, n_m0)
    return [b for b in mask_blocks if is_leader_block(scheme, b[0])]


def assumed_start(scheme: str, plant: StateSpace, guess: StateSpace | TransferFunction, n_m: int, P_m,
                  Lambda=None, Lambda_e=None, C_0=None, C_m0=None) -> tuple[np.ndarray, float]:
    """``theta(0)``, ``rho(0)`` of the realistic start (module docstring) for a leader assumed to be ``guess``.

    Parameters
    ----------
    scheme : str
    plant : StateSpace
        The follower's (nominal) model, order ``n``.
    guess : StateSpace or TransferFunction
        The assumed leader (the follower itself for ``nominal_of: follower``).
    n_m : int
        The leader order the controller is built for (the leader's, or a bound on it).
    P_m, Lambda, Lambda_e : polynomials (highest power first)
    C_0 : ndarray, shape (n_0, n), optional
    C_m0 : ndarray, shape (n_m0, n_m), optional

    Returns
    -------
    theta0 : ndarray, shape (n_theta,)
    rho0 : float
        ``k_p`` of the follower.

    Raises
    ------
    AssumptionError
        The assumed leader breaks (A2) (its relative degree is below ``n*``), or the follower breaks (A1).
    """
    n_star = plant.relative_degree
    g = guess.transfer_function() if isinstance(guess, StateSpace) else guess
    if g.relative_degree < n_star:
        raise AssumptionError("nominal_of", f"the assumed leader's relative degree {g.relative_degree} is below "
                                            f"the follower's n* = {n_star} (assumption A2)")
    if isinstance(guess, StateSpace) and guess.n == n_m:
        d = nominal_design(scheme, plant, guess, P_m, Lambda, Lambda_e, C_0, C_m0)
        return d.theta.copy(), d.rho
    if is_baseline(scheme):          # the baseline's theta* does not depend on the leader
        d = nominal_design(scheme, plant, plant, P_m, Lambda, None)
        return d.theta.copy(), d.rho
    own = plant_part(scheme, plant, P_m, Lambda, C_0)
    n_0 = 0 if C_0 is None else int(np.atleast_2d(C_0).shape[0])
    n_m0 = 0 if C_m0 is None else int(np.atleast_2d(C_m0).shape[0])
    blocks = _leader_blocks(scheme, plant.n, n_m, n_0, n_m0)
    beta = fit_leader_part(_fit_kinds(blocks), g, as_poly(P_m, "P_m"),
                           None if Lambda_e is None else as_poly(Lambda_e, "Lambda_e"))
    return np.r_[own.theta, own.factor * beta], own.rho


def _fit_kinds(blocks) -> list[tuple[str, int]]:
    """What each entry of the leader's regressor is, for :func:`~refmrac_ros.core.design.fit_leader_part`."""
    kinds: list[tuple[str, int]] = []
    for _name, kind, ch, size, width in blocks:
        if kind == "filt" and ch == CH_UM:
            kinds += [("um_filt", i) for i in range(size)]
        elif kind == "filt" and ch == CH_YM and width == 1:
            kinds += [("ym_filt", i) for i in range(size)]
        elif kind == "direct" and ch == CH_YM and size == 1:
            kinds.append(("ym", 0))
        elif kind == "direct" and ch == CH_UM:
            kinds.append(("um", 0))
        else:                          # x_m, y_m0 (their coordinates are the leader's): zero
            kinds += [("none", 0)] * size
    return kinds


