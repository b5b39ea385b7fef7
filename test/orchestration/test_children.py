"""How refmrac-run starts its node processes: forked where safe, else exec; the same processes either way."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import FIGURE_RUN_S, node_of_run, refmrac_run

from refmrac_ros.orchestration import children
from refmrac_ros.orchestration.children import ForkedProcess, can_fork
from refmrac_ros.orchestration.domains import FASTDDS_PROFILE
from refmrac_ros.record.mcapio import open_log
from refmrac_ros.report.report import read_series


def _forked(code: int | None = None, sleep: float = 0.0) -> ForkedProcess:
    pid = os.fork()
    if pid == 0:
        time.sleep(sleep)
        os._exit(code or 0)
    return ForkedProcess(pid)


def test_a_forked_process_reports_its_exit_like_popen():
    p = _forked(3)
    assert p.wait(timeout=10) == 3 and p.poll() == 3 and p.returncode == 3
    p = _forked(0, sleep=30)
    assert p.poll() is None
    with pytest.raises(subprocess.TimeoutExpired):
        p.wait(timeout=0.05)
    p.send_signal(signal.SIGKILL)
    assert p.wait(timeout=10) == -signal.SIGKILL      # as Popen: minus the signal
    p.send_signal(signal.SIGTERM)                     # ended: nothing is sent, nothing raised


def test_no_fork_while_another_thread_runs_or_when_exec_is_asked(monkeypatch):
    monkeypatch.delenv(children.START_ENV, raising=False)
    assert can_fork() == (threading.active_count() == 1)    # (the suite's background jobs are threads)
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not can_fork()            # a thread's locks would be copied held
    finally:
        stop.set()
        t.join()
    monkeypatch.setattr(threading, "active_count", lambda: 1)
    assert can_fork()
    monkeypatch.setenv(children.START_ENV, "exec")
    assert not can_fork()


def _u(folder: Path) -> np.ndarray:
    return read_series(open_log(folder / "run.mcap"), "/controller/u").channel("u")


@pytest.mark.ros
def test_exec_started_nodes_give_the_forked_ones_log_bit_for_bit(figure_runs, tmp_path):
    """Figure 1's figure run (refmrac-run: its nodes forked) and the same run exec-started: the same ``u``."""
    d = tmp_path / "exec"
    refmrac_run(["config/fig1.yaml", "--clock", "sim", "--duration", str(FIGURE_RUN_S["fig1"]), "--out", d],
                env=dict(os.environ, REFMRAC_START="exec"))
    forked = _u(figure_runs["fig1"][0])
    assert forked.size == 3000 and np.array_equal(_u(d), forked)


@pytest.mark.ros
def test_a_forked_node_has_its_command_line_and_none_of_the_orchestrators_files(tmp_path):
    """Also when the variables the orchestrator sets for its own node come first in its environment (here a
    caller's own Fast DDS profile): setting one before the fork cut the space a node's title takes (ps showed
    every node as refmrac-run).
    """
    seen: dict = {}

    def look(d: Path) -> None:
        pid = node_of_run(d, "controller", timeout=120)
        try:
            seen["fds"] = {os.readlink(f"/proc/{pid}/fd/{f}") for f in os.listdir(f"/proc/{pid}/fd")}
            seen["cmdline"] = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
        except OSError as exc:      # gone already: the assertions below say so
            seen["error"] = repr(exc)

    d = tmp_path / "wall"
    t = threading.Thread(target=look, args=(d,))
    t.start()
    # Wall mode: the nodes live for the 3 s of the run after they have started.
    own = tmp_path / "profile.xml"
    own.write_bytes(FASTDDS_PROFILE.read_bytes())
    first = {"FASTRTPS_DEFAULT_PROFILES_FILE": str(own), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env = dict(first, **{k: v for k, v in os.environ.items() if k not in first})
    refmrac_run(["config/fig1.yaml", "--clock", "wall", "--duration", "3", "--out", d, "--no-record"], env=env)
    t.join(timeout=60)
    assert "cmdline" in seen, seen
    assert seen["cmdline"].endswith(f"-m refmrac_ros.nodes.controller --ros-args --params-file {d}/params.yaml "
                                    "-r __node:=controller"), seen["cmdline"]
    # Not the run folder's lock or the domain's lease: only its log and what it opened itself.
    assert not any(f.endswith(".lock") for f in seen["fds"]), seen["fds"]
    assert str(d / "logs" / "controller.log") in seen["fds"]
    # The run's environment: the nodes met the monitor on the run's own domain (on another, no sample would flow).
    assert json.loads((d / "summary.json").read_text())["domain_id"] != 0
