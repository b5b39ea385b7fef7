"""PNG plots laid out like the paper's Figures 1-4."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from refmrac_ros.files import open_output

#: How many estimates ``estimates.png`` draws one by one (the ones that move most); the rest as a norm.
MOVING_ESTIMATES = 4
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    # Tick labels as plain numbers: an offset such as "1e-5+1.227e4" is unreadable at a glance.
    matplotlib.rcParams["axes.formatter.useoffset"] = False
    import matplotlib.pyplot as plt

    return plt


def fit_titles(fig) -> None:
    """Re-wrap any title wider than its room: the figure for the figure's title, an axes for its own.

    Measured with the renderer, so that a long scenario description is never cut off at the edges.
    """
    import textwrap

    renderer = fig.canvas.get_renderer()
    sup = fig._suptitle if hasattr(fig, "_suptitle") else None
    texts = ([(sup, 0.96 * fig.bbox.width)] if sup is not None else []) + \
        [(ax.title, 1.05 * ax.get_window_extent(renderer).width) for ax in fig.axes]
    for text, room in texts:
        words = " ".join(text.get_text().split())
        for _ in range(8):                  # a few narrowing passes; each shrinks the line by the overflow
            width = text.get_window_extent(renderer).width
            longest = max((len(line) for line in text.get_text().splitlines()), default=0)
            if not words or width <= room or longest <= 12:
                break
            text.set_text(textwrap.fill(words, max(12, int(longest * room / width) - 1)))


#: Most entries in one column of a legend.
LEGEND_ROWS = 12


def save_figure(plt, fig, axes, path: Path, xlabel: str | None = "t (s)") -> Path:
    """Grid, the x label (None: keep the axes' own), legends, titles fitted, and the figure written to ``path``."""
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if xlabel is not None:
        axes[-1].set_xlabel(xlabel)
    handles = axes[-1].get_legend_handles_labels()[0]
    if handles:     # (a scatter of one cloud has nothing to name)
        # Many lines (a formation of 64): columns of at most LEGEND_ROWS entries in small type, so the legend stays
        # inside the figure.
        cols = math.ceil(len(handles) / LEGEND_ROWS)
        axes[-1].legend(loc="best", ncol=cols, fontsize="medium" if cols == 1 else "xx-small" if cols > 3 else "small")
    fig.tight_layout()
    fit_titles(fig)
    fig.tight_layout()
    with open_output(path, "wb", replace=True) as fh:   # never through a symlink
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
    return Path(path)


def relative_motion(theta, scale=None) -> np.ndarray:
    """``max_t |theta_i(t) - theta_i(0)| / scale_i`` of each column of ``theta`` (N, n_theta).

    ``scale_i`` defaults to ``max_t |theta_i(t)|``: an estimate of 1e4 that
    moves by 1 moves less than one of 0.1 that moves by 0.05.
    """
    theta = np.asarray(theta, dtype=float)
    if theta.ndim != 2 or theta.shape[0] == 0:
        return np.zeros(0)
    ok = np.where(np.isfinite(theta), theta, theta[0])
    move = np.max(np.abs(ok - ok[0]), axis=0)
    ref = np.max(np.abs(ok), axis=0) if scale is None else np.abs(np.asarray(scale, dtype=float))
    return move / np.where(ref > 0, ref, 1.0)


def moving_estimates(theta, k: int = MOVING_ESTIMATES, scale=None) -> list[int]:
    """Indices of the ``k`` columns of ``theta`` that move most (:func:`relative_motion`), most first."""
    rel = relative_motion(theta, scale)
    return [int(i) for i in np.argsort(-rel, kind="stable") if rel[i] > 0][:k]


def event_markers(ax, events: dict[str, list[float]] | None) -> None:
    """Vertical lines at plant changes, and a rug of the samples counted stale or lost, labelled."""
    for label, times in (events or {}).items():
        times = [float(x) for x in times]
        if not times:
            continue
        if label.startswith("plant change"):
            for i, x in enumerate(times):
                ax.axvline(x, color="tab:red", ls=":", lw=1.2, label=label if i == 0 else None)
        else:
            ax.plot(times, np.full(len(times), 0.02), "|", color="tab:orange", ms=8, mew=1.0,
                    transform=ax.get_xaxis_transform(), label=f"{label} ({len(times)})")


def plot_tracking(path: Path, t, e, y, y_m, title: str, t_y=None, events: dict[str, list[float]] | None = None) -> Path:
    """``e(t)``; ``|e(t)|`` on a log scale with the run's events; ``y(t)`` against ``y_m(t)`` (Figures 1-4).

    ``t_y`` is the time of the ``y``/``y_m`` samples when it differs from ``t``;
    ``events`` maps a label to times: ``"plant change"`` (vertical lines) or
    a kind of late sample, e.g. ``"stale or lost"`` (a rug along the bottom).
    """
    plt = _pyplot()
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(7.5, 8.0), sharex=True, height_ratios=(1.0, 1.0, 1.2))
    a1.set_title(title)
    a1.plot(t, e, lw=1.0)
    a1.set_ylabel("e(t) = y - y_m (rad)")
    e = np.asarray(e, dtype=float)
    mag = np.abs(e)
    a2.semilogy(t, np.maximum(mag, 1e-300), lw=0.8, color="tab:blue")
    pos = mag[np.isfinite(mag) & (mag > 0)]
    if pos.size:       # scaled to the error, not to an exact 0 at t = 0 (which would put the floor at 1e-300)
        a2.set_ylim(max(float(np.percentile(pos, 0.5)) / 3.0, float(pos.max()) * 1e-10), float(pos.max()) * 3.0)
    for i, level in enumerate((1e-3, 1e-4)):
        a2.axhline(level, color="0.5", lw=0.7, ls="--", label="1e-3, 1e-4" if i == 0 else None)
    event_markers(a2, events)
    a2.set_ylabel("|e(t)| (rad)")
    if a2.get_legend_handles_labels()[0]:
        a2.legend(fontsize=7, loc="upper right")
    ty = t if t_y is None else t_y
    a3.plot(ty, y_m, "--", lw=1.5, label="y_m(t) (leader)")
    a3.plot(ty, y, lw=1.0, label="y(t) (follower)")
    a3.set_ylabel("pitch angle (rad)")
    return save_figure(plt, fig, (a1, a2, a3), path)


def _robust_limits(*series, t=None, skip_s: float = 1.0) -> tuple[float, float] | None:
    """y-limits that show the signals after the first ``skip_s`` seconds (a start-up spike off scale)."""
    vals = np.concatenate([np.asarray(s, dtype=float)[(t >= t[0] + skip_s)] if t is not None else np.asarray(s)
                           for s in series])
    vals = vals[np.isfinite(vals)]
    if vals.size < 10:
        return None
    lo, hi = np.percentile(vals, [0.5, 99.5])
    pad = 0.15 * (hi - lo) if hi > lo else max(abs(hi), 1e-12)
    return float(lo - pad), float(hi + pad)


def plot_estimates(path: Path, t, theta, theta_names, u, u_m, title: str, t_u=None, rho=None,
                   theta_star=None, rho_star=None) -> Path:
    """The estimates an engineer looks at, and the inputs.

    Top: the :data:`MOVING_ESTIMATES` estimates that move most, each in its
    own panel with its ``theta*_i`` (dashed) when known; then ``rho(t)``
    with ``rho*``, and the rest summarised as ``||theta(t) - theta(0)||``
    over the estimates not drawn; bottom: ``u(t)`` and ``u_m(t)``, scaled to
    what follows the first second (a start-up spike is marked, not drawn to
    scale).

    Parameters
    ----------
    t : (N,) s
    theta : (N, n_theta)
    theta_names : list of str, n_theta names
    u, u_m : (N,) or on ``t_u``
    rho : (N,), optional
    theta_star : (n_theta,), optional, the true leader's ``theta*`` (a simulation or a log of one knows it)
    rho_star : float, optional
    """
    plt = _pyplot()
    theta = np.asarray(theta, dtype=float)
    t = np.asarray(t, dtype=float)
    names = [theta_names[i] if i < len(theta_names) else f"theta_{i}" for i in range(theta.shape[1])]
    star = None if theta_star is None else np.asarray(theta_star, dtype=float).reshape(-1)
    if star is not None and star.size != theta.shape[1]:
        star = None
    scale = None if star is None else np.maximum(np.abs(star), np.max(np.abs(np.nan_to_num(theta)), axis=0))
    moving = moving_estimates(theta, MOVING_ESTIMATES, scale)
    fig = plt.figure(figsize=(9.0, 10.0))
    gs = fig.add_gridspec(4, 2, height_ratios=(1.0, 1.0, 1.0, 1.2))
    axes = []
    for j in range(MOVING_ESTIMATES):
        ax = fig.add_subplot(gs[j // 2, j % 2])
        axes.append(ax)
        if j >= len(moving):
            ax.text(0.5, 0.5, "no other estimate moves", ha="center", va="center", transform=ax.transAxes)
            ax.set_yticks([])
            continue
        i = moving[j]
        ax.plot(t, theta[:, i], lw=1.0, label=f"{names[i]}(t)")
        if star is not None:
            ax.axhline(star[i], color="k", ls="--", lw=0.9, label=f"{names[i]}* = {star[i]:.4g}")
        ax.set_title(f"{names[i]}: moves most" if j == 0 else names[i], fontsize=9)
        ax.legend(fontsize=7, loc="best")
    ax_rho = fig.add_subplot(gs[2, 0])
    axes.append(ax_rho)
    if rho is not None:
        ax_rho.plot(t, rho, lw=1.0, label="rho(t)")
        if rho_star is not None:
            ax_rho.axhline(float(rho_star), color="k", ls="--", lw=0.9, label=f"rho* = {float(rho_star):.4g}")
        ax_rho.legend(fontsize=7, loc="best")
    ax_rho.set_title("rho", fontsize=9)
    ax_rest = fig.add_subplot(gs[2, 1])
    axes.append(ax_rest)
    rest = [i for i in range(theta.shape[1]) if i not in moving]
    if rest:
        d = np.linalg.norm(theta[:, rest] - theta[0, rest], axis=1)
        ax_rest.plot(t, d, lw=1.0, color="tab:green")
    ax_rest.set_title(f"the other {len(rest)} estimates: ||theta(t) - theta(0)||", fontsize=9)
    ax_u = fig.add_subplot(gs[3, :])
    axes.append(ax_u)
    tu = t if t_u is None else np.asarray(t_u, dtype=float)
    ax_u.plot(tu, u_m, "--", lw=1.2, label="u_m(t) (leader)")
    ax_u.plot(tu, u, lw=0.8, label="u(t) (follower)")
    lim = _robust_limits(u, u_m, t=tu)
    if lim is not None:
        peak = float(np.nanmax(np.abs(np.asarray(u, dtype=float))))
        if peak > max(abs(lim[0]), abs(lim[1])):
            ax_u.set_ylim(*lim)
            ax_u.text(0.01, 0.97, f"start-up peak |u| = {peak:.3g}, off scale", transform=ax_u.transAxes,
                      fontsize=7, va="top")
    ax_u.set_ylabel("elevator input")
    for ax in axes[:-1]:
        ax.tick_params(labelsize=8)
    fig.suptitle(title)
    return save_figure(plt, fig, axes, path)


def plot_formation(path: Path, t, y_m, y: dict, e: dict, theta: dict, title: str) -> Path:
    """A formation: ``|e_i(t)|`` on a log scale, every ``y_i(t)`` against ``y_m(t)``, and how far each ``theta_i`` moved.

    The last panel is ``||theta_i(t) - theta_i(0)|| / ||theta_i(0)||``: the norms themselves differ by
    orders of magnitude between followers and hide the adaptation.
    """
    plt = _pyplot()
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(7.5, 8.5), sharex=True)
    a1.set_title(title)
    for name in y:
        a1.semilogy(t, np.maximum(np.abs(e[name]), 1e-12), lw=0.8, label=name)
        a2.plot(t, y[name], lw=0.9, label=name)
        th = np.asarray(theta[name])
        a3.plot(t, np.linalg.norm(th - th[0], axis=1) / max(float(np.linalg.norm(th[0])), 1e-300), lw=0.9, label=name)
    a2.plot(t, y_m, "k--", lw=1.2, label="y_m (leader)")
    a1.set_ylabel("|e_i(t)| (rad)")
    a2.set_ylabel("y_i(t), y_m(t) (rad)")
    a3.set_ylabel("||theta_i - theta_i(0)|| / ||theta_i(0)||")
    return save_figure(plt, fig, (a1, a2, a3), path)
