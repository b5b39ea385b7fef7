"""What a sweep's table says: success rate with its confidence interval, percentiles, the worst runs, plots."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pyarrow as pa

from refmrac_ros.sweep.runner import STATUSES
from refmrac_ros.sweep.spec import SweepSpec

#: Percentiles of every metric in the summary.
PERCENTILES = (5, 25, 50, 75, 95, 100)


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of a proportion (95 % by default); ``(nan, nan)`` for ``n = 0``."""
    if n == 0:
        return float("nan"), float("nan")
    p = successes / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, centre - half), min(1.0, centre + half)


def _worst_first(spec: SweepSpec, values: np.ndarray) -> np.ndarray:
    """Indices from the worst to the best by the success metric (NaN first: no value is worst)."""
    key = -values if spec.success.op in ("<=", "<") else values
    key = np.where(np.isfinite(key), key, -np.inf)
    return np.argsort(key, kind="stable")


def summarize(spec: SweepSpec, table: pa.Table, total: int, worst: int = 5) -> dict:
    """The summary of a (possibly partial) table of ``total`` runs."""
    cols = table.to_pydict()
    status = cols.get("status", [])
    counts = {s: status.count(s) for s in STATUSES}
    valid = len(status) - counts["refused"]               # the runs that met the assumptions
    wins = int(sum(cols.get("success", [])))
    lo, hi = wilson(wins, valid)
    ok = np.array([s == "ok" for s in status], dtype=bool)
    pct = {}
    for m in spec.metrics:
        v = np.array(cols.get(m, []), dtype=float)[ok] if status else np.zeros(0)
        v = v[np.isfinite(v)]
        pct[m] = {f"p{p}": float(np.percentile(v, p)) for p in PERCENTILES} if v.size else {}
    main = np.array(cols.get(spec.success.metric, []), dtype=float)
    cand = np.flatnonzero(np.isin(np.array(status), ["ok", "diverged", "unstable"])) if status else np.zeros(0, int)
    order = cand[_worst_first(spec, main[cand])] if cand.size else cand
    varied = [c for c in table.column_names if c.startswith("v.")]
    worst_rows = [{"run": int(cols["run"][i]), "status": status[i], spec.success.metric: float(main[i]),
                   **{c: cols[c][i] for c in varied}} for i in order[:worst]]
    reasons: dict[str, int] = {}
    for s, r in zip(status, cols.get("reason", []), strict=False):
        if s != "ok":
            key = f"{s}: {r.split(':')[0][:80]}"
            reasons[key] = reasons.get(key, 0) + 1
    return {"sweep": spec.name, "runs": total, "done": len(status), "complete": len(status) == total,
            "counts": counts, "success": str(spec.success), "successes": wins, "valid_runs": valid,
            "success_rate": wins / valid if valid else float("nan"), "success_rate_ci95": [lo, hi],
            "percentiles": pct, "worst": worst_rows,
            "reasons": dict(sorted(reasons.items(), key=lambda kv: -kv[1])[:20])}


def summary_text(s: dict) -> str:
    """The summary as the lines ``refmrac-sweep`` prints."""
    c = s["counts"]
    lo, hi = s["success_rate_ci95"]
    lines = [f"sweep {s['sweep']}: {s['done']} of {s['runs']} runs" + ("" if s["complete"] else " (incomplete)"),
             f"  ok {c['ok']}, refused {c['refused']}, diverged {c['diverged']}, unstable {c['unstable']}, "
             f"failed {c['failed']}",
             f"  success ({s['success']}): {s['successes']} of {s['valid_runs']} valid runs = "
             f"{100 * s['success_rate']:.1f} % (95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)"]
    for m, p in s["percentiles"].items():
        if p:
            lines.append(f"  {m:24s} p5 {p['p5']:.3g}  p50 {p['p50']:.3g}  p95 {p['p95']:.3g}  max {p['p100']:.3g}")
    if s["worst"]:
        lines.append("  worst runs: " + ", ".join(f"{w['run']} ({w['status']}, {w[s['success'].split()[0]]:.3g})"
                                                  for w in s["worst"]))
    for r, n in list(s["reasons"].items())[:5]:
        lines.append(f"  {n} x {r}")
    return "\n".join(lines)


def plot_sweep(out: Path, spec: SweepSpec, table: pa.Table, worst_e: list[tuple[int, np.ndarray, np.ndarray]]) -> list[Path]:
    """``ecdf.png`` of the main metric, ``vs_<param>.png`` of it against each varied number, ``worst_e.png``."""
    from refmrac_ros.report.plots import _pyplot, save_figure

    plt = _pyplot()
    cols = table.to_pydict()
    metric = spec.success.metric
    ok = np.array([s == "ok" for s in cols["status"]], dtype=bool)
    v = np.array(cols[metric], dtype=float)
    paths = []
    fig, ax = plt.subplots(figsize=(6.5, 4.0))
    x = np.sort(v[ok & np.isfinite(v)])
    if x.size:
        ax.step(x, np.arange(1, x.size + 1) / x.size, where="post")
        if x[0] > 0:
            ax.set_xscale("log")
    ax.axvline(spec.success.bound, color="k", ls="--", lw=0.8, label=str(spec.success))
    ax.set_xlabel(metric)
    ax.set_ylabel("fraction of ok runs")
    ax.set_title(f"{spec.name}: ECDF of {metric} ({int(ok.sum())} ok runs)")
    paths.append(save_figure(plt, fig, (ax,), out / "ecdf.png", xlabel=None))     # each has its own x label
    for c in [c for c in table.column_names if c.startswith("v.")]:
        try:
            p = np.array(cols[c], dtype=float)
        except (TypeError, ValueError):
            continue                            # text (a grid of schemes): no scatter
        fig, ax = plt.subplots(figsize=(6.5, 4.0))
        sel = ok & np.isfinite(p) & np.isfinite(v)
        ax.scatter(p[sel], v[sel], s=8)
        if np.all(v[sel] > 0) and sel.any():
            ax.set_yscale("log")
        ax.axhline(spec.success.bound, color="k", ls="--", lw=0.8)
        ax.set_xlabel(c[2:])
        ax.set_ylabel(metric)
        paths.append(save_figure(plt, fig, (ax,), out / f"vs_{c[2:].replace('.', '_')}.png", xlabel=None))
    if worst_e:
        fig, ax = plt.subplots(figsize=(6.5, 4.0))
        for run, t, e in worst_e:
            ax.semilogy(t, np.maximum(np.abs(e), 1e-12), lw=0.8, label=f"run {run}")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("|e(t)| (rad)")
        ax.set_title(f"{spec.name}: the {len(worst_e)} worst runs")
        paths.append(save_figure(plt, fig, (ax,), out / "worst_e.png", xlabel=None))
    return paths
