"""Formations offline: one leader and several followers, in a star or a chain (issue #14, first part).

Each follower tracks either the leader or another follower. A follower that
tracks follower ``j`` sees ``j`` exactly as the paper's follower sees its
leader: ``y_m = y_j`` (as ``j`` broadcasts it), ``u_m = u_j`` and, for the
``x_m`` schemes, ``x_m = x_j``. The predecessor's plant is then the unknown
reference system, driven by its own input; it need not be stable, since its
controller keeps its signals bounded (the remark after Theorem 5.1).

Every sample runs the same step code as the nodes and :func:`simulate`:

1. the leader samples ``y_m``, ``u_m``, ``x_m``;
2. every follower samples its ``y`` (as measured) and ``x``;
3. the controllers compute their ``u`` in the order the ``tracks`` links
   require (a follower after the one it tracks, whose ``u`` of this sample
   it needs);
4. every plant holds its ``u`` over one period, and the leader its ``u_m``.

A formation of one follower that tracks the leader gives :func:`simulate`'s
numbers bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from refmrac_ros.core.controller import AdaptiveController
from refmrac_ros.core.systems import Leader, Plant
from refmrac_ros.errors import ConfigError

#: ``tracks`` of a follower that follows the leader itself.
LEADER = "leader"
#: Most followers in one formation.
MAX_FOLLOWERS = 64


@dataclass
class Follower:
    """One follower of a formation: its name, whom it tracks, its plant and its controller."""

    name: str
    tracks: str
    plant: Plant
    controller: AdaptiveController


@dataclass
class FormationResult:
    """Sampled trajectories of every follower (``N`` samples), by name.

    ``y``, ``u``, ``e`` (true ``y_i - y_ref``, ``y_ref`` the true output of whom
    it tracks) and ``rho`` are ``{name: (N,)}``, ``theta`` is ``{name: (N, n_theta)}``
    (the estimates before sample k's update, as :func:`simulate` keeps them);
    ``y_m``, ``u_m`` are the leader's.
    """

    t: np.ndarray
    y_m: np.ndarray
    u_m: np.ndarray
    y: dict[str, np.ndarray]
    u: dict[str, np.ndarray]
    e: dict[str, np.ndarray]
    theta: dict[str, np.ndarray]
    tracks: dict[str, str]
    order: list[str]
    rho: dict[str, np.ndarray] = field(default_factory=dict)

    def max_abs_e(self, name: str, t_from: float = 0.0, t_to: float | None = None) -> float:
        """``max |e_i|`` over ``t_from <= t < t_to`` (rad)."""
        sel = (self.t >= t_from - 1e-12) & ((self.t < t_to - 1e-12) if t_to is not None else True)
        return float(np.max(np.abs(self.e[name][sel])))


def formation_order(tracks: dict[str, str], field: str = "followers") -> list[str]:
    """The followers in an order where each comes after the one it tracks.

    Parameters
    ----------
    tracks : dict
        ``{name: whom it tracks}``, ``"leader"`` or another follower's name, in the config's order.

    Raises
    ------
    ConfigError
        Naming the follower, for a name that is not a follower or the leader, a follower that
        tracks itself or a cycle, and for more than :data:`MAX_FOLLOWERS` followers.
    """
    if not tracks:
        raise ConfigError(field, "give at least one follower")
    if len(tracks) > MAX_FOLLOWERS:
        raise ConfigError(field, f"{len(tracks)} followers, more than the {MAX_FOLLOWERS} supported")
    for name, whom in tracks.items():
        if name == LEADER:
            raise ConfigError(f"{field}.{name}", "'leader' is the leader's name, not a follower's")
        if whom != LEADER and whom not in tracks:
            raise ConfigError(f"{field}.{name}.tracks", f"unknown {whom!r:.40}: give 'leader' or a follower's name")
    order: list[str] = []
    placed: set[str] = set()
    for name in tracks:
        chain: list[str] = []
        seen: set[str] = set()
        cur = name
        while cur != LEADER and cur not in placed:
            if cur in seen:
                loop = " -> ".join([*chain[chain.index(cur):], cur])
                raise ConfigError(f"{field}.{cur}.tracks", f"the tracks links go round in a cycle ({loop})")
            seen.add(cur)
            chain.append(cur)
            cur = tracks[cur]
        for c in reversed(chain):
            order.append(c)
            placed.add(c)
    return order


def simulate_formation(leader: Leader, followers: list[Follower], steps: int) -> FormationResult:
    """Run ``steps`` samples of the formation; the leader, plants and controllers are advanced in place.

    Parameters
    ----------
    leader : Leader
    followers : list of Follower
        Names unique; ``tracks`` each ``"leader"`` or another's name; one sample period for all.
    steps : int
        Number of samples ``N``.
    """
    names = [f.name for f in followers]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ConfigError(f"followers.{dup}", "two followers have this name")
    by_name = {f.name: f for f in followers}
    order = formation_order({f.name: f.tracks for f in followers})
    h = leader.h
    for f in followers:
        if not (np.isclose(f.plant.h, h, rtol=1e-12) and np.isclose(f.controller.h, h, rtol=1e-12)):
            raise ValueError(f"follower {f.name}: leader, plants and controllers must share one sample period")
    t = (leader.k + np.arange(steps)) * h
    y_m_out, u_m_out = np.zeros(steps), np.zeros(steps)
    y = {n: np.zeros(steps) for n in names}
    u = {n: np.zeros(steps) for n in names}
    e = {n: np.zeros(steps) for n in names}
    theta = {n: np.zeros((steps, by_name[n].controller.n_theta)) for n in names}
    rho = {n: np.zeros(steps) for n in names}
    for k in range(steps):
        y_true_m = leader.output()
        y_m, u_m, x_m = leader.step()                    # samples, then holds u_m over the period
        seen = {LEADER: (y_m, u_m, x_m, y_true_m, leader.C_m0 @ x_m)}   # what each member broadcasts
        for n in order:
            f = by_name[n]
            y_i, x_i = f.plant.measured_output(), f.plant.x.copy()
            y_ref, u_ref, x_ref, y_ref_true, y_ref0 = seen[f.tracks]
            theta[n][k] = f.controller.theta
            rho[n][k] = f.controller.rho[0]
            c = f.controller
            u_i = c.step(y_i, y_ref, u_ref, x=x_i, x_m=x_ref, y_0=f.plant.C_0 @ x_i if c.n_0 else None,
                         y_m0=y_ref0 if c.n_m0 else None)
            seen[n] = (y_i, u_i, x_i, f.plant.output(), None)
            y[n][k], u[n][k], e[n][k] = f.plant.output(), u_i, f.plant.output() - y_ref_true
        for n in order:
            by_name[n].plant.advance(seen[n][1], by_name[n].controller.slope)
        y_m_out[k], u_m_out[k] = y_true_m, u_m
    return FormationResult(t, y_m_out, u_m_out, y, u, e, theta, {f.name: f.tracks for f in followers}, order, rho)
