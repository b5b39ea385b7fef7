"""Shared fixtures and helpers for the test suite."""

from __future__ import annotations

import numpy as np

from refmrac_ros.core.lti import StateSpace, poly_from_roots


def random_stable_roots(rng, k, lo=0.3, hi=3.0):
    """``k`` roots with real parts in ``[-hi, -lo]``, some in complex pairs."""
    roots = []
    while len(roots) < k:
        if k - len(roots) >= 2 and rng.random() < 0.4:
            re, im = -rng.uniform(lo, hi), rng.uniform(0.2, 2.0)
            roots += [complex(re, im), complex(re, -im)]
        else:
            roots.append(-rng.uniform(lo, hi))
    return roots


def random_model(rng, n, rel_deg, stable_zeros=True, stable_poles=True, gain=None):
    """A random SISO model of order ``n`` and relative degree ``rel_deg`` in random coordinates."""
    zeros = random_stable_roots(rng, n - rel_deg) if stable_zeros else [rng.uniform(0.2, 2.0)] + random_stable_roots(rng, n - rel_deg - 1)
    if stable_poles:
        poles = random_stable_roots(rng, n)
    else:
        poles = [rng.uniform(0.05, 1.0)] + random_stable_roots(rng, n - 1)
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


import os
import sys

# Every process the tests start stays on this machine (see README).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
# The console scripts live next to the interpreter running the tests.
os.environ["PATH"] = os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", "")

import pytest  # noqa: E402


@pytest.fixture
def domain():
    """A ROS domain id held for this test only (lock file shared with refmrac-run)."""
    from refmrac_ros.run import lease_domain

    lease = lease_domain()
    yield lease.domain_id
    lease.close()
