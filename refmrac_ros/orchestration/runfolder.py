"""A run's output folder: new (or replaced on request), locked for the whole run, never through symlinks.

``refmrac-run`` refuses a folder that holds a previous run unless told to
replace it (``--overwrite``), so that re-running a scenario never destroys
a log; ``--out auto`` (the default) picks a new timestamped folder. A lock
file held for the run's lifetime keeps two runs out of one folder.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import time
from pathlib import Path

from refmrac_ros.errors import ConfigError, OutputError
from refmrac_ros.files import output_folder

LOCK_NAME = ".refmrac-run.lock"


def auto_folder(name: str, base: Path = Path("runs")) -> Path:
    """``base/<name>-<YYYYmmdd-HHMMSS>``, with ``-2``, ``-3``, ... if that exists already."""
    stem = f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    path, k = base / stem, 1
    while path.exists() or path.is_symlink():
        k += 1
        path = base / f"{stem}-{k}"
    return path


class RunFolder:
    """The output folder of one run, held (flock) from :meth:`open` to :meth:`close`.

    Parameters
    ----------
    path : Path
        The folder; created if missing.
    overwrite : bool
        Replace what a previous run left there (files and folders are removed,
        symlinks unlinked, never followed). Without it a non-empty folder is an error.
    """

    def __init__(self, path: Path, overwrite: bool = False) -> None:
        self.path = Path(path)
        self.overwrite = overwrite
        self._fd: int | None = None
        self.created = False

    def open(self) -> RunFolder:
        """Create, check and lock the folder; clear it first with ``overwrite``. A ConfigError says why not."""
        path = self.path
        self.created = not path.exists() and not path.is_symlink()
        output_folder(path, "--out")
        try:
            fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
        except OSError as exc:
            raise ConfigError("--out", f"cannot lock {path} ({exc.strerror or exc})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise ConfigError("--out", f"{path} is in use by another run; give another folder or --out auto") from None
        self._fd = fd
        try:
            left = sorted(p.name for p in path.iterdir() if p.name != LOCK_NAME)
            if left and not self.overwrite:
                shown = ", ".join(left[:4]) + (", ..." if len(left) > 4 else "")
                raise ConfigError("--out", f"{path} holds a previous run ({shown}); use --overwrite to replace it "
                                           "or --out auto for a new folder")
            for name in left:
                self._remove(path / name)
        except BaseException:
            self.close()
            raise
        return self

    @staticmethod
    def _remove(p: Path) -> None:
        try:
            if p.is_symlink() or not p.is_dir():
                p.unlink()
            else:
                shutil.rmtree(p)           # does not follow symlinks inside
        except OSError as exc:
            raise OutputError(f"cannot remove the previous run's {p.name} ({exc.strerror or exc})",
                              field=str(p.parent)) from None

    def close(self) -> None:
        """Release the lock; a folder this run created and left empty (it failed early) is removed."""
        if self._fd is not None:
            os.close(self._fd)             # releases the lock
            self._fd = None
            if self.created and [p.name for p in self.path.iterdir()] == [LOCK_NAME]:
                (self.path / LOCK_NAME).unlink()
                self.path.rmdir()

    def __enter__(self) -> RunFolder:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()
