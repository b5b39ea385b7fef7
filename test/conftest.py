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
import subprocess  # noqa: E402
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
    complete and with the offline simulator's numbers all the same. Figures 2-4 start at collection
    (:func:`pytest_collection_finish`) and run beside the ROS-free tests; Figure 1 runs when first asked for.
    """
    import time

    from refmrac_ros.orchestration.domains import lease_domain
    from refmrac_ros.ros.testing import Probe
    from refmrac_ros.ros.topics import sample_topics

    global _FIGURES
    (jobs, stops), _FIGURES = _FIGURES or _start_figure_runs(tmp_path_factory.mktemp("figures"), dict(os.environ)), None
    t = sample_topics()
    # Figure 1's run has this process's probe on its topics: it runs here, not beside the ROS-free tests.
    d = tmp_path_factory.mktemp("fig1")
    lease = lease_domain()
    probe = Probe(lease.domain_id, [t["leader"], t["follower"], t["u"], t["diagnostics"]])
    try:
        fig1 = (d, refmrac_run([*_figure_args("fig1", d), "--expect-subscribers", "1"], lease.domain_id,
                               timeout=300, plots=True, env=dict(os.environ, **lease.env())))
    finally:
        time.sleep(0.5)
        probe.close()
        lease.close()
    runs = {"fig1": fig1, **{fig: job.result(timeout=900) for fig, job in jobs.items()}}
    out = FigureRuns({fig: runs[fig] for fig in FIGURE_RUN_S})        # the tests iterate in this order
    out.probe, out.recorder_stop_s = probe.samples, stops["fig2"]
    return out


def _figure_args(fig: str, d: Path) -> list[str]:
    return [f"config/{fig}.yaml", "--clock", "sim", "--out", str(d), "--duration", str(FIGURE_RUN_S[fig])]


def _stop_recorder(d: Path) -> float:
    """Stop the recorder of the run writing into ``d`` (SIGSTOP) for ``FIGURE_2_RECORDER_STOP_S`` once the run has
    started, and longer, until the follower has paused for it; how long it was stopped (s).
    """
    import signal
    import time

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
    return time.monotonic() - start


#: Figures 2-4's runs of :func:`figure_runs` and Figure 2's recorder stop, started at collection when a test asks.
_FIGURES: tuple[dict[str, Future], dict[str, float]] | None = None


def _start_figure_runs(base: Path, env: dict) -> tuple[dict[str, Future], dict[str, float]]:
    """Start Figures 2-4's runs in two threads of their own: ``({fig: future (folder, process)}, stops)``, where
    ``stops["fig2"]`` is set to how long Figure 2's recorder was stopped (:func:`_stop_recorder`).

    Their domains are leased, and the environment taken, now: the tests running meanwhile may change
    ``os.environ`` (monkeypatch).
    """
    import threading

    from refmrac_ros.orchestration.domains import lease_domain

    leases = {fig: lease_domain() for fig in ("fig2", "fig3", "fig4")}
    stops = {"fig2": 0.0}

    def run(fig: str) -> tuple[Path, subprocess.CompletedProcess]:
        d = base / fig
        try:
            return d, refmrac_run(_figure_args(fig, d), leases[fig].domain_id, timeout=300, check=False,
                                  env=dict(env, **leases[fig].env()))
        finally:
            leases[fig].close()

    def figure_2() -> tuple[Path, subprocess.CompletedProcess]:
        stopper = threading.Thread(target=lambda: stops.update(fig2=_stop_recorder(base / "fig2")), daemon=True)
        stopper.start()
        try:
            return run("fig2")
        finally:
            stopper.join(timeout=60)

    # Figure 2's run mostly waits on its stopped recorder: Figures 3 and 4 run meanwhile, one after the other.
    fig2 = ThreadPoolExecutor(1, thread_name_prefix="refmrac-figure-2")
    others = ThreadPoolExecutor(1, thread_name_prefix="refmrac-figures-3-4")
    jobs = {"fig2": fig2.submit(figure_2), "fig3": others.submit(run, "fig3"), "fig4": others.submit(run, "fig4")}
    fig2.shutdown(wait=False)
    others.shutdown(wait=False)
    return jobs, stops


def pytest_collection_modifyitems(config, items):
    """The ROS-free tests first (a stable sort): the core fails fast, and the background jobs overlap it."""
    items.sort(key=lambda item: item.get_closest_marker("ros") is not None)


#: The background jobs of this session: test name -> (future result, its workspace folder).
_BACKGROUND: dict[str, tuple[Future, Path]] = {}


#: Where the figure runs started at collection write (removed at the end of the session).
_FIGURES_DIR: list[Path] = []


def pytest_collection_finish(session):
    global _FIGURES
    if any("figure_runs" in getattr(item, "fixturenames", ()) for item in session.items):
        # Figures 2-4 through the nodes take half a minute, most of it waiting: they run beside the ROS-free tier.
        _FIGURES_DIR.append(Path(tempfile.mkdtemp(prefix="refmrac-figures-")))
        _FIGURES = _start_figure_runs(_FIGURES_DIR[0], dict(os.environ))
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
    pending = list(_FIGURES[0].values()) if _FIGURES else []
    for job in pending:
        job.cancel()
    if all(job.done() for job in pending):
        for d in _FIGURES_DIR:
            shutil.rmtree(d, ignore_errors=True)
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
