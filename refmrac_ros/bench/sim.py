"""Offline simulator speed on the Section 6 scenario (steps per second, one core).

Usage: ``scripts/bench sim [--config config/fig1.yaml] [--repeat 7] [--steps 100000] [--processes 5]``

Every design runs with both adaptive laws.  The runs are interleaved (one of each case per round), so that a
change in the machine's speed during the benchmark falls on every case alike, and long enough (100,000 steps,
Figure 1 continued to 1,000 s) that the timer and the caches do not count.  The whole measurement is repeated
in ``--processes`` fresh processes: the speed of one design moves by up to 15 % from one process to the next
while the designs alternate within each (measured: the ratio of the sampled to the continuous design's time per
step ranged over 1.06 to 1.33 in eight processes of the same code; the cause is not established), so one process
alone does not decide a comparison.

Then the cost of accuracy (:func:`accuracy_costs`): on the issue's example, both designs' tracking floor and wall
time per simulated second at 10, 100 and 1,000 Hz, since a design that does more per step can need far fewer steps.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import itertools
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import NamedTuple

import numpy as np

from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core.simulate import simulate

#: The designs whose speed the benchmarks print: (``controller.design``, ``controller.u_hold``).
DESIGN_HOLDS = (("continuous", "zoh"), ("sampled", "zoh"), ("sampled", "ramp"))
#: Steps per run: Figure 1 at 100 Hz continued to 1,000 s.
STEPS = 100_000


class Rate(NamedTuple):
    """The measured speed of one design and law."""

    design: str
    u_hold: str
    law: str
    n_theta: int
    states: int
    loop: float       #: median steps/s of the closed loop alone
    best: float       #: best steps/s of the closed loop alone
    total: float      #: median steps/s with the set-up (design, filter bank, the run's arrays)

    @property
    def label(self) -> str:
        return f"{self.design}, ramp hold" if self.u_hold == "ramp" else self.design


@contextlib.contextmanager
def one_core() -> Iterator[None]:
    """Run the block on this process's first allowed core, then on all of them again (children inherit it)."""
    cores = os.sched_getaffinity(0) if hasattr(os, "sched_setaffinity") else None
    if cores is not None:
        os.sched_setaffinity(0, {sorted(cores)[0]})
    try:
        yield
    finally:
        if cores is not None:
            os.sched_setaffinity(0, cores)


def design_rates(config: str = "config/fig1.yaml", repeat: int = 7, steps: int = STEPS) -> list[Rate]:
    """Steps/s of every design of :data:`DESIGN_HOLDS` with the gradient and the least-squares law, on one core."""
    with one_core():
        base = load_scenario(config)
        least_squares = scenario_from_dict(dict(base.raw, controller=dict(base.raw["controller"],
                                                                          law="least_squares"))).law
        cases = [dataclasses.replace(base, controller_design=design, law=law, u_hold=u_hold)
                 for (design, u_hold), law in itertools.product(DESIGN_HOLDS, (base.law, least_squares))]
        for sc in cases:
            simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), 10)   # compile or load the cache
        loop: list[list[float]] = [[] for _ in cases]
        total: list[list[float]] = [[] for _ in cases]
        for _ in range(repeat):
            for i, sc in enumerate(cases):
                t0 = time.perf_counter()
                r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), steps)
                total[i].append(steps / (time.perf_counter() - t0))
                loop[i].append(steps / r.wall_time)
        c = [sc.make_controller() for sc in cases]
        return [Rate(sc.controller_design, sc.u_hold, sc.law.kind, ci.n_theta, ci.bank.Phi.shape[0],
                     statistics.median(lo), max(lo), statistics.median(to))
                for sc, ci, lo, to in zip(cases, c, loop, total, strict=True)]


def process_rates(processes: int, config: str = "config/fig1.yaml", repeat: int = 7, steps: int = STEPS) -> list[list[Rate]]:
    """:func:`design_rates` measured in ``processes`` fresh interpreters, one after another."""
    out = []
    for _ in range(processes):
        cmd = [sys.executable, "-m", "refmrac_ros.bench.sim", "--json", "--config", config, "--repeat", str(repeat),
               "--steps", str(steps)]
        done = subprocess.run(cmd, check=True, capture_output=True, text=True)
        out.append([Rate(*r) for r in json.loads(done.stdout)])
    return out


def combined(runs: list[list[Rate]]) -> tuple[list[Rate], dict[tuple[str, str, str], list[float]]]:
    """The median over processes of each case's rates, and each case's ratio to the continuous design per process."""
    rates = [Rate(*case[0][:5], statistics.median(r.loop for r in case), max(r.best for r in case),
                  statistics.median(r.total for r in case)) for case in zip(*runs, strict=True)]
    ratios: dict[tuple[str, str, str], list[float]] = {}
    for run in runs:
        cont = {r.law: r.loop for r in run if r.design == "continuous"}
        for r in run:
            if r.design != "continuous":
                ratios.setdefault((r.label, r.law, r.design), []).append(r.loop / cont[r.law])
    return rates, ratios


class Cost(NamedTuple):
    """What one design costs for the tracking it gives on the issue's example (:func:`accuracy_costs`)."""

    design: str
    rate: float
    floor: float          #: max |e| over the last 50 s of 100 s, at the samples and between them (rad)
    loop: float           #: median steps/s of the closed loop alone

    @property
    def wall_per_s(self) -> float:
        """Wall time per simulated second (s)."""
        return self.rate / self.loop


#: The rates :func:`accuracy_costs` compares at.
ACCURACY_RATES = (10.0, 100.0, 1000.0)


def accuracy_costs(repeat: int = 3, rates=ACCURACY_RATES) -> list[Cost]:
    """Floor and speed of both designs on the issue's example (aircraft follower, second-order leader unlike it,
    ``theta*``; :mod:`refmrac_ros.bench.sampled`) at each of ``rates``, on one core.

    Steps/s alone favour the design that does less per step; what a user pays for a given tracking error is the wall
    time per simulated second at the rate that reaches it.
    """
    from refmrac_ros.bench.sampled import SINE, UNLIKE, controller, run
    from refmrac_ros.core.aircraft import aircraft
    from refmrac_ros.core.systems import Leader, Plant

    plant = aircraft()
    cases = [(d, rate) for rate in rates for d in ("continuous", "sampled")]
    floors = {}
    for d, rate in cases:
        r = run(plant, UNLIKE, d, rate, ref=SINE)
        floors[d, rate] = max(r.max_abs_e(50.0), r.max_abs_e_between(50.0))
    loop: dict[tuple[str, float], list[float]] = {c: [] for c in cases}
    with one_core():
        for _ in range(repeat):
            for d, rate in cases:
                steps = int(100.0 * rate)
                r = simulate(Leader(UNLIKE, np.zeros(UNLIKE.n), SINE, 1 / rate), Plant(plant, 1 / rate),
                             controller(plant, UNLIKE, d, rate), steps)
                loop[d, rate].append(steps / r.wall_time)
    return [Cost(d, rate, floors[d, rate], statistics.median(loop[d, rate])) for d, rate in cases]


def accuracy_saving(costs: list[Cost]) -> tuple[Cost, Cost] | None:
    """``(best, cheap)``: the continuous design's lowest floor, and the sampled design's cheapest rate (wall time per
    simulated second) that tracks at least as well; None when no rate of the sampled design does.
    """
    best = min((c for c in costs if c.design == "continuous"), key=lambda c: c.floor)
    match = [c for c in costs if c.design == "sampled" and c.floor <= best.floor]
    return (best, min(match, key=lambda c: c.wall_per_s)) if match else None


def print_accuracy_costs(costs: list[Cost]) -> None:
    """The table of :func:`accuracy_costs`, and what the sampled design saves against the continuous design's best."""
    print("issue's example (aircraft, second-order leader unlike it, theta*), 100 s, one core: floor = max |e| over "
          "the last 50 s at and between the samples")
    for c in costs:
        print(f"  {c.design:<11} {c.rate:>6g} Hz: floor {c.floor:.1e} rad, {c.loop:>10,.0f} steps/s, "
              f"{1e6 * c.wall_per_s:.1f} us per simulated second")
    saving = accuracy_saving(costs)
    if saving is not None:
        best, cheap = saving
        print(f"  the sampled design at {cheap.rate:g} Hz tracks to {cheap.floor:.1e} rad, below the continuous "
              f"design's {best.floor:.1e} at {best.rate:g} Hz, in {best.wall_per_s / cheap.wall_per_s:.0f} times less "
              "wall time per simulated second")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench-sim", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="config/fig1.yaml")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--steps", type=int, default=STEPS)
    ap.add_argument("--processes", type=int, default=5)
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)   # one process's rates, for the parent
    args = ap.parse_args(argv)
    if args.json:
        print(json.dumps([list(r) for r in design_rates(args.config, args.repeat, args.steps)]))
        return 0
    rates, ratios = combined(process_rates(args.processes, args.config, args.repeat, args.steps))
    print(f"offline simulator, {args.config}, {args.steps:,} steps per run, one core, {args.repeat} interleaved runs "
          f"in each of {args.processes} processes (medians over the processes)")
    for r in rates:
        print(f"  {r.label:<25} {r.law:<14} {r.n_theta} parameters, {r.states} filter states: "
              f"closed loop {r.loop:>10,.0f} steps/s (best {r.best:,.0f}), with set-up {r.total:,.0f}")
    for (label, law, _), q in ratios.items():
        print(f"  {label} / continuous, {law}: {statistics.median(q):.2f} of the continuous design's steps/s "
              f"(processes: {min(q):.2f} to {max(q):.2f})")
    print(f"  target {100_000:,} steps/s")
    print_accuracy_costs(accuracy_costs())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
