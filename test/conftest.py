"""Shared fixtures and helpers for the test suite."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from refmrac_ros.core.random_models import random_model, random_stable_roots  # noqa: F401 (used by tests)

# Every process the tests start stays on this machine (see README).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
# The tests' own nodes discover as fast as refmrac-run's (refmrac_ros/orchestration/fastdds_profile.xml).
if not any(os.environ.get(k) for k in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")):
    os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(
        Path(__file__).resolve().parents[1] / "refmrac_ros" / "orchestration" / "fastdds_profile.xml")
# The console scripts live next to the interpreter running the tests.
os.environ["PATH"] = os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", "")

import pytest  # noqa: E402
from helpers import FIGURE_RUN_S, ROOT, refmrac_run  # noqa: E402

# Relative paths in the tests ("config/fig1.yaml") mean the repository's, from any working directory.
os.chdir(ROOT)


@pytest.fixture
def domain(monkeypatch):
    """A ROS domain id held for this test only (lock file shared with refmrac-run).

    The processes the test starts may use it (``--domain-id``): the test holds its lease for them.
    """
    from refmrac_ros.orchestration.domains import HELD_VAR, lease_domain

    lease = lease_domain()
    monkeypatch.setenv(HELD_VAR, str(lease.domain_id))
    yield lease.domain_id
    lease.close()


@pytest.fixture(scope="session")
def figure_runs(tmp_path_factory):
    """The Figure 1-4 scenarios through the nodes in sim mode, recorded: ``{fig: (folder, process)}``.

    Shared by the recorder's and the report's tests (made once, when the first asks).
    """
    out = {}
    for fig, dur in FIGURE_RUN_S.items():
        d = tmp_path_factory.mktemp(fig)
        out[fig] = (d, refmrac_run([f"config/{fig}.yaml", "--clock", "sim", "--out", str(d), "--duration", str(dur)],
                                   timeout=300, plots=fig == "fig1"))
    return out
