"""Helpers the test modules share (imported as ``helpers``; pytest puts ``test/`` on the path)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

#: The repository root: configs and data are found from here, whatever the working directory.
ROOT = Path(__file__).resolve().parents[1]

#: Duration of each figure in the shared recorded runs (the ``figure_runs`` fixture): the report's
#: numbers are compared with the simulator's over whatever the run covers.
FIGURE_RUN_S = {"fig1": 30.0, "fig2": 30.0, "fig3": 30.0, "fig4": 30.0}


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


def node_of_run(out: Path, name: str, timeout: float = 60.0) -> int:
    """The pid of node ``name`` of the ``refmrac-run`` writing into ``out``, once the sample nodes have started the run.

    (Not merely matched their peers: on a loaded machine the start can come seconds later, and a
    fault injected before it hits the set-up, not the run.)
    """
    import time

    marker = f"{out}/params.yaml -r __node:={name}"
    deadline = time.time() + timeout
    pid = None
    while time.time() < deadline and pid is None:
        found = subprocess.run(["pgrep", "-f", marker], capture_output=True, text=True).stdout.split()
        pid = int(found[0]) if found else None
        time.sleep(0.05)
    assert pid, f"no process of node {name} for {out}"
    logs = [out / "logs" / f"{n}.log" for n in ("leader", "follower", "controller")]
    while time.time() < deadline and not all(f.exists() and " started" in f.read_text(errors="replace")
                                             for f in logs):
        time.sleep(0.05)
    return pid


def tool(*cmd: str, cwd: Path = ROOT, env: dict | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """``cmd`` with its executable from the venv running the tests, output captured."""
    import sys

    exe = shutil.which(cmd[0], path=str(Path(sys.executable).parent)) or cmd[0]
    return subprocess.run([exe, *cmd[1:]], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


def colcon_build(ws: Path) -> subprocess.CompletedProcess:
    """Copy the package's git-tracked files to ``ws/src/refmrac_ros`` and ``colcon build`` ``ws``."""
    src = ws / "src" / "refmrac_ros"
    files = subprocess.run(["git", "ls-files"], capture_output=True, text=True, check=True, cwd=ROOT).stdout.split()
    if not files:  # not a git checkout: copy the package parts
        files = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file() and ".venv" not in p.parts]
    for f in files:
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    return tool("colcon", "build", "--base-paths", "src", cwd=ws)


#: Checks that need nothing but a process of their own (the type check, the colcon build): started
#: in the background once the session's tests are collected (``conftest.pytest_collection_finish``),
#: so that they use the second core while the ROS-free tests run first; their tests wait for them.
BACKGROUND_JOBS = {
    "test_mypy_on_the_core_is_clean": lambda ws: tool("mypy", "--no-incremental"),
    "test_colcon_build_installs_executables_and_ament_marker": colcon_build,
}
