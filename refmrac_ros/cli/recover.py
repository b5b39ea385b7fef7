"""``refmrac-recover``: rewrite a truncated run log (recorder killed) as a complete MCAP file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from refmrac_ros.cli import run_cli
from refmrac_ros.files import output_file
from refmrac_ros.record.mcapio import open_log, recover


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="refmrac-recover", description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path, help="the truncated run.mcap")
    ap.add_argument("-o", "--output", type=Path, default=None, help="output (default: <log>-recovered.mcap)")
    args = ap.parse_args(argv)
    dst = args.output or args.log.with_name(args.log.stem + "-recovered.mcap")
    output_file(dst)
    src, sc = recover(args.log, dst)
    out = open_log(dst)
    total = sum(out.counts.values())
    if src.complete:
        state = "was complete and intact"
    elif sc.dropped:
        state = "was damaged: dropped " + ", ".join(f"{n} bytes at byte {off} ({why})" for off, n, why in sc.dropped[:5]) \
            + (f" and {len(sc.dropped) - 5} more" if len(sc.dropped) > 5 else "") \
            + ("; the tail was truncated" if sc.end == "truncated" else "")
    else:
        state = "was truncated"
    print(f"{args.log} {state}; wrote {dst} with {total} messages on {len(out.topics)} topics")
    return 0


def entry() -> None:
    sys.exit(run_cli("refmrac-recover", main))
