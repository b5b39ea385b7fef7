"""``refmrac-compare``: several runs side by side -- a table and overlaid plots of e(t) and theta(t).

Each run is a recorded log (``run.mcap``, or a ``refmrac-run`` folder) or
an offline result (a ``refmrac-sim`` folder with ``trajectories.npz``).
Writes ``compare.txt``, ``compare.json``, ``compare_e.png`` (``e(t)`` and
``|e(t)|`` on a log scale, overlaid) and ``compare_theta.png`` (``||theta(t)||``,
``rho(t)`` and the estimates the runs share, overlaid).
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from refmrac_ros.errors import ConfigError
from refmrac_ros.files import output_folder, write_output
from refmrac_ros.jsontext import json_text
from refmrac_ros.report.metrics import settling_time, window_max

#: Largest number of shared estimates drawn one panel each.


@dataclass
class Trajectory:
    """One run's error and estimates.

    Attributes
    ----------
    label : str
    scheme : str
    t : (N,) s
    e : (N,) rad, the true tracking error ``y - y_m`` where the run has it
    theta : (N, n_theta)
    theta_names : list of str
    rho : (N,)
    source : str
    """

    label: str
    scheme: str
    t: np.ndarray
    e: np.ndarray
    theta: np.ndarray
    theta_names: list
    rho: np.ndarray
    source: str = ""


def load_runs(path, label: str | None = None) -> list[Trajectory]:
    """The :class:`Trajectory` of each follower of a log, a run folder or a ``refmrac-sim`` folder.

    One for a one-follower run; one per follower, labelled ``<label>:<name>``, for a formation.
    """
    p = Path(path)
    if p.is_dir():
        if (p / "run.mcap").exists():
            p = p / "run.mcap"
        elif (p / "trajectories.npz").exists():
            p = p / "trajectories.npz"
        else:
            raise ConfigError(str(path), "holds neither run.mcap nor trajectories.npz")
    if not p.exists():
        raise ConfigError(str(path), "no such file or folder")
    if p.suffix == ".npz":
        return _load_npz(p, label)
    if p.suffix == ".mcap":
        from refmrac_ros.report.report import report

        rep = report(p, None, plots=False)
        s = rep.series
        m = rep.metrics
        base = label or m.get("scenario") or p.parent.name
        if "followers" in m:
            return [Trajectory(f"{base}:{name}", f["scheme"], s[name]["t"], s[name]["e"], s[name]["theta"],
                               f["theta_names"], s[name]["rho"], str(p)) for name, f in m["followers"].items()]
        return [Trajectory(base, m.get("scheme") or "?", s["t"], s["e"], s["theta"], m["theta_names"], s["rho"],
                           str(p))]
    raise ConfigError(str(path), "must be a .mcap log, a trajectories.npz or a folder holding one")


#: The most a trajectories.npz may unpack to (a zip bomb is refused before anything is unpacked).
MAX_NPZ_BYTES = 2 << 30


def _load_npz(p: Path, label: str | None) -> list[Trajectory]:
    try:
        with zipfile.ZipFile(p) as zf:
            unpacked = sum(i.file_size for i in zf.infolist())
    except (zipfile.BadZipFile, OSError, EOFError):
        raise ConfigError(str(p), "is not a refmrac-sim trajectories file (not an npz archive)") from None
    if unpacked > MAX_NPZ_BYTES:
        raise ConfigError(str(p), f"unpacks to {unpacked / 2**20:,.0f} MiB, more than the "
                                  f"{MAX_NPZ_BYTES / 2**20:,.0f} MiB a trajectories file may hold")
    meta = {}
    summary = p.parent / "summary.json"
    if summary.exists():
        try:
            meta = json.loads(summary.read_text())
        except (OSError, ValueError):
            meta = {}
    base = label or meta.get("label") or meta.get("scenario") or p.parent.name
    try:
        with np.load(p, allow_pickle=False) as z:  # plain arrays only
            keys = set(z.files)
            if "e" not in keys and any(k.startswith("e_") for k in keys):      # a formation's
                names = [k[2:] for k in z.files if k.startswith("e_")]
                arrays = [(n, *(np.asarray(z[f"{k}_{n}"], float) for k in ("e", "theta", "rho"))) for n in names]
                t = np.asarray(z["t"], float)
                schemes = {n: f.get("scheme", "?") for n, f in meta.get("followers", {}).items()}
                runs = [(f"{base}:{n}", schemes.get(n, "?"), t, e, th, rho, []) for n, e, th, rho in arrays]
            else:
                t, e, theta, rho = (np.asarray(z[k], float) for k in ("t", "e", "theta", "rho"))
                names = [str(v) for v in z["theta_names"]] if "theta_names" in z else []
                runs = [(base, meta.get("scheme", "?"), t, e, theta, rho, names or meta.get("theta_names") or [])]
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise ConfigError(str(p), f"is not a refmrac-sim trajectories file ({exc.__class__.__name__})") from None
    out = []
    for lab, scheme, t, e, theta, rho, names in runs:
        if not (t.ndim == e.ndim == rho.ndim == 1 and theta.ndim == 2 and len(t) == len(e) == len(rho) == len(theta)):
            raise ConfigError(str(p), "is not a refmrac-sim trajectories file (arrays of inconsistent shapes)")
        names = list(names) or [f"theta.{i}" for i in range(theta.shape[1])]
        out.append(Trajectory(lab, scheme, t, e, theta, names, rho, str(p)))
    return out


def row(tr: Trajectory, t_after: float, window: float = 10.0) -> dict:
    """Comparison metrics of one run (``t_after``: start of the settled stretch, s)."""
    t, e = tr.t, tr.e
    ok = np.isfinite(e)
    t, e = t[ok], e[ok]
    T1 = float(t[-1])
    i_after = int(np.searchsorted(tr.t, t_after - 1e-9))
    i_after = min(i_after, tr.t.size - 1)
    return {
        "label": tr.label,
        "scheme": tr.scheme,
        "duration_s": T1 - float(t[0]) + (t[1] - t[0] if t.size > 1 else 0.0),
        "max_abs_e": float(np.max(np.abs(e))),
        "max_abs_e_after": window_max(t, e, t_after, T1),
        "max_abs_e_last_window": window_max(t, e, T1 - window, T1),
        "rms_e_after": float(np.sqrt(np.mean(e[t >= t_after - 1e-9] ** 2))) if np.any(t >= t_after - 1e-9)
        else float("nan"),
        "settling_time_1e-3": settling_time(t, e, 1e-3),
        "theta_change_after": float(np.linalg.norm(tr.theta[-1] - tr.theta[i_after])),
        "theta_norm_final": float(np.linalg.norm(tr.theta[-1])),
        "rho_change_after": float(tr.rho[-1] - tr.rho[i_after]),
        "rho_final": float(tr.rho[-1]),
    }


def table_text(rows: list[dict], t_after: float, window: float = 10.0) -> str:
    """The comparison as a fixed-width text table."""
    head = (f"{'run':<28} {'scheme':<8} {'max|e|':>9} {f'>{t_after:g}s':>9} {f'last {window:g}s':>9} "
            f"{'RMS>' + f'{t_after:g}s':>9} {'settle':>7} {'|dtheta|':>9} {'drho':>10} {'rho end':>10}")
    lines = [head, "-" * len(head)]
    for r in rows:
        st = r["settling_time_1e-3"]
        lines.append(f"{r['label'][:28]:<28} {r['scheme'][:8]:<8} {r['max_abs_e']:9.2e} {r['max_abs_e_after']:9.2e} "
                     f"{r['max_abs_e_last_window']:9.2e} {r['rms_e_after']:9.2e} "
                     f"{(f'{st:.1f}') if np.isfinite(st) else 'never':>7} {r['theta_change_after']:9.2e} "
                     f"{r['rho_change_after']:+10.2e} {r['rho_final']:+10.5f}")
    lines.append(f"max|e| in rad; settle = time after which |e| < 1e-3; |dtheta|, drho: change of the "
                 f"estimates from t = {t_after:g} s to the end")
    return "\n".join(lines)


def plot_compare(out: Path, runs: list[Trajectory], title: str = "") -> list[Path]:
    """``compare_e.png`` (``e(t)`` and ``|e(t)|`` on a log scale) and ``compare_theta.png`` in ``out``.

    ``compare_theta.png`` is four panels: how far each run's ``theta``
    moved (``||theta(t) - theta(0)||``), ``rho(t)``, and the two estimates
    the runs share that move most (relative to their size).
    """
    from refmrac_ros.report.plots import _pyplot, relative_motion, save_figure

    plt = _pyplot()
    paths = []
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8.0, 6.5), sharex=True)
    a1.set_title(title or "tracking error")
    for tr in runs:
        a1.plot(tr.t, tr.e, lw=0.9, label=tr.label)
        a2.semilogy(tr.t, np.maximum(np.abs(tr.e), 1e-12), lw=0.7, label=tr.label)
    a1.set_ylabel("e(t) = y - y_m (rad)")
    a2.set_ylabel("|e(t)| (rad)")
    a1.legend(fontsize=7, loc="best")
    paths.append(save_figure(plt, fig, (a1, a2), out / "compare_e.png"))

    shared = [n for n in runs[0].theta_names if all(n in tr.theta_names for tr in runs)]
    # Each shared estimate's motion: the most any run moved it, relative to its size in that run.
    motion = np.max([relative_motion(tr.theta[:, [tr.theta_names.index(n) for n in shared]]) for tr in runs],
                    axis=0) if shared else np.zeros(0)
    picked = [shared[j] for j in np.argsort(-motion, kind="stable")[:2] if motion[j] > 0]
    fig, axes = plt.subplots(2, 2, figsize=(10.0, 6.5), sharex=True)
    axes = axes.reshape(-1)
    fig.suptitle(title or "estimates")
    for tr in runs:
        axes[0].plot(tr.t, np.linalg.norm(tr.theta - tr.theta[0], axis=1), lw=0.9, label=tr.label)
        axes[1].plot(tr.t, tr.rho, lw=0.9, label=tr.label)
        for ax, name in zip(axes[2:], picked, strict=False):
            ax.plot(tr.t, tr.theta[:, tr.theta_names.index(name)], lw=0.8, label=tr.label)
    axes[0].set_title("||theta(t) - theta(0)||: how far the estimates moved", fontsize=9)
    axes[1].set_title("rho(t)", fontsize=9)
    for ax, name in zip(axes[2:], picked, strict=False):
        ax.set_title(f"{name}(t), a shared estimate that moves most", fontsize=9)
    for ax in axes[len(picked) + 2:]:
        ax.text(0.5, 0.5, "no further shared estimate", ha="center", va="center", transform=ax.transAxes)
    for ax in axes[2:]:
        ax.set_xlabel("t (s)")
    axes[0].legend(fontsize=7, loc="best")
    paths.append(save_figure(plt, fig, list(axes), out / "compare_theta.png", xlabel=None))
    return paths


def compare(runs: list[Trajectory], out: Path | None, t_after: float | None = None, window: float = 10.0,
            title: str = "", plots: bool = True) -> tuple[list[dict], str]:
    """Rows, table text and (into ``out``) the files of a comparison."""
    if not runs:
        raise ConfigError("runs", "give at least one run")
    if t_after is None:
        t_after = 0.5 * min(float(tr.t[-1]) for tr in runs)
    rows = [row(tr, t_after, window) for tr in runs]
    text = table_text(rows, t_after, window)
    if out is not None:
        out = output_folder(out)
        write_output(out / "compare.txt", text + "\n", replace=True)
        write_output(out / "compare.json", json_text({"t_after_s": t_after, "window_s": window, "runs": rows}),
                     replace=True)
        if plots:
            plot_compare(out, runs, title)
    return rows, text
