"""Real-world conditions study: the tables of the README's "Real-world conditions" section.

Runs the offline simulator (the same step code as the nodes) on the paper's
scenarios under a plant change, measurement noise with each robust
modification off and on, and the traditional-MRAC baseline, and prints
the tables as Markdown.  ``--out DIR`` also writes ``refmrac-compare``
tables and overlaid plots of each experiment.

Usage: ``scripts/bench conditions [--out runs/conditions] [--only change|noise|baseline]``
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from refmrac_ros.config import Scenario, scenario_from_dict
from refmrac_ros.core.simulate import SimResult, simulate
from refmrac_ros.report.compare import Trajectory, compare

CONFIG = Path(__file__).resolve().parents[2] / "config"
#: The baseline's differentiator time constants (s) in the study.
DIFF_TAUS = (0.05, 0.01, 0.2)
#: Robust modifications in the noise study (the fig1 design: ||theta*|| = 1.12e4, k_p = -0.023).
PROJECTION = {"theta_max": 2.0e4, "rho_min": 5.0e-3, "rho_max": 0.5}
SIGMA = {"sigma0": 0.1, "M0": 1.5e4, "M0_rho": 0.1}
#: A tighter switching sigma, below ||theta*|| (outside what the theory asks for; for contrast).
SIGMA_TIGHT = {"sigma0": 0.1, "M0": 8.0e3, "M0_rho": 0.1}


def dead_zone_for(std: float) -> float:
    """Dead-zone bound for noise of standard deviation ``std`` on y: 0.2 std.

    |epsilon|/m from such noise has its 99th percentile near 0.15 std on the
    fig1 scenario (m is about 17 there), so the zone covers the noise, not
    the error the law has to remove.
    """
    return 0.2 * std


def base(figure: str = "fig1") -> dict:
    """The raw scenario mapping of ``config/<figure>.yaml``."""
    return yaml.safe_load((CONFIG / f"{figure}.yaml").read_text())


def variant(figure: str = "fig1", *, duration: float | None = None, scheme: str | None = None,
            diff_tau: float = DIFF_TAUS[0], fixed: bool = False, b_scale_at: tuple[float, float] | None = None,
            noise_y: float = 0.0, noise_y_m: float = 0.0, robust: dict | None = None, seed: int = 1,
            gain: float | None = None, name: str | None = None) -> Scenario:
    """A scenario built from a paper figure with the study's conditions.

    ``fixed``: the non-adaptive controller with ``theta = theta*``, ``rho = rho*``;
    ``b_scale_at = (t, s)``: elevator effectiveness scaled by ``s`` at ``t``;
    ``noise_y``, ``noise_y_m``: noise standard deviations (rad);
    ``gain``: ``Gamma = gain I`` and ``gamma = gain``.
    """
    raw = copy.deepcopy(base(figure))
    raw["name"] = name or figure
    if duration is not None:
        raw["duration"] = duration
    c = raw["controller"]
    if scheme is not None:
        raw["scheme"] = scheme
        if scheme == "of_mrac":
            c.pop("Lambda_e", None)
            c["diff_tau"] = diff_tau
    if fixed:
        c["adaptive"] = False
        c["theta0"] = {"nominal_scale": 1.0}
        c["rho0"] = {"nominal_scale": 1.0}
    if b_scale_at is not None:
        raw["plant"]["changes"] = [{"at": b_scale_at[0], "b_scale": b_scale_at[1]}]
    if noise_y:
        raw["plant"]["noise"] = {"std": noise_y, "seed": seed}
    if noise_y_m:
        raw["leader"]["noise"] = {"std": noise_y_m, "seed": seed + 1000}
    if robust:
        c["robust"] = robust
    if gain is not None:
        c["Gamma"] = c["gamma"] = gain
    return scenario_from_dict(raw)


def run(sc: Scenario) -> SimResult:
    return simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)


def trajectory(label: str, sc: Scenario, r: SimResult) -> Trajectory:
    return Trajectory(label, sc.scheme, r.t, r.e, r.theta, r.theta_names, r.rho, "simulator")


def _fmt(v: float) -> str:
    return f"{v:.2e}"


def plant_change(out: Path | None) -> str:
    """Elevator effectiveness halved at t = 50 s, every Section 6 input (150 s, and on to 600 s)."""
    lines = ["| input (v_m) | controller | max\\|e\\| 40-50 s | max\\|e\\| 50-60 s | max\\|e\\| 140-150 s | "
             "max\\|e\\| 590-600 s |", "|---|---|---|---|---|---|"]
    inputs = {"fig1": "300", "fig2": "300 sin 0.3t", "fig3": "Figure 3 (2 sines)", "fig4": "Figure 4 (3 sines)"}
    for fig, desc in inputs.items():
        runs = []
        for label, kw in (("adaptive (of_ym)", {}), ("fixed theta*", {"fixed": True}),
                          (f"baseline of_mrac, tau {DIFF_TAUS[0]:g} s", {"scheme": "of_mrac"})):
            sc = variant(fig, duration=600.0, b_scale_at=(50.0, 0.5), **kw)
            r = run(sc)
            runs.append(trajectory(label, sc, r))
            lines.append(f"| {desc} | {label} | {_fmt(r.max_abs_e(40, 50))} | {_fmt(r.max_abs_e(50, 60))} | "
                         f"{_fmt(r.max_abs_e(140, 150))} | {_fmt(r.max_abs_e(590, 600))} |")
        if out is not None:
            compare(runs, out / f"change-{fig}", 50.0, title=f"{fig}: b x 0.5 at 50 s")
    return "\n".join(lines)


#: Noise study blocks: (noise std on y, Gamma = gamma, duration s).
NOISE_BLOCKS = ((1e-4, 5.0, 300.0), (1e-3, 5.0, 300.0), (1e-2, 500.0, 600.0))


def noise_mods(std: float) -> dict:
    """The modifications compared at noise level ``std`` (label -> controller.robust)."""
    return {"off": None, "projection": {"projection": PROJECTION}, "switching sigma": {"sigma": SIGMA},
            "switching sigma, M0 8e3": {"sigma": SIGMA_TIGHT},
            f"dead zone {0.25 * dead_zone_for(std):g}": {"dead_zone": 0.25 * dead_zone_for(std)},
            f"dead zone {dead_zone_for(std):g}": {"dead_zone": dead_zone_for(std)},
            "all three": {"projection": PROJECTION, "sigma": SIGMA, "dead_zone": dead_zone_for(std)}}


def noisy(std: float, gain: float, duration: float, robust: dict | None, figure: str = "fig1") -> Scenario:
    """``figure`` with noise ``std`` on y and ``Gamma = gain I``, ``gamma = gain``."""
    return variant(figure, duration=duration, noise_y=std, robust=robust, gain=gain)


def noise(out: Path | None) -> str:
    """Noise on y, v_m = 300, each modification off and on (settled from t = 100 s)."""
    lines = ["| noise std on y | Gamma = gamma | run | modification | max\\|e\\| from 100 s | RMS e from 100 s | "
             "\\|theta(end)-theta(100)\\| | rho(100) -> rho(end) | min sign(k_p) rho |",
             "|---|---|---|---|---|---|---|---|---|"]
    for std, gain, duration in NOISE_BLOCKS:
        runs = []
        for label, robust in noise_mods(std).items():
            sc = noisy(std, gain, duration, robust)
            r = run(sc)
            i = int(round(100.0 * sc.rate))
            sel = r.t >= 100.0 - 1e-9
            runs.append(trajectory(label, sc, r))
            lines.append(f"| {std:g} | {gain:g} | {duration:g} s | {label} | {_fmt(r.max_abs_e(100))} | "
                         f"{_fmt(float(np.sqrt(np.mean(r.e[sel] ** 2))))} | "
                         f"{_fmt(float(np.linalg.norm(r.theta[-1] - r.theta[i])))} | "
                         f"{r.rho[i]:+.4f} -> {r.rho[-1]:+.4f} | {float(np.min(sc.sign_kp * r.rho)):+.4f} |")
        if out is not None:
            compare(runs, out / f"noise-{std:g}", 100.0, title=f"noise std {std:g} rad on y, Gamma {gain:g}")
    return "\n".join(lines)


def baseline(out: Path | None) -> str:
    """The paper's of_ym against the baseline, with and without noise, 300 s."""
    conds = {"none": {}, "y 1e-4": {"noise_y": 1e-4}, "y 1e-3": {"noise_y": 1e-3},
             "y_m 1e-4": {"noise_y_m": 1e-4}, "y_m 1e-3": {"noise_y_m": 1e-3}}
    ctrls = {"paper of_ym": {}}
    for tau in DIFF_TAUS:
        ctrls[f"baseline, tau {tau:g} s"] = {"scheme": "of_mrac", "diff_tau": tau}
    head = "| input | noise | " + " | ".join(f"{c}: max\\|e\\| 100-300 s" for c in ctrls) + " |"
    lines = [head, "|---|---|" + "---|" * len(ctrls)]
    for fig, desc in (("fig1", "300"), ("fig2", "300 sin 0.3t")):
        for cname, ckw in conds.items():
            cells, runs = [], []
            for label, kw in ctrls.items():
                sc = variant(fig, duration=300.0, **ckw, **kw)
                r = run(sc)
                cells.append(_fmt(r.max_abs_e(100)) if np.all(np.isfinite(r.e)) else "diverged")
                runs.append(trajectory(label, sc, r))
            lines.append(f"| {desc} | {cname} | " + " | ".join(cells) + " |")
            if out is not None:
                compare(runs, out / f"baseline-{fig}-{cname.replace(' ', '')}", 100.0,
                        title=f"{fig}, noise {cname}")
    return "\n".join(lines)


STUDIES = {"change": plant_change, "noise": noise, "baseline": baseline}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench-conditions", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="also write comparison tables and plots here")
    ap.add_argument("--only", choices=sorted(STUDIES), action="append", help="run only this study (repeat)")
    args = ap.parse_args(argv)
    keys = args.only or list(STUDIES)
    for i, key in enumerate(keys, 1):
        fn = STUDIES[key]
        t0 = time.perf_counter()
        print(f"bench conditions: study {i} of {len(keys)}: {key} ...", file=sys.stderr, flush=True)
        print(f"### {fn.__doc__.splitlines()[0]}\n")
        print(fn(args.out))
        print()
        print(f"bench conditions: {key} done in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
