"""Fast DDS's shared-memory files that no live process owns any more.

Every Fast DDS participant on this machine opens a shared-memory segment
(``/dev/shm/fastrtps_<16 hex digits>``) and listening ports
(``fastrtps_port<N>``, with the semaphore ``sem.fastrtps_port<N>_mutex``), each
with a lock file (``_el`` held exclusively, or ``_sl`` shared) that the owner
keeps locked while it lives.  A process that exits cleanly removes its files; one
killed by a signal (a node ``refmrac-run`` had to SIGKILL, a crash, a test's
fault) leaves them, and they stay in memory until the machine restarts: measured
here, 145 MB in about 1,000 such files after a day of test runs.  This is eProsima's
``fastdds shm clean`` (``tools/fastdds/shm/clean.py``), with one precaution more: a
lock file younger than :data:`MIN_AGE_S` is left alone, since its owner may be
between creating it and locking it.  ``refmrac-run`` calls it when a node of its
run died by a signal, and the test suite when it ends.  (A port file whose lock
files are both gone is left too, as ``fastdds shm clean`` leaves it: nothing says
whose it was.)
"""

from __future__ import annotations

import fcntl
import os
import re
import time
from pathlib import Path

#: Where Fast DDS keeps its shared memory on Linux.
SHM_DIR = Path("/dev/shm")
#: Lock files younger than this are never taken for a dead owner's (s): their owner may still be between creating
#: and locking them (microseconds, but a stopped or starved process can take longer).
MIN_AGE_S = 2.0
_SEGMENT_LOCK = re.compile(r"^fastrtps_[0-9a-z]{16}_(el|sl)$")
_PORT_LOCK = re.compile(r"^fastrtps_port\d{1,5}_(el|sl)$")


def _unowned(lock: Path, now: float) -> bool:
    """True when nobody holds ``lock`` (and it is old enough to have been locked by its owner)."""
    try:
        if now - lock.stat().st_mtime < MIN_AGE_S:
            return False
        fd = os.open(lock, os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return False              # gone meanwhile, or not ours to open
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False              # its owner is alive
    finally:
        os.close(fd)              # closing drops the lock we may have taken
    return True


def dead_owner_files(shm_dir: Path = SHM_DIR) -> list[Path]:
    """The files of every segment and port in ``shm_dir`` whose lock no live process holds."""
    try:
        names = sorted(os.listdir(shm_dir))
    except OSError:
        return []
    now = time.time()
    out: list[Path] = []
    for name in names:
        lock = shm_dir / name
        if _SEGMENT_LOCK.match(name) and _unowned(lock, now):
            out += [shm_dir / name[:-3], lock]
        elif _PORT_LOCK.match(name) and _unowned(lock, now):
            out += [shm_dir / name[:-3], lock, shm_dir / f"sem.{name[:-3]}_mutex"]
    return out


def remove_dead_owner_files(shm_dir: Path = SHM_DIR) -> int:
    """Remove :func:`dead_owner_files`; the number of files removed."""
    removed = 0
    for f in dead_owner_files(shm_dir):
        try:
            f.unlink()
            removed += 1
        except OSError:
            pass                  # already gone (a port's mutex may not exist)
    return removed
