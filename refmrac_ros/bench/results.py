"""Write docs/results.md from runs made now: the paper's study, the discretisation, the speed.

Usage: ``scripts/bench results [--out docs/results.md] [--no-nodes]``.  Every
number in the file comes from this run (the date and the machine are in its
first lines), so the page cannot drift from the code.  ``--no-nodes`` leaves
out the ROS node-set timing (it needs the ROS environment and about a minute).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import statistics
import time
from pathlib import Path

from refmrac_ros.bench.sim import STEPS, accuracy_costs, accuracy_saving, combined, process_rates
from refmrac_ros.config import load_scenario
from refmrac_ros.core.schemes import SCHEMES
from refmrac_ros.core.simulate import simulate

INPUTS = {"fig1": "Fig. 1: 300", "fig2": "Fig. 2: 300 sin 0.3t", "fig3": "Fig. 3: + 250 sin 0.5t",
          "fig4": "Fig. 4: + 200 sin 0.7t"}


def paper_study() -> list[str]:
    out = ["## The paper's study (Section 6)", "",
           "Output feedback with `y_m` (`of_ym`), `Gamma = 5 I`, `gamma = 5`, `theta(0) = 1.1 theta*`, "
           "`rho(0) = 1.1 rho*`, 100 Hz, 100 s, the continuous design (`config/fig1.yaml` .. `fig4.yaml`).", "",
           "| input `v_m` | max \\|e\\| first 10 s | max \\|e\\| last 10 s | `y_m` at 100 s |", "|---|---|---|---|"]
    for fig, label in INPUTS.items():
        sc = load_scenario(f"config/{fig}.yaml")
        r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
        out.append(f"| {label} | {r.max_abs_e(0, 10):.2e} | {r.max_abs_e(90):.2e} | {r.y_m[-1]:.5f} |")
    out += ["", "The design numbers (`alpha_1`, `alpha_2`, `L_r`, `Theta_1*`, `Theta_2*`, `A_m + b_m k_1m^T`) "
            "match the paper to its printed digits (`test/core/test_design.py`); the printed `theta*` used "
            "`k_p = -0.023` instead of `c A b = -0.022966`."]
    return out


def discretisation() -> list[str]:
    out = ["## Discretisation", "",
           "With `theta = theta*` frozen, Figure 2's input, 100 Hz: the error left by the exact discretisation "
           "of the filters (max \\|e\\| over 10-50 s, rad). `u`, `u_m` use the exact zero-order hold; the "
           "measured signals the first-order (`foh`, default) or zero-order hold.", "",
           "| scheme | `hold: foh` | `hold: zoh` |", "|---|---|---|"]
    base = load_scenario("config/fig2.yaml")
    for scheme in SCHEMES:
        cells = []
        for hold in ("foh", "zoh"):
            sc = base.with_overrides(scheme=scheme, duration=50.0)
            sc = dataclasses.replace(sc, hold=hold, theta0=sc.design.theta, rho0=sc.design.rho, adaptive=False)
            r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
            cells.append(f"{r.max_abs_e(10):.1e}")
        out.append(f"| `{scheme}` | " + " | ".join(cells) + " |")
    return out


def simulator_speed(repeat: int = 7, processes: int = 5) -> list[str]:
    out = ["## Offline simulator speed", "",
           f"Figure 1 continued to 1,000 s ({STEPS:,} steps), one core, {repeat} interleaved runs in each of {processes} "
           "processes, medians over the processes (closed loop only; `./scripts/bench sim`); the last column's range is "
           "over the processes.", "",
           "| design | law | parameters | filter states | steps/s | of the continuous design's |", "|---|---|---|---|---|---|"]
    rates, ratios = combined(process_rates(processes, repeat=repeat))
    for r in rates:
        q = ratios.get((r.label, r.law, r.design))
        share = "1" if q is None else f"{statistics.median(q):.2f} ({min(q):.2f} to {max(q):.2f})"
        out.append(f"| {r.label} | {r.law} | {r.n_theta} | {r.states} | {r.loop:,.0f} | {share} |")
    saving = accuracy_saving(accuracy_costs())
    if saving is not None:
        best, cheap = saving
        out += ["", f"Per simulated second at a given tracking error the order turns: on the issue's example the sampled "
                    f"design at {cheap.rate:g} Hz tracks to {cheap.floor:.1e} rad, {best.floor / cheap.floor:.0f} times "
                    f"below the continuous design at {best.rate:g} Hz ({best.floor:.1e}), in "
                    f"{best.wall_per_s / cheap.wall_per_s:.0f} times less wall time per simulated second (the benchmark's "
                    "second part; [sampled_design.md](sampled_design.md#measured) has the table)."]
    return out


def node_speed(repeat: int = 3) -> list[str]:
    from refmrac_ros.bench.nodes import sim_runs

    out = ["## Node set speed", "",
           f"Sim mode (lock-step on `/clock`), Figure 1, 100 s at 100 Hz, median of {repeat} runs "
           "(`./scripts/bench nodes`, which also measures wall-mode timing).", "",
           "| processes | wall time (s) | real-time factor |", "|---|---|---|"]
    sc = load_scenario("config/fig1.yaml")
    for record in (False, True):
        walls, rtf = sim_runs(sc, repeat, record)
        what = "5 (with the recorder)" if record else "4 (orchestrator, leader, follower, controller)"
        out.append(f"| {what} | {statistics.median(walls):.2f} | {statistics.median(rtf):.1f}x |")
    from refmrac_ros.bench.nodes import START_MODES, start_times

    runs = max(repeat, 5)
    times = start_times(runs)
    out += ["", f"`refmrac-run` end to end on 1 s of Figure 1 in sim mode (start, discovery, the run, the report "
                f"without figures), median of {runs} runs, interleaved (`./scripts/bench nodes --only start`): "
            + ", ".join(f"{statistics.median(t):.2f} s with the nodes {START_MODES[how]}" for how, t in times.items())
            + " (`REFMRAC_START=exec`)."]
    return out


def formation_speed() -> list[str]:
    from refmrac_ros.bench.formations import sim_table, wall_table

    return (["## Formations through the nodes", "",
             "Stars and chains of N unlike followers (`./scripts/bench formations`), as processes (two per "
             "follower and the leader) and with `--compose` (one container process). Targets on these 2 cores: "
             "a star of 8 at least 5x real time, a chain of 8 at least 3x, 16 followers at least 1x in one of "
             "the modes, 16 followers in at most 3 GB with `--compose`; a star of 4 in wall mode misses no "
             "sample.", ""]
            + sim_table([1, 2, 4, 8, 16], 20.0, record=False) + [""] + wall_table())


def sweep_results() -> list[str]:
    from refmrac_ros.bench.sweeps import memory, speed, studies

    return (["## Sweeps", "",
             "`refmrac-sweep` over the offline simulator (`./scripts/bench sweeps`, [sweeps.md](sweeps.md)). "
             "Targets on these 2 cores: at least 1,000,000 scenario-steps/s end to end, a parallel efficiency "
             "from 1 to 2 workers of at least 85 %, at most 1 GB for 100,000 runs.", ""]
            + speed() + [""] + memory() + [""] + studies())


def random_leaders() -> list[str]:
    from refmrac_ros.bench.leaders import tables

    return (["## Random leaders from the realistic start", "",
             "What a user with a truly unknown leader meets (`./scripts/bench leaders`, "
             "[adaptive_laws.md](adaptive_laws.md#defaults)): the defaults from the start a user can compute, on "
             "1,000 random leaders of each pole family, with noise, at 10 to 1000 Hz, and every law under every "
             "design. Targets: no start refused, none diverged, at least 99 % below 1e-3 of max |y_m| over the "
             "last 10 s with a median at or below 1e-6 (100 Hz), and at least 99 % below 2e-3 under noise.", ""]
            + tables())


def scheme_families() -> list[str]:
    from refmrac_ros.bench.families import table

    return ["## Scheme families", "",
            "State, output and partial-state feedback (`y_0 = [q, theta]`, "
            "[partial_state.md](partial_state.md)) with the paper's gains and `1.1 theta*`; filter states of "
            "the whole bank; steps/s of the loop on one core (`./scripts/bench families`).", "", *table()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench-results", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/results.md"))
    ap.add_argument("--no-nodes", action="store_true", help="leave out the node-set timing")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    parts = [["# Results", "",
              f"Generated by `./scripts/bench results` on {time.strftime('%Y-%m-%d')}, {platform.machine()}, "
              f"{os.cpu_count()} cores, Python {platform.python_version()}; these machines are shared, so the "
              "speeds move between runs. Other studies: [sampled_design.md](sampled_design.md) "
              "(`./scripts/bench sampled`), [adaptive_laws.md](adaptive_laws.md) (`./scripts/bench laws`), "
              "[conditions.md](conditions.md) (`./scripts/bench conditions`)."],
             paper_study(), random_leaders(), discretisation(), simulator_speed(), scheme_families()]
    if not args.no_nodes:
        parts.append(node_speed())
        parts.append(formation_speed())
    parts.append(sweep_results())
    text = "\n\n".join("\n".join(p) for p in parts) + "\n"
    tmp = args.out.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(args.out)                 # never a half-written page
    print(text)
    print(f"wrote {args.out} ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
