"""Safe wrapper of the adaptive controller for samples from the outside world.

The paper's laws assume clean signals.  :class:`SupervisedController` keeps
the controller's state finite whatever arrives: a sample that is not finite
or is absurdly large (or an input that is stale) is not fed to the filters;
its last good value is held instead, the adaptive laws freeze for that
sample so ``theta`` and ``rho`` are never corrupted, and the output is the
last good ``u`` (or a configured safe value).  Every event is counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from refmrac_ros.core.controller import AdaptiveController
from refmrac_ros.core.kernels import N_FIT

#: Default bound on the magnitude of any input sample.
MAX_ABS_INPUT = 1e6


@dataclass
class Counters:
    """Event counts reported on the diagnostics topic."""

    samples: int = 0
    rejected: int = 0      # input samples not finite or beyond the bound
    stale: int = 0         # steps taken with an input older than allowed
    frozen: int = 0        # steps with the adaptive laws frozen
    safe_output: int = 0   # steps whose output was the held / safe value
    nonfinite_u: int = 0   # computed outputs that were not finite (discarded)
    reasons: dict = field(default_factory=dict)

    def note(self, reason: str) -> None:
        """Count one more sample rejected for ``reason``."""
        self.reasons[reason] = self.reasons.get(reason, 0) + 1


class SupervisedController:
    """An :class:`AdaptiveController` that never outputs a non-finite ``u``.

    Parameters
    ----------
    ctrl : AdaptiveController
    u_safe : float or None
        Output while inputs are invalid or stale; ``None`` holds the last good ``u``.
    max_abs : float
        Input samples larger than this in magnitude are rejected.
    """

    def __init__(self, ctrl: AdaptiveController, u_safe: float | None = None, max_abs: float = MAX_ABS_INPUT) -> None:
        self.ctrl = ctrl
        self.u_safe = u_safe
        self.max_abs = max_abs
        self.counters = Counters()
        self.last_good = ctrl.meas.copy()
        self.u_last = 0.0
        self.ok = True
        self.last_reason = ""

    def _valid(self, v) -> bool:
        if isinstance(v, float):
            return abs(v) <= self.max_abs  # False for NaN as well
        arr = np.asarray(v, dtype=float)
        return bool(np.all(np.abs(arr) <= self.max_abs))

    def step(self, y: float, y_m: float, u_m: float, x=None, x_m=None, stale: str = "", y_0=None,
             y_m0=None) -> float:
        """One sample; returns the control to apply (always finite).

        ``stale`` names an input that is too old ("" when all are fresh).
        """
        c = self.ctrl
        n = c.n
        o = 3 + n + c.n_m
        meas = c.meas
        reason = stale
        for name, value, sl in (("u_m", u_m, slice(0, 1)), ("y", y, slice(1, 2)), ("y_m", y_m, slice(2, 3)),
                                ("x", x, slice(3, 3 + n)), ("x_m", x_m, slice(3 + n, o)),
                                ("y_0", y_0, slice(o, o + c.n_0)), ("y_m0", y_m0, slice(o + c.n_0, None))):
            if value is None:
                continue
            if self._valid(value):
                meas[sl] = value
            else:
                meas[sl] = self.last_good[sl]
                self.counters.rejected += 1
                reason = reason or f"{name} not finite or beyond {self.max_abs:g}"
        if stale:
            self.counters.stale += 1
        ok = not reason
        self.counters.samples += 1
        if ok:
            self.last_good[:] = meas
            snap = (c.theta.copy(), c.rho.copy(), c.z.copy(), c.s_prev.copy(), c.P.copy(), c.kf[:N_FIT].copy())
            u = c.step_raw(meas, adapt=True)
            if math.isfinite(u) and np.all(np.isfinite(c.theta)) and math.isfinite(c.rho[0]):
                self.u_last = u
            else:
                c.theta[:], c.rho[:], c.z[:], c.s_prev[:], c.P[:], c.kf[:N_FIT] = snap   # kf's values after N_FIT are fixed
                c.k -= 1
                self.counters.nonfinite_u += 1
                reason = "computed u not finite"
                ok = False
        if not ok:
            u = self.u_last if self.u_safe is None else self.u_safe
            c.step_raw(meas, adapt=False, override=u)
            self.counters.frozen += 1
            self.counters.safe_output += 1
            self.counters.note(reason)
        self.ok = ok
        self.last_reason = reason
        return float(u)
