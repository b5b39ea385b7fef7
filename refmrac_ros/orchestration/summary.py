"""What a run reports when it ends."""

from __future__ import annotations

import subprocess
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class RunSummary:
    """The figures a run ends with (also written to ``summary.json``)."""

    scenario: str
    scheme: str
    clock: str
    rate_hz: float
    steps: int
    samples: int = 0
    wall_s: float = float("nan")
    real_time_factor: float = float("nan")
    max_abs_e: float = float("nan")
    max_abs_e_last_window: float = float("nan")
    window_s: float = float("nan")
    domain_id: int = -1
    run_id: str = ""
    counters: dict = field(default_factory=dict)
    published: dict = field(default_factory=dict)
    missing: dict = field(default_factory=dict)      # topic -> samples published but not in the log
    recorded: dict = field(default_factory=dict)
    exit_codes: dict = field(default_factory=dict)
    #: A formation's followers: name -> tracks, scheme, samples, max |e| (overall, last window), counters, status.
    followers: dict = field(default_factory=dict)
    #: Node process -> CPU seconds, peak RSS and PSS (MB) at the end of the run.
    resources: dict = field(default_factory=dict)
    #: ``""`` for a run that ended, else the signal that stopped it (``SIGINT``, ``SIGTERM``): the figures
    #: are then those of the samples that ran.
    interrupted: str = ""
    #: Where the tracking figures and message counts come from: ``log`` (the recorded run: the report's
    #: own numbers, the same function over the same samples) or ``nodes`` (the controllers' status).
    metrics_source: str = "nodes"
    #: A run split across hosts (--roles): this side's roles, the other side's, and the link between them
    #: (the other side's clock minus this one's and the one-way delay, from pings, in ms).
    roles: list = field(default_factory=list)
    link: dict = field(default_factory=dict)
    #: The error the run ended with ("" if none): a lost other side, a stall.
    error: str = ""

    def adopt_log_metrics(self, metrics: dict) -> None:
        """Take the report's figures of the recorded log (``Report.metrics``), so that the summary and the
        report agree exactly: samples, max |e| overall and over the last window, and the log's message counts.
        """
        self.metrics_source = "log"
        self.recorded = dict(metrics.get("message_counts", self.recorded))
        per = metrics.get("followers")
        if per is None:
            t = metrics["tracking"]
            self.samples = int(metrics["samples"])
            self.max_abs_e, self.max_abs_e_last_window = float(t["max_abs_e"]), float(t["max_abs_e_last_window"])
            self.window_s = float(t["window_s"])
            return
        for name, f in per.items():
            if name in self.followers:
                self.followers[name].update(max_abs_e=float(f["max_abs_e"]),
                                            max_abs_e_last_window=float(f["max_abs_e_last_window"]))
        done = [f for f in self.followers.values() if not str(f.get("status", "")).startswith("lost")]
        if done:
            self.max_abs_e = max(f["max_abs_e"] for f in done)
            self.max_abs_e_last_window = max(f["max_abs_e_last_window"] for f in done)

    def text(self) -> str:
        """The summary as the lines ``refmrac-run`` prints."""
        lines = self._lines()
        if self.followers:
            lines.append(f"  {'follower':10s} {'tracks':10s} {'max |e|':>10s} {'last ' + format(self.window_s, 'g') + ' s':>10s}"
                         f"  status")
            for name, f in self.followers.items():
                lines.append(f"  {name:10s} {f['tracks']:10s} {f['max_abs_e']:10.3e} {f['max_abs_e_last_window']:10.3e}"
                             f"  {f['status']}")
        return "\n".join(lines)

    def _lines(self) -> list[str]:
        return [
            f"run {self.scenario} ({self.scheme}), clock {self.clock}, domain {self.domain_id}"
            + (f", interrupted by {self.interrupted}" if self.interrupted else ""),
            f"  steps               {self.samples} of {self.steps} at {self.rate_hz:g} Hz",
            f"  final max |e|       {self.max_abs_e_last_window:.3e} rad over the last {self.window_s:g} s",
            f"  max |e| overall     {self.max_abs_e:.3e} rad",
            f"  wall time           {self.wall_s:.3f} s",
            f"  real-time factor    {self.real_time_factor:.1f}x",
            "  events              " + ", ".join(f"{k} {v}" for k, v in self.counters.items()),
        ]


def git_revision() -> str:
    """The package's git revision (``unknown`` outside a checkout)."""
    try:
        here = Path(__file__).resolve().parent
        p = subprocess.run(["git", "-C", str(here), "describe", "--always", "--dirty", "--abbrev=12"],
                           capture_output=True, text=True, timeout=5)
        return p.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"
