"""Which process on this machine a Fast DDS endpoint belongs to, so that an error can name a stranger.

A Fast DDS GUID (an endpoint's ``gid`` in rclpy's graph queries, 16 bytes) begins with its participant's
prefix: the vendor id ``01 0f``, two bytes of the host's id, the low 16 bits of the process id (little
endian), then two random bytes and the participant's number (measured with rmw_fastrtps_cpp on Jazzy,
Fast DDS 2.14).  The process id is thus known modulo 65,536, which on one machine names the process
(or a short list of them).
"""

from __future__ import annotations

from pathlib import Path

#: eProsima's RTPS vendor id, the first two bytes of a Fast DDS GUID.
FASTDDS_VENDOR = b"\x01\x0f"


def gid_host_pid16(gid) -> tuple[bytes, int] | None:
    """``(host id, pid mod 65536)`` of a Fast DDS endpoint's ``gid``; None for another vendor's or a short one."""
    g = bytes(gid)
    if len(g) < 12 or g[:2] != FASTDDS_VENDOR:
        return None
    return g[2:4], int.from_bytes(g[4:6], "little")


def processes_with_pid16(pid16: int, proc: Path = Path("/proc")) -> list[tuple[int, str]]:
    """``(pid, command line)`` of every live process whose id is ``pid16`` modulo 65,536."""
    out = []
    try:
        entries = [e for e in proc.iterdir() if e.name.isdigit() and int(e.name) & 0xFFFF == pid16]
    except OSError:
        return []
    for e in sorted(entries, key=lambda e: int(e.name)):
        try:
            cmd = (e / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            continue                      # gone meanwhile
        out.append((int(e.name), cmd))
    return out


def describe_owner(gid, host: bytes | None, width: int = 100) -> str:
    """`` (pid N: its command line)`` for an endpoint of a process on this host (``host``: this host's id in a
    GUID), `` (another host)`` for one elsewhere, ``""`` when nothing can be said.
    """
    hp = gid_host_pid16(gid)
    if hp is None:
        return ""
    if host is not None and hp[0] != host:
        return " (another host)"
    procs = processes_with_pid16(hp[1])
    if not procs:
        return f" (a process that has ended, pid {hp[1]} modulo 65536)"
    return " (" + "; ".join(f"pid {pid}: {_shortened(cmd, width)}" if cmd else f"pid {pid}"
                            for pid, cmd in procs[:3]) + ")"


def _shortened(cmd: str, width: int) -> str:
    """``cmd`` in at most ``width`` characters: its start and its end (where a node's params file is)."""
    if len(cmd) <= width:
        return cmd
    head = width // 3
    return f"{cmd[:head]}...{cmd[len(cmd) - (width - head - 3):]}"
