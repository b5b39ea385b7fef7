"""``refmrac-replay``: republish a recorded run into a live graph, like ``ros2 bag play``.

Messages go out serialized, as recorded, on publishers with the recorded
QoS (``offered_qos_profiles``), in the order and spacing of one of the log's
time bases, divided by ``--rate``:

- ``receive``: the log times of a log recorded in wall time (when the
  recorder received each message); the default for such logs, as
  ``ros2 bag play`` does.
- ``sim``: the log times of a log recorded in sim mode (the run's sim time
  when the recorder received each message, as rosbag2 records under
  ``use_sim_time``).
- ``header``: the publish times, i.e. the header stamps (the send time for
  unstamped types). The default for sim-mode logs, whose stamps are each
  sample's own sim time: ``--start-offset 10`` then starts at the samples
  of t = 10 s.

``--start-offset S`` skips the first S seconds of that time base (in a
sim-mode log, everything before sim time S); an offset past the end is an
error. ``--clock [HZ]`` publishes ``/clock`` in the same time base, so that
sim-time nodes follow the replay (the recorded ``/clock`` is then not
replayed).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

from refmrac_ros.cli import run_cli
from refmrac_ros.errors import ConfigError
from refmrac_ros.orchestration.domains import domain_from_env
from refmrac_ros.record.mcapio import RunLog, open_log, require_run_log
from refmrac_ros.record.qos import parse_offered
from refmrac_ros.validators import integer, number

_stop = False


def _on_signal(signum, frame) -> None:
    global _stop
    _stop = True


def qos_from_offered(text: str):
    """A QoS profile compatible with every recorded publisher (rosbag2's choice when playing)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    profiles = parse_offered(text)
    reliable = bool(profiles) and all(p.get("reliability") == 1 for p in profiles)
    latched = bool(profiles) and all(p.get("durability") == 1 for p in profiles)
    depth = max([int(p.get("depth", 0) or 0) for p in profiles] + [10])
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _sleep_until(t: float) -> None:
    # Sleep most of the way, then spin the last millisecond for sub-ms spacing.
    while not _stop:
        left = t - time.perf_counter()
        if left <= 0:
            return
        time.sleep(left - 0.001 if left > 0.002 else 0)


TIME_BASES = ("receive", "header", "sim")
#: A stamp after this (September 2001) is a wall-clock time; a run's sim time never gets there.
WALL_EPOCH_NS = 10**18


def time_base_of(log: RunLog, asked: str | None) -> str:
    """The time base to replay ``log`` in: ``asked``, or the log's default; one line if the log has no such base."""
    recorded = log.time_base
    base = asked or ("header" if recorded == "sim" else "receive")
    if base in ("receive", "sim") and base != recorded:
        other = "sim or header" if recorded == "sim" else "receive or header"
        how = "sim mode (its log times are the run's sim time)" if recorded == "sim" else "wall time (receive times)"
        raise ConfigError("--time-base", f"{base}: {log.path} was recorded in {how}; use {other}")
    return base


def time_window(log: RunLog, topics: list[str], base: str, offset_s: float) -> tuple[int, int]:
    """``(origin, end)`` in ns of ``topics`` in ``base``: where time 0 of the replay is, and the last message.

    A sim-mode log's sim and header times start at sim time 0; a wall log's
    at its first message. An offset past the end, and header stamps of two
    clocks (a wall-stamped topic next to sim-stamped ones), are one-line errors.
    """
    lo, hi = (0, 1) if base != "header" else (2, 3)
    spans = {t: log.spans[t] for t in topics if t in log.spans}
    if not spans:
        raise ConfigError("--topics", f"the replayed topics hold no messages in {log.path}")
    wall = sorted(t for t, s in spans.items() if s[lo] >= WALL_EPOCH_NS)
    if base == "header" and wall and len(wall) < len(spans):
        sim = sorted(set(spans) - set(wall))
        raise ConfigError("--time-base", f"header: the stamps of {wall[0]} are wall-clock times and those of "
                                         f"{sim[0]} are not; leave one out with --exclude-topics, or replay "
                                         f"in {'sim' if log.time_base == 'sim' else 'receive'} time")
    origin = 0 if log.time_base == "sim" and not wall else min(s[lo] for s in spans.values())
    end = max(s[hi] for s in spans.values())
    if origin + offset_s * 1e9 > end:
        raise ConfigError("--start-offset", f"{offset_s:g} s is past the end of {log.path}: its {base} time "
                                            f"runs {(end - origin) / 1e9:.6g} s")
    return origin, end


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="refmrac-replay", description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path, help="run.mcap")
    ap.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    ap.add_argument("--loop", action="store_true", help="play again and again until interrupted")
    ap.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                    help="skip the first S seconds of the time base (a sim-mode log: before sim time S)")
    ap.add_argument("--time-base", choices=TIME_BASES, default=None,
                    help="what spaces the messages: receive (log time of a wall log), sim (log time of a "
                         "sim-mode log) or header (the stamps); default: receive for wall logs, header for sim")
    ap.add_argument("--topics", nargs="+", default=None, help="replay only these topics")
    ap.add_argument("--exclude-topics", nargs="+", default=[], help="do not replay these topics")
    ap.add_argument("--clock", type=float, nargs="?", const=100.0, default=None, metavar="HZ",
                    help="publish /clock from the recorded time at HZ (default 100)")
    ap.add_argument("--wait-subscribers", type=int, default=0, metavar="N",
                    help="before playing, wait (up to 10 s) until every replayed topic has N subscribers")
    ap.add_argument("--delay", type=float, default=0.0, metavar="S", help="wait S seconds before playing")
    ap.add_argument("--domain-id", type=int, default=None, help="ROS domain id (default $ROS_DOMAIN_ID)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    # Limits up front (nan and inf included): a replay that would never end or never start is refused.
    number(args.rate, "--rate", positive=True, hi=1000.0)
    number(args.start_offset, "--start-offset", lo=0.0, hi=1e9)
    number(args.delay, "--delay", lo=0.0, hi=3600.0)
    if args.clock is not None:
        number(args.clock, "--clock", positive=True, hi=10_000.0)
    integer(args.wait_subscribers, "--wait-subscribers", 0, 100)
    domain = integer(args.domain_id, "--domain-id", 0, 232) if args.domain_id is not None else domain_from_env()
    log = require_run_log(open_log(args.log))  # an incomplete log says how to recover it; another tool's is refused
    topics = [t for t in log.topics if (args.topics is None or t in args.topics) and t not in args.exclude_topics]
    if args.clock is not None and "/clock" in topics:
        topics.remove("/clock")
    unknown = sorted(set(args.topics or []) - set(log.topics))
    if unknown:
        raise ConfigError("--topics", f"{unknown[0]} is not in {args.log} (it has {', '.join(sorted(log.topics))})")
    if not topics:
        raise ConfigError("--topics", "nothing to replay")
    base = time_base_of(log, args.time_base)
    origin, _ = time_window(log, topics, base, args.start_offset)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.pop("ROS_LOCALHOST_ONLY", None)

    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    from refmrac_ros.nodes.recorder import get_message
    from refmrac_ros.ros.messages import set_stamp
    from refmrac_ros.ros.node import domain_line, teardown

    kw = {"domain_id": args.domain_id} if args.domain_id is not None else {}
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO, **kw)
    if not args.quiet:
        print(domain_line("refmrac-replay", 0 if domain is None else domain), file=sys.stderr, flush=True)
    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = rclpy.create_node("refmrac_replay", start_parameter_services=False)
    try:
        pubs = {t: node.create_publisher(get_message(log.topics[t]), t, qos_from_offered(log.qos.get(t, "")))
                for t in topics}
        clock_pub = node.create_publisher(Clock, "/clock", 10) if args.clock is not None else None
        clock_msg = Clock()
        deadline = time.monotonic() + 10.0
        while args.wait_subscribers and time.monotonic() < deadline and not _stop:
            if all(node.count_subscribers(t) >= args.wait_subscribers for t in topics):
                break
            time.sleep(0.02)
        if args.delay > 0:
            time.sleep(args.delay)
        sent = 0
        t0 = origin + int(args.start_offset * 1e9)
        while not _stop:
            start = time.perf_counter()
            next_clock = start
            for log_time, topic, data in log.in_time_order(topics, publish=base == "header"):
                if _stop:
                    break
                if log_time < t0:
                    continue
                due = start + (log_time - t0) / 1e9 / args.rate
                while clock_pub is not None and next_clock <= due and not _stop:
                    _sleep_until(next_clock)
                    set_stamp(clock_msg.clock, t0 + int((time.perf_counter() - start) * args.rate * 1e9))
                    clock_pub.publish(clock_msg)
                    next_clock += 1.0 / args.clock
                _sleep_until(due)
                pubs[topic].publish(data)
                sent += 1
            if not args.loop:
                break
        time.sleep(0.2)  # let reliable writers deliver the tail
        if not args.quiet:
            run_id = log.metadata.get("refmrac_run", {}).get("run_id", "")
            print(f"replayed {sent} messages on {len(topics)} topic{'s' if len(topics) != 1 else ''} from {args.log} ({base} time"
                  + (f", from {args.start_offset:g} s" if args.start_offset else "") + ")"
                  + (f" (run id {run_id}: a node driven by them needs -p run_id:={run_id})" if run_id else ""))
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        teardown([node])
    return 130 if _stop else 0


def entry() -> None:
    sys.exit(run_cli("refmrac-replay", main))
