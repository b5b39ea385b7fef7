"""Helpers the test modules share (imported as ``helpers``; pytest puts ``test/`` on the path)."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
from pathlib import Path

#: The repository root: configs and data are found from here, whatever the working directory.
ROOT = Path(__file__).resolve().parents[1]

#: Duration of each figure in the shared recorded runs (the ``figure_runs`` fixture): the report's
#: numbers are compared with the simulator's over whatever the run covers.
FIGURE_RUN_S = {"fig1": 30.0, "fig2": 120.0, "fig3": 30.0, "fig4": 30.0}
#: Figure 2's figure run has its recorder stopped (SIGSTOP) this long once the run has started, and
#: longer if need be, until the follower has paused for it (at most FIGURE_2_RECORDER_STOP_MAX_S).
FIGURE_2_RECORDER_STOP_S = 22.0
FIGURE_2_RECORDER_STOP_MAX_S = 60.0


def refmrac_run(args: list[str], domain: int | None = None, *, timeout: float = 240, check: bool = True,
                quiet: bool = True, plots: bool = False, **kw) -> subprocess.CompletedProcess:
    """``refmrac-run args`` on ``domain``, or on a domain leased for this call when ``domain`` is None.

    With ``check`` a non-zero exit fails the test with the end of stderr. Without ``plots`` the
    report has no figures (about 1.5 s a run saved; the tests that look at figures ask for them).
    """
    from refmrac_ros.orchestration.domains import lease_domain

    lease = lease_domain() if domain is None else None
    dom = lease.domain_id if lease is not None else domain
    if lease is not None:
        kw["env"] = dict(kw.get("env") or os.environ, **lease.env())
    try:
        p = subprocess.run([shutil.which("refmrac-run"), *map(str, args), "--domain-id", str(dom),
                            *(["--quiet"] if quiet else []), *([] if plots else ["--no-plots"])],
                           capture_output=True, text=True, timeout=timeout, **kw)
    finally:
        if lease is not None:
            lease.close()
    if check:
        assert p.returncode == 0, p.stderr[-3000:]
    return p


def node_of_run(out: Path, name: str, timeout: float = 60.0, started: tuple[str, ...] = ("leader", "follower",
                                                                                       "controller")) -> int:
    """The pid of node ``name`` of the ``refmrac-run`` writing into ``out``, once the sample nodes have started the run.

    (Not merely matched their peers: on a loaded machine the start can come seconds later, and a
    fault injected before it hits the set-up, not the run.) ``name`` is the node's key, ``f2/follower``
    for a formation's; ``started`` the keys of the nodes whose logs must say the run started.
    """
    import time

    ns, _, node = name.rpartition("/")
    marker = f"{out}/params.yaml -r __node:={node}" + (f" -r __ns:=/{ns}" if ns else "")
    deadline = time.time() + timeout
    pid = None
    while time.time() < deadline and pid is None:
        found = subprocess.run(["pgrep", "-f", marker], capture_output=True, text=True).stdout.split()
        pid = int(found[0]) if found else None
        time.sleep(0.05)
    assert pid, f"no process of node {name} for {out}"
    logs = [out / "logs" / f"{n.replace('/', '.')}.log" for n in started]
    while time.time() < deadline and not all(f.exists() and " started" in f.read_text(errors="replace")
                                             for f in logs):
        time.sleep(0.05)
    return pid


def tool(*cmd: str, cwd: Path = ROOT, env: dict | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """``cmd`` with its executable from the venv running the tests, output captured."""
    import sys

    exe = shutil.which(cmd[0], path=str(Path(sys.executable).parent)) or cmd[0]
    return subprocess.run([exe, *cmd[1:]], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


def colcon_build(ws: Path) -> dict[str, subprocess.CompletedProcess]:
    """Copy the package's git-tracked files to ``ws/src/refmrac_ros``, ``colcon build`` ``ws``, and use the result.

    Returns the processes by name: ``build``; then, as ``ros2 run refmrac_ros <exe>`` does (the
    prefix from the ament index, then ``<prefix>/lib/refmrac_ros/<exe>``), ``prefix`` (the index
    lookup), ``sim`` (a 2 s ``refmrac-sim`` of the installed copy, its kernels compiled afresh, into
    ``ws/o``) and ``module`` (where ``import refmrac_ros`` comes from).
    """
    import sys

    src = ws / "src" / "refmrac_ros"
    files = subprocess.run(["git", "ls-files"], capture_output=True, text=True, check=True, cwd=ROOT).stdout.split()
    if not files:  # not a git checkout: copy the package parts
        files = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file() and ".venv" not in p.parts]
    for f in files:
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    out = {"build": tool("colcon", "build", "--base-paths", "src", cwd=ws)}
    prefix = ws / "install" / "refmrac_ros"
    site = next((prefix / "lib").glob("python3*/site-packages"), None)
    if out["build"].returncode != 0 or site is None:
        return out
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix), PYTHONPATH=str(site))
    run = dict(capture_output=True, text=True, env=env, cwd=ws, timeout=600)
    out["prefix"] = subprocess.run([sys.executable, "-c", "from ament_index_python.packages import "
                                    "get_package_prefix as g; print(g('refmrac_ros'))"], **run)
    out["sim"] = subprocess.run([str(prefix / "lib" / "refmrac_ros" / "refmrac-sim"),
                                 str(prefix / "share/refmrac_ros/config/fig1.yaml"), "--duration", "2",
                                 "--out", str(ws / "o")], **run)
    out["module"] = subprocess.run([sys.executable, "-c", "import refmrac_ros; print(refmrac_ros.__file__)"], **run)
    return out


#: Checks that need nothing but a process of their own (the type check, the colcon build): started
#: in the background once the session's tests are collected (``conftest.pytest_collection_finish``),
#: so that they use the second core while the ROS-free tests run first; their tests wait for them.
BACKGROUND_JOBS = {
    "test_mypy_on_the_core_is_clean": lambda ws: tool("mypy", "--no-incremental"),
    "test_colcon_build_installs_executables_and_ament_marker": colcon_build,
}


@contextlib.contextmanager
def wall_runs_at_once(base: Path, names, args: list[str]):
    """``{name: Popen}`` of one ``refmrac-run args --out base/<name>`` per name, all at once, each on its own domain.

    Wall-mode runs mostly wait on the clock, so several share the two cores well. On leaving, a
    run still going is killed and the domains are given back.
    """
    from refmrac_ros.orchestration.domains import lease_domain

    leases = {n: lease_domain() for n in names}
    procs: dict = {}
    try:
        procs = {n: subprocess.Popen([shutil.which("refmrac-run"), *args, "--out", str(base / n), "--domain-id",
                                      str(leases[n].domain_id)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, env=dict(os.environ, **leases[n].env()))
                 for n in names}
        yield procs
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
        for lease in leases.values():
            lease.close()


def shm_files_of(pid: int) -> set[str]:
    """The Fast DDS files in /dev/shm of process ``pid``: those it has open (its locks and ports), and the segments
    its lock files guard.  (It also maps the segments of the participants it talks to: those are theirs.)
    """
    import contextlib

    names = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        with contextlib.suppress(OSError):
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
            if target.startswith("/dev/shm/fastrtps_"):
                names.add(os.path.basename(target))
    return names | {n[:-3] for n in names if n.endswith(("_el", "_sl"))}
