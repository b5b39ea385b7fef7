"""Sweep benchmarks and the shipped studies (issue #15): speed, parallel efficiency, memory, results.

Usage: ``scripts/bench sweeps [--only speed|memory|studies] [--runs-memory 100000]``.
Prints Markdown (quoted in docs/results.md by ``scripts/bench results``); never a test.

* speed: 1,000 runs of the Section 6 scenario (Figure 1) of 30 s at 100 Hz,
  each from its own random ``theta(0)`` (+-1 % per component), end to end
  through ``refmrac-sweep`` (load, pool, simulation, the table written),
  with 1 and 2 workers, three times each, interleaved: scenario-steps/s and
  the parallel efficiency ``T_1 / (2 T_2)``.
* memory: 100,000 short runs (0.5 s) with 2 workers: the peak of the
  proportional memory (PSS) of the sweep's processes, sampled from ``/proc``.
* studies: the sweeps of ``config/sweeps/`` (``unknown_leaders*`` and ``never_diverge*``: ``scripts/bench leaders``),
  each summarised.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq
import yaml

ROOT = Path(__file__).resolve().parents[2]
EXE = [sys.executable, "-m", "refmrac_ros.cli.sweep"]


def _sweep_file(d: Path, name: str, runs: int, duration: float) -> Path:
    raw = {"name": name, "base": str(ROOT / "config/fig1.yaml"), "seed": 1, "runs": runs,
           "set": {"duration": duration}, "vary": {"controller.theta0": {"relative": 0.01}},
           "success": "max_abs_e_last_window <= 1e-2"}
    p = d / f"{name}.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def _pss_tree(pid: int) -> float:
    """MB of proportional memory of ``pid`` and its descendants."""
    total = 0.0
    stack = [pid]
    while stack:
        p = stack.pop()
        try:
            for line in Path(f"/proc/{p}/smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    total += int(line.split()[1]) / 1024
            for t in Path(f"/proc/{p}/task").iterdir():
                stack += [int(c) for c in (t / "children").read_text().split()]
        except OSError:
            continue
    return total


def _run(args: list[str], sample_memory: bool = False) -> tuple[float, float]:
    """Wall seconds of one ``refmrac-sweep`` and the peak PSS (MB) of its processes."""
    t0 = time.perf_counter()
    p = subprocess.Popen(EXE + args + ["--quiet", "--no-plots"], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True)
    peak = 0.0
    while p.poll() is None:
        if sample_memory:
            peak = max(peak, _pss_tree(p.pid))
        time.sleep(0.2)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(p.stderr.read() if p.stderr else "refmrac-sweep failed")
    return wall, peak


def speed(repeat: int = 3) -> list[str]:
    out = ["### Speed", "",
           f"1,000 runs of Figure 1, 30 s at 100 Hz (3,000,000 scenario-steps), each from its own `theta(0)` "
           f"(+-1 % per component), end to end through `refmrac-sweep` (start, load, pool, simulation, the "
           f"table written; no plots); {repeat} runs each, interleaved, median.", "",
           "| workers | wall (s) | scenario-steps/s | parallel efficiency |", "|---|---|---|---|"]
    walls: dict[int, list[float]] = {1: [], 2: []}
    with tempfile.TemporaryDirectory() as d:
        f = _sweep_file(Path(d), "speed", 1000, 30.0)
        for i in range(repeat):
            for w in (1, 2):
                walls[w].append(_run([str(f), "--workers", str(w), "--out", f"{d}/o{w}-{i}"])[0])
        s = {w: json.loads(Path(f"{d}/o{w}-0/summary.json").read_text()) for w in (1, 2)}
    t1, t2 = statistics.median(walls[1]), statistics.median(walls[2])
    for w, t in ((1, t1), (2, t2)):
        eff = f"{t1 / (2 * t2) * 100:.0f} %" if w == 2 else "-"
        out.append(f"| {w} | {t:.2f} | {3_000_000 / t:,.0f} | {eff} |")
    r1, r2 = s[1]["scenario_steps_per_s"], s[2]["scenario_steps_per_s"]
    out += ["", f"Inside the sweep (the pool, loading the compiled kernels, the simulations and the table, without "
                f"the start of the process: Python and the imports, about 0.5 s on one core): "
                f"{r1:,} scenario-steps/s with 1 worker, {r2:,} with 2, a parallel efficiency of "
                f"{r2 / (2 * r1) * 100:.0f} %."]
    return out


def memory(runs: int = 100_000) -> list[str]:
    with tempfile.TemporaryDirectory() as d:
        f = _sweep_file(Path(d), "memory", runs, 0.5)
        wall, peak = _run([str(f), "--workers", "2", "--out", f"{d}/o"], sample_memory=True)
        rows = pq.read_metadata(f"{d}/o/results.parquet").num_rows
        size = Path(f"{d}/o/results.parquet").stat().st_size
    return ["### Memory", "",
            f"{rows:,} runs of Figure 1 of 0.5 s with 2 workers: peak proportional memory of the sweep's "
            f"processes {peak:,.0f} MB (sampled every 0.2 s from `/proc`), {wall:.0f} s, a table of "
            f"{size / 2**20:.1f} MB."]


def _study(path: Path, d: str) -> tuple[dict, object]:
    out = Path(d) / path.stem
    _run([str(path), "--workers", "2", "--out", str(out)])
    return json.loads((out / "summary.json").read_text()), pq.read_table(out / "results.parquet").to_pydict()


def _rate(s: dict) -> str:
    lo, hi = s["success_rate_ci95"]
    return f"{100 * s['success_rate']:.1f} % ({100 * lo:.1f}-{100 * hi:.1f} %)"


def _by(t: dict, key: str, metric: str, only_ok: bool = True) -> dict:
    groups: dict = {}
    for k, m, st in zip(t[key], t[metric], t["status"], strict=True):
        if st == "ok" or not only_ok:
            groups.setdefault(k, []).append(m)
    return groups


def _p(v: list, q: float) -> float:
    v = sorted(x for x in v if x is not None)
    return v[min(len(v) - 1, int(q * len(v)))] if v else float("nan")


def studies() -> list[str]:
    out = ["### Studies (`config/sweeps/`)", ""]
    with tempfile.TemporaryDirectory() as d:
        s, t = _study(ROOT / "config/sweeps/unknown_leaders_paper_start.yaml", d)
        out += ["**(a) Unknown leaders** from the realistic start with the defaults: [Random leaders from the "
                "realistic start](#random-leaders-from-the-realistic-start) (`unknown_leaders*.yaml`, "
                "`./scripts/bench leaders`). From the paper's start (`unknown_leaders_paper_start.yaml`): 1,000 "
                "random leaders of orders 1-6, each under both designs, `of_ym`, the paper's law, `1.1 theta*` of "
                "each pair, Figure 2's input, 100 s; the final error relative to max |y_m| "
                f"(`e_last_relative`). Runs: {s['counts']}.", "",
                "| design | ok runs | success (e_last_relative <= 1e-2) | median | p90 | max |", "|---|---|---|---|---|---|"]
        for design, v in sorted(_by(t, "v.controller.design", "e_last_relative").items()):
            ok = [x for x in v if x is not None]
            wins = sum(x <= 1e-2 for x in ok)
            out.append(f"| {design} | {len(ok)} | {100 * wins / max(len(ok), 1):.1f} % | {_p(ok, 0.5):.2e} | "
                       f"{_p(ok, 0.9):.2e} | {max(ok):.2e} |")
        refused = [r for r, st in zip(t["reason"], t["status"], strict=True) if st == "refused"]
        out += ["", f"Refused ({len(refused)}): " + "; ".join(sorted({r.split(':')[0] + ': ' + r.split(':')[1][:60]
                                                                        for r in refused})[:3]), ""]
        s, t = _study(ROOT / "config/sweeps/follower_uncertainty.yaml", d)
        out += [f"**(b) Follower uncertainty** (`follower_uncertainty.yaml`): A and b within +-20 %, 500 followers, "
                f"from the nominal design. Runs: {s['counts']}; success (max |e| last 10 s <= 1e-3 rad): {_rate(s)}; "
                f"max |e| last 10 s: median {s['percentiles']['max_abs_e_last_window'].get('p50', float('nan')):.2e}, "
                f"p95 {s['percentiles']['max_abs_e_last_window'].get('p95', float('nan')):.2e}, "
                f"max {s['percentiles']['max_abs_e_last_window'].get('p100', float('nan')):.2e} rad.", ""]
        s, t = _study(ROOT / "config/sweeps/gains.yaml", d)
        out += ["**(c) Gains** (`gains.yaml`): `Gamma` x `gamma`, measurement noise 1e-4 rad, 4 noise seeds each, "
                "100 s: median settling time to 1e-3 rad and median error floor (max |e| last 10 s).", "",
                "| Gamma | gamma | settling to 1e-3 (s) | floor (rad) |", "|---|---|---|---|"]
        pairs: dict = {}
        for G, g, st, fl, ok in zip(t["v.controller.Gamma"], t["v.controller.gamma"], t["settling_time_1e-3"],
                                    t["max_abs_e_last_window"], t["status"], strict=True):
            if ok == "ok":
                pairs.setdefault((G, g), []).append((st, fl))
        for (G, g), v in sorted(pairs.items()):
            sts = [x for x, _ in v if x is not None]
            out.append(f"| {G:g} | {g:g} | {statistics.median(sts) if sts else float('nan'):.1f} | "
                       f"{statistics.median(fl for _, fl in v):.2e} |")
        s, t = _study(ROOT / "config/sweeps/sample_rate.yaml", d)
        out += ["", "**(d) Sample rate** (`sample_rate.yaml`): the unlike leader, 120 s: max |e| of the last 10 s "
                "relative to max |y_m|.", "", "| rate (Hz) | continuous | sampled |", "|---|---|---|"]
        cells: dict = {}
        for r, des, v, st in zip(t["rate"] if "rate" in t else t["v.rate"], t["v.controller.design"],
                                 t["e_last_relative"], t["status"], strict=True):
            cells[(r, des)] = f"{v:.2e}" if st == "ok" and v is not None else st
        for r in sorted({r for r, _ in cells}):
            out.append(f"| {r:g} | {cells.get((r, 'continuous'), '-')} | {cells.get((r, 'sampled'), '-')} |")
        for name, what in (("initial_estimates", "the realistic start `{nominal_of: follower}` with the defaults, "
                                                 "the third-order leader of `config/unknown_leader.yaml`"),
                           ("initial_estimates_paper_start", "`theta*` with the paper's law, Figure 2")):
            s, t = _study(ROOT / f"config/sweeps/{name}.yaml", d)
            out += ["", f"**(e) Initial estimates** (`{name}.yaml`): `theta(0)` = {what}, with its own error in "
                        "every component, magnitude 0.1-10 % per run (log-uniform), 100 s; max |e| of the last 10 s "
                        f"relative to max |y_m| by magnitude. Runs: {s['counts']}.", "",
                    "| magnitude | runs | ok | median | worst |", "|---|---|---|---|---|"]
            for lo, hi in [(0.001, 0.003), (0.003, 0.01), (0.01, 0.03), (0.03, 0.1)]:
                sel = [(m, st) for r, m, st in zip(t["v.controller.theta0"], t["e_last_relative"], t["status"],
                                                   strict=True) if lo <= r < hi]
                ok = [m for m, st in sel if st == "ok" and m is not None]
                out.append(f"| {100 * lo:g}-{100 * hi:g} % | {len(sel)} | {len(ok)} | "
                           f"{statistics.median(ok) if ok else float('nan'):.2e} | "
                           f"{max(ok) if ok else float('nan'):.2e} |")
        out += ["", directions(d), ""]
        for name, what in (("initial_estimates_remedies", "errors of the realistic start, the unknown third-order "
                                                          "leader, the sampled design"),
                           ("initial_estimates_remedies_paper_start", "starts around `theta*`, Figure 2, the "
                                                                      "continuous design")):
            s, t = _study(ROOT / f"config/sweeps/{name}.yaml", d)
            out += [f"What helps (`{name}.yaml`): the same 50 random +-3 % {what}, under each law; max |e| of the "
                    "last 10 s relative to max |y_m|.", "", "| law | Gamma | ok | success (<= 1e-3) | median | "
                    "worst |", "|---|---|---|---|---|---|"]
            groups: dict = {}
            for law, G, m, st in zip(t["v.controller.law"], t["v.controller.Gamma"], t["e_last_relative"],
                                     t["status"], strict=True):
                groups.setdefault((law, str(G)), []).append(m if st == "ok" else None)
            for (law, G), v in groups.items():
                ok = [x for x in v if x is not None]
                out.append(f"| {law} | {G} | {len(ok)} | {100 * sum(x <= 1e-3 for x in ok) / max(len(ok), 1):.0f} % "
                           f"| {statistics.median(ok) if ok else float('nan'):.2e} | "
                           f"{max(ok) if ok else float('nan'):.2e} |")
            out.append("")
    return out


def directions(d: str) -> str:
    """Which directions of error in theta(0) the paper's law corrects slowly: +-1 % in one component at a time."""
    from refmrac_ros.config import load_scenario

    sc = load_scenario(ROOT / "config/fig2.yaml")
    names = sc.make_controller().theta_names
    n = len(names)
    grid = [{"nominal_scale": [1.0 + (0.01 * sgn if i == j else 0.0) for i in range(n)]}
            for j in range(n) for sgn in (1, -1)]
    raw = {"name": "directions", "base": str(ROOT / "config/fig2.yaml"), "seed": 1, "set": {"duration": 100.0},
           "vary": {"controller.theta0": {"grid": grid}}, "success": "max_abs_e_last_window <= 1e-3"}
    f = Path(d) / "directions.yaml"
    f.write_text(yaml.safe_dump(raw))
    _, t = _study(f, d)
    worst = {}
    for i, m in enumerate(t["max_abs_e_last_window"]):
        worst[names[i // 2]] = max(worst.get(names[i // 2], 0.0), m if m is not None else float("inf"))
    ranked = sorted(worst.items(), key=lambda kv: -kv[1])
    return ("Directions (a 1 % error in one component of `theta*` at a time, either sign, the paper's law, "
            "Figure 2, 100 s; max |e| of the last 10 s, the worse sign): slowest "
            + ", ".join(f"`{k}` {v:.1e}" for k, v in ranked[:4]) + "; fastest "
            + ", ".join(f"`{k}` {v:.1e}" for k, v in ranked[-3:]) + " rad.")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench-sweeps", description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("speed", "memory", "studies"), default=None)
    ap.add_argument("--runs-memory", type=int, default=100_000)
    args = ap.parse_args(argv)
    parts = []
    if args.only in (None, "speed"):
        parts.append(speed())
    if args.only in (None, "memory"):
        parts.append(memory(args.runs_memory))
    if args.only in (None, "studies"):
        parts.append(studies())
    print("\n\n".join("\n".join(p) for p in parts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
