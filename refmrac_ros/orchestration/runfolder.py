"""A run's output folder: new (or replaced on request), locked for the whole run, never through symlinks.

``refmrac-run`` refuses a folder that holds a previous run unless told to
replace it (``--overwrite``), so that re-running a scenario never destroys
a log; ``--out auto`` (the default) picks a new timestamped folder. A lock
file held for the run's lifetime keeps two runs out of one folder.
"""

from __future__ import annotations

from refmrac_ros.files import LOCK_NAME, ResultFolder, auto_folder

__all__ = ["LOCK_NAME", "RunFolder", "auto_folder"]


class RunFolder(ResultFolder):
    """The output folder of one run (:class:`refmrac_ros.files.ResultFolder`), held for the whole run."""

    def __init__(self, path, overwrite: bool = False) -> None:
        super().__init__(path, overwrite, "--out")
