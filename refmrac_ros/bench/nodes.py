"""Node-set benchmarks: sim-mode real-time factor and wall-mode timing.

Usage: ``scripts/bench nodes [--repeat 3] [--only sim|wall|start] [--config config/fig1.yaml]``.
Prints figures; never a test.

* sim: the Section 6 scenario (Figure 1), 100 s at 100 Hz, 4 processes
  (orchestrator, leader, follower, controller): wall time and real-time factor.
* wall: 100 Hz for 20 s and 1 kHz for 10 s: samples missed by the controller
  and the spread of the sample period of the follower and the controller
  (from the header stamps seen by an outside subscriber).
* start: ``refmrac-run`` end to end on 1 s of the scenario (start, discovery,
  the run, the report without figures), with the nodes forked (the default)
  and exec-started (``REFMRAC_START=exec``), interleaved.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from refmrac_ros.cli.run import Orchestrator
from refmrac_ros.config import load_scenario
from refmrac_ros.orchestration.domains import lease_domain
from refmrac_ros.ros.topics import sample_topics


def sim_runs(sc, repeat: int, record: bool = False) -> tuple[list[float], list[float]]:
    """Wall times (s) and real-time factors of ``repeat`` sim-mode runs of ``sc`` through the nodes."""
    walls, rtf = [], []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as d:
            s = Orchestrator(sc, "sim", Path(d), progress=False, record=record).run()
        walls.append(s.wall_s)
        rtf.append(s.real_time_factor)
    return walls, rtf


def bench_sim(repeat: int, record: bool = False, config: str = "config/fig1.yaml") -> None:
    sc = load_scenario(config)
    walls, rtf = sim_runs(sc, repeat, record)
    procs = "5 processes (with the recorder)" if record else "4 processes"
    print(f"sim mode, {sc.name} ({sc.scheme}), {sc.steps} samples at {sc.rate:g} Hz, {procs}, {repeat} runs")
    print(f"  wall time          median {statistics.median(walls):6.3f} s   (best {min(walls):.3f} s, target <= 5 s)")
    print(f"  real-time factor   median {statistics.median(rtf):6.1f}x   (best {max(rtf):.1f}x, target >= 20x)")


def bench_wall(rate: float, duration: float, rt_priority: int = 0) -> None:
    from refmrac_ros.ros.testing import Probe

    sc = load_scenario("config/fig1.yaml").with_overrides(rate=rate, duration=duration)
    t = sample_topics()
    topics = [t["follower"], t["u"]]
    extra = {n: {"rt_priority": rt_priority} for n in ("leader", "follower", "controller")} if rt_priority else {}
    lease = lease_domain()
    probe = Probe(lease.domain_id, topics)
    os.environ.update(lease.env())          # the run may use the id this function holds
    try:
        with tempfile.TemporaryDirectory() as d:
            s = Orchestrator(sc, "wall", Path(d), domain_id=lease.domain_id, progress=False,
                             params_extra=extra, expect_subscribers=0).run()
        time.sleep(0.3)
        samples = probe.samples
    finally:
        probe.close()
        lease.close()
    h_ms = 1e3 / rate
    how = f", SCHED_FIFO {rt_priority}" if rt_priority else ", normal scheduling"
    print(f"wall mode at {rate:g} Hz for {duration:g} s{how}: controller samples {s.samples}, "
          f"missed {s.counters.get('missed')}, lost {s.counters.get('lost')}, stale {s.counters.get('stale')}")
    for name, topic in (("follower", t["follower"]), ("controller", t["u"])):
        st = np.array([x[1] for x in samples[topic]], dtype=np.int64)
        dev = np.abs(np.diff(st) / 1e6 - h_ms)
        print(f"  {name:10s} period {np.mean(np.diff(st)) / 1e6:7.4f} ms mean, |period - {h_ms:g} ms|: "
              f"p50 {np.percentile(dev, 50):.4f}  p99 {np.percentile(dev, 99):.4f}  max {dev.max():.4f} ms "
              f"({st.size} samples)")


#: How ``refmrac-run`` starts its nodes (``REFMRAC_START``), as the start benchmark names them.
START_MODES = {"fork": "forked", "exec": "exec-started"}


def start_times(repeat: int, config: str = "config/fig1.yaml") -> dict[str, list[float]]:
    """End-to-end times (s) of ``refmrac-run`` on 1 s of ``config`` in sim mode, by :data:`START_MODES`, interleaved."""
    times: dict[str, list[float]] = {how: [] for how in START_MODES}
    exe = shutil.which("refmrac-run") or "refmrac-run"
    for _ in range(repeat):
        for how in times:
            with tempfile.TemporaryDirectory() as d:
                t0 = time.perf_counter()
                subprocess.run([exe, config, "--clock", "sim", "--duration", "1", "--no-plots", "--quiet",
                                "--out", f"{d}/run"], check=True, capture_output=True,
                               env=dict(os.environ, REFMRAC_START=how))
                times[how].append(time.perf_counter() - t0)
    return times


def bench_start(repeat: int, config: str = "config/fig1.yaml") -> None:
    times = start_times(repeat, config)
    print(f"refmrac-run end to end, {config}, 1 s in sim mode (5 processes, recorded, report without figures), "
          f"{repeat} runs each")
    for how, t in times.items():
        print(f"  nodes {START_MODES[how]:12s} median {statistics.median(t):6.2f} s   (best {min(t):.2f} s)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench-nodes", description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", choices=("sim", "wall", "start"), default=None)
    ap.add_argument("--config", default="config/fig1.yaml", help="scenario of the sim-mode runs")
    args = ap.parse_args(argv)
    if args.only in (None, "sim"):
        bench_sim(args.repeat, config=args.config)
        bench_sim(args.repeat, record=True, config=args.config)
    if args.only in (None, "start"):
        bench_start(max(args.repeat, 5), config=args.config)
    if args.only in (None, "wall"):
        bench_wall(100.0, 20.0)
        bench_wall(1000.0, 10.0)
        bench_wall(1000.0, 10.0, rt_priority=50)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
