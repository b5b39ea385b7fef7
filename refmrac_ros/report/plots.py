"""PNG plots laid out like the paper's Figures 1-4."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from refmrac_ros.files import open_output


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _two_panels(plt, title: str):
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6.0), sharex=True)
    a1.set_title(title)
    return fig, a1, a2


def save_figure(plt, fig, axes, path: Path, xlabel: str | None = "t (s)") -> Path:
    """Grid, the x label (None: keep the axes' own), legends, and the figure written to ``path``."""
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if xlabel is not None:
        axes[-1].set_xlabel(xlabel)
    if axes[-1].get_legend_handles_labels()[0]:     # (a scatter of one cloud has nothing to name)
        axes[-1].legend(loc="best")
    fig.tight_layout()
    with open_output(path, "wb", replace=True) as fh:   # never through a symlink
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
    return Path(path)


def plot_tracking(path: Path, t, e, y, y_m, title: str, t_y=None) -> Path:
    """Top: ``e(t)``; bottom: ``y(t)`` against ``y_m(t)`` (as in Figures 1-4).

    ``t_y`` is the time of the ``y``/``y_m`` samples when it differs from ``t``.
    """
    plt = _pyplot()
    fig, a1, a2 = _two_panels(plt, title)
    a1.plot(t, e, lw=1.0)
    a1.set_ylabel("e(t) = y - y_m (rad)")
    ty = t if t_y is None else t_y
    a2.plot(ty, y_m, "--", lw=1.5, label="y_m(t) (leader)")
    a2.plot(ty, y, lw=1.0, label="y(t) (follower)")
    a2.set_ylabel("pitch angle (rad)")
    return save_figure(plt, fig, (a1, a2), path)


def plot_estimates(path: Path, t, theta, theta_names, u, u_m, title: str, t_u=None) -> Path:
    """Top: ``theta(t)`` relative to ``theta(0)``; bottom: ``u(t)`` and ``u_m(t)``."""
    plt = _pyplot()
    theta = np.asarray(theta)
    fig, a1, a2 = _two_panels(plt, title)
    ref = np.where(np.abs(theta[0]) > 0, theta[0], 1.0)
    for i in range(theta.shape[1]):
        a1.plot(t, theta[:, i] / ref[i], lw=0.8, label=theta_names[i] if i < len(theta_names) else str(i))
    a1.set_ylabel("theta_i(t) / theta_i(0)")
    if theta.shape[1] <= 16:
        a1.legend(fontsize=6, ncol=4, loc="best")
    tu = t if t_u is None else t_u
    a2.plot(tu, u_m, "--", lw=1.2, label="u_m(t) (leader)")
    a2.plot(tu, u, lw=0.8, label="u(t) (follower)")
    a2.set_ylabel("elevator input (model units)")
    return save_figure(plt, fig, (a1, a2), path)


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
