"""``refmrac-report``: the console script of :mod:`refmrac_ros.report.report`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from refmrac_ros.cli import run_cli
from refmrac_ros.files import output_folder
from refmrac_ros.report import report as _lib
from refmrac_ros.report.report import report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="refmrac-report", description=_lib.__doc__.splitlines()[0])
    ap.add_argument("log", help="run.mcap written by the recorder")
    ap.add_argument("--out", type=Path, default=None, help="folder for the report (default: the log's folder)")
    ap.add_argument("--leader-ns", default="/leader")
    ap.add_argument("--follower-ns", default="/follower")
    ap.add_argument("--controller-ns", default="/controller")
    ap.add_argument("--no-plots", action="store_true", help="metrics only (no tracking.png, estimates.png)")
    args = ap.parse_args(argv)
    out = output_folder(args.out, create=False) if args.out is not None else Path(args.log).resolve().parent
    rep = report(args.log, out, args.leader_ns, args.follower_ns, args.controller_ns, plots=not args.no_plots)
    print(rep.text())
    print(f"wrote {out}/report.txt, report.json" + ("" if args.no_plots else ", tracking.png, estimates.png"))
    return 0


def entry() -> None:
    sys.exit(run_cli("refmrac-report", main))
