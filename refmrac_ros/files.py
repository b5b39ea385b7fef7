"""Output files that are never written through a symlink, nor over a file by accident.

Every file refmrac_ros writes (logs, reports, plots, summaries, params files)
is created here with ``O_NOFOLLOW``: a symlink planted at the path is an
error, never a way to write elsewhere. Without ``replace`` the file must not
exist (``O_EXCL``). The folders and files a command will write are checked
before it starts any work (:func:`output_folder`, :func:`output_file`), so a
mistyped ``--out`` costs one line, not a finished simulation.
"""

from __future__ import annotations

import os
from pathlib import Path

from refmrac_ros.errors import OutputError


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
