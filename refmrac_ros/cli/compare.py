"""``refmrac-compare``: the console script of :mod:`refmrac_ros.report.compare`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from refmrac_ros.cli import run_cli
from refmrac_ros.errors import ConfigError
from refmrac_ros.files import ResultFolder, auto_folder, output_folder
from refmrac_ros.report import compare as _lib
from refmrac_ros.report.compare import compare, load_runs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="refmrac-compare", description=_lib.__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="run.mcap, a refmrac-run folder or a refmrac-sim folder (2 or more; a formation's "
                         "followers are one row each, <label>:<name>)")
    ap.add_argument("--label", action="append", default=[], help="label of a run (in order; repeat)")
    ap.add_argument("--out", type=Path, default=None,
                    help="output folder (default: a new runs/compare-<date>-<time>); a folder that holds earlier "
                         "results is refused unless --overwrite")
    ap.add_argument("--overwrite", action="store_true", help="replace what --out holds")
    ap.add_argument("--after", type=float, default=None,
                    help="start (s) of the settled stretch for the table (default: half the shortest run)")
    ap.add_argument("--window", type=float, default=10.0, help="length (s) of the last window (default 10)")
    ap.add_argument("--title", default="", help="plot title")
    ap.add_argument("--no-plots", action="store_true", help="table only")
    args = ap.parse_args(argv)
    if len(args.label) > len(args.runs):
        raise ConfigError("--label", f"{len(args.label)} labels for {len(args.runs)} runs")
    if not (args.window > 0):
        raise ConfigError("--window", "must be positive")
    out = args.out or auto_folder("compare")
    output_folder(out, create=False)        # before loading the runs
    labels = args.label + [None] * (len(args.runs) - len(args.label))
    runs = [tr for p, lab in zip(args.runs, labels, strict=False) for tr in load_runs(p, lab)]
    with ResultFolder(out, args.overwrite):
        _, text = compare(runs, out, args.after, args.window, args.title, not args.no_plots)
    print(text)
    print(f"wrote {out}/compare.txt, compare.json" + ("" if args.no_plots else ", compare_e.png, compare_theta.png"))
    return 0


def entry() -> None:
    sys.exit(run_cli("refmrac-compare", main))
