"""One run of a sweep: its scenario (the base with run ``i``'s values), simulated offline, as a table row.

Run ``i``'s random numbers come from ``SeedSequence(seed, spawn_key=(i,))``
only, never from the worker that runs it, so a run gives the same row in
any process, engine or order. A case that breaks an assumption is a
``refused`` row with the reason (never drawn again); one whose signals
leave every bound a ``diverged`` row; one that ends without tracking (its
error over the last window above :data:`UNSTABLE_FACTOR` max |y_m|) an
``unstable`` row; one that raises a ``failed`` row.
"""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from refmrac_ros.config import scenario_from_dict
from refmrac_ros.core.lti import poly_from_roots
from refmrac_ros.core.random_models import damped_roots, random_stable_roots
from refmrac_ros.core.simulate import SimResult, simulate
from refmrac_ros.errors import RefmracError
from refmrac_ros.report.metrics import tracking_metrics
from refmrac_ros.sweep.spec import METRICS, SweepSpec, Variation, _get, set_path

#: A run whose |e| exceeds this many times max |y_m| anywhere has diverged.
DIVERGED_FACTOR = 1e6
#: A run whose max |e| over the last window exceeds this many times max |y_m| is ``unstable``: at the end its
#: error is larger than the leader's whole output, so the follower is not tracking (it may blow up later).
UNSTABLE_FACTOR = 1.0
#: Row statuses.
STATUSES = ("ok", "refused", "diverged", "unstable", "failed")


@dataclass
class Case:
    """Run ``run`` of a sweep: its scenario mapping and the values drawn for it (``{column: value}``)."""

    run: int
    seed: int
    raw: dict
    values: dict
    refused: str = ""


def run_seed(spec: SweepSpec, run: int) -> np.random.SeedSequence:
    """Run ``run``'s seed: the sweep seed's child number ``run`` (as ``SeedSequence(seed).spawn`` gives it);
    of a ``paired`` sweep, child number ``run % runs`` (the same draws at every grid point).
    """
    return np.random.SeedSequence(spec.seed, spawn_key=(run % spec.runs_per_point if spec.paired else run,))


def _grid_values(spec: SweepSpec, point: int) -> list:
    out = []
    for g in reversed(spec.grids):            # the last grid varies fastest
        point, j = divmod(point, len(g.args))  # type: ignore[arg-type]
        out.append(g.args[j])                  # type: ignore[index]
    return out[::-1]


def _perturbed(value, factor):
    if isinstance(value, list):
        return [_perturbed(v, factor) for v in value]
    return float(value) * factor()


def _random_leader(rng: np.random.Generator, args: dict, raw: dict, base_lambda_e_root: float) -> tuple[dict, str]:
    lo, hi = args["order"]
    n = int(rng.integers(lo, hi + 1))
    r_lo, r_hi = args["relative_degree"]
    if r_lo > n:               # no model of this order has such a relative degree
        return {"v.leader.order": n, "v.leader.relative_degree": None}, \
            f"leader: no relative degree from {r_lo} to {r_hi} fits order {n}"
    rd = int(rng.integers(r_lo, min(r_hi, n) + 1))
    values = {"v.leader.order": n, "v.leader.relative_degree": rd}
    p_lo, p_hi = args["poles"]
    z_lo, z_hi = args["zeros"]
    poles = random_stable_roots(rng, n, lo=-p_hi, hi=-p_lo) if "damping" not in args else \
        damped_roots(rng, n, args["damping"], (-p_hi, -p_lo))
    zeros = random_stable_roots(rng, n - rd, lo=-z_hi, hi=-z_lo)
    g_lo, g_hi = args["gain"]
    gain = float(rng.choice([-1.0, 1.0]) * rng.uniform(g_lo, g_hi))
    P = poly_from_roots(poles)
    Z = poly_from_roots(zeros) if zeros else np.ones(1)
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1] = -P[::-1][:-1]
    c = np.zeros(n)
    c[:len(Z)] = gain * Z[::-1]
    b = np.zeros(n)
    b[-1] = 1.0
    # A companion matrix's norm grows as the poles' product: balance it (a diagonal similarity), so that
    # the relative-degree test on the Markov parameters c A^i b stays well posed up to order 12.
    A, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    b, c = b / scale, c * scale
    values["v.leader.slowest_pole"] = float(max(np.real(poles)))
    if "damping" in args:
        values["v.leader.least_damping"] = float(min(-np.real(p) / abs(p) for p in poles))
    ld = raw["leader"]
    for key in ("model", "A", "b", "c", "x0"):
        ld.pop(key, None)
    ld.update(A=A.tolist(), b=b.tolist(), c=c.tolist(), k_1m=[0.0] * n)   # stable: no loop of its own
    if "Lambda_e" in raw["controller"]:     # the y_m schemes' observer of the leader: degree n_m - 1
        raw["controller"]["Lambda_e"] = {"roots": [base_lambda_e_root] * (n - 1)} if n > 1 else [1.0]
    return values, ""


def _plain_copy(v):
    """A copy of parsed YAML data (dicts and lists of scalars): ``copy.deepcopy`` in a tenth of its time."""
    if isinstance(v, dict):
        return {k: _plain_copy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_plain_copy(x) for x in v]
    return v


@functools.lru_cache(maxsize=16)
def _slowest_root(lam: tuple) -> float:
    return float(np.min(np.real(np.roots(lam)))) if len(lam) > 1 else -2.0


def case(spec: SweepSpec, run: int) -> Case:
    """The scenario mapping of run ``run`` (``0 <= run < spec.total``) and its drawn values."""
    ss = run_seed(spec, run)
    rng = np.random.default_rng(ss)
    raw = _plain_copy(spec.base_raw)
    raw["name"] = f"{spec.name}-{run}"[:64]
    values: dict = {}
    refused = ""
    grid = iter(_grid_values(spec, run // spec.runs_per_point))
    lam = spec.base.Lambda_e
    lam_root = _slowest_root(tuple(lam.tolist())) if lam is not None else -2.0
    for v in spec.variations:
        col = f"v.{v.path}"
        if v.kind == "grid":
            value = next(grid)
            set_path(raw, v.path, copy.deepcopy(value))
            values[col] = value
        elif v.kind in ("uniform", "log_uniform", "normal"):
            a, b = v.args  # type: ignore[misc]
            x = float(rng.uniform(a, b) if v.kind == "uniform" else
                      math.exp(rng.uniform(math.log(a), math.log(b))) if v.kind == "log_uniform" else rng.normal(a, b))
            set_path(raw, v.path, x)
            values[col] = x
        elif v.kind == "seed":
            x = int(rng.integers(0, 2**31 - 1))
            set_path(raw, v.path, x)
            values[col] = x
        elif v.kind == "relative":
            values[col] = _relative(spec, raw, v, rng)
        elif v.kind == "random":
            drawn, why = _random_leader(rng, v.args, raw, lam_root)  # type: ignore[arg-type]
            values.update(drawn)
            refused = refused or why
    return Case(run, int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1)), raw, values, refused)


def _relative(spec: SweepSpec, raw: dict, v: Variation, rng: np.random.Generator) -> float:
    """Perturb every entry of ``v.path`` by a random relative factor; returns the largest |factor - 1|
    (with a ``log_uniform`` magnitude: the run's magnitude).
    """
    how, r = v.args  # type: ignore[misc]
    worst = [0.0]
    if how == "log_uniform":      # this run's magnitude, then uniform within it
        r = math.exp(rng.uniform(math.log(r[0]), math.log(r[1])))
        how = "uniform"
        magnitude = r

    def factor() -> float:
        f = 1.0 + (rng.uniform(-r, r) if how == "uniform" else rng.normal(0.0, r))
        worst[0] = max(worst[0], abs(f - 1.0))
        return f

    current, _ = _get(raw, v.path)
    if isinstance(current, dict):      # theta0: {nominal_scale: s} or {nominal_of: ..., scale: s}: a scale per entry
        key = "scale" if "nominal_of" in current else "nominal_scale"
        s = float(current.get(key, 1.0)) if not isinstance(current.get(key), list) else 1.0
        scales = [s * factor() for _ in range(spec.base.theta0.size)]
        set_path(raw, v.path, {"nominal_of": current["nominal_of"], "scale": scales} if key == "scale"
                 else {"nominal_scale": scales})
    else:
        set_path(raw, v.path, _perturbed(current, factor))
    return magnitude if v.args[0] == "log_uniform" else worst[0]  # type: ignore[index]


def _metrics(r: SimResult) -> dict:
    t, e = r.t, r.e
    finite = np.isfinite(e)
    y_m_peak = float(np.max(np.abs(r.y_m))) if r.y_m.size else float("nan")
    if not np.all(finite):
        first = int(np.argmin(finite))
        e, t = e[:first], t[:first]
    m = tracking_metrics(t, e) if e.size else {}
    out = {k: float(m.get(k, float("nan"))) for k in ("max_abs_e", "max_abs_e_first_window",
                                                        "max_abs_e_last_window", "rms_e", "settling_time_1e-3",
                                                        "settling_time_1e-4")}
    out["y_m_peak"] = y_m_peak
    out["e_last_relative"] = out["max_abs_e_last_window"] / y_m_peak if y_m_peak > 0 else float("nan")
    out["theta_final_norm"] = float(np.linalg.norm(r.theta[-1])) if np.all(np.isfinite(r.theta[-1])) else float("nan")
    out["rho_final"] = float(r.rho[-1])
    return out


def run_case(spec: SweepSpec, run: int, trajectories: bool = False) -> tuple[dict, SimResult | None]:
    """The row of run ``run`` (and, with ``trajectories``, its simulation)."""
    c = case(spec, run)
    row: dict = {"run": run, "seed": c.seed, "status": "ok", "reason": "", "success": False}
    row.update(c.values)
    nan = dict.fromkeys(METRICS, float("nan"))
    if c.refused:
        return row | nan | {"status": "refused", "reason": c.refused}, None
    try:
        sc = scenario_from_dict(c.raw)
    except RefmracError as exc:
        return row | nan | {"status": "refused", "reason": str(exc)[:500]}, None
    try:
        with np.errstate(all="ignore"):
            r = simulate(sc.make_leader(), sc.make_plant(), sc.parsed_controller(), sc.steps)
            m = _metrics(r)
    except Exception as exc:  # a run never stops the sweep: it is a failed row
        return row | nan | {"status": "failed", "reason": f"{exc.__class__.__name__}: {exc}"[:500]}, None
    row.update(m)
    bound = DIVERGED_FACTOR * max(m["y_m_peak"], 1e-12)
    if not (np.all(np.isfinite(r.u)) and np.all(np.isfinite(r.e))):
        k = int(np.argmin(np.isfinite(r.u) & np.isfinite(r.e)))
        row.update(status="diverged", reason=f"non-finite signals from t = {r.t[k]:g} s")
    elif m["max_abs_e"] > bound:
        row.update(status="diverged", reason=f"|e| reached {m['max_abs_e']:.3g}, beyond {DIVERGED_FACTOR:g} max |y_m|")
    elif not m["max_abs_e_last_window"] <= UNSTABLE_FACTOR * m["y_m_peak"]:
        row.update(status="unstable", reason=f"max |e| over the last window {m['max_abs_e_last_window']:.3g}, beyond "
                                             f"{UNSTABLE_FACTOR:g} max |y_m| = {m['y_m_peak']:.3g}")
    else:
        row["success"] = bool(spec.success.holds(m[spec.success.metric]))
    return row, (r if trajectories else None)
