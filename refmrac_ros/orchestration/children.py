"""The run's child processes: started with a params file, stopped with SIGINT, SIGTERM, SIGKILL.

A node process is forked from the orchestrator where that is safe (no other Python
thread, and no ROS context in the orchestrator ever: Fast DDS leaves threads behind
after its shutdown, so only ``refmrac-run``'s own process forks): the child then has the
orchestrator's imports (numpy, numba, rclpy, the kernels) instead of importing them
again, which saves about 1 s of CPU per node on start.  It is otherwise the same
process as ``python -m refmrac_ros.nodes.<role> --ros-args ...``: its own session,
its log on stdout and stderr, no other inherited file, the run's environment, and
that command line as its title (``ps``, ``pgrep -f``; setting the title takes the
space of the environment's strings, so ``/proc/<pid>/environ`` reads empty while
the process has its environment).  ``REFMRAC_START=exec`` starts every node with
exec instead.
"""

from __future__ import annotations

import ctypes
import importlib
import io
import logging
import os
import re
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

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


#: Environment variable: ``exec`` starts every node process with exec (``fork``, the default: forked where safe).
START_ENV = "REFMRAC_START"


class ForkedProcess:
    """A forked node process, with the parts of :class:`subprocess.Popen` the orchestrator uses."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        """The exit status (``-signal`` if killed by one) once the process has ended, else None."""
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:       # reaped elsewhere
                self.returncode = -1
                return self.returncode
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the end; :class:`subprocess.TimeoutExpired` after ``timeout`` s."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while (code := self.poll()) is None:
            if deadline is not None and time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired(f"pid {self.pid}", timeout or 0.0)
            time.sleep(0.01)
        return code

    def send_signal(self, sig: int) -> None:
        """Send ``sig`` unless the process has ended."""
        if self.poll() is None:
            os.kill(self.pid, sig)


def can_fork() -> bool:
    """True where a node may be forked from this process: Linux, one Python thread, not ``REFMRAC_START=exec``.

    (The caller also guarantees that no ROS context exists here yet: DDS threads do not survive a fork.)
    """
    return (hasattr(os, "fork") and os.environ.get(START_ENV, "fork") != "exec"
            and threading.active_count() == 1)


def _fork_node(cmd: list[str], module: str, log_fd: int, env: dict, setup: Callable[[], None]) -> ForkedProcess:
    """Fork a process that runs ``module``'s ``main`` as ``cmd`` would (see the module docstring)."""
    mod = importlib.import_module(module)      # imported once here, shared by every child
    for stream in (sys.stdout, sys.stderr):
        stream.flush()                          # nothing buffered may reach the child's log
    pid = os.fork()
    if pid:
        return ForkedProcess(pid)
    _node_child(mod, cmd, log_fd, env, setup)


def _node_child(mod, cmd: list[str], log_fd: int, env: dict, setup: Callable[[], None]) -> NoReturn:
    """In the forked child: become ``cmd``'s process and run the node; never returns."""
    code = 1
    try:
        os.setsid()
        setup()
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(log_fd, 1)
        os.dup2(log_fd, 2)
        # No other inherited file (the run folder's and the domain's locks): as close_fds does.
        fds = [int(f) for f in os.listdir("/proc/self/fd") if int(f) > 2]
        if fds:
            os.closerange(3, max(fds) + 1)
        import setproctitle

        setproctitle.setproctitle(" ".join(cmd))   # before the environment changes: it needs the original one
        os.environ.clear()
        os.environ.update(env)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        # New text streams on the log: the inherited ones keep the orchestrator's buffering (sys.stdin
        # needs none, it reads fd 0, now /dev/null).
        for fd, name in ((1, "stdout"), (2, "stderr")):
            raw = io.FileIO(fd, "w", closefd=False)
            setattr(sys, name, io.TextIOWrapper(raw, encoding="utf-8", errors="backslashreplace",
                                                line_buffering=True, write_through=True))
        sys.argv = [mod.__file__ or cmd[2], *cmd[3:]]
        code = int(mod.main(sys.argv) or 0)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:   # noqa: BLE001 - the child must end here, with the error in its log
        traceback.print_exc()
    finally:
        # What the interpreter's exit would do, then leave without the orchestrator's exit handlers.
        try:
            for t in threading.enumerate():
                if t is not threading.main_thread() and not t.daemon:
                    t.join()
            logging.shutdown()
            for stream in (sys.stdout, sys.stderr):
                stream.flush()
        except BaseException:   # noqa: BLE001 - the exit status is the node's
            pass
        os._exit(code)


@dataclass
class Child:
    """A node process of the run, with its log file."""

    name: str
    proc: subprocess.Popen | ForkedProcess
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
                nice: int = 0, role: str | None = None, namespace: str = "", fork: bool = False) -> Child:
    """Start a node process with ``params_file``, logging to ``logs/<name>.log`` (``/`` in ``name`` as ``.``).

    ``name`` is the node's key (``leader``, ``f2/follower``); ``role`` the module of
    :data:`NODE_MODULES` that runs it (default: ``name``); the node is named after
    the last part of ``name``, in ``namespace``.  A ``container`` runs several
    nodes, named by ``extra_args``, and gets no remaps.  ``fork``: the caller has
    no ROS context yet, so the process is forked where :func:`can_fork` allows.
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

    proc: subprocess.Popen | ForkedProcess
    try:
        if fork and can_fork():
            proc = _fork_node(cmd, NODE_MODULES[role], fh.fileno(), env, setup)
        else:
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=fh, stderr=subprocess.STDOUT, env=env,
                                    start_new_session=True, preexec_fn=setup)
    finally:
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
