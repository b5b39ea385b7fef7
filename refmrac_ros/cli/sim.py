"""``refmrac-sim``: run a scenario in the offline simulator (no ROS).

Writes ``summary.json``, ``summary.txt``, ``trajectories.npz`` and the
Figure-style plots into ``--out`` and prints the summary. A formation config
(a ``followers:`` list) is simulated follower by follower in the order of
their ``tracks`` links; its summary has a ``followers`` map.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from refmrac_ros.cli import run_cli
from refmrac_ros.config import Formation, load_config
from refmrac_ros.core.formation import FormationResult, simulate_formation
from refmrac_ros.core.simulate import SimResult, simulate
from refmrac_ros.errors import ConfigError
from refmrac_ros.files import ResultFolder, auto_folder, open_output, output_folder, write_output
from refmrac_ros.jsontext import json_text
from refmrac_ros.orchestration.budget import check_sim_fits
from refmrac_ros.report.metrics import formation_metrics, settling_text, tracking_metrics
from refmrac_ros.report.plots import plot_estimates, plot_formation, plot_tracking


def summarize(sc, r: SimResult) -> dict:
    """Summary of an offline run: metrics, final estimates and speed."""
    return {
        "scenario": sc.name,
        "scheme": sc.scheme,
        "rate_hz": sc.rate,
        "duration_s": sc.duration,
        "steps": r.steps,
        "y_m_final": float(r.y_m[-1]),
        "metrics": tracking_metrics(r.t, r.e),
        "theta_final": r.theta[-1].tolist(),
        "theta_names": r.theta_names,
        "rho_final": float(r.rho[-1]),
        "theta_star": sc.design.theta.tolist(),
        "rho_star": sc.design.rho,
        "rho_star_final": float(sc.changes[-1].model.transfer_function().k_p) if sc.changes else sc.design.rho,
        "adaptive": sc.adaptive,
        "robust": sc.robust.as_dict(),
        "conditions": {"noise_y_std": sc.noise.std, "noise_y_m_std": sc.leader_noise.std,
                       "input_disturbance": sc.disturbance_desc, "changes_at_s": [c.at for c in sc.changes]},
        "steps_per_s": r.steps / r.wall_time if r.wall_time > 0 else None,
        "design": sc.controller_design,
        "u_hold": sc.u_hold,
        "law": sc.law.as_dict(),
        "between": _between(r),
    }


def _between(r: SimResult) -> dict | None:
    """Error between the samples and the Nyquist component of ``u`` (last 10 s and whole run)."""
    if r.e_between is None:
        return None
    t_end = float(r.t[-1])
    w = min(10.0, t_end)
    return {"points_per_period": r.between, "window_s": w,
            "max_abs_e_between_last_window": r.max_abs_e_between(t_end - w),
            "max_abs_e_between": r.max_abs_e_between(),
            "nyquist_u_last_window": r.nyquist_u(t_end - w)}


def summary_text(s: dict) -> str:
    m = s["metrics"]
    lines = [
        f"scenario {s['scenario']} ({s['scheme']}, {s['design']} design, {s.get('law', {}).get('kind', 'gradient')} "
        f"law), {s['steps']} samples at {s['rate_hz']:g} Hz",
        f"  y_m at end          {s['y_m_final']:+.6f} rad",
        f"  max |e| overall     {m['max_abs_e']:.3e} rad",
        f"  max |e| first {m['window_s']:g} s  {m['max_abs_e_first_window']:.3e} rad",
        f"  max |e| last {m['window_s']:g} s   {m['max_abs_e_last_window']:.3e} rad",
        f"  RMS e               {m['rms_e']:.3e} rad",
        f"  settling to 1e-4    {settling_text(m['settling_time_1e-4'])}",
        f"  rho final           {s['rho_final']:+.6f} (rho* = {s['rho_star_final']:+.6f})",
    ]
    b = s.get("between")
    if b:
        lines.append(f"  between samples     max |e| last {b['window_s']:g} s {b['max_abs_e_between_last_window']:.3e} rad "
                     f"({b['points_per_period']} points per period)")
        lines.append(f"  Nyquist part of u   {b['nyquist_u_last_window']:.3e} (last {b['window_s']:g} s)")
    if s.get("steps_per_s"):
        lines.append(f"  simulator speed     {s['steps_per_s']:,.0f} steps/s (the loop, kernels loaded beforehand)")
    return "\n".join(lines)


def write_outputs(out: Path, sc, r: SimResult) -> dict:
    output_folder(out)
    s = summarize(sc, r)
    write_output(out / "summary.json", json_text(s), replace=True)
    write_output(out / "summary.txt", summary_text(s) + "\n", replace=True)
    with open_output(out / "trajectories.npz", "wb", replace=True) as fh:
        np.savez_compressed(fh, t=r.t, y=r.y, y_m=r.y_m, u=r.u, u_m=r.u_m, e=r.e,
                            epsilon=r.epsilon, theta=r.theta, rho=r.rho, theta_names=np.array(r.theta_names),
                            y_meas=r.y_meas, y_m_meas=r.y_m_meas, d=r.d,
                            **({"u_slope": r.u_slope} if r.u_slope is not None else {}))
    title = f"{sc.name}: {sc.description or sc.scheme}"
    plot_tracking(out / "tracking.png", r.t, r.e, r.y, r.y_m, title,
                  events={"plant change": [ch.at for ch in sc.changes]})
    plot_estimates(out / "estimates.png", r.t, r.theta, r.theta_names, r.u, r.u_m, title, rho=r.rho,
                   theta_star=sc.design.theta, rho_star=sc.design.rho)
    return s


def summarize_formation(fm: Formation, r: FormationResult) -> dict:
    """Summary of an offline formation run: per-follower metrics, and the chain's error amplification."""
    followers = formation_metrics(r.t, r.e, {m.name: m.tracks for m in fm.members})
    for m in fm.members:
        followers[m.name] |= {"scheme": m.pair.scheme, "theta_final": r.theta[m.name][-1].tolist()}
    return {"scenario": fm.name, "rate_hz": fm.rate, "duration_s": fm.duration, "steps": fm.steps,
            "order": r.order, "followers": followers}


def formation_text(s: dict) -> str:
    lines = [f"formation {s['scenario']}: {len(s['followers'])} followers, {s['steps']} samples at {s['rate_hz']:g} Hz",
             f"  {'follower':12s} {'tracks':12s} {'max |e|':>10s} {'first 10 s':>10s} {'last 10 s':>10s} "
             f"{'L2 ratio':>9s}"]
    for name, f in s["followers"].items():
        ratio = f"{f['l2_ratio_to_tracked']:.3f}" if "l2_ratio_to_tracked" in f else "-"
        lines.append(f"  {name:12s} {f['tracks']:12s} {f['max_abs_e']:10.3e} {f['max_abs_e_first_window']:10.3e} "
                     f"{f['max_abs_e_last_window']:10.3e} {ratio:>9s}")
    return "\n".join(lines)


def _run_formation(fm: Formation, out: Path) -> int:
    followers = fm.make_followers()
    check_sim_fits(fm.steps, sum(12 + f.controller.n_theta for f in followers), 0)
    r = simulate_formation(fm.make_leader(), followers, fm.steps)
    if not all(np.all(np.isfinite(u)) for u in r.u.values()):
        raise ConfigError("controller", "the simulated formation diverged (non-finite u); check gains and sign_kp")
    output_folder(out)
    s = summarize_formation(fm, r)
    write_output(out / "summary.json", json_text(s), replace=True)
    write_output(out / "summary.txt", formation_text(s) + "\n", replace=True)
    arrays = {"t": r.t, "y_m": r.y_m, "u_m": r.u_m}
    for n in r.order:
        arrays.update({f"y_{n}": r.y[n], f"u_{n}": r.u[n], f"e_{n}": r.e[n], f"theta_{n}": r.theta[n],
                       f"rho_{n}": r.rho[n]})
    with open_output(out / "trajectories.npz", "wb", replace=True) as fh:
        np.savez_compressed(fh, **arrays)
    plot_formation(out / "formation.png", r.t, r.y_m, r.y, r.e, r.theta, f"{fm.name}: {len(fm.members)} followers")
    print(formation_text(s))
    print(f"wrote {out}/summary.txt, summary.json, trajectories.npz, formation.png")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="refmrac-sim", description=__doc__.splitlines()[0])
    ap.add_argument("config", help="scenario YAML (see config/fig1.yaml)")
    ap.add_argument("--out", type=Path, default=None,
                    help="output folder (default: a new runs/<name>-sim-<date>-<time>); a folder that holds "
                         "earlier results is refused unless --overwrite")
    ap.add_argument("--overwrite", action="store_true", help="replace what --out holds")
    ap.add_argument("--duration", type=float, default=None, help="override the duration (s)")
    ap.add_argument("--rate", type=float, default=None, help="override the sample rate (Hz)")
    ap.add_argument("--scheme", default=None, help="override the scheme")
    ap.add_argument("--between", type=int, default=10, metavar="M",
                    help="points per period at which the exact error between samples is computed (0: off; default 10)")
    args = ap.parse_args(argv)
    if args.between < 0 or args.between == 1 or args.between > 1000:
        raise ConfigError("--between", f"must be 0 (off) or 2 to 1000 points per period, got {args.between}")
    sc = load_config(args.config)
    if args.duration is not None or args.rate is not None or args.scheme is not None:
        sc = sc.with_overrides(rate=args.rate, duration=args.duration, scheme=args.scheme)
    out = args.out or auto_folder(f"{sc.name}-sim")
    output_folder(out, create=False)
    with ResultFolder(out, args.overwrite):        # refused, locked and checked before the work
        if isinstance(sc, Formation):
            return _run_formation(sc, out)
        return _run(sc, args, out)


def _run(sc, args, out: Path) -> int:
    ctrl = sc.make_controller()
    check_sim_fits(sc.steps, 12 + ctrl.n_theta, args.between)
    # Load (or compile) the kernels on throw-away objects first: the reported speed is the loop's alone.
    simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), 2, between=args.between)
    r = simulate(sc.make_leader(), sc.make_plant(), ctrl, sc.steps, between=args.between)
    if not np.all(np.isfinite(r.u)):
        raise ConfigError("controller", "the simulated loop diverged (non-finite u); check gains and sign_kp")
    s = write_outputs(out, sc, r)
    print(summary_text(s))
    print(f"wrote {out}/summary.txt, summary.json, trajectories.npz, tracking.png, estimates.png")
    return 0


def entry() -> None:
    sys.exit(run_cli("refmrac-sim", main))
