"""The three families of controllers side by side (issue #16): state, partial-state and output feedback.

Usage: ``scripts/bench families [--repeat 3]`` (also a section of ``scripts/bench results``).
Prints Markdown: per scheme its parameters, filter states (the filter bank's
state, ``W_m`` filters included), the offline loop's steps/s on one core
(Figure 1, median of ``repeat``) and max |e| over the last 10 s of each of
Figures 1-4 with the paper's gains and ``theta(0) = 1.1 theta*``. The
partial-state schemes measure ``y_0 = [q, theta]`` (``config/partial_fig*.yaml``;
``ps_ym0`` also the leader's ``[q, theta]``).
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics

import yaml

from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core.schemes import PARTIAL_SCHEMES, SCHEMES
from refmrac_ros.core.simulate import simulate

FAMILY = {"sf": "state", "of": "output", "ps": "partial state"}


def partial_variant(fig: int, scheme: str) -> dict:
    """``config/partial_fig<fig>.yaml`` as data, with ``scheme`` (``ps_ym0``: the leader's ``[q, theta]`` and
    ``Lambda_e = (s + 4)^2``, as the shipped configs' comment says; ``ps_xm``: no ``Lambda_e``).
    """
    raw = yaml.safe_load(open(f"config/partial_fig{fig}.yaml"))
    raw["scheme"] = scheme
    if scheme == "ps_ym0":
        raw["leader"]["C_m0"] = ["q", "theta"]
        raw["controller"]["Lambda_e"] = {"roots": [-4, -4]}
    elif scheme == "ps_xm":
        raw["controller"].pop("Lambda_e")
    return raw


def scenario(scheme: str, fig: int):
    """Figure ``fig`` with ``scheme``: the paper's config, or for a partial-state scheme :func:`partial_variant`."""
    if not scheme.startswith("ps"):
        return load_scenario(f"config/fig{fig}.yaml").with_overrides(scheme=scheme)
    return scenario_from_dict(partial_variant(fig, scheme))


def table(repeat: int = 3) -> list[str]:
    out = ["| family | scheme | parameters | filter states | steps/s (Fig. 1) | "
           "max \\|e\\| last 10 s: Fig. 1 | Fig. 2 | Fig. 3 | Fig. 4 |", "|---|---|---|---|---|---|---|---|---|"]
    for scheme in SCHEMES + PARTIAL_SCHEMES:
        errs = []
        rate = 0.0
        for fig in (1, 2, 3, 4):
            sc = scenario(scheme, fig)
            rates = []
            for _ in range(repeat if fig == 1 else 1):
                c = sc.make_controller()
                r = simulate(sc.make_leader(), sc.make_plant(), c, sc.steps)
                rates.append(r.steps / r.wall_time)
            if fig == 1:
                rate = statistics.median(rates)
                n_theta, states = c.n_theta, c.bank.Phi.shape[0]
            errs.append(r.max_abs_e(sc.duration - 10.0))
        out.append(f"| {FAMILY[scheme[:2]]} | `{scheme}` | {n_theta} | {states} | {rate:,.0f} | "
                   + " | ".join(f"{e:.2e}" for e in errs) + " |")
    return out


def lambda_table() -> list[str]:
    """Max |e| over the last 10 s of Figures 2-4 for the partial-state ``y_m`` forms and the roots of
    ``Lambda`` (``(s - a)^2``) and, for ``ps_ym0``, ``Lambda_e`` (``(s - b)^2``): the shipped choice is
    ``a = -3`` and, for ``ps_ym0``, ``b = -4``.
    """
    out = ["| scheme | `Lambda` roots | `Lambda_e` roots | Fig. 2 | Fig. 3 | Fig. 4 |", "|---|---|---|---|---|---|"]
    for scheme, lam, lam_e in (("ps_ym", -2, None), ("ps_ym", -3, None), ("ps_ym0", -2, -2), ("ps_ym0", -3, -2),
                               ("ps_ym0", -2, -4), ("ps_ym0", -3, -4)):
        errs = []
        for fig in (2, 3, 4):
            raw = copy.deepcopy(scenario(scheme, fig).raw)
            raw["controller"]["Lambda"] = {"roots": [lam, lam]}
            if lam_e is not None:
                raw["controller"]["Lambda_e"] = {"roots": [lam_e, lam_e]}
            sc = scenario_from_dict(raw)
            r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
            errs.append(r.max_abs_e(sc.duration - 10.0))
        le = "-2, -2, -2" if lam_e is None else f"{lam_e}, {lam_e}"
        out.append(f"| `{scheme}` | {lam}, {lam} | {le} | " + " | ".join(f"{e:.2e}" for e in errs) + " |")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench-families", description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    simulate(*(lambda s: (s.make_leader(), s.make_plant(), s.make_controller()))(scenario("ps_ym", 1)), 10)
    print("\n".join(table(args.repeat)))
    print()
    print("\n".join(lambda_table()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
