"""Every plot the package writes renders with no text cut off, no offset tick notation, and names what moves.

Each figure is checked as it is closed (``matplotlib.pyplot.close`` wrapped):
its tight bounding box (titles, labels, tick labels, legends) must lie inside
the figure, and no axis may use an offset (``1e-5+1.227e4``).
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from helpers import ROOT

from refmrac_ros.cli import run_cli
from refmrac_ros.report import plots
from refmrac_ros.report.compare import Trajectory, compare

LONG_TITLE = ("a scenario with a long name: " + "every condition at once, " * 6).strip()


@pytest.fixture
def checked(monkeypatch):
    """``{figure name: (problems, axes titles)}`` of every figure closed while the test runs."""
    plt = plots._pyplot()
    seen: dict[str, tuple[list[str], list[str]]] = {}
    real_close = plt.close

    def close(fig=None):
        if fig is not None and hasattr(fig, "canvas"):
            seen[f"figure {len(seen)}: " + _name(fig)] = (_problems(fig), [ax.get_title() for ax in fig.axes])
        return real_close(fig)

    monkeypatch.setattr(plt, "close", close)
    return seen


def _name(fig) -> str:
    texts = [fig._suptitle.get_text()] if fig._suptitle is not None else []
    texts += [ax.get_title() for ax in fig.axes]
    return next((t for t in texts if t), "(untitled)")[:60]


def _problems(fig) -> list[str]:
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    out = []
    tight = fig.get_tightbbox(renderer)          # inches
    w, h = fig.get_size_inches()
    tol = 1.0 / fig.dpi
    if tight.x0 < -tol or tight.y0 < -tol or tight.x1 > w + tol or tight.y1 > h + tol:
        out.append(f"text outside the figure: tight bbox {tight.bounds} of a {w:g} x {h:g} in figure")
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            off = axis.get_offset_text().get_text()
            # An offset reads "+1.227e4" or "1e-5+1.227e4" (a plain multiplier "1e-5" is fine).
            if "+" in off or off[:1] in ("-", "\u2212"):
                out.append(f"offset notation {off!r} on {ax.get_title() or ax.get_ylabel()}")
    return out


def _ok(checked) -> bool:
    return all(not problems for problems, _ in checked.values())


def test_simulator_plots_fit_and_name_the_moving_estimates(tmp_path, checked, monkeypatch):
    from refmrac_ros.cli.sim import main as sim_main

    cfg = yaml.safe_load((ROOT / "config/damage.yaml").read_text())
    cfg.update(duration=60.0, description=LONG_TITLE)
    path = tmp_path / "long.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert run_cli("refmrac-sim", sim_main, [str(path), "--out", str(tmp_path / "s")]) == 0
    assert len(checked) == 2 and _ok(checked), [p for p, _ in checked.values()]
    assert (tmp_path / "s" / "tracking.png").stat().st_size > 10_000


def test_the_estimates_plot_labels_what_moves_with_its_theta_star(tmp_path, checked):
    t = np.linspace(0.0, 10.0, 1001)
    theta = np.tile([1.2e4, 3.0, -0.5, 7.0, 2.0, 1.0], (t.size, 1)).astype(float)
    theta[:, 2] += 0.3 * (1 - np.exp(-t))          # moves most, relatively
    theta[:, 0] += 50.0 * (1 - np.exp(-t))         # big estimate, small relative motion
    names = [f"theta_{i}" for i in range(6)]
    star = np.array([1.21e4, 3.0, -0.2, 7.0, 2.0, 1.0])
    u = np.r_[400.0, np.sin(t[1:])]                # a start-up spike
    assert plots.moving_estimates(theta, 2, np.maximum(np.abs(star), np.abs(theta).max(axis=0))) == [2, 0]
    plots.plot_estimates(tmp_path / "e.png", t, theta, names, u, np.sin(t), LONG_TITLE, rho=np.full(t.size, -0.02),
                         theta_star=star, rho_star=-0.023)
    (problems, titles), = checked.values()
    assert not problems, problems
    # The estimates that move most, named (most first), then rho and the rest as one norm.
    assert titles[:2] == ["theta_2: moves most", "theta_0"], titles
    assert "rho" in titles and "the other 4 estimates: ||theta(t) - theta(0)||" in titles, titles


def test_compare_and_formation_plots_fit(tmp_path, checked):
    from refmrac_ros.cli.sim import main as sim_main

    t = np.linspace(0.0, 20.0, 2001)
    runs = []
    for k, label in enumerate(("a run with a long label", "b")):
        theta = np.tile([1.227e4, 8.43, -1.52, 1.1], (t.size, 1)) + (k + 1) * 1e-5 * t[:, None]
        runs.append(Trajectory(label, "of_ym", t, 1e-2 * np.exp(-t) * (k + 1), theta,
                               ["theta_1.0", "theta_1.1", "theta_2", "theta_34"], -0.026 + 0 * t, "simulator"))
    compare(runs, tmp_path / "c", title=LONG_TITLE)
    assert run_cli("refmrac-sim", sim_main, ["config/formation_star.yaml", "--duration", "5",
                                            "--out", str(tmp_path / "f")]) == 0
    assert len(checked) >= 3 and _ok(checked), checked


def test_sweep_plots_fit(tmp_path, checked):
    from refmrac_ros.cli.sweep import main as sweep_main

    raw = {"name": "plots", "base": str(ROOT / "config/fig1.yaml"), "seed": 3, "set": {"duration": 4.0},
           "vary": {"controller.Gamma": {"grid": [1.0, 5.0, 20.0]}}, "success": "max_abs_e_last_window <= 1e-1"}
    spec = tmp_path / "s.yaml"
    spec.write_text(yaml.safe_dump(raw))
    assert run_cli("refmrac-sweep", sweep_main, [str(spec), "--workers", "1", "--out", str(tmp_path / "w"),
                                                 "--quiet"]) == 0
    assert len(checked) >= 3 and _ok(checked), checked


def test_a_formation_of_64_followers_keeps_its_legend_inside_the_figure(tmp_path, checked):
    """The finding: a 64-follower formation.png whose legend ran off the figure (its curves drawn from made-up
    trajectories; the figure is what is checked).
    """
    t = np.linspace(0.0, 20.0, 201)
    names = [f"f{i}" for i in range(64)]
    e = {n: 1e-2 * np.exp(-(1 + i / 64) * t) for i, n in enumerate(names)}
    y = {n: np.sin(0.3 * t) + e[n] for n in names}
    theta = {n: np.tile([1.0, 2.0], (t.size, 1)) + 1e-3 * t[:, None] for n in names}
    plots.plot_formation(tmp_path / "formation.png", t, np.sin(0.3 * t), y, e, theta, "formation of 64 followers")
    assert len(checked) == 1 and _ok(checked), checked
