"""``python -m refmrac_ros.cli.warmup``: compile the numba kernels once, into numba's cache.

The set-up step of ``./scripts/demo`` and ``./scripts/test`` runs it, so that
the first simulation, node or test after a fresh clone does not pay for the
compilation (30 s as below on a clean clone, 2026-12-24; 35 s the same day while the loop of
first-order leaders compiled apart). It runs a few steps of
every shipped scenario, with each adaptive law and design, through both the
offline loop and the nodes' per-sample step code, and of followers behind
leaders of first and second order without a loop of their own (the shapes
numba specialises on that no shipped scenario has: no ``Lambda_e`` for a
first-order leader).

Most of the time goes to two compilations: the offline loop (21 s alone on a clean clone, 2026-12-24; one for
every model, since :func:`refmrac_ros.core.simulate.simulate` types a first-order model's one-entry ``Phi`` as
the others' views) and the nodes' step code (13 s). They are independent, so the nodes' part runs in a child
process, on the second core, while this process compiles the offline loop; a last pass over everything then
loads what both cached (about a second), and compiles whatever one of the two did not leave in the cache.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from refmrac_ros.config import Formation, load_config, scenario_from_dict
from refmrac_ros.core.formation import simulate_formation
from refmrac_ros.core.simulate import simulate
from refmrac_ros.errors import RefmracError

CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"


#: The parts the compilation splits into (:func:`main`): the nodes' per-sample step code, and the offline loop.
PARTS = ("nodes", "offline")


def warm(config_dir: Path = CONFIG_DIR, steps: int = 20, part: str | None = None) -> int:
    """Run ``steps`` samples of each scenario in ``config_dir`` through the offline loop and the nodes' step code
    (with ``part`` of :data:`PARTS`, only that part's); the number of scenarios run.
    """
    n = 0
    for path in sorted(config_dir.glob("*.yaml")):
        if path.name.endswith(".params.yaml"):
            continue
        sc = load_config(path)
        if isinstance(sc, Formation):                        # every pair's kernels: the nodes' step code
            if part != "offline":
                simulate_formation(sc.make_leader(), sc.make_followers(), steps)
            n += 1
            continue
        variants = [sc]
        try:
            variants.append(scenario_from_dict({**sc.raw, "controller": {**sc.raw["controller"], "design": "sampled"}}))
        except RefmracError:
            pass          # e.g. a rate too low for the sampled design: the continuous one still compiles
        for variant in variants:
            ctrl = variant.make_controller()
            if part != "nodes":
                simulate(variant.make_leader(), variant.make_plant(), ctrl, steps, between=2)
            if part != "offline":
                ctrl.warm_up()
                variant.make_plant().warm_up()
                variant.make_leader().warm_up()
        n += 1
    return n


def warm_step_pieces() -> None:
    """The adaptive law's step and the switching sigma on their own (the tests of the laws call them so: their
    compilation is the nodes' part's, which has time to spare beside the offline loops).
    """
    import numpy as np

    from refmrac_ros.core import kernels

    nt = 3
    P = np.eye(nt + 1)
    kernels._adapt(np.zeros(nt), np.array([-1.0]), np.ones(nt), 0.1, 0.1, 2.0, np.eye(nt), P, P.copy(), 1.0, -1.0,
                   0.01, np.zeros(kernels.N_MODS), np.empty(4 * (nt + 1)))
    kernels._switching_sigma(1.0, 0.1, 2.0)


def warm_unlike_leaders(steps: int = 20, part: str | None = None) -> int:
    """A few steps behind random leaders of order 1 (``of_xm``) and 2 (``of_ym``), both designs (the sampled one with
    both holds on ``u``) and both laws (with ``part`` of :data:`PARTS`, only that part's).
    """
    import numpy as np

    from refmrac_ros.core.controller import AdaptiveController
    from refmrac_ros.core.design import nominal_design
    from refmrac_ros.core.laws import GRADIENT, default_law
    from refmrac_ros.core.lti import poly_from_roots
    from refmrac_ros.core.random_models import random_model
    from refmrac_ros.core.reference import Reference
    from refmrac_ros.core.systems import Leader, Plant

    rng = np.random.default_rng(0)
    plant = random_model(rng, 3, 1)
    ref = Reference("sine", (0.1, 0.4, 0.0))
    n = 0
    for n_m, scheme in ((1, "of_xm"), (2, "of_ym")):
        leader = random_model(rng, n_m, 1)
        P_m, Lam = poly_from_roots([-1.0]), poly_from_roots([-2.0] * (plant.n - 1))
        Lam_e = poly_from_roots([-2.0] * (n_m - 1)) if n_m >= 2 else None
        nd = nominal_design(scheme, plant, leader, P_m, Lam, Lam_e)
        for design, u_hold in (("continuous", "zoh"), ("sampled", "zoh"), ("sampled", "ramp")):
            for law in (GRADIENT, default_law("least_squares", 0.01)):
                c = AdaptiveController(scheme=scheme, n=plant.n, n_m=n_m, P_m=P_m, rate=100.0, Gamma=5.0, gamma=5.0,
                                       sign_kp=int(np.sign(nd.rho)), theta0=nd.theta, rho0=nd.rho, Lambda=Lam,
                                       Lambda_e=Lam_e, hold="foh", design=design, law=law, u_hold=u_hold)
                p = Plant(plant, 0.01, u_hold=u_hold)
                if part != "offline":
                    p.warm_up()
                    c.warm_up()
                if part != "nodes":
                    simulate(Leader(leader, np.zeros(n_m), ref, 0.01), p, c, steps, between=10)
                n += 1
    return n


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--part"] and len(argv) == 2 and argv[1] in PARTS:     # the child of the call below
        warm(part=argv[1])
        warm_unlike_leaders(part=argv[1])
        if argv[1] == "nodes":
            warm_step_pieces()
        return 0
    if argv:
        print(f"refmrac_ros.cli.warmup: takes no arguments, got {' '.join(argv)}", file=sys.stderr)
        return 2
    t0 = time.monotonic()
    child = subprocess.Popen([sys.executable, "-m", "refmrac_ros.cli.warmup", "--part", PARTS[0]])
    try:
        warm(part=PARTS[1])
        warm_unlike_leaders(part=PARTS[1])
    finally:
        code = child.wait()
    if code:
        print(f"refmrac_ros.cli.warmup: compiling the nodes' kernels failed (exit {code})",
              file=sys.stderr)
        return 1
    n = warm()                 # loads both parts' kernels, and compiles what one of them did not cache
    warm_unlike_leaders()
    warm_step_pieces()
    print(f"[setup] numba kernels compiled and cached ({n} scenarios, {time.monotonic() - t0:.1f} s)",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
