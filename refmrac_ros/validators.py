"""The validators every parser uses: numbers, arrays, mappings, closed vocabularies, booleans.

A leaf module (it imports only :mod:`refmrac_ros.errors` and numpy), so the
core's parsers of reference inputs and disturbances, the scenario config and
the node parameters all check input the same way and word their one-line
errors the same way: ``<field>: <reason>``.
"""

from __future__ import annotations

import math
import re

import numpy as np

from refmrac_ros.errors import ConfigError

#: Limits that keep a run sane on one machine: the largest magnitude of any number in a
#: configuration, and the largest model order.
MAX_ABS = 1e9
MAX_ORDER = 20
#: Sample rate (Hz) and duration (s) limits of a run.
MAX_RATE = 100_000.0
#: Samples of one run (rate x duration): 10 million, e.g. 100 s at 100 kHz or 28 h at 100 Hz.
MAX_STEPS = 10_000_000
#: Wall mode runs in real time; above this rate the nodes cannot keep up on these machines (1 kHz is tested).
MAX_WALL_RATE = 2_000.0
#: Samples of the controller's trailing metrics window (metrics_window x rate).
MAX_WINDOW_SAMPLES = 1_000_000
MAX_DURATION = 1e6


def show(value) -> str:
    """``value`` for an error message: its type and at most 40 characters of its repr."""
    text = repr(value)
    return f"{type(value).__name__} {text[:40]}{'...' if len(text) > 40 else ''}"



def check_keys(value, path: str, allowed: dict[str, bool]) -> dict:
    """``value`` must be a mapping with the required keys and no unknown ones."""
    if not isinstance(value, dict):
        raise ConfigError(path or "config", f"must be a mapping, got {type(value).__name__}")
    for k in value:
        if not isinstance(k, str):
            raise ConfigError(path or "config", f"keys must be strings, got {k!r:.40}")
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        raise ConfigError(join(path, unknown[0]), f"unknown key; expected one of {', '.join(allowed)}")
    for k, required in allowed.items():
        if required and k not in value:
            raise ConfigError(join(path, k), "missing required key")
    return value


def join(path: str, key: str) -> str:
    """``path.key`` (``key`` alone at the top level)."""
    return f"{path}.{key}" if path else key


def number(value, path: str, *, positive: bool = False, lo: float | None = None, hi: float | None = None) -> float:
    """A finite real number, optionally positive and within ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(path, f"must be a number, got {show(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(path, f"must be finite, got {v}")
    limit = MAX_ABS if hi is None else max(MAX_ABS, hi)   # a field may allow more (e.g. a prior scale)
    if abs(v) > limit:
        raise ConfigError(path, f"magnitude {v:g} is beyond {limit:g}")
    if positive and v <= 0:
        raise ConfigError(path, f"must be positive, got {v:g}")
    if lo is not None and v < lo:
        raise ConfigError(path, f"must be at least {lo:g}, got {v:g}")
    if hi is not None and v > hi:
        raise ConfigError(path, f"must be at most {hi:g}, got {v:g}")
    return v


def _plain_finite(values: list) -> np.ndarray | None:
    """``values`` as floats when every one is an int or float (never bool) of magnitude at most MAX_ABS, else None."""
    if not all(type(v) is float or type(v) is int for v in values):
        return None
    try:
        a = np.array(values, dtype=float)
    except OverflowError:
        return None
    return a if bool(np.all(np.abs(a) <= MAX_ABS)) else None     # NaN and inf fail the comparison


def array(value, path: str, ndim: int) -> np.ndarray:
    """A finite 1-D or 2-D array of numbers from nested lists."""
    if ndim == 1:
        if not isinstance(value, list) or not value:
            raise ConfigError(path, f"must be a non-empty list of numbers, got {show(value)}")
        if len(value) > 4 * MAX_ORDER:
            raise ConfigError(path, f"has {len(value)} entries, more than {4 * MAX_ORDER}")
        fast = _plain_finite(value)          # the usual case, without an error path per entry
        if fast is not None:
            return fast
        return np.array([number(v, f"{path}[{i}]") for i, v in enumerate(value)])
    if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
        raise ConfigError(path, f"must be a list of rows (a matrix), got {show(value)}")
    rows = [array(r, f"{path}[{i}]", 1) for i, r in enumerate(value)]
    if len({r.size for r in rows}) != 1:
        raise ConfigError(path, "rows have different lengths")
    return np.vstack(rows)


def choice(value, path: str, options) -> str:
    """One of ``options`` (a closed vocabulary such as ``hold`` or ``design``)."""
    if not isinstance(value, str) or value not in options:
        raise ConfigError(path, f"must be one of {', '.join(options)}, got {show(value)}")
    return value


def boolean(value, path: str) -> bool:
    """A YAML/ROS bool (never a number or a string)."""
    if not isinstance(value, bool):
        raise ConfigError(path, f"must be a bool (true or false), got {show(value)}")
    return value


def integer(value, path: str, lo: int, hi: int, hi_text: str | None = None) -> int:
    """An integer (never a bool or a float) in ``[lo, hi]``; ``hi_text`` words the bound in the message."""
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(path, f"must be an integer from {lo} to {hi_text or hi}, got {value!r:.40}")
    return value


#: A run id: what ``refmrac-run`` draws (12 hex digits) or any other of at most 64 such characters.
RUN_ID_RE = re.compile(r"[A-Za-z0-9_-]{0,64}")


def run_id_of(p: dict) -> str:
    """The ``run_id`` node parameter: letters, digits, ``_`` and ``-``, at most 64 (empty for a node run alone)."""
    v = p.get("run_id", "")
    if not isinstance(v, str) or not RUN_ID_RE.fullmatch(v):
        raise ConfigError("run_id", f"must be up to 64 letters, digits, '_' or '-', got {show(v)}")
    return v
