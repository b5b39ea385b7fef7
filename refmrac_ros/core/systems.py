"""Leader and follower systems stepped once per sample.

Both integrate their models exactly under a zero-order hold of their input
(the leader's ``u_m`` is held by its own sampled LQR loop, eq. (6.5)).
"""

from __future__ import annotations

import numpy as np

from refmrac_ros.core import kernels
from refmrac_ros.core.lti import StateSpace
from refmrac_ros.core.reference import Reference
from refmrac_ros.errors import DimensionError


def _initial_state(x0, n: int, name: str) -> np.ndarray:
    x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(-1).copy()
    if x.shape != (n,):
        raise DimensionError(name, f"must have {n} entries, got {x.size}")
    return x


class Plant:
    """The follower ``dx/dt = A x + b u``, ``y = c x`` (eq. (1.1)) at sample period ``h``.

    Parameters
    ----------
    model : StateSpace
    h : float
        Sample period (s).
    x0 : array_like, shape (n,), optional
    """

    def __init__(self, model: StateSpace, h: float, x0=None) -> None:
        self.model = model
        self.h = h
        self.Phi, G = model.discretize(h)
        self.Gam = np.ascontiguousarray(G[:, 0])
        self.c = np.ascontiguousarray(model.c)
        self.x = _initial_state(x0, model.n, "plant.x0")
        self.k = 0

    @property
    def t(self) -> float:
        return self.k * self.h

    def output(self) -> float:
        """``y = c x`` at the current sample."""
        return kernels.lti_output(self.x, self.c)

    def warm_up(self) -> None:
        """Compile (or load) the step kernels without changing the state."""
        kernels.lti_output(self.x, self.c)
        kernels.lti_advance(self.x.copy(), self.Phi, self.Gam, 0.0)

    def advance(self, u: float) -> None:
        """Hold ``u`` over one period and move to the next sample."""
        kernels.lti_advance(self.x, self.Phi, self.Gam, float(u))
        self.k += 1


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
    """

    def __init__(self, model: StateSpace, k_1m, reference: Reference, h: float, x0=None) -> None:
        super().__init__(model, h, x0)
        self.k_1m = np.asarray(k_1m, dtype=float).reshape(-1).copy()
        if self.k_1m.shape != (model.n,):
            raise DimensionError("leader.k_1m", f"must have {model.n} entries, got {self.k_1m.size}")
        self.reference = reference

    def warm_up(self) -> None:
        super().warm_up()
        kernels.leader_input(self.x, self.k_1m, 0.0)

    def sample(self) -> tuple[float, float, float]:
        """``(v_m, y_m, u_m)`` at the current sample (``x_m`` is :attr:`x`)."""
        v = self.reference.at(self.t)
        return v, self.output(), kernels.leader_input(self.x, self.k_1m, v)

    def step(self) -> tuple[float, float, np.ndarray]:
        """Sample, then advance: returns ``(y_m, u_m, x_m)`` of this sample."""
        _, y_m, u_m = self.sample()
        x_m = self.x.copy()
        self.advance(u_m)
        return y_m, u_m, x_m
