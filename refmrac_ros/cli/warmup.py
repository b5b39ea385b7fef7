"""``python -m refmrac_ros.cli.warmup``: compile the numba kernels once, into numba's cache.

The set-up step of ``./scripts/demo`` and ``./scripts/test`` runs it, so that
the first simulation, node or test after a fresh clone does not pay for the
compilation (about 40 s on the reference machine). It runs a few steps of
every shipped scenario, with each adaptive law and design, through both the
offline loop and the nodes' per-sample step code.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core.simulate import simulate
from refmrac_ros.errors import RefmracError

CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"


def warm(config_dir: Path = CONFIG_DIR, steps: int = 20) -> int:
    """Run ``steps`` samples of each scenario in ``config_dir``; the number of scenarios run."""
    n = 0
    for path in sorted(config_dir.glob("*.yaml")):
        if path.name.endswith(".params.yaml"):
            continue
        sc = load_scenario(path)
        variants = [sc]
        try:
            variants.append(scenario_from_dict({**sc.raw, "controller": {**sc.raw["controller"], "design": "sampled"}}))
        except RefmracError:
            pass          # e.g. a rate too low for the sampled design: the continuous one still compiles
        for variant in variants:
            ctrl = variant.make_controller()
            simulate(variant.make_leader(), variant.make_plant(), ctrl, steps, between=2)
            ctrl.warm_up()
            variant.make_plant().warm_up()
            variant.make_leader().warm_up()
        n += 1
    return n


def main(argv=None) -> int:
    t0 = time.monotonic()
    n = warm()
    print(f"[setup] numba kernels compiled and cached ({n} scenarios, {time.monotonic() - t0:.1f} s)",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
