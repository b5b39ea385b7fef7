"""``refmrac-report``: metrics and Figure-style plots of a recorded run.

Reads the MCAP log (the ``mcap`` library, our CDR decoder), computes the
tracking metrics over the controller's ``e`` samples (max |e| in windows,
RMS, settling time), the final ``theta`` and ``rho``, the message count of
every topic and the real-time factor.  When the run had measurement noise
or a disturbance, the metrics are of the *true* error ``y - y_m`` from the
ground-truth topics (``/follower/truth``, ``/leader/truth``); those of the
measured error are kept beside them.  It writes ``report.txt``,
``report.json``, ``tracking.png`` (``e(t)``, ``y(t)`` against ``y_m(t)``,
as Figures 1-4) and ``estimates.png`` (``theta(t)``, ``u(t)``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from refmrac_ros.files import output_folder, write_output
from refmrac_ros.jsontext import json_text
from refmrac_ros.names import sample_topics
from refmrac_ros.record.mcapio import RUN_METADATA, LogError, open_log, require_run_log
from refmrac_ros.report.formation import formation_of, formation_report
from refmrac_ros.report.metrics import settling_text, tracking_metrics
from refmrac_ros.report.plots import plot_estimates, plot_tracking
from refmrac_ros.ros.cdr import CdrError, decode_joint_state_full


@dataclass
class Series:
    """One JointState topic as arrays: stamps (ns), log times (ns), names, values (N, channels); ``foreign``: how
    many samples of another run (another ``frame_id``) the topic held and were left out.
    """

    stamps: np.ndarray
    log_times: np.ndarray
    names: list
    values: np.ndarray
    foreign: int = 0

    def channel(self, name: str) -> np.ndarray:
        return self.values[:, self.names.index(name)]


def read_series(log, topic: str, required: bool = True, messages=None, run_id: str | None = None) -> Series | None:
    """The ``JointState`` samples of ``topic``: from ``messages`` (``RunLog.read``'s list for it) or the log.

    With ``run_id`` only the samples stamped with it (``header.frame_id``) count; the others (a log replayed
    into the run, another run on the domain) are counted in ``Series.foreign`` and left out.
    """
    stamps, logs, rows, names = [], [], [], None
    foreign = 0
    source = messages if messages is not None else ((lt, pt, d) for _, lt, pt, d in log.messages([topic]))
    for log_time, _, data in source:
        try:
            st, frame, nm, vals = decode_joint_state_full(data)
        except CdrError:
            continue
        if run_id is not None and frame != run_id:
            foreign += 1
            continue
        if names is None:
            names = nm
        if nm != names:
            continue
        stamps.append(st)
        logs.append(log_time)
        rows.append(vals)
    if names is None:
        if not required:
            return None
        raise LogError(f"no samples on {topic}" + (f" of run {run_id} ({foreign} of other runs)" if foreign else ""),
                       field=str(log.path))
    return Series(np.array(stamps, dtype=np.int64), np.array(logs, dtype=np.int64), list(names),
                  np.array(rows, dtype=float), foreign)


def true_error(diag: Series, foll: Series, lead: Series, foll_truth: Series | None,
               lead_truth: Series | None) -> np.ndarray | None:
    """``y - y_m`` at the controller's samples from the ground-truth topics (None without them)."""
    if foll_truth is None and lead_truth is None:
        return None
    y_src = foll_truth if foll_truth is not None else foll
    ym_src = lead_truth if lead_truth is not None else lead
    y = dict(zip(y_src.stamps.tolist(), y_src.channel("y"), strict=False))
    y_m = dict(zip(ym_src.stamps.tolist(), ym_src.channel("y_m"), strict=False))
    out = np.full(diag.stamps.size, np.nan)
    for i, st in enumerate(diag.stamps.tolist()):
        if st in y and st in y_m:
            out[i] = y[st] - y_m[st]
    return out if np.any(np.isfinite(out)) else None


@dataclass
class Report:
    metrics: dict
    #: Trajectories behind the metrics: t (s), e (rad), theta (N, n_theta), rho (N,).
    series: dict = field(default_factory=dict)

    def text(self) -> str:
        m = self.metrics
        t = m["tracking"]
        lines = [
            f"report of {m['log']} ({m.get('scenario', '?')}, {m.get('scheme', '?')}, clock {m.get('clock', '?')})",
            f"  samples             {m['samples']} at {m['rate_hz']:g} Hz ({m['duration_s']:.2f} s)",
            f"  error               {m.get('error_source', 'controller e')}",
            f"  max |e| overall     {t['max_abs_e']:.3e} rad",
            f"  max |e| first {t['window_s']:g} s  {t['max_abs_e_first_window']:.3e} rad",
            f"  max |e| last {t['window_s']:g} s   {t['max_abs_e_last_window']:.3e} rad",
            f"  RMS e               {t['rms_e']:.3e} rad",
            f"  settling to 1e-3    {settling_text(t['settling_time_1e-3'])}, to 1e-4 "
            f"{settling_text(t['settling_time_1e-4'])}",
            f"  rho final           {m['rho_final']:+.6f}",
            f"  real-time factor    {m['real_time_factor']:.1f}x",
            "  messages            " + ", ".join(f"{k} {v}" for k, v in sorted(m["message_counts"].items()))
            + " (in the log)",
            *([f"  foreign samples     {sum(m['foreign_samples'].values())} of other runs, left out ("
               + ", ".join(f"{k} {v}" for k, v in sorted(m["foreign_samples"].items())) + ")"]
              if m.get("foreign_samples") else []),
        ]
        return "\n".join(lines)


class FormationReport(Report):
    """A formation's report: ``metrics["followers"]`` by name; ``series[name]``: t (s), e, y (rad), theta, rho."""

    def text(self) -> str:
        m = self.metrics
        lines = [f"report of {m['log']} ({m.get('scenario', '?')}, formation of {len(m['followers'])}, "
                 f"clock {m.get('clock', '?')})",
                 f"  samples             {m['samples']} at {m['rate_hz']:g} Hz ({m['duration_s']:.2f} s)",
                 f"  error               {m['error_source']}",
                 f"  {'follower':10s} {'tracks':10s} {'max |e|':>10s} {'first 10 s':>10s} {'last 10 s':>10s} "
                 f"{'RMS e':>10s} {'L2 ratio':>9s} {'peak ratio':>10s}"]
        for name, f in m["followers"].items():
            l2 = f"{f['l2_ratio_to_tracked']:.3f}" if "l2_ratio_to_tracked" in f else "-"
            pk = f"{f['peak_ratio_to_tracked']:.3f}" if "peak_ratio_to_tracked" in f else "-"
            lines.append(f"  {name:10s} {f['tracks']:10s} {f['max_abs_e']:10.3e} {f['max_abs_e_first_window']:10.3e} "
                         f"{f['max_abs_e_last_window']:10.3e} {f['rms_e']:10.3e} {l2:>9s} {pk:>10s}")
        lines.append(f"  real-time factor    {m['real_time_factor']:.1f}x")
        return "\n".join(lines)


def run_events(meta: dict, td: np.ndarray, diag) -> dict[str, list[float]]:
    """What ``tracking.png`` marks: the scenario's plant changes (from the run's config in the log's
    metadata) and the samples the controller counted stale or lost (where its counters rose).
    """
    events: dict[str, list[float]] = {}
    try:
        raw = json.loads(meta.get("scenario_config", "{}"))
        events["plant change"] = [float(ch["at"]) for ch in (raw.get("plant") or {}).get("changes") or []]
    except (ValueError, TypeError, KeyError, AttributeError):
        pass                    # a config of another form: no markers rather than a failed report
    late = np.zeros(td.size, dtype=bool)
    for key in ("stale", "lost"):
        if key in diag.names:
            late[1:] |= np.diff(diag.channel(key)) > 0
    events["stale or lost"] = td[late].tolist()
    return events


def report(path, out: Path | None = None, leader_ns="/leader", follower_ns="/follower",
           controller_ns="/controller", plots: bool = True) -> Report:
    """Metrics (and plots into ``out``) of the run log at ``path``.

    A formation's log gets :func:`refmrac_ros.report.formation.formation_report` (a
    :class:`~refmrac_ros.report.formation.FormationReport`, with a ``followers`` map).
    """
    log = require_run_log(open_log(path))
    followers = formation_of(log.metadata.get(RUN_METADATA, {}))
    if followers is not None:
        return formation_report(log, log.metadata.get(RUN_METADATA, {}), followers, out, plots)
    t = sample_topics(leader_ns, follower_ns, controller_ns)
    keys = ("diagnostics", "leader", "follower", "u", "truth", "leader_truth")
    msgs = log.read([t[k] for k in keys])                       # one pass over the file for all six
    meta = log.metadata.get(RUN_METADATA, {})
    run_id = meta.get("run_id") or None                         # the run's own samples only (a log of this version)
    diag, lead, foll, u, foll_truth, lead_truth = (
        read_series(log, t[k], required="truth" not in k, messages=msgs[t[k]], run_id=run_id) for k in keys)
    series = (diag, lead, foll, u, foll_truth, lead_truth)
    steps = diag.stamps.size
    if "rate_hz" in meta:
        rate = float(meta["rate_hz"])
    else:
        d = np.diff(diag.stamps)
        d = d[d > 0]
        rate = 1e9 / float(np.median(d)) if d.size else 100.0
    t0 = diag.stamps[0]
    td = (diag.stamps - t0) / 1e9
    e_meas = diag.channel("e")
    e_true = true_error(diag, foll, lead, foll_truth, lead_truth)
    e = e_meas if e_true is None else e_true
    ok = np.isfinite(e)
    theta_names = diag.names[diag.names.index("frozen") + 1:]
    theta = diag.values[:, len(diag.names) - len(theta_names):]
    wall = log.wall_span(t["diagnostics"])         # a sim-time log keeps its wall clock in its metadata
    sim_span = (diag.stamps[-1] - diag.stamps[0]) / 1e9
    metrics = {
        "log": str(path), "scenario": meta.get("scenario"), "scheme": meta.get("scheme"), "clock": meta.get("clock"),
        "git_revision": meta.get("git_revision"),
        "samples": int(steps), "rate_hz": rate, "duration_s": steps / rate,
        "tracking": tracking_metrics(td[ok], e[ok]),
        "error_source": "controller e" if e_true is None else "true y - y_m (truth topics)",
        "theta_names": theta_names, "theta_final": theta[-1].tolist(), "rho_final": float(diag.channel("rho")[-1]),
        "counters": {k: int(diag.channel(k)[-1]) for k in ("missed", "lost", "stale", "rejected", "frozen")},
        "message_counts": dict(log.counts),
        "run_id": run_id,
        "foreign_samples": {t[k]: x.foreign for k, x in zip(keys, series, strict=True) if x is not None and x.foreign},
        "real_time_factor": sim_span / wall if wall > 0 else float("nan"),
    }
    if e_true is not None:
        metrics["tracking_measured"] = tracking_metrics(td, e_meas)
    rep = Report(metrics, {"t": td, "e": e, "theta": theta, "rho": diag.channel("rho")})
    if out is not None:
        out = output_folder(out)
        write_output(out / "report.json", json_text(metrics), replace=True)
        write_output(out / "report.txt", rep.text() + "\n", replace=True)
        if plots:
            title = f"{meta.get('scenario', Path(path).stem)}: {meta.get('scheme', '')} ({meta.get('clock', '')} clock)"
            tl = (lead.stamps - t0) / 1e9
            tu = (u.stamps - t0) / 1e9
            y_src = foll_truth if foll_truth is not None else foll
            y_m_src = lead_truth if lead_truth is not None else lead
            y_m = np.interp((y_src.stamps - t0) / 1e9, (y_m_src.stamps - t0) / 1e9, y_m_src.channel("y_m"))
            plot_tracking(out / "tracking.png", td, e, y_src.channel("y"), y_m, title, t_y=(y_src.stamps - t0) / 1e9,
                          events=run_events(meta, td, diag))
            u_m = np.interp(tu, tl, lead.channel("u_m"))
            star = meta.get("theta_star")
            plot_estimates(out / "estimates.png", td, theta, theta_names, u.channel("u"), u_m, title, t_u=tu,
                           rho=diag.channel("rho"), theta_star=json.loads(star) if star else None,
                           rho_star=float(meta["rho_star"]) if meta.get("rho_star") else None)
    return rep
