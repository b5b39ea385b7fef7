"""Random SISO models for studies and tests: stable, minimum phase, in random coordinates."""

from __future__ import annotations

import numpy as np

from refmrac_ros.core.lti import StateSpace, poly_from_roots
from refmrac_ros.errors import AssumptionError


def random_stable_roots(rng: np.random.Generator, k: int, lo: float = 0.3, hi: float = 3.0) -> list:
    """``k`` roots with real parts in ``[-hi, -lo]`` (rad/s), some in complex pairs."""
    roots: list = []
    while len(roots) < k:
        if k - len(roots) >= 2 and rng.random() < 0.4:
            re, im = -rng.uniform(lo, hi), rng.uniform(0.2, 2.0)
            roots += [complex(re, im), complex(re, -im)]
        else:
            roots.append(-rng.uniform(lo, hi))
    return roots


def damped_roots(rng: np.random.Generator, k: int, damping: tuple[float, float],
                 frequency: tuple[float, float]) -> list:
    """``k`` roots in complex pairs ``-zeta w_n +- j w_n sqrt(1 - zeta^2)`` (one real root ``-w_n`` when ``k`` is odd).

    ``zeta`` uniform in ``damping`` (within ``[0, 1]``), ``w_n`` uniform in ``frequency`` (rad/s): lightly damped
    pairs, as an aircraft's short-period and phugoid modes are.
    """
    roots: list = []
    while len(roots) < k:
        w = rng.uniform(*frequency)
        if k - len(roots) >= 2:
            z = rng.uniform(*damping)
            im = w * np.sqrt(max(1.0 - z * z, 0.0))
            roots += [complex(-z * w, im), complex(-z * w, -im)] if im > 0 else [-w, -w]
        else:
            roots.append(-w)
    return roots


def random_model(rng: np.random.Generator, n: int, rel_deg: int, stable_zeros: bool = True,
                 stable_poles: bool = True, gain: float | None = None) -> StateSpace:
    """A random model of order ``n`` and relative degree ``rel_deg``.

    Poles (and zeros, unless ``stable_zeros`` is False, which puts one zero
    in the right half plane) from :func:`random_stable_roots`; high-frequency
    gain ``gain`` or a random ``+-[0.2, 5]``; a random similarity transform.
    """
    zeros = random_stable_roots(rng, n - rel_deg) if stable_zeros else \
        [rng.uniform(0.2, 2.0)] + random_stable_roots(rng, n - rel_deg - 1)
    poles = random_stable_roots(rng, n) if stable_poles else [rng.uniform(0.05, 1.0)] + random_stable_roots(rng, n - 1)
    Z = poly_from_roots(zeros) if zeros else np.ones(1)
    P = poly_from_roots(poles)
    k = gain if gain is not None else rng.choice([-1, 1]) * rng.uniform(0.2, 5.0)
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1] = -P[::-1][:-1]
    b = np.zeros(n)
    b[-1] = 1.0
    c = np.zeros(n)
    c[: len(Z)] = k * Z[::-1]
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    T = Q @ np.diag(rng.uniform(0.5, 2.0, n))
    Ti = np.linalg.inv(T)
    return StateSpace.from_arrays(T @ A @ Ti, T @ b, c @ Ti)


def random_leader_follower(rng: np.random.Generator, follower: StateSpace | None = None,
                           max_leader_order: int = 6) -> tuple[StateSpace, StateSpace]:
    """A follower (``follower``, or random of order 2-4 and ``n*`` 1-3) and a random leader unlike it.

    The leader has order ``max(1, n*)`` to ``max_leader_order`` and relative
    degree ``n*`` up to its order (assumption (A2)); a draw whose high Markov
    parameters are lost in round-off is drawn again from the same generator.
    """
    if follower is None:
        n = int(rng.integers(2, 5))
        follower = random_model(rng, n, int(rng.integers(1, min(n, 3) + 1)))
    n_star = follower.relative_degree
    while True:
        n_m = int(rng.integers(max(1, n_star), max_leader_order + 1))
        leader = random_model(rng, n_m, int(rng.integers(n_star, n_m + 1)))
        try:
            _ = leader.relative_degree  # raises for a leader without a defined relative degree
        except AssumptionError:
            continue
        return follower, leader
