"""``refmrac-recover``: rewrite a truncated run log (recorder killed) as a complete MCAP file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from refmrac_ros.cli import run_cli
from refmrac_ros.record.mcapio import open_log, recover


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="refmrac-recover", description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path, help="the truncated run.mcap")
    ap.add_argument("-o", "--output", type=Path, default=None, help="output (default: <log>-recovered.mcap)")
    args = ap.parse_args(argv)
    dst = args.output or args.log.with_name(args.log.stem + "-recovered.mcap")
    src = recover(args.log, dst)
    out = open_log(dst)
    total = sum(out.counts.values())
    state = "was complete already" if src.complete else "was truncated"
    print(f"{args.log} {state}; wrote {dst} with {total} messages on {len(out.topics)} topics")
    return 0


def entry() -> None:
    sys.exit(run_cli("refmrac-recover", main))
