"""Study of the adaptive laws from a realistic start (tables of docs/adaptive_laws.md).

Usage: ``scripts/bench laws [--quick]``.  Prints Markdown tables; every number
comes from the runs made here (deterministic, offline).  The leader is the
aircraft with every entry of ``A_m`` and ``b_m`` perturbed by up to +-20 %
(``config/unknown_leader_20_fig*.yaml``); the follower does not know it.
"""

from __future__ import annotations

import argparse
import platform

import numpy as np

from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core.simulate import SimResult, simulate

LAWS = {
    "gradient, `Gamma = gamma = 5` (paper)": {"law": "gradient"},
    "gradient, `Gamma: {scaled: 5000}`": {"law": "gradient", "Gamma": {"scaled": 5000.0}},
    "least squares (default settings)": {"law": "least_squares"},
}


def scenario(fig: int, duration: float, noise: float = 0.0, **controller):
    raw = load_scenario(f"config/unknown_leader_20_fig{fig}.yaml").raw
    raw = dict(raw, duration=duration, controller=dict(raw["controller"], **controller))
    raw["plant"] = dict(raw["plant"])
    if noise:
        raw["plant"]["noise"] = {"std": noise, "seed": 7}
    return scenario_from_dict(raw)


def starts(sc, seeds: int):
    """(label, theta0, rho0) of each start; the random ones around the true leader's theta*."""
    th, rho = sc.design.theta, sc.design.rho
    out = [("true `1.1 theta*`", 1.1 * th, 1.1 * rho), ("assumed (own model)", sc.theta0, sc.rho0)]
    for pct in (1, 3, 10):
        for seed in range(seeds):
            rng = np.random.default_rng(seed)
            out.append((f"random +-{pct} %", th * (1 + rng.uniform(-pct / 100, pct / 100, th.size)), rho))
    return out


def time_to(r: SimResult, tol: float) -> float | None:
    """Time after which ``|e|`` stays below ``tol`` (None: not within the run)."""
    bad = np.flatnonzero(~(np.abs(r.e) < tol))
    if bad.size == 0:
        return 0.0
    return None if bad[-1] == r.e.size - 1 else float(r.t[bad[-1] + 1])


def _t(v: float | None) -> str:
    return "-" if v is None else f"{v:.0f}"


def _median_time(v: list) -> str:
    """Median of times where a run that never got there counts as later than all."""
    finite = sorted(x for x in v if x is not None)
    if len(finite) * 2 <= len(v):
        return "-"
    return _t(float(np.median(finite + [np.inf] * (len(v) - len(finite)))))


def comparison(T: float, seeds: int, figs) -> list[str]:
    out = ["### Laws x start x input: time to 1e-3 and 1e-4 rad (s; - = not within the run) and max |e| "
           f"over the last 10 s of {T:g} s (rad)", "",
           "Random starts: median over the seeds (the worst in brackets); runs whose |e| exceeded 1 rad counted "
           "(\"beyond 1 rad\").", "",
           "| input | start | " + " | ".join(LAWS) + " |", "|---|---|" + "---|" * len(LAWS)]
    for fig in figs:
        base = scenario(fig, T)
        groups: dict[str, dict[str, list]] = {}
        for label, th0, rho0 in starts(base, seeds):
            for name, ctrl in LAWS.items():
                sc = scenario(fig, T, **dict(ctrl, theta0=th0.tolist(), rho0=float(rho0)))
                r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
                finite = bool(np.all(np.isfinite(r.e)))
                ok = finite and np.max(np.abs(r.e)) < 1.0
                groups.setdefault(label, {}).setdefault(name, []).append(
                    (time_to(r, 1e-3), time_to(r, 1e-4), r.max_abs_e(T - 10.0) if finite else np.inf, ok))
        for label, by_law in groups.items():
            cells = []
            for name in LAWS:
                runs = by_law[name]
                last = np.array([x[2] for x in runs])
                t3 = [x[0] for x in runs]
                t4 = [x[1] for x in runs]
                bad = sum(not x[3] for x in runs)
                if len(runs) == 1:
                    cells.append(f"{_t(t3[0])} / {_t(t4[0])} / {last[0]:.1e}" + (" beyond 1 rad" if bad else ""))
                else:
                    cells.append(f"{_median_time(t3)} / {_median_time(t4)} / {np.median(last):.1e} ({np.max(last):.1e})"
                                 + (f", {bad} beyond 1 rad" if bad else ""))
            out.append(f"| Fig. {fig} | {label} | " + " | ".join(cells) + " |")
    return out


def noise_table(T: float, figs) -> list[str]:
    out = ["### Noise on y: true max |e| after 100 s, and drift `||theta(T) - theta(100)|| / ||theta(100)||`, "
           f"assumed start, {T:g} s", "",
           "| input | noise (rad) | gradient (paper) | least squares set for clean data (`P0: {noise: 1e-7}`) | "
           "least squares, default (`noise` = the declared `plant.noise`) |", "|---|---|---|---|---|"]
    for fig in figs:
        for noise in (1e-4, 1e-3):
            cells = []
            for ctrl in ({"law": "gradient"}, {"law": {"least_squares": {"P0": {"prior": 0.2, "noise": 1e-7}}}},
                         {"law": "least_squares"}):
                sc = scenario(fig, T, noise, **ctrl)
                r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
                k = int(round(100.0 * sc.rate))
                if not (np.all(np.isfinite(r.theta)) and np.all(np.isfinite(r.e))):
                    cells.append("non-finite")
                    continue
                drift = np.linalg.norm(r.theta[-1] - r.theta[k]) / np.linalg.norm(r.theta[k])
                peak = float(np.max(np.abs(r.e)))
                cells.append(f"{r.max_abs_e(100.0):.1e}, drift {drift:.1e}" + (f", peak {peak:.2g} rad" if peak > 1.0 else ""))
            out.append(f"| Fig. {fig} | {noise:g} | " + " | ".join(cells) + " |")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench-laws", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="Figure 2 only, 2 seeds, shorter runs")
    args = ap.parse_args(argv)
    figs = (2,) if args.quick else (1, 2, 3, 4)
    print(f"# adaptive laws from a realistic start ({platform.machine()}, Python {platform.python_version()})\n")
    for line in comparison(100.0 if args.quick else 300.0, 2 if args.quick else 5, figs):
        print(line)
    print()
    for line in noise_table(200.0 if args.quick else 600.0, figs):
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
