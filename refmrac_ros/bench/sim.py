"""Offline simulator speed on the Section 6 scenario (steps per second, one core).

Usage: ``scripts/bench sim [--config config/fig1.yaml] [--repeat 5]``
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import os
import statistics
import time

from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core.simulate import simulate

#: The designs whose speed the benchmarks print: (``controller.design``, ``controller.u_hold``).
DESIGN_HOLDS = (("continuous", "zoh"), ("sampled", "zoh"), ("sampled", "ramp"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench-sim", description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="config/fig1.yaml")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    base = load_scenario(args.config)
    least_squares = scenario_from_dict(dict(base.raw, controller=dict(base.raw["controller"],
                                                                      law="least_squares"))).law
    for (design, u_hold), law in itertools.product(DESIGN_HOLDS, (base.law, least_squares)):
        sc = dataclasses.replace(base, controller_design=design, law=law, u_hold=u_hold)
        simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), 10)  # compile or load the cache
        loop_rates, total_rates = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            c = sc.make_controller()
            r = simulate(sc.make_leader(), sc.make_plant(), c, sc.steps)
            total = time.perf_counter() - t0
            loop_rates.append(r.steps / r.wall_time)
            total_rates.append(r.steps / total)
        hold = ", ramp hold" if u_hold == "ramp" else ""
        print(f"offline simulator, scenario {sc.name} ({sc.scheme}, {design} design{hold}, {law.kind} law, "
              f"{c.n_theta} parameters, {c.bank.Phi.shape[0]} filter states), {sc.steps} steps, one core, {args.repeat} runs")
        print(f"  closed loop only         median {statistics.median(loop_rates):>12,.0f} steps/s  "
              f"(best {max(loop_rates):,.0f})")
        print(f"  with set-up (design etc) median {statistics.median(total_rates):>12,.0f} steps/s")
    print(f"  target                   {100_000:>19,} steps/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
