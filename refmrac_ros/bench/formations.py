"""Formation benchmarks (issue #14): real-time factor, CPU and memory of stars and chains of N followers.

Usage: ``scripts/bench formations [--sizes 1 2 4 8 16] [--duration 20] [--record] [--no-wall]``.
Prints a Markdown table (quoted in docs/results.md); never a test.

* sim mode at 100 Hz: a star and a chain of N followers, each as processes
  (two per follower, and the leader) and with ``--compose`` (one container):
  the real-time factor, the CPU seconds and peak memory of the node
  processes, and their total proportional memory (shared pages split).
* wall mode at 100 Hz, a star of 4 for 20 s: the samples missed, lost and
  bridged (stale) by each controller, in both modes.

The followers differ: they cycle through the aircraft, the aircraft with
0.8 and 1.2 times its elevator effectiveness, and the third-order follower
of ``config/formation_star.yaml``.
"""

from __future__ import annotations

import argparse
import copy
import tempfile
from pathlib import Path

import yaml

from refmrac_ros.cli.run import Orchestrator
from refmrac_ros.config import Formation, formation_from_dict
from refmrac_ros.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def formation(kind: str, n: int, duration: float) -> Formation:
    """A star or a chain of ``n`` followers, cycling through the shipped star's four kinds of plant."""
    star = yaml.safe_load((ROOT / "config/formation_star.yaml").read_text())
    kinds = [{"plant": {"model": "aircraft"}}] + [
        {k: v for k, v in f.items() if k in ("plant", "controller")} for f in star["followers"]]
    raw = copy.deepcopy(star)
    raw.update(name=f"{kind}{n}", duration=duration)
    raw["followers"] = [{"name": f"f{i + 1}", "tracks": "leader" if kind == "star" or i == 0 else f"f{i}",
                         **copy.deepcopy(kinds[i % len(kinds)])} for i in range(n)]
    for i, f in enumerate(raw["followers"][1:], 1):
        ahead = raw["followers"][i - 1]["plant"]
        if kind == "chain" and len(ahead.get("A", [[0] * 4])) == 3:     # behind the third-order follower: n_m = 3
            f.setdefault("controller", {})["Lambda_e"] = {"roots": [-2, -2]}
    return formation_from_dict(raw)


def run_once(fm: Formation, clock: str, compose: bool, record: bool):
    """One run; its summary (with the node processes' resources)."""
    with tempfile.TemporaryDirectory() as d:
        return Orchestrator(fm, clock, Path(d), progress=False, record=record, compose=compose,
                            stall_timeout=120.0, discovery_timeout=180.0).run()


def _resources(s) -> tuple[float, float, float, int]:
    nodes = {k: v for k, v in s.resources.items() if k != "recorder" and v}
    cpu = sum(v["cpu_s"] for v in nodes.values())
    peak = max(v["rss_peak_mb"] for v in nodes.values())
    pss = sum(v["pss_mb"] for v in nodes.values())
    return cpu, peak, pss, len(nodes)


def sim_table(sizes: list[int], duration: float, record: bool, echo: bool = False) -> list[str]:
    """Markdown lines: a row per formation, size and mode (``echo``: print each row as it comes)."""
    out = [f"Sim mode, 100 Hz, {duration:g} s per run" + (", recorded" if record else ", not recorded")
           + "; CPU and memory of the node processes (the recorder apart), read from `/proc` at the end of "
             "the run: CPU includes each process's start (imports, kernel warm-up: the benchmark runs its "
             "orchestrator in-process, which exec-starts the nodes).", "",
           "| formation | N | mode | processes | real-time factor | node CPU (s) | peak RSS per process (MB) "
           "| total PSS (MB) |", "|---|---|---|---|---|---|---|---|"]
    if echo:
        print("\n".join(out), flush=True)
    for kind in ("star", "chain"):
        for n in sizes:
            fm = formation(kind, n, duration)
            for compose in (False, True):
                try:
                    s = run_once(fm, "sim", compose, record)
                except ConfigError as exc:          # too many processes for one domain's discovery
                    out.append(f"| {kind} | {n} | {'compose' if compose else 'processes'} | {2 * n + 1} | "
                               f"refused: {exc.reason.split(';')[0]} | | | |")
                    if echo:
                        print(out[-1], flush=True)
                    continue
                cpu, peak, pss, procs = _resources(s)
                out.append(f"| {kind} | {n} | {'compose' if compose else 'processes'} | {procs} | "
                           f"{s.real_time_factor:.1f}x | {cpu:.1f} | {peak:.0f} | {pss:.0f} |")
                if echo:
                    print(out[-1], flush=True)
    return out


def wall_table(n: int = 4, duration: float = 20.0, echo: bool = False) -> list[str]:
    """Markdown lines: wall mode at 100 Hz, a star of ``n``, per controller and mode."""
    fm = formation("star", n, duration)
    out = [f"Wall mode, 100 Hz, a star of {n} for {duration:g} s, normal scheduling, not recorded: per controller.",
           "", "| mode | follower | samples | missed | lost | stale |", "|---|---|---|---|---|---|"]
    for compose in (False, True):
        s = run_once(fm, "wall", compose, record=False)
        for name, f in s.followers.items():
            c = f["counters"]
            out.append(f"| {'compose' if compose else 'processes'} | {name} | {f['samples']} | {c.get('missed')} | "
                       f"{c.get('lost')} | {c.get('stale')} |")
    if echo:
        print("\n".join(out), flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench-formations", description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--record", action="store_true", help="record every run (the recorder's load included)")
    ap.add_argument("--no-wall", action="store_true")
    args = ap.parse_args(argv)
    sim_table(args.sizes, args.duration, args.record, echo=True)
    if not args.no_wall:
        print()
        wall_table(echo=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
