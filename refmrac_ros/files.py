"""Output files that are never written through a symlink, nor over a file by accident.

Every file refmrac_ros writes (logs, reports, plots, summaries, params files,
sweep tables) is created here with ``O_NOFOLLOW``: a symlink planted at the
path is an error, never a way to write elsewhere. Without ``replace`` the
file must not exist (``O_EXCL``); :func:`atomic_output` writes a temporary
file and renames it, so a result is never half-written. The folders and
files a command will write are checked before it starts any work
(:func:`output_folder`, :func:`output_file`), so a mistyped ``--out`` costs
one line, not a finished simulation.

One rule for every command that writes results (:class:`ResultFolder`): a
folder that holds another command's results is refused unless
``--overwrite``, with the same words everywhere, and it is locked while a
command writes into it; without ``--out`` a command makes a new dated folder
(:func:`auto_folder`).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from refmrac_ros.errors import ConfigError, OutputError


def create_file(path, replace: bool = False, mode: int = 0o644) -> int:
    """A descriptor of ``path`` opened for writing: new, or (``replace``) an existing regular file truncated."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
    flags |= os.O_TRUNC if replace else os.O_EXCL
    try:
        return os.open(path, flags, mode)
    except OSError as exc:
        if Path(path).is_symlink():
            raise OutputError("is a symlink; not written through", field=str(path)) from None
        if isinstance(exc, FileExistsError):
            raise OutputError("exists already; not overwritten", field=str(path)) from None
        raise OutputError(exc.strerror or str(exc), field=str(path)) from None


def open_output(path, mode: str = "w", replace: bool = False):
    """:func:`create_file` as a file object (``mode`` ``"w"`` or ``"wb"``)."""
    return os.fdopen(create_file(path, replace), mode)


def write_output(path, data: str | bytes, replace: bool = False) -> None:
    """Write ``data`` to ``path`` through :func:`create_file`."""
    with open_output(path, "wb" if isinstance(data, bytes) else "w", replace) as fh:
        fh.write(data)


def _writable(path: Path) -> str:
    """Why ``path`` (a folder) cannot be written into, or ``""``."""
    if os.access(path, os.W_OK | os.X_OK):
        return ""
    try:   # access() says no for a read-only file system even to root; say which it is
        ro = os.statvfs(path).f_flag & os.ST_RDONLY
    except OSError:
        ro = 0
    return "is on a read-only file system" if ro else "is not writable"


def output_folder(path, field: str = "--out", create: bool = True) -> Path:
    """``path`` as a folder to write into; created with its parents when missing (``create``).

    Without ``create`` nothing is made: the check before the work, so that a
    command that then fails on its inputs leaves nothing behind. A missing
    folder then passes when its nearest existing parent is a writable folder.

    Raises
    ------
    OutputError
        Named ``field``, when ``path`` or a parent is a symlink or a file,
        cannot be created, or is not writable (permissions or a read-only
        file system).
    """
    path = Path(path)
    if path.is_symlink():
        raise OutputError(f"{path} is a symlink; give the folder itself", field=field)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{path} is a file, not a folder", field=field)
    if not path.exists() and not create:
        parent = path.parent
        while not parent.exists() and parent != parent.parent:
            parent = parent.parent
        if not parent.is_dir():
            raise OutputError(f"cannot create {path}: {parent} is a file, not a folder", field=field)
        why = _writable(parent)
        if why:
            raise OutputError(f"cannot create {path}: {parent} {why}", field=field)
        return path
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create {path} ({exc.strerror or exc})", field=field) from None
    why = _writable(path)
    if why:
        raise OutputError(f"{path} {why}", field=field)
    return path


def output_file(path, field: str = "--output") -> Path:
    """``path`` as a file to write: not a folder, in a folder :func:`output_folder` accepts (nothing is created)."""
    path = Path(path)
    if path.is_dir() and not path.is_symlink():
        raise OutputError(f"{path} is a folder; give a file name", field=field)
    try:
        output_folder(path.parent, field, create=False)
    except OutputError as exc:
        raise OutputError(f"cannot write {path}: {exc.reason}", field=field) from None
    return path


@contextlib.contextmanager
def atomic_output(path, mode: str = "w") -> Iterator:
    """A file object for ``path`` that appears there only when complete: written to ``<path>.tmp`` (a stale one,
    whatever it is, is unlinked first, never followed), then renamed over ``path``. Nothing is left on an error.
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with contextlib.suppress(FileNotFoundError):
        if tmp.is_dir() and not tmp.is_symlink():
            raise OutputError("is a folder; not replaced", field=str(tmp))
        os.unlink(tmp)                 # a symlink is removed, not followed
    if path.is_dir() and not path.is_symlink():
        raise OutputError("is a folder; not replaced", field=str(path))
    fh = open_output(tmp, mode)
    try:
        yield fh
        fh.close()
        os.replace(tmp, path)          # replaces a link at path itself, never its target
    except BaseException:
        fh.close()
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_atomic(path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` through :func:`atomic_output`."""
    with atomic_output(path, "wb" if isinstance(data, bytes) else "w") as fh:
        fh.write(data)


def auto_folder(name: str, base: Path = Path("runs")) -> Path:
    """``base/<name>-<YYYYmmdd-HHMMSS>``, with ``-2``, ``-3``, ... if that exists already."""
    stem = f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    path, k = base / stem, 1
    while path.exists() or path.is_symlink():
        k += 1
        path = base / f"{stem}-{k}"
    return path


#: The lock file every command that writes results holds in its folder (flock) while it writes.
LOCK_NAME = ".refmrac.lock"


def holds_results(names: list[str]) -> str:
    """The words for a folder's contents: the first few names."""
    return ", ".join(names[:4]) + (", ..." if len(names) > 4 else "")


class ResultFolder:
    """An output folder one command holds (flock) from :meth:`open` to :meth:`close`.

    Parameters
    ----------
    path : Path
        The folder; created if missing.
    overwrite : bool
        Replace what is there (files and folders are removed, symlinks unlinked, never followed).
    field : str
        The option that named the folder, for the error lines.
    accept : callable, optional
        ``accept(names) -> bool``: whether the names already in the folder are this command's own to
        continue (e.g. ``refmrac-sweep --resume`` of the same sweep). Otherwise a non-empty folder is refused.
    """

    def __init__(self, path, overwrite: bool = False, field: str = "--out",
                 accept: Callable[[list[str]], bool] | None = None) -> None:
        self.path = Path(path)
        self.overwrite = overwrite
        self.field = field
        self.accept = accept
        self._fd: int | None = None
        self.created = False
        self.left: list[str] = []

    def open(self) -> ResultFolder:
        """Create, check and lock the folder; clear it first with ``overwrite``. A ConfigError says why not."""
        path = self.path
        self.created = not path.exists() and not path.is_symlink()
        output_folder(path, self.field)
        try:
            fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
        except OSError as exc:
            raise ConfigError(self.field, f"cannot lock {path} ({exc.strerror or exc})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise ConfigError(self.field, f"{path} is in use by another run; give another folder") from None
        self._fd = fd
        try:
            self.left = sorted(p.name for p in path.iterdir() if p.name != LOCK_NAME)
            if self.left and self.overwrite:
                for name in self.left:
                    self._remove(path / name)
                self.left = []
            elif self.left and not (self.accept is not None and self.accept(self.left)):
                raise ConfigError(self.field, refused_words(path, self.left, self.field))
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
        """Release the lock; a folder this command created and left empty (it failed early) is removed."""
        if self._fd is not None:
            os.close(self._fd)             # releases the lock
            self._fd = None
            with contextlib.suppress(OSError):
                if self.created and [p.name for p in self.path.iterdir()] == [LOCK_NAME]:
                    (self.path / LOCK_NAME).unlink()
                    self.path.rmdir()

    def __enter__(self) -> ResultFolder:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()


def refused_words(path, names: list[str], field: str = "--out") -> str:
    """The one line for a folder that holds earlier results (the same words for every command)."""
    return (f"{path} holds earlier results ({holds_results(names)}); use --overwrite to replace them, or another "
            f"{field}")


def claim_file(path, overwrite: bool, field: str = "--output") -> Path:
    """``path`` as a result file to write: refused, in the words of :func:`refused_words`, when it exists and
    ``overwrite`` is not given; checked as :func:`output_file` does.
    """
    path = output_file(path, field)
    if (path.exists() or path.is_symlink()) and not overwrite:
        raise ConfigError(field, f"{path} holds earlier results; use --overwrite to replace them, or another {field}")
    return path
