"""The report of a formation's log (issue #14): every follower's metrics, the chain's amplification, plots.

A formation log names its followers in its metadata (``followers``: name ->
``tracks``, ``scheme``). Follower ``fN``'s error is ``y_N - y_ref`` at the
controller's samples, ``y_ref`` the output of whom it tracks: the leader's
``y_m`` or follower ``fM``'s ``y``, from the ground-truth topics
(``/fN/truth``, ``/leader/truth``) where the run had noise or a
disturbance, else as published. Writes ``report.json`` (a ``followers``
map), ``report.txt`` and ``formation.png`` (all ``|e_i(t)|`` on a log
scale, all ``y_i(t)`` against ``y_m(t)``, each follower's estimates).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from refmrac_ros.files import output_folder, write_output
from refmrac_ros.jsontext import json_text
from refmrac_ros.names import sample_topics
from refmrac_ros.record.mcapio import LogError
from refmrac_ros.report.metrics import formation_metrics
from refmrac_ros.report.plots import plot_formation


def formation_of(meta: dict) -> dict[str, dict] | None:
    """``{name: {"tracks", "scheme", ...}}`` from a log's run metadata, or None for a one-follower run."""
    raw = meta.get("followers")
    if raw is None:
        return None
    try:
        followers = json.loads(raw) if isinstance(raw, str) else raw
    except ValueError:
        raise LogError("the run metadata's followers entry is not JSON") from None
    if not isinstance(followers, dict) or not all(isinstance(v, dict) and "tracks" in v for v in followers.values()):
        raise LogError("the run metadata's followers entry is not a formation (name -> tracks)")
    return followers


def _by_stamp(series, channel: str) -> tuple[np.ndarray, np.ndarray]:
    """``(stamps, values)`` of ``channel``, sorted by stamp."""
    order = np.argsort(series.stamps, kind="stable")
    return series.stamps[order], series.channel(channel)[order]


def _held(source: tuple[np.ndarray, np.ndarray], grid: np.ndarray, period_ns: float) -> np.ndarray:
    """The value of ``source`` at each stamp of ``grid``: its latest sample at or before the stamp, as a
    controller holds the latest sample it received, if that is less than one period old (NaN otherwise). In sim
    mode every member's samples share their stamps, so this is the sample of the same stamp.
    """
    stamps, values = source
    if stamps.size == 0:
        return np.full(grid.size, np.nan)
    i = np.searchsorted(stamps, grid, side="right") - 1
    ok = (i >= 0)
    out = np.full(grid.size, np.nan)
    j = i[ok]
    fresh = (grid[ok] - stamps[j]) < period_ns
    vals = np.where(fresh, values[j], np.nan)
    out[ok] = vals
    return out


def formation_report(log, meta: dict, followers: dict[str, dict], out: Path | None, plots: bool = True):
    """Metrics (and ``formation.png`` into ``out``) of an open formation log."""
    from refmrac_ros.report.report import FormationReport, read_series

    topics = {"leader": sample_topics()["leader"], "leader_truth": sample_topics()["leader_truth"]}
    for name in followers:
        t = sample_topics(follower_ns=f"/{name}", controller_ns=f"/{name}")
        topics.update({f"{name}:signals": t["follower"], f"{name}:truth": t["truth"],
                       f"{name}:diagnostics": t["diagnostics"]})
    msgs = log.read(list(topics.values()))                      # one pass over the file
    run_id = meta.get("run_id") or None              # the run's own samples only
    # Only the leader's samples are required: a member lost before its first sample (--keep-going) has none.
    got = {k: read_series(log, topic, required=k == "leader", messages=msgs[topic], run_id=run_id)
           for k, topic in topics.items()}
    silent = [n for n in followers if got[f"{n}:diagnostics"] is None or got[f"{n}:signals"] is None]
    if len(silent) == len(followers):
        raise LogError(f"no samples of any follower ({', '.join(silent)})", field=str(log.path))
    empty = np.zeros(0, dtype=np.int64)
    # Each member's true output by stamp: the leader's y_m, each follower's y.
    truth_used = any(got[k] is not None for k in got if k.endswith("truth"))
    lead = got["leader_truth"] or got["leader"]
    outputs = {"leader": _by_stamp(lead, "y_m")}
    for name in followers:
        src = got[f"{name}:truth"] or got[f"{name}:signals"]
        outputs[name] = _by_stamp(src, "y") if src is not None else (empty, np.zeros(0))
    # Every sample a controller stepped (a member lost mid-run, --keep-going, has NaN after its last).
    diags = {name: got[f"{name}:diagnostics"] for name in followers if name not in silent}
    grid = np.array(sorted(set().union(*(d.stamps.tolist() for d in diags.values()))), dtype=np.int64)
    rate = float(meta["rate_hz"]) if "rate_hz" in meta else 1e9 / float(np.median(np.diff(grid)))
    period_ns = 1e9 / rate
    t0 = int(grid[0])
    t = (grid - t0) / 1e9
    nan = float("nan")
    e, y, theta, rho = {}, {}, {}, {}
    for name, f in followers.items():
        if name in silent:                 # lost before its first sample: nothing to pair
            e[name] = y[name] = rho[name] = np.full(grid.size, nan)
            theta[name] = np.full((grid.size, 0), nan)
            continue
        d = diags[name]
        pos = {s: i for i, s in enumerate(d.stamps.tolist())}
        rows = np.array([pos.get(s, -1) for s in grid.tolist()])
        have = rows >= 0
        y_i = np.where(have, _held(outputs[name], grid, period_ns), nan)
        y_ref = _held(outputs[f["tracks"]], grid, period_ns)
        e[name], y[name] = y_i - y_ref, y_i
        names = d.names[d.names.index("frozen") + 1:]
        th = np.full((grid.size, len(names)), nan)
        th[have] = d.values[rows[have], len(d.names) - len(names):]
        theta[name] = th
        r = np.full(grid.size, nan)
        r[have] = d.channel("rho")[rows[have]]
        rho[name] = r
    if not any(np.any(np.isfinite(v)) for v in e.values()):
        bad = next(n for n, v in e.items() if not np.any(np.isfinite(v)))
        raise LogError(f"follower {bad}: no sample with both its output and its reference's", field=str(log.path))
    tracks = {name: f["tracks"] for name, f in followers.items()}
    samples = max(int(d.stamps.size) for d in diags.values())     # wall mode: members stamp apart
    per = formation_metrics(t, e, tracks)
    walls = [log.wall_span(topics[f"{name}:diagnostics"]) for name in diags]
    sim_span = float(t[-1] - t[0])
    for name, f in followers.items():
        if name in silent:
            per[name] |= {"scheme": f.get("scheme", "?"), "samples": 0, "theta_names": [], "theta_final": [],
                          "rho_final": nan, "counters": {}, "status": "no samples (lost before its first)"}
            continue
        d = diags[name]
        per[name] |= {"scheme": f.get("scheme", "?"), "samples": int(d.stamps.size),
                      "theta_names": d.names[d.names.index("frozen") + 1:],
                      "theta_final": d.values[-1, d.names.index("frozen") + 1:].tolist(),
                      "rho_final": float(d.channel("rho")[-1]),
                      "counters": {k: int(d.channel(k)[-1]) for k in ("missed", "lost", "stale", "rejected", "frozen")}}
    metrics = {"log": str(log.path), "scenario": meta.get("scenario"), "scheme": "formation",
               "clock": meta.get("clock"), "git_revision": meta.get("git_revision"), "samples": samples,
               "rate_hz": rate, "duration_s": samples / rate,
               "error_source": "true y_i - y_ref (truth topics)" if truth_used else "y_i - y_ref as published",
               "followers": per, "message_counts": dict(log.counts), "run_id": run_id,
               "foreign_samples": {topics[k]: x.foreign for k, x in got.items() if x is not None and x.foreign},
               "real_time_factor": sim_span / max(walls) if max(walls) > 0 else float("nan")}
    series = {name: {"t": t, "e": e[name], "y": y[name], "theta": theta[name], "rho": rho[name]} for name in followers}
    rep = FormationReport(metrics, series)
    if out is not None:
        out = output_folder(out)
        write_output(out / "report.json", json_text(metrics), replace=True)
        write_output(out / "report.txt", rep.text() + "\n", replace=True)
        if plots:
            y_m = _held(outputs["leader"], grid, period_ns)
            title = f"{meta.get('scenario', Path(log.path).stem)}: {len(followers)} followers ({meta.get('clock', '')} clock)"
            plot_formation(out / "formation.png", t, y_m, y, e, theta, title)
    return rep
