"""Two test hosts on this machine: network namespaces joined by a veth pair (issue #18).

Each :class:`HostPair` makes two namespaces with their own loopback and one
veth end each, addresses in a /24 of 10.231.0.0/16 that the test picks and
that exists only inside the two namespaces; nothing is routed out of them.
``drop`` installs an nftables rule in one namespace that drops a random
share of the packets coming in over the link; ``close`` kills whatever
still runs in the namespaces and deletes them (the veth pair goes with them).

Needs root (CI has it). If the namespaces cannot be made, :class:`NamespaceError`
says why in one line: the tests then fail with it, never skip.
"""

from __future__ import annotations

import contextlib
import glob
import os
import signal
import subprocess
import time


class NamespaceError(RuntimeError):
    """The test hosts cannot be made here (one line: why)."""


def _ip(*args: str) -> None:
    p = subprocess.run(["ip", *args], capture_output=True, text=True)
    if p.returncode:
        raise NamespaceError(f"ip {' '.join(args)}: {p.stderr.strip() or p.returncode}")


def faketime_env(offset_s: float) -> dict:
    """Environment that puts a process's (and its children's) clocks ``offset_s`` ahead (libfaketime)."""
    libs = sorted(glob.glob("/usr/lib/*/faketime/libfaketimeMT.so.1"))
    if not libs:
        raise NamespaceError("libfaketime is not installed (Debian package faketime; ./scripts/test installs it)")
    # The monotonic clock is shifted by the same constant (libfaketime 0.9.10's sleep wrappers fail with
    # EINVAL when it is left alone): only differences of it matter, so nothing else changes.
    return {"LD_PRELOAD": libs[0], "FAKETIME": f"{offset_s:+g}", "FAKETIME_NO_CACHE": "1"}


def remove_faketime_leftovers(shm_dir: str = "/dev/shm") -> int:
    """Remove libfaketime's ``faketime_shm_<pid>`` and ``sem.faketime_sem_<pid>`` of processes that are gone.

    libfaketime 0.9.10 makes them in every process it starts in and removes them at a normal exit only, so the
    two-host tests' nodes that are stopped by a signal leave them (8 bytes and a semaphore each).
    """
    removed = 0
    for name in os.listdir(shm_dir):
        for prefix in ("faketime_shm_", "sem.faketime_sem_"):
            pid = name[len(prefix):]
            if name.startswith(prefix) and pid.isdigit() and not os.path.exists(f"/proc/{pid}"):
                with contextlib.suppress(OSError):
                    os.unlink(os.path.join(shm_dir, name))
                    removed += 1
    return removed


class HostPair:
    """Hosts ``a`` and ``b``: namespaces ``<tag>a`` and ``<tag>b`` at ``10.231.<net>.1`` and ``.2``."""

    def __init__(self, tag: str, net: int) -> None:
        if os.geteuid() != 0:
            raise NamespaceError("the two-host tests need root to create network namespaces (CI runs as root)")
        self.a, self.b = f"{tag}a", f"{tag}b"
        self.addr = {self.a: f"10.231.{net}.1", self.b: f"10.231.{net}.2"}
        self.procs: list[subprocess.Popen] = []
        try:
            for ns in (self.a, self.b):
                subprocess.run(["ip", "netns", "del", ns], capture_output=True)     # a leftover of a killed run
                _ip("netns", "add", ns)
            _ip("link", "add", f"{tag}0", "type", "veth", "peer", "name", f"{tag}1")
            for ns, dev in ((self.a, f"{tag}0"), (self.b, f"{tag}1")):
                _ip("link", "set", dev, "netns", ns)
                _ip("-n", ns, "addr", "add", f"{self.addr[ns]}/24", "dev", dev)
                _ip("-n", ns, "link", "set", "lo", "up")
                _ip("-n", ns, "link", "set", dev, "up")
                _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)    # DDS discovery by multicast
            self.dev = {self.a: f"{tag}0", self.b: f"{tag}1"}
        except (NamespaceError, FileNotFoundError) as exc:
            self.close()
            raise NamespaceError(f"cannot make the test hosts: {exc}") from None

    def popen(self, ns: str, args: list[str], env: dict, **kw) -> subprocess.Popen:
        """Start ``args`` inside namespace ``ns`` (``ip netns exec`` runs it in place: the pid is its own)."""
        p = subprocess.Popen(["ip", "netns", "exec", ns, *args], env=env, start_new_session=True, **kw)
        self.procs.append(p)
        return p

    def drop(self, ns: str, percent: int) -> None:
        """Drop ``percent`` % of the packets that come into ``ns`` over the link, at random (nftables)."""
        rules = (f"add table inet refmrac_loss\n"
                 f"add chain inet refmrac_loss input {{ type filter hook input priority 0; policy accept; }}\n"
                 f"add rule inet refmrac_loss input iifname {self.dev[ns]} numgen random mod 100 < {percent} counter drop\n")
        p = subprocess.run(["ip", "netns", "exec", ns, "nft", "-f", "-"], input=rules, capture_output=True, text=True)
        if p.returncode:
            raise NamespaceError(f"nftables in {ns}: {p.stderr.strip() or p.returncode}")

    def dropped(self, ns: str) -> str:
        p = subprocess.run(["ip", "netns", "exec", ns, "nft", "list", "table", "inet", "refmrac_loss"],
                           capture_output=True, text=True)
        return p.stdout

    def pids(self, ns: str) -> list[int]:
        """Every process still running in ``ns``."""
        p = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True)
        return [int(x) for x in p.stdout.split()]

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.kill()
        for ns in (getattr(self, "a", None), getattr(self, "b", None)):
            if ns is None:
                continue
            for pid in self.pids(ns):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + 5
            while self.pids(ns) and time.monotonic() < deadline:
                time.sleep(0.05)
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
