"""Study: the ramp hold on ``u`` (``controller.u_hold: ramp``) against the held sampled design.

Usage: ``scripts/bench ramp [--quick]``.  Prints Markdown tables (docs/sampled_design.md,
"The ramp hold"); every number comes from the runs made here (deterministic, offline).

The held sampled design holds ``u_k`` over each period (zero-order hold), and for a follower of
relative degree ``n* = 1`` no held input gets below the ``O(h^2)`` floor of
:func:`refmrac_ros.core.sampled.held_input_floor`.  The ramp hold sends a slope with every
``u_k`` and the follower applies ``u(t) = u_k + slope (t - t_k)``; ``u_k`` and the slope match
the mean and the first moment of the continuous control ``v = theta^T omega`` predicted over the
coming period (:func:`refmrac_ros.core.sampled.ramp_maps`).  The runs are the package's own
simulator and kernels.
"""

from __future__ import annotations

import numpy as np

from refmrac_ros.bench import ramp_reference, study_main
from refmrac_ros.bench.sampled import (
    SINE,
    TWO_SINES,
    UNLIKE,
    controller,
    floor_table,
    random_case,
    rel,
    robustness_table,
    run,
    study_scheme,
)
from refmrac_ros.core.aircraft import aircraft
from refmrac_ros.core.controller import sampled_loop_radius
from refmrac_ros.core.laws import default_law
from refmrac_ros.core.lti import StateSpace
from refmrac_ros.core.random_models import random_model
from refmrac_ros.core.reference import Reference
from refmrac_ros.core.simulate import SimResult


def ramp_run(plant: StateSpace, leader: StateSpace, rate: float, *, t_from: float = 50.0, **kw) -> float:
    """Worst ``|y - y_m|`` after ``t_from`` (at and between the samples), relative to max ``|y_m|``, of the
    study's controller (:func:`refmrac_ros.bench.sampled.run`) with the ramp hold; ``inf`` if it diverged.
    """
    r = run(plant, leader, "sampled", rate, u_hold="ramp", **kw)
    f = max(rel(r, t_from))
    return f if np.isfinite(f) and f < 1e6 else float("inf")


def largest_jump(r: SimResult, t_from: float) -> float:
    """The largest ``|u_k - (u_{k-1} + slope_{k-1} h)|`` after ``t_from``: how far the ramp jumps at a sample."""
    assert r.u_slope is not None
    h = float(r.t[1] - r.t[0])
    jumps = np.abs(r.u[1:] - (r.u[:-1] + r.u_slope[:-1] * h))
    return float(np.max(jumps[r.t[1:] >= t_from - 1e-12]))


def _cases(quick: bool) -> list[tuple[str, StateSpace, StateSpace, Reference]]:
    seeds = range(6 if quick else 18)
    return [("example", aircraft(), UNLIKE, SINE)] + [(f"random {s}", *random_case(s), TWO_SINES) for s in seeds]


def rd1_cases(quick: bool = False) -> list[tuple[str, StateSpace, StateSpace, Reference]]:
    """``n* = 1`` followers (of random 5 and 7) behind random leaders of relative degree 1 and order 2-4.

    The 18 random cases have no such pair (their ``n* = 1`` followers are behind first-order leaders or
    leaders of higher relative degree); behind it ``y`` and ``y_m`` both jump in slope at every sample.
    """
    out = []
    for s in range(2 if quick else 4):
        rng = np.random.default_rng(100 + s)
        plant, _ = random_case(5 if s % 2 == 0 else 7)
        lead = random_model(rng, int(rng.integers(2, 5)), 1)
        out.append((f"rd1 {s} (n_m = {lead.n})", plant, lead, TWO_SINES))
    return out


def _f(v: float) -> str:
    return f"{v:.1e}" if np.isfinite(v) else "diverged"


def nominal_table(quick: bool) -> list[str]:
    """Nominal floors (``theta*``) of the three designs; every ``n* = 1`` case, then a summary."""
    out = ["### Nominal floors: zero-order hold against the ramp", "",
           "Nominal `theta*`; worst of at / between the samples (9 instants inside every period) over the last "
           "50 s of 100 s, relative to max |y_m|. \"held\": `design: sampled`; \"ramp\": `design: sampled`, "
           "`u_hold: ramp`. `of_xm` is the scheme behind a first-order leader (its measured `x_m` jumps in slope "
           "at every sample). The \"rd1\" cases are the `n* = 1` followers of random 5 and 7 behind random leaders "
           "of relative degree 1 and order 2-4 (none of the 18 random cases is such a pair).", "",
           "| case | n* | scheme | rate | continuous | held | ramp | continuous / ramp |",
           "|---|---|---|---|---|---|---|---|"]
    summary: dict[tuple[int, int], list[tuple[float, float, float]]] = {}
    for name, plant, lead, ref in _cases(quick) + rd1_cases(quick):
        scheme = study_scheme(lead)
        for rate in (10, 100):
            fc = max(rel(run(plant, lead, "continuous", rate, ref=ref), 50))
            fs = max(rel(run(plant, lead, "sampled", rate, ref=ref), 50))
            r3 = ramp_run(plant, lead, rate, ref=ref)
            summary.setdefault((plant.relative_degree, rate), []).append((fs, r3, fc / r3))
            if plant.relative_degree == 1 or name == "example":
                out.append(f"| {name} | {plant.relative_degree} | {scheme} | {rate} Hz | {_f(fc)} | {_f(fs)} | "
                           f"{_f(r3)} | {fc / r3:,.0f}x |")
    out += ["", "All cases by the follower's relative degree (worst held, worst ramp, least continuous / ramp, "
            "number of cases): " + "; ".join(
                f"`n* = {ns}` at {rate} Hz: {max(a for a, _, _ in v):.1e}, {max(b for _, b, _ in v):.1e}, "
                f"{min(q for _, _, q in v):,.0f}x ({len(v)})" for (ns, rate), v in sorted(summary.items())) + "."]
    return out


def adaptive_table(quick: bool) -> list[str]:
    """Least squares from ``1.1 theta*`` at 100 Hz, 600 s: the example and the ``n* = 1`` cases."""
    rate = 100
    T = 200.0 if quick else 600.0
    law = default_law("least_squares", 1.0 / rate)
    out = [f"### Adaptive at {rate} Hz: least squares from `1.1 theta*`", "",
           f"`law: least_squares` with the default settings; worst of at / between the samples over the last 60 s "
           f"of {T:.0f} s, relative to max |y_m|.", "",
           "| case | n* | held | ramp | held / ramp |", "|---|---|---|---|---|"]
    for name, plant, lead, ref in _cases(quick) + rd1_cases(quick):
        if plant.relative_degree != 1 and name != "example":
            continue
        fs = max(rel(run(plant, lead, "sampled", rate, ref=ref, T=T, adaptive=True, scale=1.1, law=law), T - 60))
        r3 = ramp_run(plant, lead, rate, ref=ref, T=T, adaptive=True, scale=1.1, law=law, t_from=T - 60)
        out.append(f"| {name} | {plant.relative_degree} | {_f(fs)} | {_f(r3)} | {fs / r3:,.0f}x |")
    return out


def schemes_table(quick: bool) -> list[str]:
    """The four schemes on the example and on an ``n* = 1`` case: nominal floors, held against the ramp."""
    cases = [c for c in _cases(quick) if c[0] in ("example", "random 5")]
    out = ["### The four schemes", "",
           "Nominal `theta*`, as above; the example (the aircraft, `n* = 2`, behind the issue's second-order leader) "
           "and random 5 (`n* = 1`, third-order leader).", "",
           "| case | scheme | rate | continuous | held | ramp | largest jump of the ramp at a sample |",
           "|---|---|---|---|---|---|---|"]
    for name, plant, lead, ref in cases:
        for scheme in ("sf_xm", "sf_ym", "of_xm", "of_ym"):
            for rate in (10, 100):
                fc = max(rel(run(plant, lead, "continuous", rate, ref=ref, scheme=scheme), 50))
                fs = max(rel(run(plant, lead, "sampled", rate, ref=ref, scheme=scheme), 50))
                r = run(plant, lead, "sampled", rate, ref=ref, scheme=scheme, u_hold="ramp")
                out.append(f"| {name} | {scheme} | {rate} Hz | {_f(fc)} | {_f(fs)} | {_f(max(rel(r, 50)))} | "
                           f"{largest_jump(r, 50):.1e} |")
    return out


def start_table(quick: bool) -> list[str]:
    """From ``0.9 theta*`` and ``1.1 theta*`` with the gradient law: bounded, and against the held design."""
    T = 100.0 if quick else 300.0
    cases = [c for c in _cases(quick) if c[0] in ("example", "random 5")]
    out = ["### Off `theta*` at the start", "",
           f"The gradient law, `Gamma = gamma = 500`, from `scale theta*`; worst of at / between the samples over the "
           f"last 60 s of {T:.0f} s, relative to max |y_m| (the adaptation transient, for both holds).", "",
           "| case | rate | scale | held | ramp |", "|---|---|---|---|---|"]
    for name, plant, lead, ref in cases:
        for rate in (20, 50, 100):
            for scale in (0.9, 1.1):
                fs = max(rel(run(plant, lead, "sampled", rate, ref=ref, T=T, adaptive=True, scale=scale), T - 60))
                r3 = ramp_run(plant, lead, rate, ref=ref, T=T, adaptive=True, scale=scale, t_from=T - 60)
                out.append(f"| {name} | {rate} Hz | {scale} | {_f(fs)} | {_f(r3)} |")
    return out


def kinks_table(quick: bool) -> list[str]:
    """The measured signals' slope jumps: kept (the dense reference as the ramp was first built), removed by the
    kernel where it can know them (``y`` with ``rho``, ``x_m`` of a first-order leader with its fit), and removed
    with their true coefficients everywhere (an oracle).
    """
    rates = (10, 100)
    T = 60.0
    cases = [c for c in _cases(quick) if c[0] in ("example", "random 4", "random 10", "random 5")] + rd1_cases(quick)[:1]
    out = ["### The slope jumps of the measured signals", "",
           "Nominal `theta*`, worst of at / between the samples over the last 30 s of 60 s, relative to max |y_m|. "
           "\"ramp\": `u_hold: ramp` as built, which removes the slope jumps of `x_m` (with its fit of the leader's "
           "`b_m`) and of `y` for `n* = 1` (with `rho`) behind a first-order leader. The other columns are the dense "
           "reference (`bench/ramp_reference.py`): \"kept\" with no slope jump removed (the ramp as first built), "
           "\"true\" with every measured signal `s` of relative degree 1 to an input `w` (`y` to `u` when `n* = 1`, "
           "`x` to `u`, `x_m` to `u_m`, `y_m` to `u_m` behind a leader of relative degree 1) interpolated as "
           "`s - kappa int w` with the models' `kappa` (`k_p`, `b`, `b_m`, `c_m b_m`; an oracle).", "",
           "| case | scheme | signals that jump | removed by the ramp | "
           + " | ".join(f"kept {r} Hz | ramp {r} Hz | true {r} Hz" for r in rates) + " |",
           "|---|---|---|---|" + "---|---|---|" * len(rates)]
    for name, plant, lead, ref in cases:
        schemes = ("sf_xm", "sf_ym", "of_xm") if name == "example" else (study_scheme(lead),)
        for scheme in schemes:
            jumping = [sig for sig, on in (("y", plant.relative_degree == 1),
                                           ("y_m", lead.relative_degree == 1 and scheme.endswith("ym")),
                                           ("x", scheme.startswith("sf")), ("x_m", scheme.endswith("xm"))) if on]
            bank = controller(plant, lead, "sampled", rates[0], scheme=scheme, u_hold="ramp").bank
            names = {3: "y", 4: "y_m", 5 + plant.n: "x_m"}
            removed = ", ".join(f"`{names[int(c)]}`" for _, c in bank.kinks) or "none"
            cells = []
            for r in rates:
                kw = {"ref": ref, "p": 3, "scheme": scheme, "T": T, "t_from": T / 2}
                cells.append(_f(ramp_reference.ramp_run(plant, lead, r, **kw)))
                cells.append(_f(ramp_run(plant, lead, r, ref=ref, scheme=scheme, T=T, t_from=T / 2)))
                cells.append(_f(ramp_reference.ramp_run(plant, lead, r, kinks="y,ym,x,xm", **kw)))
            out.append(f"| {name} | {scheme} | {', '.join(f'`{j}`' for j in jumping)} | {removed} | "
                       + " | ".join(cells) + " |")
    return out


def coarse_table(quick: bool) -> list[str]:
    """Is the ramp's loop bounded at coarse rates, and does the loop check refuse where it is not? ``n* = 1``."""
    rates = (5, 6, 8) if not quick else (5, 8)
    out = ["### Coarse rates", "",
           "Nominal `theta*`, 100 s, the `n* = 1` cases: the ramp's floor (as above; \"diverged\" when not finite "
           "or above 1e6) and the spectral radius of the follower's sampled loop under the ramp "
           "(`sampled_loop_radius`; at 1 or above the scenario is refused).", "",
           "| case | " + " | ".join(f"{r} Hz" for r in rates) + " |", "|---|" + "---|" * len(rates)]
    for name, plant, lead, ref in _cases(quick):
        if plant.relative_degree != 1:
            continue
        cells = []
        for r in rates:
            radius = sampled_loop_radius(controller(plant, lead, "sampled", r, u_hold="ramp"), plant)
            cells.append(f"{_f(ramp_run(plant, lead, r, ref=ref))} ({radius:.3f})")
        out.append(f"| {name} | " + " | ".join(cells) + " |")
    return out


#: The held sampled design against the ramp, and the continuous design against the ramp.
HELD_RAMP = (("held", "sampled", "zoh"), ("ramp", "sampled", "ramp"))
CONTINUOUS_RAMP = (("continuous", "continuous", "zoh"), ("ramp", "sampled", "ramp"))


def main(argv=None) -> int:
    tables = [nominal_table, lambda q: floor_table(q, HELD_RAMP), schemes_table, adaptive_table, start_table,
              lambda q: robustness_table(q, CONTINUOUS_RAMP), kinks_table, coarse_table]
    return study_main("ramp", __doc__, tables, argv, quick_help="fewer cases, shorter adaptive runs")


if __name__ == "__main__":
    raise SystemExit(main())
