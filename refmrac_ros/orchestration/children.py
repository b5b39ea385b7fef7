"""The run's child processes: started with a params file, stopped with SIGINT, SIGTERM, SIGKILL."""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from refmrac_ros.files import open_output

NODE_MODULES = {
    "leader": "refmrac_ros.nodes.leader",
    "follower": "refmrac_ros.nodes.follower",
    "controller": "refmrac_ros.nodes.controller",
    "recorder": "refmrac_ros.nodes.recorder",
}


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the orchestrator dies, so no orphan survives it."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


@dataclass
class Child:
    """A node process of the run, with its log file."""

    name: str
    proc: subprocess.Popen
    log: Path
    stopping: bool = False

    def alive(self) -> bool:
        """True while the process runs."""
        return self.proc.poll() is None

    def tail(self, lines: int = 3) -> str:
        """The last ``lines`` non-empty lines of the log, joined by `` | ``."""
        try:
            text = self.log.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        text = [t for t in text if t.strip()]
        return " | ".join(text[-lines:])


def start_child(name: str, params_file: Path, logs: Path, env: dict, extra_args: list[str] | None = None,
                nice: int = 0) -> Child:
    """Start node ``name`` (module of :data:`NODE_MODULES`) with ``params_file``, logging to ``logs/<name>.log``."""
    log = logs / f"{name}.log"
    fh = open_output(log, "wb")
    cmd = [sys.executable, "-m", NODE_MODULES[name], *(extra_args or []),
           "--ros-args", "--params-file", str(params_file), "-r", f"__node:={name}"]

    def setup() -> None:
        _die_with_parent()
        if nice:
            try:
                os.nice(nice)
            except OSError:  # raising priority needs the privilege; run as is
                pass

    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=fh, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True, preexec_fn=setup)
    fh.close()
    return Child(name, proc, log)


def stop_children(children: list[Child], grace: float = 8.0) -> None:
    """SIGINT every child, then SIGTERM, then SIGKILL; reap them all."""
    for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
        live = [c for c in children if c.alive()]
        if not live:
            return
        for c in live:
            c.stopping = True
            try:
                os.killpg(c.proc.pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline and any(c.alive() for c in live):
            time.sleep(0.02)
    for c in children:
        try:
            c.proc.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            pass
