"""Output files that are never written through a symlink, nor over a file by accident.

Every file refmrac_ros writes (logs, reports, plots, summaries, params files)
is created here with ``O_NOFOLLOW``: a symlink planted at the path is an
error, never a way to write elsewhere. Without ``replace`` the file must not
exist (``O_EXCL``).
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
