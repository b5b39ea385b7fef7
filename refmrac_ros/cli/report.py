"""``refmrac-report``: the console script of :mod:`refmrac_ros.report.report`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from refmrac_ros.cli import run_cli
from refmrac_ros.errors import ConfigError
from refmrac_ros.files import ResultFolder, output_folder
from refmrac_ros.report import report as _lib
from refmrac_ros.report.report import report

#: What the report writes.
REPORT_FILES = {"report.json", "report.txt", "tracking.png", "estimates.png", "formation.png"}


def _report_of(folder: Path) -> str:
    """The log a folder's ``report.json`` reports on ("" if none or unreadable)."""
    try:
        return str(Path(json.loads((folder / "report.json").read_text()).get("log", "")).resolve())
    except (OSError, ValueError, AttributeError, TypeError):
        return ""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="refmrac-report", description=_lib.__doc__.splitlines()[0])
    ap.add_argument("log", help="run.mcap written by the recorder")
    ap.add_argument("--out", type=Path, default=None,
                    help="folder for the report (default: the log's folder); a folder that holds other results "
                         "(not this log's report) is refused unless --overwrite")
    ap.add_argument("--overwrite", action="store_true", help="replace what --out holds")
    ap.add_argument("--leader-ns", default="/leader")
    ap.add_argument("--follower-ns", default="/follower")
    ap.add_argument("--controller-ns", default="/controller")
    ap.add_argument("--no-plots", action="store_true", help="metrics only (no tracking.png, estimates.png)")
    args = ap.parse_args(argv)
    log = Path(args.log)
    home = log.resolve().parent
    out = output_folder(args.out, create=False) if args.out is not None else home     # the output first
    if not log.is_file():
        raise ConfigError("log", f"{log} is not a file")

    def this_logs(names: list[str]) -> bool:     # the log's own folder, or a folder holding this log's report only
        return out.resolve() == home or (set(names) <= REPORT_FILES and _report_of(out) == str(log.resolve()))
    with ResultFolder(out, args.overwrite, "--out", accept=this_logs):
        rep = report(log, out, args.leader_ns, args.follower_ns, args.controller_ns, plots=not args.no_plots)
    print(rep.text())
    print(f"wrote {out}/report.txt, report.json" + ("" if args.no_plots else ", tracking.png, estimates.png"))
    return 0


def entry() -> None:
    sys.exit(run_cli("refmrac-report", main))
