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

import shutil  # noqa: E402
import tempfile  # noqa: E402
from concurrent.futures import Future, ThreadPoolExecutor  # noqa: E402

import pytest  # noqa: E402
from helpers import (  # noqa: E402
    BACKGROUND_JOBS,
    FIGURE_2_RECORDER_STOP_MAX_S,
    FIGURE_2_RECORDER_STOP_S,
    FIGURE_RUN_S,
    ROOT,
    node_of_run,
    refmrac_run,
)
from netns import remove_faketime_leftovers  # noqa: E402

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


class FigureRuns(dict):
    """``{fig: (folder, process)}``, ``probe``: what an outside subscriber got of Figure 1's run, and
    ``recorder_stop_s``: how long Figure 2's recorder was stopped (s).
    """

    probe: dict
    recorder_stop_s: float = 0.0


@pytest.fixture(scope="session")
def figure_runs(tmp_path_factory):
    """The Figure 1-4 scenarios through the nodes in sim mode, recorded: ``{fig: (folder, process)}``.

    Shared by the recorder's, the report's and the nodes' tests (made once, when the first asks).
    Figure 1's run also has a probe subscribed to the four sample topics (``.probe``, the
    samples by topic, as :class:`refmrac_ros.ros.testing.Probe` keeps them): the run waits for it.
    Figure 2's run is 120 s (12,000 samples, more than the writers' history) and its recorder is
    stopped for ``FIGURE_2_RECORDER_STOP_S`` once the run has started (longer, until the follower
    has paused for it; beyond Fast DDS's default participant lease of 20 s): the run must come out
    complete and with the offline simulator's numbers all the same.
    """
    import signal
    import threading
    import time

    from refmrac_ros.orchestration.domains import lease_domain
    from refmrac_ros.ros.testing import Probe
    from refmrac_ros.ros.topics import sample_topics

    out = FigureRuns()
    t = sample_topics()
    for fig, dur in FIGURE_RUN_S.items():
        d = tmp_path_factory.mktemp(fig)
        args = [f"config/{fig}.yaml", "--clock", "sim", "--out", str(d), "--duration", str(dur)]
        if fig == "fig2":
            def stop_recorder(d=d):
                pid = node_of_run(d, "recorder", timeout=120)
                os.kill(pid, signal.SIGSTOP)
                # A stopped recorder slows the writers (here from about 2,000 to 450 samples/s), so the
                # follower can need about as long as the stop to get 5,000 samples ahead: keep the recorder
                # stopped until the follower has paused for it, so the test does not race the wall clock.
                start = time.monotonic()
                log = d / "logs" / "follower.log"
                try:
                    while time.monotonic() - start < FIGURE_2_RECORDER_STOP_MAX_S and not (
                            time.monotonic() - start >= FIGURE_2_RECORDER_STOP_S
                            and "waiting for the recorder" in log.read_text(errors="replace")):
                        time.sleep(0.1)
                finally:
                    os.kill(pid, signal.SIGCONT)
                    out.recorder_stop_s = time.monotonic() - start

            stopper = threading.Thread(target=stop_recorder, daemon=True)
            stopper.start()
            out[fig] = (d, refmrac_run(args, timeout=300, check=False))
            stopper.join(timeout=60)
            continue
        if fig != "fig1":
            out[fig] = (d, refmrac_run(args, timeout=300))
            continue
        lease = lease_domain()
        probe = Probe(lease.domain_id, [t["leader"], t["follower"], t["u"], t["diagnostics"]])
        try:
            out[fig] = (d, refmrac_run([*args, "--expect-subscribers", "1"], lease.domain_id, timeout=300, plots=True,
                                       env=dict(os.environ, **lease.env())))
        finally:
            time.sleep(0.5)
            probe.close()
            lease.close()
        out.probe = probe.samples
    return out


def pytest_collection_modifyitems(config, items):
    """The ROS-free tests first (a stable sort): the core fails fast, and the background jobs overlap it."""
    items.sort(key=lambda item: item.get_closest_marker("ros") is not None)


#: The background jobs of this session: test name -> (future result, its workspace folder).
_BACKGROUND: dict[str, tuple[Future, Path]] = {}


def pytest_collection_finish(session):
    names = {item.originalname for item in session.items}
    jobs = [n for n in BACKGROUND_JOBS if n in names]
    if jobs:
        pool = ThreadPoolExecutor(1, thread_name_prefix="refmrac-background")   # one after another, one core
        for name in jobs:
            ws = Path(tempfile.mkdtemp(prefix="refmrac-background-"))
            _BACKGROUND[name] = (pool.submit(BACKGROUND_JOBS[name], ws), ws)
        pool.shutdown(wait=False)


def pytest_sessionfinish(session):
    for fut, ws in _BACKGROUND.values():
        fut.cancel()
        if fut.done():
            shutil.rmtree(ws, ignore_errors=True)
    # The fault tests kill nodes with signals: their Fast DDS shared memory stays in /dev/shm unless removed.
    from refmrac_ros.orchestration.shm import remove_dead_owner_files

    remove_dead_owner_files()
    remove_faketime_leftovers()


@pytest.fixture
def background_job(request, tmp_path):
    """``(result, workspace)`` of this test's job in ``helpers.BACKGROUND_JOBS``: started at collection, or run now."""
    name = request.node.originalname
    if name in _BACKGROUND:
        fut, ws = _BACKGROUND.pop(name)
        request.addfinalizer(lambda: shutil.rmtree(ws, ignore_errors=True))
        return fut.result(timeout=1200), ws
    return BACKGROUND_JOBS[name](tmp_path), tmp_path
