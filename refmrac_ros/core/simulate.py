"""Offline closed-loop simulator: leader + follower + adaptive controller.

The loop is compiled, and every sample calls the same step functions
(:mod:`refmrac_ros.core.kernels`) as the ROS nodes, in the same order:

1. the leader samples ``y_m``, ``u_m = k_1m^T x_m + v_m`` and ``x_m``;
2. the follower samples ``y = c x`` (and ``x``), and reports ``y + n``
   when the scenario has measurement noise;
3. the controller computes ``u`` from these samples and adapts;
4. leader and follower hold their inputs over one period (the follower's
   input is ``u + d`` under an input disturbance, and with the ramp hold
   ``u + d + slope (t - t_k)``; a scheduled plant change switches the
   follower's model at its sample).
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from refmrac_ros.core import kernels
from refmrac_ros.core.controller import AdaptiveController
from refmrac_ros.core.kernels import kernel
from refmrac_ros.core.lti import ramp, zoh
from refmrac_ros.core.systems import Leader, Plant


@dataclass
class SimResult:
    """Sampled trajectories of one run (``N`` samples at period ``h``).

    Attributes
    ----------
    t : (N,) s
    y, y_m : (N,) follower and leader outputs (rad for the aircraft)
    u, u_m, v_m : (N,) follower input, leader input, leader reference input
    e : (N,) true tracking error ``y - y_m``
    epsilon, xi, m2 : (N,) estimation error, ``xi``, normaliser
    theta : (N, n_theta) estimates used at each sample
    rho : (N,)
    theta_names : list of str
    wall_time : float, s spent in the loop
    y_meas : (N,) the output the controller saw (``y`` plus measurement noise)
    y_m_meas : (N,) the leader output the controller saw
    d : (N,) input disturbance held over each period
    e_between : (N,) or None
        With ``between = M > 0``: ``max |y(t) - y_m(t)|`` over the ``M - 1``
        instants ``t_k + j h / M`` strictly inside period ``k`` (the exact
        continuous responses of both aircraft under their held inputs).
    between : int
        ``M`` (0: the error between samples was not computed).
    u_slope : (N,) or None
        The ramp hold: the slope applied with each ``u`` (units of ``u`` per s; None for the held ``u``).
    """

    t: np.ndarray
    y: np.ndarray
    y_m: np.ndarray
    u: np.ndarray
    u_m: np.ndarray
    v_m: np.ndarray
    e: np.ndarray
    epsilon: np.ndarray
    xi: np.ndarray
    m2: np.ndarray
    theta: np.ndarray
    rho: np.ndarray
    theta_names: list
    wall_time: float = 0.0
    y_meas: np.ndarray | None = None
    d: np.ndarray | None = None
    y_m_meas: np.ndarray | None = None
    e_between: np.ndarray | None = None
    between: int = 0
    u_slope: np.ndarray | None = None

    @property
    def steps(self) -> int:
        """Number of samples in the run."""
        return self.t.size

    def max_abs_e(self, t_from: float = 0.0, t_to: float | None = None) -> float:
        """``max |e(t)|`` over ``t_from <= t <= t_to``."""
        sel = self.t >= t_from - 1e-12
        if t_to is not None:
            sel &= self.t <= t_to + 1e-12
        return float(np.max(np.abs(self.e[sel])))

    def max_abs_e_between(self, t_from: float = 0.0, t_to: float | None = None) -> float:
        """``max |e(t)|`` over the instants between the samples of ``t_from <= t_k <= t_to``."""
        if self.e_between is None:
            raise ValueError("the error between samples was not computed (simulate(..., between=M))")
        sel = self.t >= t_from - 1e-12
        if t_to is not None:
            sel &= self.t <= t_to + 1e-12
        return float(np.max(self.e_between[sel]))

    def nyquist_u(self, t_from: float = 0.0, t_to: float | None = None) -> float:
        """Amplitude of the alternating (Nyquist-frequency) component of ``u``.

        ``max |u_{k+1} - 2 u_k + u_{k-1}| / 4`` over the window: exactly ``A``
        for a ringing ``A (-1)^k``, and ``h^2 |u''| / 4`` for a smooth ``u``.
        """
        sel = self.t >= t_from - 1e-12
        if t_to is not None:
            sel &= self.t <= t_to + 1e-12
        u = self.u[sel]
        if u.size < 3:
            return 0.0
        return float(np.max(np.abs(u[2:] - 2 * u[1:-1] + u[:-2])) / 4)


@kernel
def _output_after(x, Phi, Gam, Gam1, c, u, delta):
    """``c (Phi x + Gamma u + Gamma_1 delta)``: the output a fraction of a period after ``x`` under the held ``u``
    (``delta = 0``; ``Gamma_1`` is then not read) or the ramp of rise ``delta`` over the period.
    """
    acc_y = 0.0
    for i in range(x.shape[0]):
        acc = Gam[i] * u
        if delta != 0.0:
            acc += Gam1[i] * delta
        for j in range(x.shape[0]):
            acc += Phi[i, j] * x[j]
        acc_y += c[i] * acc
    return acc_y


@kernel(inline=False)
def _loop(N, vm, ny, nym, du, cond, xp, Php, Gp, cp, xm, Phm, Gm, cm, k1m, n, n_m, C0, Cm0,
          meas, z, s_prev, s_now, theta, rho, Dw, cv, nz, nzv, Gam, P, P0, gam, sgn, h, adapt, mods,
          omega, zeta, diag, work, out, th_out, Phb, Gpb, Phmb, Gmb, ramp, Gp1, Gpb1, ki, kf):
    M = Phb.shape[0]
    R = z.shape[0] - 1
    for k in range(N):
        y_m = kernels.lti_output(xm, cm)
        u_m = kernels.leader_input(xm, k1m, vm[k])
        y = kernels.lti_output(xp, cp)
        meas[0] = u_m
        meas[1] = y + ny[k] if cond else y
        meas[2] = y_m + nym[k] if cond else y_m
        for i in range(n):
            meas[3 + i] = xp[i]
        for i in range(n_m):
            meas[3 + n + i] = xm[i]
        o = 3 + n + n_m
        for i in range(C0.shape[0]):          # partial states y_0 = C_0 x, y_m0 = C_m0 x_m (none: no rows)
            meas[o + i] = kernels.lti_output(xp, C0[i])
        o += C0.shape[0]
        for i in range(Cm0.shape[0]):
            meas[o + i] = kernels.lti_output(xm, Cm0[i])
        for i in range(theta.shape[0]):
            th_out[k, i] = theta[i]
        out[k, 7] = rho[0]
        kernels.controller_step(meas, z, s_prev, s_now, theta, rho, Dw, cv, nz, nzv,
                                Gam, P, P0, gam, sgn, h, adapt, mods, omega, zeta, diag, 0, 0.0, work, ki, kf)
        u = diag[kernels.D_U]
        out[k, 0] = y
        out[k, 1] = y_m
        out[k, 2] = u
        out[k, 3] = u_m
        out[k, 4] = y - y_m
        out[k, 5] = diag[kernels.D_EPS]
        out[k, 6] = diag[kernels.D_XI]
        out[k, 8] = diag[kernels.D_M2]
        out[k, 9] = meas[1]
        out[k, 10] = meas[2]
        ua = u + du[k] if cond else u
        delta = z[R] if ramp else 0.0       # the ramp's rise over this period, set by the step
        out[k, 12] = delta / h
        worst = 0.0
        for j in range(M):
            ej = abs(_output_after(xp, Phb[j], Gpb[j], Gpb1[j], cp, ua, delta)
                     - _output_after(xm, Phmb[j], Gmb[j], Gmb[j], cm, u_m, 0.0))
            if ej > worst:
                worst = ej
        out[k, 11] = worst
        kernels.lti_advance_ramp(xp, Php, Gp, Gp1, ua, delta, work)
        kernels.lti_advance(xm, Phm, Gm, u_m, work)


#: Where :func:`_loop` takes a model's transition matrix ``Phi`` (the follower's, the leader's).
PHI_ARGS = tuple(i for i, name in enumerate(inspect.signature(_loop.py_func).parameters) if name in ("Php", "Phm"))


#: :func:`_run_loop`'s compiled loops by :func:`_type_key` of the arguments.
_VIEW_OVERLOADS: dict[tuple, Callable] = {}


def _run_loop(*args) -> None:
    """:func:`_loop` with every model's ``Phi`` typed as a strided view (numba's layout ``A``).

    numba types the one-entry ``Phi`` of a first-order model as contiguous and every other model's, a view of
    a matrix exponential, as ``A``, so a first-order leader or follower would compile the loop a second time
    (20 to 35 s on a fresh clone), and that specialisation ran slower: 327 against 282 ns per step on
    ``first_order_leader.yaml`` (one core, median of 7).  The ``A`` specialisation takes any ``Phi``.
    """
    if not any(args[i].flags.c_contiguous for i in PHI_ARGS):
        _loop(*args)
        return
    key = tuple(map(_type_key, args))
    run = _VIEW_OVERLOADS.get(key)
    if run is None:                        # numba.typeof takes 5 us an array: once per kind of call
        sig = tuple(t.copy(layout="A") if i in PHI_ARGS else t for i, t in enumerate(map(numba.typeof, args)))
        if sig not in _loop.overloads:
            _loop.compile(sig)             # or loads it from numba's cache
        run = _VIEW_OVERLOADS[key] = _loop.get_overload(sig)
    run(*args)


def _type_key(a) -> tuple | type:
    """What numba's type of an argument of :func:`_loop` depends on: an array's dtype, dimensions and flags (all
    of them in one integer: contiguity, alignment, writeability), else the Python type.
    """
    if isinstance(a, np.ndarray):
        return (a.dtype.str, a.ndim, a.flags.num)
    return type(a)


def _between_maps(model, h: float, M: int, with_ramp: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Transition maps over ``tau = j h / M``, ``j = 1 .. M-1``: ``Phi``, ``Gamma`` and ``Gamma_1`` per unit rise
    ``delta`` over ``h`` (the input has risen by ``delta tau / h`` at ``tau``; zero under the ZOH),
    shapes (M-1, n, n), (M-1, n), (M-1, n).
    """
    n = model.n
    if M <= 1:
        return np.zeros((0, n, n)), np.zeros((0, n)), np.zeros((0, n))
    b = model.b.reshape(-1, 1)
    taus = [j * h / M for j in range(1, M)]
    maps = [ramp(model.A, b, tau) if with_ramp else (*zoh(model.A, b, tau), np.zeros((n, 1))) for tau in taus]
    return (np.ascontiguousarray(np.array([P for P, _, _ in maps])),
            np.ascontiguousarray(np.array([G[:, 0] for _, G, _ in maps])),
            np.ascontiguousarray(np.array([G1[:, 0] * tau / h for (_, _, G1), tau in zip(maps, taus, strict=True)])))


def partial_sensors(plant: Plant, leader: Leader, controller: AdaptiveController) -> tuple[np.ndarray, np.ndarray]:
    """``C_0`` and ``C_m0`` as the controller measures them: shapes (n_0, n) and (n_m0, n_m), or no rows."""
    out = []
    for sys_, rows, name in ((plant, controller.n_0, "plant C_0"), (leader, controller.n_m0, "leader C_m0")):
        C = sys_.C_0 if rows else np.zeros((0, sys_.x.size))
        if C.shape[0] != rows:
            raise ValueError(f"the controller measures {rows} signals of the {name}, which has {C.shape[0]} rows")
        out.append(C)
    return out[0], out[1]


def simulate(leader: Leader, plant: Plant, controller: AdaptiveController, steps: int,
             between: int = 0) -> SimResult:
    """Run ``steps`` samples of the closed loop; the three objects are advanced in place.

    Parameters
    ----------
    leader : Leader
    plant : Plant
    controller : AdaptiveController
        Must have the same sample period as ``leader`` and ``plant``.
    steps : int
        Number of samples ``N``; the result covers ``t = k0 h .. (k0 + N - 1) h``.
    between : int
        ``M >= 2`` also computes the exact error at ``M - 1`` instants inside
        every period (:attr:`SimResult.e_between`); 0 skips it (faster).
    """
    if between < 0 or between == 1:
        raise ValueError("between must be 0 or at least 2 points per period")
    if controller.bank.ramp != plant.ramp:
        raise ValueError(f"the controller's u_hold is {controller.u_hold} but the plant's is {plant.u_hold}")
    h = controller.h
    if not (np.isclose(leader.h, h, rtol=1e-12) and np.isclose(plant.h, h, rtol=1e-12)):
        raise ValueError("leader, plant and controller must share one sample period")
    k0 = plant.k
    t = (k0 + np.arange(steps)) * h
    vm = leader.reference(t)
    ny = plant.noise.sequence(k0, steps)
    nym = leader.noise.sequence(leader.k, steps)
    du = plant.disturbance.sequence(h, k0, steps)
    cond = plant.noise.active or plant.disturbance.active or leader.noise.active
    out = np.zeros((steps, 13))
    Phmb, Gmb, _ = _between_maps(leader.model, h, between)
    th = np.zeros((steps, controller.n_theta))
    b = controller.bank
    c = controller
    adapt = 1 if c.adaptive else 0
    C0, Cm0 = partial_sensors(plant, leader, c)
    work = np.empty(max(c.work.size, plant.x.size, leader.x.size))   # scratch of the step kernels
    # One compiled run per stretch of constant plant (scheduled changes split the run).
    cuts = [k - k0 for k, *_ in plant.segments if k0 < k < k0 + steps]
    bounds = [0] + cuts + [steps]
    start = time.perf_counter()
    for a, e in zip(bounds[:-1], bounds[1:], strict=False):
        plant.k = k0 + a
        plant.sync_model()
        Phb, Gpb, Gpb1 = _between_maps(plant.segments[plant.current_segment][4], h, between, plant.ramp)
        _run_loop(e - a, vm[a:e], ny[a:e], nym[a:e], du[a:e], cond, plant.x, plant.Phi, plant.Gam, plant.c,
                  leader.x, leader.Phi, leader.Gam, leader.c, leader.k_1m, c.n, c.n_m, C0, Cm0, c.meas, c.z, c.s_prev,
                  c.s_now, c.theta, c.rho, b.Dw, b.cv, b.nz, b.nzv, c.Gam, c.P, c.P0, float(c.gamma), float(c.sign_kp),
                  h, adapt, c.mods, c.omega, c.zeta, c.diag, work, out[a:e], th[a:e], Phb, Gpb, Phmb, Gmb, plant.ramp,
                  plant.Gam1, Gpb1, b.ki, c.kf)
    wall = time.perf_counter() - start
    plant.k = k0 + steps
    plant.sync_model()
    leader.k += steps
    c.k += steps
    return SimResult(t, out[:, 0], out[:, 1], out[:, 2], out[:, 3], vm, out[:, 4], out[:, 5], out[:, 6],
                     out[:, 8], th, out[:, 7], list(b.names), wall, out[:, 9], du, out[:, 10],
                     out[:, 11] if between else None, between, out[:, 12] if plant.ramp else None)
