"""Study of the sampled-data design: tracking floors and robustness (tables of docs/sampled_design.md).

Usage: ``scripts/bench sampled [--quick]``.  Prints Markdown tables; every
number comes from the runs made here (deterministic, offline).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from refmrac_ros.bench import study_main
from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core.aircraft import aircraft
from refmrac_ros.core.controller import AdaptiveController, sampled_loop_radius
from refmrac_ros.core.design import nominal_design
from refmrac_ros.core.laws import GRADIENT, default_law
from refmrac_ros.core.lti import StateSpace, poly_from_roots, zoh
from refmrac_ros.core.random_models import random_leader_follower
from refmrac_ros.core.reference import Reference
from refmrac_ros.core.sampled import held_input_floor
from refmrac_ros.core.simulate import simulate
from refmrac_ros.core.systems import Leader, Plant

UNLIKE = StateSpace.from_arrays([[0.0, 1.0], [-6.1379, -4.9549]], [0.0, 1.0], [6.1379, 0.0])
SINE = Reference("sine", (0.1, 0.4, 0.0))
TWO_SINES = Reference("sum", (), (Reference("sine", (1.0, 0.4, 0.0)), Reference("sine", (0.5, 0.7, 0.3))))
RATES = (10, 20, 50, 100, 1000)
#: The rate (Hz) at which the continuous design stands in for the paper's continuous-time law (robustness_table).
LAW_RATE = 10_000.0


def random_case(seed: int):
    """The aircraft follower every third case, else a random one; a random leader unlike it."""
    rng = np.random.default_rng(1000 + seed)
    return random_leader_follower(rng, aircraft() if seed % 3 == 0 else None)


def study_scheme(leader) -> str:
    """The study's scheme behind ``leader``: ``of_ym``, or ``of_xm`` behind a first-order leader (no ``Lambda_e``)."""
    return "of_ym" if leader.n >= 2 else "of_xm"


def controller(plant, leader, design, rate, *, adaptive=False, scale=1.0, gain=500.0, theta=None, law=GRADIENT,
               scheme=None, u_hold="zoh"):
    """The study's controller: ``of_ym`` (``of_xm`` behind a first-order leader) unless ``scheme`` is given,
    ``P_m = (s + 1)^{n*}``, ``Lambda``, ``Lambda_e`` with roots at -2, from ``scale theta*`` (or ``theta(theta*)``).
    """
    scheme = scheme or study_scheme(leader)
    ns = plant.relative_degree
    P_m = poly_from_roots([-1.0] * ns)
    Lam = poly_from_roots([-2.0] * (plant.n - 1))
    Lam_e = poly_from_roots([-2.0] * (leader.n - 1)) if leader.n >= 2 else None
    nd = nominal_design(scheme, plant, leader, P_m, Lam, Lam_e)
    th = scale * nd.theta if theta is None else theta(nd.theta)
    return AdaptiveController(scheme=scheme, n=plant.n, n_m=leader.n, P_m=P_m, rate=rate, Gamma=gain, gamma=gain,
                              sign_kp=int(np.sign(nd.rho)), theta0=th, rho0=scale * nd.rho, Lambda=Lam,
                              Lambda_e=Lam_e, hold="foh", adaptive=adaptive, design=design, law=law, u_hold=u_hold)


def run(plant, leader, design, rate, *, ref=TWO_SINES, T=100.0, adaptive=False, scale=1.0, gain=500.0,
        theta=None, law=GRADIENT, scheme=None, u_hold="zoh"):
    """The study's closed loop (:func:`controller`) over ``T`` s, with the error at 9 instants inside every period."""
    c = controller(plant, leader, design, rate, adaptive=adaptive, scale=scale, gain=gain, theta=theta, law=law,
                   scheme=scheme, u_hold=u_hold)
    return simulate(Leader(leader, np.zeros(leader.n), ref, 1 / rate), Plant(plant, 1 / rate, u_hold=u_hold), c,
                    int(T * rate), between=10)


def rel(r, t_from: float) -> tuple[float, float]:
    ym = float(np.max(np.abs(r.y_m)))
    return r.max_abs_e(t_from) / ym, r.max_abs_e_between(t_from) / ym


#: The designs a study compares: (label, ``controller.design``, ``controller.u_hold``).
HELD = (("continuous", "continuous", "zoh"), ("sampled", "sampled", "zoh"))


def floor_table(quick: bool, designs=HELD) -> list[str]:
    """The floors of ``designs`` (nominal and adaptive) on the issue's example and on the random leaders."""
    (base, d0, h0), (other, d1, h1) = designs
    out = ["### The issue's example: aircraft follower, second-order leader, `v_m = 0.1 sin 0.4t`, `of_ym`", "",
           "max |e| in rad (max |y_m| = 0.097); nominal: `theta*`, last 50 s of 100 s; adaptive: from `1.1 theta*`, "
           "`Gamma = gamma = 500`, last 60 s of 600 s. \"at / between\": at the samples / at 9 instants inside "
           "every period.", "",
           f"| rate | {base} nominal at / between | {other} nominal at / between | {base} adaptive | "
           f"{other} adaptive | Nyquist part of u ({other}) |",
           "|---|---|---|---|---|---|"]
    plant = aircraft()
    for rate in RATES:
        cells = []
        for _, d, u_hold in designs:
            r = run(plant, UNLIKE, d, rate, ref=SINE, u_hold=u_hold)
            cells.append(f"{r.max_abs_e(50):.1e} / {r.max_abs_e_between(50):.1e}")
            nyq = r.nyquist_u(50)
        for _, d, u_hold in designs:
            if rate > 100 and quick:
                cells.append("-")
                continue
            r = run(plant, UNLIKE, d, rate, ref=SINE, T=600.0, adaptive=True, scale=1.1, u_hold=u_hold)
            e = max(r.max_abs_e(540), r.max_abs_e_between(540))
            cells.append(f"{e:.1e}" if np.isfinite(e) else "diverged")
        out.append(f"| {rate} Hz | " + " | ".join(cells) + f" | {nyq:.1e} |")
    seeds = range(6 if quick else 18)
    out += ["", f"### Random leaders unlike the follower ({len(seeds)} cases)", "",
            "Followers: the aircraft every third case, else random minimum-phase of order 2-4, `n*` 1-3; leaders of "
            "order 1-6 and relative degree `n*`..`n_m`, no loop of their own, `v_m = sin 0.4t + 0.5 sin(0.7t + 0.3)`. "
            "Nominal `theta*`, worst of at / between the samples over the last 50 s of 100 s, relative to "
            "max |y_m|: median and worst case.", "",
            f"| rate | {base} median | {base} worst | {other} median | {other} worst | worst ratio |",
            "|---|---|---|---|---|---|"]
    cases = [random_case(s) for s in seeds]
    for rate in RATES:
        if quick and rate == 1000:
            continue
        c = np.array([max(rel(run(p, lead, d0, rate, u_hold=h0), 50)) for p, lead in cases])
        s = np.array([max(rel(run(p, lead, d1, rate, u_hold=h1), 50)) for p, lead in cases])
        out.append(f"| {rate} Hz | {np.median(c):.1e} | {c.max():.1e} | {np.median(s):.1e} | {s.max():.1e} | "
                   f"{_x(float(np.min(c / s)))}x |")
    parts = []
    for rate in (10, 100):
        by_ns: dict[int, list[tuple[float, float]]] = {}
        for (p, lead) in cases:
            fs = max(rel(run(p, lead, d1, rate, u_hold=h1), 50))
            fc = max(rel(run(p, lead, d0, rate, u_hold=h0), 50))
            by_ns.setdefault(p.relative_degree, []).append((fs, fc / fs))
        parts.append(f"{rate} Hz: " + "; ".join(
            f"`n* = {k}` worst {max(f for f, _ in v):.1e}, least ratio {_x(min(q for _, q in v))}x ({len(v)})"
            for k, v in sorted(by_ns.items())))
    out += ["", f"The {other} design by the follower's relative degree (worst floor relative to max |y_m|, least ratio "
            f"{base} / {other}, number of cases): " + "; ".join(parts) + "."]
    return out


def held_floor(plant: StateSpace, r, rate: float, t_from: float = 50.0) -> float:
    """:func:`held_input_floor` on the largest slope of ``u`` after ``t_from``, in the units of ``y``.

    (A run that tracks: its ``u`` is within ``O(h^2)`` of the control that tracks exactly.)
    """
    u = np.asarray(r.u).ravel()[int(t_from * rate):]
    slope = float(np.max(np.abs(np.diff(u)))) * rate
    k_p = plant.markov(plant.relative_degree - 1)          # c A^(n*-1) b
    return held_input_floor(k_p, slope, 1.0 / rate, plant.relative_degree)


def held_floor_table(quick: bool) -> list[str]:
    """The floor no held input avoids, against the sampled design's, the continuous design's and the targets."""
    seeds = range(6 if quick else 18)
    cases = [("example", aircraft(), UNLIKE, SINE)] + [(f"random {s}", *random_case(s), TWO_SINES) for s in seeds]
    out = [f"### The floor no held input avoids ({len(cases)} cases)", "",
           "`2 |k_p| max |du/dt| (h/4)^(n*+1) / (n*+1)!` (\"Limits\"), `du/dt` from the nominal sampled run; "
           "nominal floors as above (worst of at / between, last 50 s of 100 s), relative to max |y_m|. "
           "The issue's example and every `n* = 1` case, then the range of the others.", "",
           "| case | n* | 10 Hz bound | sampled | continuous / bound | 100 Hz bound | sampled | continuous / bound |",
           "|---|---|---|---|---|---|---|---|"]
    others: dict[int, list[float]] = {}
    for name, plant, lead, ref in cases:
        cells = []
        for rate in (10, 100):
            s = run(plant, lead, "sampled", rate, ref=ref)
            c = run(plant, lead, "continuous", rate, ref=ref)
            ym = float(np.max(np.abs(s.y_m)))
            b = held_floor(plant, s, rate) / ym
            fs, fc = max(rel(s, 50)), max(rel(c, 50))
            cells += [f"{b:.1e}", f"{fs:.1e} ({fs / b:.1f}x)", f"{fc / b:.0f}"]
            others.setdefault(plant.relative_degree, []).append(fs / b)
        if plant.relative_degree == 1 or name == "example":
            out.append(f"| {name} | {plant.relative_degree} | " + " | ".join(cells) + " |")
    rest = "; ".join(f"`n* = {ns}`: {_x(min(r))} to {_x(max(r))} times the bound ({len(r) // 2} "
                     f"case{'s' if len(r) > 2 else ''})"
                     for ns, r in sorted(others.items()) if ns > 1)
    out += ["", f"The sampled design's floor for the other cases, at both rates: {rest}."]
    return out


def _x(v: float) -> str:
    """A ratio to two significant figures (``1.3``, ``42``, ``2,182``)."""
    return f"{v:.1f}" if v < 10 else f"{v:,.0f}"


def low_rate_table(quick: bool) -> list[str]:
    """Loop stability at coarse rates on random followers and leaders: both designs at theta*."""
    count = 50 if quick else 150
    out = [f"### Coarse rates: the follower's loop at `theta*` ({count} random cases)", "",
           "Random followers (the aircraft every third case) and leaders unlike them, as above; nominal `theta*`. "
           "\"unstable\": spectral radius of the sampled closed loop >= 1 (`sampled_loop_radius`, the kernel's step "
           "as a linear map), which the sampled design's rate check refuses; runs of 100 s confirm it (max |e| "
           "over the last 50 s above 10 max |y_m|, or not finite).", "",
           "| rate | continuous unstable | sampled unstable | sampled runs that diverge | of them refused by the check |",
           "|---|---|---|---|---|"]
    cases = []
    for seed in range(count):
        rng = np.random.default_rng(5000 + seed)
        cases.append(random_leader_follower(rng, aircraft() if seed % 3 == 0 else None))
    for rate in (5, 6, 8, 10, 20):
        unstable = {"continuous": 0, "sampled": 0}
        diverged = refused = 0
        for plant, lead in cases:
            radius = {d: sampled_loop_radius(controller(plant, lead, d, rate), plant) for d in unstable}
            for d in unstable:
                unstable[d] += int(radius[d] >= 1.0)
            e = max(rel(run(plant, lead, "sampled", rate), 50))
            if not (np.isfinite(e) and e < 10.0):
                diverged += 1
                refused += int(radius["sampled"] >= 1.0)
        out.append(f"| {rate} Hz | {unstable['continuous']} | {unstable['sampled']} | {diverged} | {refused} |")
    return out


def adaptive_random_table(quick: bool) -> list[str]:
    """Adaptive floors on the random leaders: least squares (default settings) from ``1.1 theta*``."""
    seeds = range(6 if quick else 18)
    out = [f"### Adaptive, random leaders ({len(seeds)} cases): least squares from `1.1 theta*`", "",
           "`law: least_squares` with the default settings (docs/adaptive_laws.md); worst of at / between the "
           "samples over the last 60 s of 600 s, relative to max |y_m|, against the nominal sampled controller's "
           "(last 50 s of 100 s) and the continuous design's with the same law and start (least ratio over the "
           "cases, and over the `n* = 1` cases).", "",
           "| rate | adaptive median | adaptive worst | below 1e-5 | nominal worst | worst adaptive / nominal | "
           "continuous adaptive median | least continuous / sampled (`n* = 1`) |",
           "|---|---|---|---|---|---|---|---|"]
    cases = [random_case(s) for s in seeds]
    first = np.array([p.relative_degree == 1 for p, _ in cases])
    for rate in (10, 100):
        law = default_law("least_squares", 1.0 / rate)
        a, c = (np.array([max(rel(run(p, lead, d, rate, T=600.0, adaptive=True, scale=1.1, law=law), 540.0))
                          for p, lead in cases]) for d in ("sampled", "continuous"))
        n = np.array([max(rel(run(p, lead, "sampled", rate), 50)) for p, lead in cases])
        out.append(f"| {rate} Hz | {np.median(a):.1e} | {a.max():.1e} | {int(np.sum(a < 1e-5))}/{a.size} | "
                   f"{n.max():.1e} | {np.max(a / n):.2f} | {np.median(c):.1e} | {np.min(c / a):,.0f}x "
                   f"({np.min((c / a)[first]):,.0f}x) |")
    return out


def robustness_table(quick: bool, designs=HELD) -> list[str]:
    """Robustness of ``designs[1]`` against ``designs[0]``: perturbed initial estimates on Figure 2, fixed gains
    off ``theta*`` on the issue's example.

    Where ``designs[1]`` ends above ``designs[0]``, the table gives ``designs[0]`` at :data:`LAW_RATE` too, against
    itself at 100 Hz: near the paper's continuous-time law, of which the sampled designs are a faithful
    implementation; when it is above as well, the excess is the law's own transient, which the 100 Hz hold lowers.
    """
    (base, base_design, base_hold), (other, *_) = designs
    out = ["### Initial estimates perturbed per component (Figure 2, 100 Hz, paper gains)", "",
           "`theta(0) = theta* (1 + delta)`, `delta_i` uniform in `[-p, p]`, 20 seeds each; max |e| over the last "
           f"10 s of 100 s (rad). Where the {other} design ends above the {base} design: the {base} design at "
           f"{LAW_RATE:,.0f} Hz, against itself at 100 Hz (its limit, the paper's continuous-time law).", "",
           f"| p | design | bounded | median | worst | {other} <= {base} | where above: seed: {other} / {base}, "
           f"{base} at {LAW_RATE:,.0f} / 100 Hz |",
           "|---|---|---|---|---|---|---|"]
    sc = load_scenario("config/fig2.yaml")
    fast = scenario_from_dict(dict(sc.raw, rate=LAW_RATE))

    def error(scenario, th0, design, u_hold) -> float:
        s = dataclasses.replace(scenario, theta0=th0, controller_design=design, u_hold=u_hold)
        e = simulate(s.make_leader(), s.make_plant(), s.make_controller(), s.steps).max_abs_e(90.0)
        return e if np.isfinite(e) and e < 10 else np.inf

    for pct in (0.01, 0.03) if quick else (0.01, 0.03, 0.10):
        starts = [sc.design.theta * (1 + np.random.default_rng(seed).uniform(-pct, pct, sc.design.theta.size))
                  for seed in range(20)]
        res = {label: np.array([error(sc, th0, d, u_hold) for th0 in starts]) for label, d, u_hold in designs}
        above = np.flatnonzero(res[other] > res[base])
        law = [error(fast, starts[i], base_design, base_hold) / res[base][i] for i in above]
        for label, _, _ in designs:
            e = res[label]
            fin = e[np.isfinite(e)]
            better = int(np.sum(res[other] <= res[base]))
            out.append(f"| ±{pct:.0%} | {label} | {fin.size}/20 | {np.median(fin):.1e} | {fin.max():.1e} | "
                       + (f"{better}/20 (worst ratio {np.max(res[other] / res[base]):.4f}) | "
                          + "; ".join(f"{i}: {res[other][i] / res[base][i]:.4f}, {q:.4f}"
                                      for i, q in zip(above, law, strict=True))
                          if label == other else " |") + " |")
    out += ["", "### Fixed gains off `theta*` (adaptation off): the issue's example at 100 Hz", "",
            "`theta = theta* (1 + delta)`, 20 seeds per `p`; a run is stable when max |e| stays below 1 rad over 100 s.",
            "The naive one-step discrete design (`u = [r_m(k) - (c A_d - p c) x] / (c b_d)`, sampled plant, "
            "`p = e^{-h}`) is given by the largest closed-loop eigenvalue with its gain off by `p` in one direction.", "",
            f"| p | {base} stable | {other} stable | naive discrete max abs eig |", "|---|---|---|---|"]
    plant = aircraft()
    h = 0.01
    Phi, G = zoh(plant.A, plant.b.reshape(-1, 1), h)
    G = G[:, 0]
    pz = np.exp(-h)
    K = (plant.c @ Phi - pz * plant.c) / (plant.c @ G)
    for pct in (0.01, 0.03, 0.1, 0.3):
        stable = {}
        for label, d, u_hold in designs:
            ok = 0
            for seed in range(20):
                rng = np.random.default_rng(seed)
                r = run(plant, UNLIKE, d, 100, ref=SINE, u_hold=u_hold,
                        theta=lambda t, rng=rng, pct=pct: t * (1 + rng.uniform(-pct, pct, t.size)))
                ok += int(np.all(np.isfinite(r.e)) and r.max_abs_e() < 1.0)
            stable[label] = ok
        eig = max(np.max(np.abs(np.linalg.eigvals(Phi - np.outer(G, K * (1 + s * pct))))) for s in (-1, 1))
        out.append(f"| ±{pct:.0%} | {stable[base]}/20 | {stable[other]}/20 | {eig:.3f} |")
    return out


def main(argv=None) -> int:
    return study_main("sampled", __doc__, [lambda q: ["## Tracking floors", ""] + floor_table(q), held_floor_table,
                                           adaptive_random_table,
                                           lambda q: ["## Robustness", ""] + robustness_table(q), low_rate_table],
                      argv, quick_help="fewer cases and no 1 kHz adaptive runs")


if __name__ == "__main__":
    raise SystemExit(main())
