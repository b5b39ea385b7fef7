"""Command-line entry points."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

import refmrac_ros.threads  # noqa: F401  (before any numpy import: one BLAS thread)
from refmrac_ros.errors import RefmracError


def run_cli(prog: str, main: Callable[[list[str] | None], int], argv: list[str] | None = None) -> int:
    """Run ``main``; a user mistake becomes one line on stderr and exit status 2."""
    try:
        return int(main(argv) or 0)
    except RefmracError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of our output went away (``refmrac-run ... | head``): not a fault to trace back.
        # Point stdout at /dev/null so that the interpreter's final flush does not fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141          # 128 + SIGPIPE, as a shell reports a command killed by it
