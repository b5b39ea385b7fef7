"""``refmrac-start``: start nodes started by hand together, as ``refmrac-run`` starts its own.

Nodes given ``wait_for_start: true`` (``refmrac-params --wait-for-start``)
match their peers and then wait. This command waits until every node named
in ``--nodes`` reports ready on ``/diagnostics``, publishes the start message
(``/refmrac/start``, latched) with a wall-clock start time ``--delay``
seconds ahead, and returns once every node reports started. In wall mode
the nodes then tick on one common grid from that time, so a hand-started
trio runs as an orchestrated one does; in sim mode they start lock-step.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from refmrac_ros.cli import run_cli
from refmrac_ros.validators import integer, number


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="refmrac-start", description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", nargs="+", default=["leader", "follower", "controller"], metavar="NAME",
                    help="the nodes to wait for, by status name (default: leader follower controller)")
    ap.add_argument("--run-id", default="", help="the nodes' run_id parameter (default: none)")
    ap.add_argument("--timeout", type=float, default=60.0, metavar="S",
                    help="give up after S seconds without every node ready (default 60)")
    ap.add_argument("--delay", type=float, default=1.0, metavar="S",
                    help="start S seconds after the start message, so that every node has it in time, "
                         "also on a loaded machine (default 1)")
    ap.add_argument("--domain-id", type=int, default=None, help="ROS domain id (default $ROS_DOMAIN_ID)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    number(args.timeout, "--timeout", positive=True, hi=3600.0)
    number(args.delay, "--delay", lo=0.05, hi=60.0)
    from refmrac_ros.orchestration.domains import domain_from_env

    if args.domain_id is not None:
        domain = integer(args.domain_id, "--domain-id", 0, 232)
    else:
        env = domain_from_env()
        domain = 0 if env is None else env
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.pop("ROS_LOCALHOST_ONLY", None)

    from refmrac_ros.orchestration.domains import RunError
    from refmrac_ros.ros.monitor import Monitor

    mon = Monitor(domain, {}, args.run_id)
    try:
        if not mon.spin_until(lambda: mon.discovered(args.nodes), args.timeout):
            raise RunError(f"not every node is ready within {args.timeout:g} s ({mon.missing(args.nodes)}); "
                           f"are they started with wait_for_start:=true and run_id "
                           f"{args.run_id or 'unset'}?")
        hashes = {n: mon.status[n].get("scenario_hash", "") for n in args.nodes}
        if len(set(hashes.values())) > 1:
            raise RunError("the nodes run different scenarios (" + ", ".join(f"{n} {h or 'none'}" for n, h in
                                                                                hashes.items())
                           + "): start them from one params file (refmrac-params)")
        if any(mon.status[n].get("started") == "True" for n in args.nodes):
            raise RunError(f"{', '.join(n for n in args.nodes if mon.status[n].get('started') == 'True')} "
                           "started already: nothing to start")
        sim = all(mon.status[n].get("clock") == "sim" for n in args.nodes)
        at_ns = time.time_ns() + int(args.delay * 1e9)
        mon.start(0 if sim else at_ns)       # sim mode: the stamp is sim time 0, as refmrac-run sends it
        # Until each node says it started (a slow reader still gets the latched message).
        if not mon.spin_until(lambda: all(mon.status[n].get("started") == "True" for n in args.nodes),
                              max(args.timeout, 10.0)):
            late = [n for n in args.nodes if mon.status[n].get("started") != "True"]
            raise RunError(f"{', '.join(late)} did not start within {max(args.timeout, 10.0):g} s "
                           f"of the start message")
        if not args.quiet:
            when = "lock-step in sim time" if sim else time.strftime("%H:%M:%S", time.localtime(at_ns / 1e9)) + \
                f".{at_ns // 1_000_000 % 1000:03d}"
            print(f"refmrac-start: started {', '.join(args.nodes)} ({when})", flush=True)
    finally:
        mon.close()
    return 0


def entry() -> None:
    sys.exit(run_cli("refmrac-start", main))
