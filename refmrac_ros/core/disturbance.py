"""Real-world conditions for the follower: sensor noise, input disturbances, plant changes.

All three are sample sequences that depend only on the sample index ``k``,
the sample period ``h`` and a seed, so the offline simulator and the
follower node produce exactly the same values:

* :class:`MeasurementNoise` -- white Gaussian noise added to the measured
  ``y`` (the plant itself is unaffected): ``y_k = c x_k + n_k``.
* :class:`InputDisturbance` -- ``d(t)`` added to the control at the plant
  input, ``dx/dt = A x + b (u + d)``, held over each period like ``u``:
  any reference description (constant, sine, step, sum) plus band-limited
  noise (white noise through ``1/(s/w_c + 1)``, exactly discretised).
* :class:`PlantChange` -- from time ``at`` on, the plant is ``(A', b', c')``
  (for example the elevator effectiveness ``b' = 0.5 b``: damage).

A description is plain data from the scenario (``plant.noise``,
``plant.input_disturbance``, ``plant.changes``); the README shows the forms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from refmrac_ros.core.lti import StateSpace
from refmrac_ros.core.reference import Reference, parse_reference
from refmrac_ros.errors import ConfigError
from refmrac_ros.validators import check_keys, number

#: Samples drawn per block of a noise sequence (blocks are seeded independently,
#: so any stretch of the sequence can be produced without the ones before it).
BLOCK = 4096
MAX_SEED = 2**63 - 1


def parse_seed(value, field: str) -> int:
    """A noise seed: an integer from 0 to 2^63 - 1."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_SEED:
        raise ConfigError(field, f"must be an integer from 0 to 2^63 - 1, got {value!r:.40}")
    return int(value)


def white_noise(seed: int, k0: int, count: int) -> np.ndarray:
    """Standard normal samples ``w_k0 .. w_(k0+count-1)`` of the sequence ``seed``.

    Block ``j`` (samples ``j*BLOCK .. (j+1)*BLOCK - 1``) comes from its own
    generator ``PCG64(SeedSequence(seed, spawn_key=(j,)))``, so the values
    do not depend on how the sequence is cut into requests.
    """
    out = np.empty(count)
    k = k0
    while k < k0 + count:
        j, i = divmod(k, BLOCK)
        block = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(j,)))).standard_normal(BLOCK)
        take = min(BLOCK - i, k0 + count - k)
        out[k - k0:k - k0 + take] = block[i:i + take]
        k += take
    return out


@dataclass(frozen=True)
class MeasurementNoise:
    """White Gaussian noise of standard deviation ``std`` on the measured output.

    Parameters
    ----------
    std : float
        Standard deviation (units of ``y``: rad for the aircraft); 0 = none.
    seed : int
    """

    std: float = 0.0
    seed: int = 0

    @property
    def active(self) -> bool:
        """True when the noise is on (``std > 0``)."""
        return self.std > 0

    def sequence(self, k0: int, count: int) -> np.ndarray:
        """``n_k`` for ``k = k0 .. k0 + count - 1``."""
        if not self.active:
            return np.zeros(count)
        return self.std * white_noise(self.seed, k0, count)


@njit(cache=True)
def _ar1(w, a, gain, d_prev, out):
    """``d_k = a d_(k-1) + gain w_k`` over a chunk (in place); returns the last ``d``."""
    for i in range(w.shape[0]):
        d_prev = a * d_prev + gain * w[i]
        out[i] = d_prev
    return d_prev


@dataclass(frozen=True)
class BandLimitedNoise:
    """Gaussian noise of standard deviation ``std`` through a first-order low-pass of bandwidth ``w_c`` (rad/s).

    Exactly sampled at period ``h``: ``d_k = a d_(k-1) + std sqrt(1 - a^2) w_k``
    with ``a = exp(-w_c h)`` and ``d_0 = std w_0`` (stationary from the start).
    """

    std: float
    bandwidth: float
    seed: int

    def sequence(self, h: float, k0: int, count: int, d_prev: float | None = None) -> np.ndarray:
        """``d_k0 .. d_(k0+count-1)``; ``d_prev`` is ``d_(k0-1)`` (else the recursion runs from 0)."""
        if k0 > 0 and d_prev is None:
            d_prev = float(self.sequence(h, 0, k0)[-1])
        w = white_noise(self.seed, k0, count)
        a = math.exp(-self.bandwidth * h)
        gain = self.std * math.sqrt(1.0 - a * a)
        out = np.empty(count)
        if count == 0:
            return out
        if k0 == 0:
            out[0] = self.std * w[0]
            _ar1(w[1:], a, gain, out[0], out[1:])
        else:
            _ar1(w, a, gain, float(d_prev if d_prev is not None else 0.0), out)
        return out


@dataclass
class InputDisturbance:
    """``d(t)`` added to the plant input: a deterministic part plus band-limited noise terms.

    :meth:`sequence` gives the values at samples ``k0 .. k0 + count - 1``;
    the node asks for consecutive chunks, the simulator for all at once,
    and both get the same numbers.
    """

    deterministic: tuple[Reference, ...] = ()
    noise: tuple[BandLimitedNoise, ...] = ()
    _state: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def active(self) -> bool:
        """True when any part of the disturbance is on."""
        return bool(self.deterministic or self.noise)

    def sequence(self, h: float, k0: int, count: int) -> np.ndarray:
        """Disturbance at samples ``k0 .. k0 + count - 1`` of period ``h`` (s), shape (count,)."""
        t = (k0 + np.arange(count)) * h
        out = np.zeros(count)
        for ref in self.deterministic:
            out = out + ref(t)
        for i, nz in enumerate(self.noise):
            # The noise is a recursion in k: continue from the last chunk when it ends at k0.
            nxt, last = self._state.get(i, (0, None))
            vals = nz.sequence(h, k0, count, last if nxt == k0 else None)
            if count:
                self._state[i] = (k0 + count, float(vals[-1]))
            out = out + vals
        return out


@dataclass(frozen=True)
class PlantChange:
    """From time ``at`` (s) on, the plant is ``model`` (a scheduled change: damage, a new flight condition)."""

    at: float
    model: StateSpace

    def index(self, h: float) -> int:
        """First sample index that uses the new plant."""
        return int(math.ceil(self.at / h - 1e-9))


# ---------------------------------------------------------------------------
# Parsing of scenario descriptions
# ---------------------------------------------------------------------------

def parse_noise(desc, field: str, peak=None) -> MeasurementNoise:
    """``{std: s, seed: k}`` or ``{relative: r, seed: k}`` -> :class:`MeasurementNoise`.

    ``relative``: the standard deviation is ``r`` times the peak of the leader's output over the run,
    ``peak()`` (called only then; a study of leaders of any size can give each the same signal-to-noise).
    """
    m = check_keys(desc, field, {"std": False, "relative": False, "seed": False})
    if ("std" in m) == ("relative" in m):
        raise ConfigError(field, "give one of std (in units of the output) or relative (to max |y_m| over the run)")
    key = "std" if "std" in m else "relative"
    v = number(m[key], f"{field}.{key}", hi=1e6)
    if v < 0:
        raise ConfigError(f"{field}.{key}", f"must not be negative, got {v:g}")
    std = v if key == "std" else v * float(peak())
    return MeasurementNoise(std, parse_seed(m.get("seed", 0), f"{field}.seed"))


def parse_input_disturbance(desc, field: str = "plant.input_disturbance", depth: int = 0) -> InputDisturbance:
    """A reference description (constant, sine, step, sum), or ``{noise: {std, bandwidth, seed}}``, or a sum of both."""
    if depth > 8:
        raise ConfigError(field, "nested too deeply (more than 8 levels)")
    if isinstance(desc, dict) and len(desc) == 1 and "noise" in desc:
        sub = f"{field}.noise"
        m = check_keys(desc["noise"], sub, {"std": True, "bandwidth": True, "seed": False})
        std = number(m["std"], f"{sub}.std")
        if std < 0:
            raise ConfigError(f"{sub}.std", f"must not be negative, got {std:g}")
        bw = number(m["bandwidth"], f"{sub}.bandwidth", positive=True)
        return InputDisturbance((), (BandLimitedNoise(std, bw, parse_seed(m.get("seed", 0), f"{sub}.seed")),))
    if isinstance(desc, dict) and len(desc) == 1 and "sum" in desc:
        body = desc["sum"]
        if not isinstance(body, list) or not body or len(body) > 64:
            raise ConfigError(f"{field}.sum", "must be a list of 1 to 64 descriptions")
        det: list[Reference] = []
        noise: list[BandLimitedNoise] = []
        for i, d in enumerate(body):
            part = parse_input_disturbance(d, f"{field}.sum[{i}]", depth + 1)
            det += part.deterministic
            noise += part.noise
        return InputDisturbance(tuple(det), tuple(noise))
    if not (isinstance(desc, (int, float)) and not isinstance(desc, bool)) and not (isinstance(desc, dict)
                                                                                  and len(desc) == 1):
        raise ConfigError(field, "must be a number or a mapping with exactly one of constant, sine, step, noise, sum")
    return InputDisturbance((parse_reference(desc, field, depth),))
