"""The run's child processes: started with a params file, stopped with SIGINT, SIGTERM, SIGKILL."""

from __future__ import annotations

import ctypes
import os
import re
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
    "container": "refmrac_ros.nodes.container",
}


_KB_LINE = re.compile(r"^(\w+):\s+(\d+) kB$", re.MULTILINE)


def _kb_fields(text: str) -> dict[str, int]:
    """``Name:   123 kB`` lines of a ``/proc`` file as ``{name: kB}``."""
    return {m[1]: int(m[2]) for m in _KB_LINE.finditer(text)}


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

    def usage(self) -> dict[str, float]:
        """CPU seconds so far, peak resident memory and proportional memory (shared pages split) in MB.

        From ``/proc``; empty once the process is gone (or where there is no ``/proc``).
        """
        pid = self.proc.pid
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
            fields = stat[stat.rindex(")") + 2:].split()
            cpu = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")    # utime + stime
            status = _kb_fields(Path(f"/proc/{pid}/status").read_text())
            rollup = _kb_fields(Path(f"/proc/{pid}/smaps_rollup").read_text())
        except (OSError, ValueError, IndexError):
            return {}
        return {"cpu_s": round(cpu, 2), "rss_peak_mb": round(status.get("VmHWM", 0) / 1024, 1),
                "pss_mb": round(rollup.get("Pss", 0) / 1024, 1)}

    def tail(self, lines: int = 3) -> str:
        """The last ``lines`` non-empty lines of the log, joined by `` | ``."""
        try:
            text = self.log.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        text = [t for t in text if t.strip()]
        return " | ".join(text[-lines:])


def start_child(name: str, params_file: Path, logs: Path, env: dict, extra_args: list[str] | None = None,
                nice: int = 0, role: str | None = None, namespace: str = "") -> Child:
    """Start a node process with ``params_file``, logging to ``logs/<name>.log`` (``/`` in ``name`` as ``.``).

    ``name`` is the node's key (``leader``, ``f2/follower``); ``role`` the module of
    :data:`NODE_MODULES` that runs it (default: ``name``); the node is named after
    the last part of ``name``, in ``namespace``.  A ``container`` runs several
    nodes, named by ``extra_args``, and gets no remaps.
    """
    role = role or name
    log = logs / f"{name.replace('/', '.')}.log"
    fh = open_output(log, "wb")
    remaps = [] if role == "container" else ["-r", f"__node:={name.rsplit('/', 1)[-1]}"]
    if namespace:
        remaps += ["-r", f"__ns:={namespace}"]
    cmd = [sys.executable, "-m", NODE_MODULES[role], *(extra_args or []),
           "--ros-args", "--params-file", str(params_file), *remaps]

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
