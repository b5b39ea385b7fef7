"""Leader and follower systems stepped once per sample.

Both integrate their models exactly under a zero-order hold of their input
(the leader's ``u_m`` is held by its own sampled LQR loop, eq. (6.5)); the
follower, with ``u_hold="ramp"``, under the ramp ``u_k + slope (t - t_k)``
that the sampled design's ramp hold sends with each ``u_k``.
"""

from __future__ import annotations

import numpy as np

from refmrac_ros.core import kernels
from refmrac_ros.core.disturbance import InputDisturbance, MeasurementNoise
from refmrac_ros.core.lti import U_HOLDS, StateSpace, ramp, zoh
from refmrac_ros.core.reference import Reference
from refmrac_ros.errors import DimensionError
from refmrac_ros.validators import choice


def _initial_state(x0, n: int, name: str) -> np.ndarray:
    x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(-1).copy()
    if x.shape != (n,):
        raise DimensionError(name, f"must have {n} entries, got {x.size}")
    return x


#: Samples of noise and disturbance computed at a time by a stepping node.
CHUNK = 1024


class Plant:
    """The follower ``dx/dt = A x + b (u + d)``, ``y = c x`` (eq. (1.1)) at sample period ``h``.

    Parameters
    ----------
    model : StateSpace
    h : float
        Sample period (s).
    x0 : array_like, shape (n,), optional
    changes : sequence of PlantChange
        Scheduled changes of the model (in time order).
    noise : MeasurementNoise, optional
        Noise on the measured output :meth:`measured_output`.
    disturbance : InputDisturbance, optional
        ``d(t)`` added to the input over each period.
    C_0 : array_like, shape (n_0, n), optional
        Partial-state sensors ``y_0 = C_0 x`` (:meth:`partial_state`; Section 5); none by default.
    u_hold : {"zoh", "ramp"}
        How ``u`` acts over each period: held (the default), or the ramp ``u + slope (t - t_k)``
        (:meth:`advance` then takes the slope).
    """

    def __init__(self, model: StateSpace, h: float, x0=None, changes=(), noise: MeasurementNoise | None = None,
                 disturbance: InputDisturbance | None = None, C_0=None, u_hold: str = "zoh") -> None:
        self.model = model
        self.h = h
        self.u_hold = choice(u_hold, "u_hold", U_HOLDS)
        self.ramp = self.u_hold == "ramp"
        self.x = _initial_state(x0, model.n, "plant.x0")
        self.C_0 = _sensors(C_0, model.n, "plant.C_0")
        self._tmp = np.empty(model.n)       # the step kernel's scratch
        self.k = 0
        self.segments = [(0,) + self._discrete(model)]   # (first sample, Phi, Gamma, c, model, Gamma_1)
        for ch in changes:
            k_at = ch.index(h)
            if k_at <= self.segments[-1][0]:
                raise DimensionError("plant.changes", f"change at {ch.at:g} s falls on the same sample as the one before")
            self.segments.append((k_at,) + self._discrete(ch.model))
        self._seg = 0
        _, self.Phi, self.Gam, self.c, _, self.Gam1 = self.segments[0]
        self.noise = noise or MeasurementNoise()
        self.disturbance = disturbance or InputDisturbance()
        # Fixed for the plant's life: decided once, not per sample.
        self._noisy = self.noise.active
        self._disturbed = self.disturbance.active
        self._chunk_k0: int | None = None
        self._n = self._d = np.zeros(0)

    def _discrete(self, model: StateSpace) -> tuple:
        """``(Phi, Gamma, c, model, Gamma_1)``: ``Gamma_1`` the response to a rise of 1 over the period (zero: ZOH)."""
        if self.ramp:
            Phi, G, G1 = ramp(model.A, model.b.reshape(-1, 1), self.h)
        else:
            Phi, G = model.discretize(self.h)
            G1 = np.zeros_like(G)
        return (Phi, np.ascontiguousarray(G[:, 0]), np.ascontiguousarray(model.c), model,
                np.ascontiguousarray(G1[:, 0]))

    @property
    def current_segment(self) -> int:
        """0 for the initial model, i for the model of the i-th scheduled change."""
        return self._seg

    def sync_model(self) -> None:
        """Switch to the model in force at sample ``k``."""
        while self._seg + 1 < len(self.segments) and self.k >= self.segments[self._seg + 1][0]:
            self._seg += 1
            _, self.Phi, self.Gam, self.c, _, self.Gam1 = self.segments[self._seg]

    def _conditions(self) -> tuple[float, float]:
        """``(n_k, d_k)`` of this sample, computed in chunks of :data:`CHUNK` samples."""
        k = self.k
        if self._chunk_k0 is None or not self._chunk_k0 <= k < self._chunk_k0 + CHUNK:
            self._chunk_k0 = k
            self._n = self.noise.sequence(k, CHUNK)
            self._d = self.disturbance.sequence(self.h, k, CHUNK)
        i = k - self._chunk_k0
        return float(self._n[i]), float(self._d[i])

    @property
    def t(self) -> float:
        """Time of the current sample (s)."""
        return self.k * self.h

    def output(self) -> float:
        """``y = c x`` at the current sample (the true output)."""
        return kernels.lti_output(self.x, self.c)

    def partial_state(self) -> np.ndarray:
        """``y_0 = C_0 x`` at the current sample, shape (n_0,) (the partial-state sensors, noise-free)."""
        return self.C_0 @ self.x

    def measured_output(self) -> float:
        """``y + n`` at the current sample: what the follower's sensor reports."""
        y = kernels.lti_output(self.x, self.c)
        if self._noisy:
            y = y + self._conditions()[0]
        return y

    def input_disturbance(self) -> float:
        """``d`` over the current period (0 without a disturbance)."""
        return self._conditions()[1] if self._disturbed else 0.0

    def warm_up(self) -> None:
        """Compile (or load) the step kernels, and draw the first noise chunk, without changing the state."""
        kernels.lti_output(self.x, self.c)
        kernels.lti_advance_ramp(self.x.copy(), self.Phi, self.Gam, self.Gam1, 0.0, 0.0, self._tmp)
        if self._noisy or self._disturbed:
            self._conditions()

    def advance(self, u: float, slope: float = 0.0) -> None:
        """Apply ``u`` (plus the input disturbance) over one period and move to the next sample.

        ``slope`` (units of ``u`` per s): with ``u_hold="ramp"`` the input is ``u + slope (t - t_k)``;
        a held plant takes only 0.
        """
        u = float(u)
        if self._disturbed:
            u = u + self._conditions()[1]
        if slope != 0.0 and not self.ramp:
            raise ValueError("a plant with u_hold zoh holds u: it cannot apply a slope")
        kernels.lti_advance_ramp(self.x, self.Phi, self.Gam, self.Gam1, u, float(slope) * self.h, self._tmp)
        self.k += 1
        if len(self.segments) > 1:
            self.sync_model()


class Leader(Plant):
    """The leader ``(A_m, b_m, c_m)`` with its loop ``u_m = k_1m^T x_m + v_m`` (eq. (6.5)).

    Parameters
    ----------
    model : StateSpace
        Open-loop leader model.
    k_1m : array_like, shape (n_m,)
    reference : Reference
        ``v_m(t)``.
    h : float
    x0 : array_like, optional
    noise : MeasurementNoise, optional
        Noise on the published ``y_m`` (the leader's own loop uses ``x_m`` and is unaffected).
    C_m0 : array_like, shape (n_m0, n_m), optional
        The leader's partial state ``y_m0 = C_m0 x_m`` (the ``ps_ym0`` scheme; :meth:`partial_state`).
    """

    def __init__(self, model: StateSpace, k_1m, reference: Reference, h: float, x0=None,
                 noise: MeasurementNoise | None = None, C_m0=None) -> None:
        super().__init__(model, h, x0, noise=noise)
        self.C_0 = _sensors(C_m0, model.n, "leader.C_m0")     # partial_state() gives y_m0
        self.k_1m = np.asarray(k_1m, dtype=float).reshape(-1).copy()
        if self.k_1m.shape != (model.n,):
            raise DimensionError("leader.k_1m", f"must have {model.n} entries, got {self.k_1m.size}")
        self.reference = reference

    @property
    def C_m0(self) -> np.ndarray:
        """The leader's partial-state sensors ``y_m0 = C_m0 x_m``, shape (n_m0, n_m) (the plant's ``C_0`` slot)."""
        return self.C_0

    def warm_up(self) -> None:
        """Compile (or load) the step kernels, the leader's own loop included."""
        super().warm_up()
        kernels.leader_input(self.x, self.k_1m, 0.0)

    def sample(self) -> tuple[float, float, float]:
        """``(v_m, y_m, u_m)`` at the current sample (``x_m`` is :attr:`x`; ``y_m`` as measured)."""
        v = self.reference.at(self.t)
        return v, self.measured_output(), kernels.leader_input(self.x, self.k_1m, v)

    def step(self) -> tuple[float, float, np.ndarray]:
        """Sample, then advance: returns ``(y_m, u_m, x_m)`` of this sample (``y_m`` as measured)."""
        _, y_m, u_m = self.sample()
        x_m = self.x.copy()
        self.advance(u_m)
        return y_m, u_m, x_m


def _sensors(C, n: int, name: str) -> np.ndarray:
    """A sensor matrix of shape (rows, n), C-contiguous float (shape (0, n) for none)."""
    if C is None:
        return np.zeros((0, n))
    C = np.ascontiguousarray(np.atleast_2d(np.asarray(C, dtype=float)))
    if C.ndim != 2 or C.shape[1] != n:
        raise DimensionError(name, f"must have n = {n} columns, got shape {C.shape}")
    return C


def leader_peak(model: StateSpace, k_1m, reference: Reference, x0, h: float, steps: int) -> float:
    """``max_k |y_m(t_k)|`` over ``steps`` samples of the leader with its loop, without noise (the run's samples)."""
    Phi, Gam = zoh(model.A, model.b.reshape(-1, 1), h)
    k = np.asarray(k_1m, dtype=float).reshape(-1)
    v = np.asarray(reference(np.arange(steps) * h), dtype=float).reshape(-1)
    return float(kernels.output_peak(np.ascontiguousarray(Phi + Gam @ k[None, :]), np.ascontiguousarray(Gam[:, 0]),
                                     np.ascontiguousarray(model.c), np.array(x0, dtype=float), v, np.empty(model.n)))
