"""Reference inputs ``v_m(t)`` of the leader, built from a safe description.

A description is plain data (as read from YAML), never code:

* a number, or ``{constant: c}``
* ``{sine: {amplitude: A, frequency: w, phase: p}}`` (``w`` in rad/s, ``p`` in rad)
* ``{step: {time: t0, value: v, initial: v0}}``
* ``{sum: [description, ...]}``
* ``{preset: fig1}`` .. ``fig4``, the inputs of Section 6.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from refmrac_ros.errors import ConfigError
from refmrac_ros.validators import check_keys, number

#: Section 6: Figures 1-4.
PRESETS = {
    "fig1": {"constant": 300.0},
    "fig2": {"sine": {"amplitude": 300.0, "frequency": 0.3}},
    "fig3": {"sum": [{"sine": {"amplitude": 300.0, "frequency": 0.3}},
                     {"sine": {"amplitude": 250.0, "frequency": 0.5}}]},
    "fig4": {"sum": [{"sine": {"amplitude": 300.0, "frequency": 0.3}},
                     {"sine": {"amplitude": 250.0, "frequency": 0.5}},
                     {"sine": {"amplitude": 200.0, "frequency": 0.7}}]},
}
#: Largest magnitude accepted for any number in a description.


@dataclass(frozen=True)
class Reference:
    """A parsed reference input; call it with a time array (s)."""

    kind: str
    params: tuple
    terms: tuple = ()

    def __call__(self, t) -> np.ndarray:
        """Value at the times ``t`` (s), same shape as ``t``."""
        t = np.asarray(t, dtype=float)
        if self.kind == "constant":
            return np.full_like(t, self.params[0])
        if self.kind == "sine":
            a, w, p = self.params
            return a * np.sin(w * t + p)
        if self.kind == "step":
            t0, v, v0 = self.params
            return np.where(t >= t0, v, v0)
        out = np.zeros_like(t)
        for term in self.terms:
            out = out + term(t)
        return out

    def at(self, t: float) -> float:
        """Value at one time, identical to the array evaluation."""
        return float(self(np.array([t]))[0])


def parse_reference(desc, field: str = "leader.reference", depth: int = 0) -> Reference:
    """Build a :class:`Reference` from a description, or raise :class:`ConfigError`."""
    if depth > 8:
        raise ConfigError(field, "nested too deeply (more than 8 levels)")
    if isinstance(desc, (int, float)) and not isinstance(desc, bool):
        return Reference("constant", (number(desc, field),))
    if not isinstance(desc, dict) or len(desc) != 1:
        raise ConfigError(field, "must be a number or a mapping with exactly one of constant, sine, step, sum, preset")
    (kind, body), = desc.items()
    sub = f"{field}.{kind}"
    if kind == "constant":
        return Reference("constant", (number(body, sub),))
    if kind == "sine":
        m = check_keys(body, sub, {"amplitude": True, "frequency": True, "phase": False})
        return Reference("sine", (number(m["amplitude"], f"{sub}.amplitude"),
                                  number(m["frequency"], f"{sub}.frequency"),
                                  number(m.get("phase", 0.0), f"{sub}.phase")))
    if kind == "step":
        m = check_keys(body, sub, {"time": True, "value": True, "initial": False})
        return Reference("step", (number(m["time"], f"{sub}.time"), number(m["value"], f"{sub}.value"),
                                  number(m.get("initial", 0.0), f"{sub}.initial")))
    if kind == "sum":
        if not isinstance(body, list) or not body or len(body) > 64:
            raise ConfigError(sub, "must be a list of 1 to 64 descriptions")
        terms = tuple(parse_reference(d, f"{sub}[{i}]", depth + 1) for i, d in enumerate(body))
        return Reference("sum", (), terms)
    if kind == "preset":
        if not isinstance(body, str) or body not in PRESETS:
            raise ConfigError(sub, f"unknown preset {body!r:.40}; choose one of {', '.join(PRESETS)}")
        return parse_reference(PRESETS[body], sub, depth + 1)
    raise ConfigError(sub, "unknown reference kind; use constant, sine, step, sum or preset")
