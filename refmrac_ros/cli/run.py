"""``refmrac-run``: start a scenario's nodes as processes, without ``ros2 launch``.

Starts the leader, follower and controller (and, when recording, the
recorder) as child processes with a generated params file, on an isolated
``ROS_DOMAIN_ID`` with discovery on this machine only, waits for
discovery, starts the run, shows progress, and stops every child cleanly
at the end, on Ctrl-C or SIGTERM.  A child that dies ends the run with a
message naming it and a non-zero exit status.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import secrets
import signal
import sys
import time
from pathlib import Path

from refmrac_ros.cli import run_cli
from refmrac_ros.config import Formation, Scenario, load_config, scenario_of
from refmrac_ros.errors import ConfigError, RefmracError
from refmrac_ros.files import write_output
from refmrac_ros.jsontext import json_text
from refmrac_ros.layout import RunLayout, layout_of
from refmrac_ros.names import START_TOPIC
from refmrac_ros.orchestration.budget import check_log_fits
from refmrac_ros.orchestration.children import Child, start_child, stop_children
from refmrac_ros.orchestration.domains import (
    DISCOVERY_RANGES,
    RUN_ENV_VARS,
    RefusedToStart,
    RunError,
    child_env,
    domain_from_env,
    lease_domain,
)
from refmrac_ros.orchestration.roles import ROLES, parse_roles, scenario_hash, side_name
from refmrac_ros.orchestration.runfolder import RunFolder, auto_folder
from refmrac_ros.orchestration.shm import remove_dead_owner_files
from refmrac_ros.orchestration.summary import RunSummary, git_revision
from refmrac_ros.params import check_wall_rate, dump_params
from refmrac_ros.ros.monitor import Monitor
from refmrac_ros.ros.topics import SAMPLE_DEPTH
from refmrac_ros.validators import run_id_of

#: DDS participants that discovery with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST finds on one domain:
#: rmw_fastrtps sends its announcements to the first 32 participant ports of 127.0.0.1 only
#: (measured: a star of 15 as processes, 32 participants, runs; one more never matches).
MAX_PARTICIPANTS = 32
#: How long a run whose recorder exited waits for the recorder's last status, which says why (s).
RECORDER_STATUS_WAIT_S = 2.0


#: How long a side of a run split across hosts waits for the other side to come up (s).
OTHER_SIDE_TIMEOUT_S = 120.0
#: How long a side that stops a split run stays to be heard by the other side (s): its nodes may not
#: have discovered this side's yet when this side saw theirs, or it would wait for them in vain.
TELL_OTHER_SIDE_S = 10.0


class Orchestrator:
    """One run of a scenario or a formation through the nodes (see module docstring)."""

    def __init__(self, cfg: Scenario | Formation, clock: str, out: Path, domain_id: int | None = None,
                 discovery_range: str = "LOCALHOST", record: bool = False, progress: bool = True,
                 discovery_timeout: float = 30.0, stall_timeout: float = 30.0, params_extra: dict | None = None,
                 expect_subscribers: int = 0, overwrite: bool = False, record_timeout: float = 20.0,
                 compose: bool = False, keep_going: bool = False, roles: tuple[str, ...] | None = None,
                 run_id: str | None = None, peers: str = "") -> None:
        if discovery_range not in DISCOVERY_RANGES:
            raise ConfigError("--discovery-range", f"must be one of {', '.join(DISCOVERY_RANGES)}")
        self.cfg = cfg
        self.formation = isinstance(cfg, Formation)
        self.clock = clock
        self.out = Path(out)
        self.overwrite = overwrite
        self.record_timeout = record_timeout
        self.requested_domain = domain_id
        self.discovery_range = discovery_range
        self.peers = peers                 # ROS_STATIC_PEERS of the nodes and the monitor ("" = none)
        self.record = record
        self.progress = progress
        self.discovery_timeout = discovery_timeout
        self.stall_timeout = stall_timeout
        self.params_extra = params_extra or {}
        self.expect_subscribers = expect_subscribers
        self.compose = compose
        self.keep_going = keep_going
        self.layout: RunLayout = layout_of(cfg, clock, record)
        self._check_participants()
        self.children: list[Child] = []
        #: Fork the node processes (children.py). Only a process that has never had a ROS context may:
        #: Fast DDS leaves threads behind after its shutdown. ``refmrac-run`` (main) sets it; an
        #: orchestrator run inside another program (a test, a benchmark) starts its nodes with exec.
        self.fork_nodes = False
        self.run_id = run_id or secrets.token_hex(6)     # in every sample, status and the start message
        # --roles: this side runs some of the nodes, another host the rest (issue #18).
        self.every_role = parse_roles(None, record)
        self.roles = roles or self.every_role
        self.split = self.roles != self.every_role
        self.record_here = record and "recorder" in self.roles
        self.side = side_name(self.roles)
        self.start_topic = f"{START_TOPIC}/{self.side}" if self.split else START_TOPIC
        self.starter = "controller" in self.roles     # the side that starts the run and follows it
        self.peer = None
        self.interrupted: int | None = None
        self.partial: RunSummary | None = None     # an interrupted run's summary of the part that ran
        #: --rt-priority (passed to the nodes in params_extra): whether to tell the console it took
        self.rt_priority = max((int(v.get("rt_priority", 0)) for v in self.params_extra.values()), default=0)
        self._winding_down = False     # interrupted: let the recorder finish, summarise, then stop
        #: --keep-going: member -> what happened to it (its follower or controller died).
        self.lost: dict[str, str] = {}

    def participants(self) -> int:
        """DDS participants of the run: a node process each (one container with ``--compose``), this
        orchestrator's monitor, and the expected outside subscribers.
        """
        nodes = self.layout.nodes
        procs = (1 + sum(n.role == "recorder" for n in nodes)) if self.compose else len(nodes)
        return procs + 1 + self.expect_subscribers

    def _check_participants(self) -> None:
        n = self.participants()
        if n > MAX_PARTICIPANTS:
            raise ConfigError("--compose" if not self.compose else "--expect-subscribers",
                              f"this run needs {n} DDS participants ({len(self.layout.nodes)} nodes"
                              f"{'' if self.compose else ', a process each'}, the orchestrator, the probes), more "
                              f"than the {MAX_PARTICIPANTS} that localhost discovery finds on one domain"
                              + ("; give --compose to run the nodes in one process" if not self.compose else ""))

    @property
    def sc(self) -> Scenario:
        """The scenario (a formation's leader pair: its rate, duration and leader)."""
        return scenario_of(self.cfg)

    def _on_signal(self, signum, frame) -> None:
        self.interrupted = signum

    def node_names(self) -> list[str]:
        """The nodes' keys (``leader``, ``follower`` ... or ``f2/follower`` ... in a formation)."""
        return self.layout.keys()

    def expected_graph(self) -> dict[str, tuple[int, int]]:
        recorders = 1 if self.record else 0
        return self.layout.expected_graph(self.clock, recorders + self.expect_subscribers, recorders)

    def run(self, folder: RunFolder | None = None) -> RunSummary:
        """Run the scenario into ``self.out``, held by ``folder`` (opened here for the run if None)."""
        own = folder is None
        folder = RunFolder(self.out, self.overwrite).open() if own else folder
        try:
            return self._run()
        finally:
            if own:
                folder.close()

    def _params(self) -> dict:
        lay = self.layout
        for n in lay.nodes:
            lay.params[n.key]["ros__parameters"]["run_id"] = self.run_id
            if self.split:      # each side its own start message, stamped on its own clock
                lay.params[n.key]["ros__parameters"]["start_topic"] = self.start_topic
        if self.record:
            lay.add_params("recorder", self.recorder_params())
            if self.clock == "sim":       # pause for a recorder that falls behind rather than lose samples
                lay.add_params("follower", {"record_window": SAMPLE_DEPTH // 2})
        for who, values in self.params_extra.items():
            lay.add_params(who, dict(values))
        return lay.params_file()

    def _start_children(self, params_file: Path, logs: Path, env: dict) -> None:
        nodes = self.layout.nodes
        if self.compose:
            inside = [n for n in nodes if n.role != "recorder"]
            args = [a for n in inside for a in ("--node", f"{n.role}:{n.namespace}")]
            self.children.append(start_child("container", params_file, logs, env, args, role="container",
                                             nice=self.niceness("container"), fork=self.fork_nodes))
            nodes = [n for n in nodes if n.role == "recorder"]
        for n in nodes:
            if n.role not in self.roles:
                continue                        # the other side's (--roles)
            self.children.append(start_child(n.key, params_file, logs, env, role=n.role, namespace=n.namespace,
                                             nice=self.niceness(n.role), fork=self.fork_nodes))

    def _run(self) -> RunSummary:
        sc = self.sc
        logs = self.out / "logs"
        logs.mkdir()
        params_file = self.out / "params.yaml"
        write_output(params_file, dump_params(self._params()))
        forced = self.requested_domain is not None
        lease = lease_domain(self.requested_domain if forced else domain_from_env(), forced)
        if lease.note and self.progress:
            print(f"refmrac-run: {lease.note}", file=sys.stderr)
        scheme = "formation" if self.formation else sc.scheme
        summary = RunSummary(self.cfg.name, scheme, self.clock, sc.rate, sc.steps, domain_id=lease.domain_id,
                             run_id=self.run_id, roles=list(self.roles) if self.split else [])
        env = child_env(lease.domain_id, self.discovery_range, self.peers)
        # The monitor's rclpy context reads the discovery range and the DDS profile from the
        # environment: give it the children's for the run and put the caller's back afterwards.
        saved_env = {k: os.environ.get(k) for k in RUN_ENV_VARS}
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        monitor = None
        interrupted = False
        try:
            # The nodes first, forked before this process has a ROS context (fork_nodes), then the monitor:
            # the nodes repeat their "ready" status until the start message, so none is missed.
            self._start_children(params_file, logs, env)
            # Only now: a forked node sets its title in the space of this process's original environment
            # strings, and a variable set here before the fork moves out of that space and cuts it short
            # (seen: with a caller's own FASTRTPS_DEFAULT_PROFILES_FILE, ps showed every node as refmrac-run).
            for k in RUN_ENV_VARS:
                if k in env:
                    os.environ[k] = env[k]
                else:
                    os.environ.pop(k, None)
            monitor = Monitor(lease.domain_id, self.expected_graph(), self.run_id)
            if self.split:
                from refmrac_ros.ros.peer import Peer

                self.peer = Peer(monitor.node, self.run_id, self.side, self.roles, scenario_hash(self.layout.params))
            self._await(monitor, summary)
        except KeyboardInterrupt:
            interrupted = True
            raise
        except RunError as exc:
            summary.error = str(exc)
            if self.peer is not None and monitor is not None:
                with contextlib.suppress(Exception):
                    # A refusal is this side's own: said as refuse, which no running side takes for its abort.
                    self._tell_other_side(monitor, "refuse" if isinstance(exc, RefusedToStart) else "abort",
                                          why=str(exc))
            raise
        finally:
            if self.peer is not None:      # words of this run that were ignored: malformed, or a third side's
                summary.link = dict(summary.link or {}, malformed_words=self.peer.malformed,
                                    third_side_words=self.peer.strangers)
            summary.resources = {c.name: c.usage() for c in self.children if c.alive()}
            stop_children(self.children)
            for c in self.children:
                summary.exit_codes[c.name] = c.proc.returncode
            if any(c.proc.returncode for c in self.children):
                # a node that died by a signal, or left a hung DDS teardown (ros/node.py), left its shared memory behind
                remove_dead_owner_files()
            if monitor is not None:
                monitor.close()
            lease.close()
            for s, h in old.items():
                signal.signal(s, h)
            for k, v in saved_env.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
            if interrupted and summary.interrupted:       # the part that ran, summarised in _await
                _write_summary(self.out, summary)
                self.partial = summary
            if summary.error:
                # Best effort: on a full disk the summary cannot be written either, and the error says why.
                with contextlib.suppress(OSError, RefmracError):
                    _write_summary(self.out, summary)
        _write_summary(self.out, summary)
        return summary

    def niceness(self, role: str) -> int:
        """Scheduling priority offsets so that the recorder always keeps up (no loss).

        In sim mode the loop runs as fast as the CPU allows, so the sample
        nodes yield to the recorder; in wall mode the recorder is raised a
        little above everything else when the privilege allows it.
        """
        if not self.record:
            return 0
        if self.clock == "sim":
            return 0 if role == "recorder" else 5
        return -5 if role == "recorder" else 0

    @property
    def log_path(self) -> Path:
        return self.out / "run.mcap"

    def recorder_params(self) -> dict:
        sc = self.sc
        meta = {
            "scenario": self.cfg.name, "scheme": "formation" if self.formation else sc.scheme, "clock": self.clock,
            "rate_hz": sc.rate, "run_id": self.run_id,
            "duration_s": sc.duration, "steps": sc.steps, "start_time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "git_revision": git_revision(), "scenario_config": self.cfg.raw,
        }
        if isinstance(self.cfg, Formation):
            meta["followers"] = {m.name: {"tracks": m.tracks, "scheme": m.pair.scheme,
                                          "theta_star": m.pair.design.theta.tolist(), "rho_star": m.pair.design.rho}
                                 for m in self.cfg.members}
        else:
            meta.update(theta_star=sc.design.theta.tolist(), rho_star=sc.design.rho)
        return {"output": str(self.log_path), "metadata": json.dumps(meta, default=str)}

    def _member_of(self, key: str) -> str | None:
        """The formation member whose node (or the container holding it) is ``key``."""
        return next((m.name for m in self.layout.members if key in (m.follower, m.controller)), None)

    def _check_children(self, mon: Monitor | None = None) -> None:
        for c in self.children:
            code = c.proc.poll()
            if code is None or c.stopping:
                continue
            how = f"was killed by signal {-code}" if code < 0 else f"exited with status {code}"
            member = self._member_of(c.name) if self.formation else None
            if self.keep_going and member is not None:
                c.stopping = True                     # noted once; the others go on
                at = int(mon.status.get(c.name, {}).get("samples", 0)) if mon is not None else 0
                self.lost.setdefault(member, f"{c.name} {how} at sample {at}")
                if self.progress:
                    print(f"refmrac-run: node '{c.name}' {how} at sample {at}; going on without follower "
                          f"{member} (--keep-going)", file=sys.stderr)
                if mon is not None:
                    mon.announce_lost(sorted(f"/{m}" for m in self.lost))
                continue
            if mon is not None and c.name == "recorder" and code != 0:
                # It says why it stopped (a full disk ...) on /diagnostics before it exits; the message can come after
                # the exit is seen.
                mon.spin_until(lambda: bool(mon.status.get("recorder", {}).get("failure")), RECORDER_STATUS_WAIT_S)
                self._recorder_failure(mon)
            detail = c.tail()
            raise RunError(f"node '{c.name}' {how} before the run ended"
                           + (f": {detail}" if detail else "") + f" (log: {c.log})")

    def _running_members(self):
        return [m for m in self.layout.members if m.name not in self.lost]

    def _lost_topics(self) -> set[str]:
        """The topics of the lost members' nodes (--keep-going): no longer expected complete in the log."""
        return {t for m in self.layout.members if m.name in self.lost for t in m.own_topics()}

    def _other_side_ready(self) -> bool:
        """A split run: the other side has said who it is, and the two sides fit together (else one line)."""
        if self.peer is None:
            return True
        why = self.peer.disagreement(self.every_role)
        if why:
            raise RefusedToStart(f"refusing to start: {why}")
        self._check_other_side(0, lost=False)    # not yet beating while it starts its nodes
        return self.peer.other is not None

    def _tell_other_side(self, mon: Monitor, kind: str, **extra) -> None:
        """A split run's side that stops (``abort`` with why, or ``done``): say so, and stay until the other
        side has heard it (it says abort or done too, or is lost), at most :data:`TELL_OTHER_SIDE_S`.
        """
        peer = self.peer
        peer.say(kind, **extra)
        if peer.other is None:
            return                              # never heard from: nobody to tell
        deadline = time.monotonic() + TELL_OTHER_SIDE_S
        while (time.monotonic() < deadline and peer.kind() not in ("abort", "done", "refuse") and not peer.lost()
               and self.interrupted is None):      # Ctrl-C: leave now
            peer.beat()
            mon.spin(0.05)

    def _start_split(self, mon: Monitor, summary: RunSummary) -> None:
        """Start both sides together: the side with the controller measures the other side's clock,
        picks the start and says go; each side starts its own nodes on its own clock.
        """
        peer = self.peer
        if self.starter:
            est = peer.measure_clock(mon.spin)
            start_ns = time.time_ns() + 1_000_000_000       # time for the go to cross, on a loaded link too
            peer.say("go", start_ns=start_ns, offset_ns=est.offset_ns, one_way_ns=est.one_way_ns)
            offset, one_way, pings = est.offset_ns, est.one_way_ns, est.pings
            local = start_ns
        else:
            t0 = time.monotonic()
            while peer.kind() != "go":
                self._poll(mon)
                self._check_other_side(0)        # its abort or loss: a named error
                if time.monotonic() - t0 > OTHER_SIDE_TIMEOUT_S:
                    raise RunError(f"the other side ({', '.join(peer.other.get('roles', []))}) did not start the "
                                   f"run within {OTHER_SIDE_TIMEOUT_S:g} s")
            go = peer.other
            # The starter measured this side's clock minus its own: the start on this clock.
            local = int(go["start_ns"]) + int(go["offset_ns"])
            offset, one_way, pings = -int(go["offset_ns"]), int(go["one_way_ns"]), 0
        summary.link = {"side": self.side, "other_side": peer.other.get("side"), "other_host": peer.other.get("host"),
                        "clock_offset_ms": offset / 1e6, "one_way_ms": one_way / 1e6, "pings": pings}
        mon.publish_link(summary.link)
        if self.progress:
            print(f"refmrac-run: side {self.side}, with {peer.other.get('side')} on {peer.other.get('host')}: its "
                  f"clock {offset / 1e6:+.3f} ms from this one, {one_way / 1e6:.3f} ms one way", file=sys.stderr)
        mon.start(local if self.clock == "wall" else 0, self.start_topic)

    def _await(self, mon: Monitor, summary: RunSummary) -> None:
        t0 = time.monotonic()
        # A split run's other side may be started a while later, by hand on another host.
        timeout = max(self.discovery_timeout, OTHER_SIDE_TIMEOUT_S) if self.split else self.discovery_timeout
        # The other side first: a disagreement or its abort is named even before every node is discovered.
        while not (self._other_side_ready() and mon.discovered(self.node_names())):
            self._poll(mon)
            if time.monotonic() - t0 > timeout:
                other = ""
                if self.peer is not None and self.peer.other is None:
                    other = (f"; the other side of run {self.run_id} not heard from: is it started with "
                             f"--run-id {self.run_id} and the same --discovery-range and --peers?")
                raise RunError(f"nodes not discovered within {timeout:g} s "
                               f"({mon.missing(self.node_names())}{other}; logs in {self.out / 'logs'})")
        if self.split:
            self._start_split(mon, summary)
        else:
            start_ns = time.time_ns() + 300_000_000
            mon.start(start_ns if self.clock == "wall" else 0)     # sim mode: every stamp of the log is sim time
        try:
            if self.split and not self.starter:
                self._follow_other_side(mon, summary)
                return
            self._follow(mon, summary)
        except KeyboardInterrupt:
            # Ctrl-C or SIGTERM once running: let the recorder take what was published, summarise the
            # samples that ran (marked interrupted), then let the caller stop the nodes.
            self._winding_down = True
            summary.interrupted = signal.Signals(self.interrupted).name if self.interrupted else "SIGINT"
            with contextlib.suppress(Exception):
                self.after_done(mon)
            with contextlib.suppress(Exception):
                self._summarize(mon, summary)
            raise

    def _follow(self, mon: Monitor, summary: RunSummary) -> None:
        """From the start message to the end of the run: progress, stalls, the last samples, the summary."""
        t_start = time.monotonic()
        last_print = 0.0
        last_samples, last_change = -1, time.monotonic()
        rt_told = not (self.rt_priority and self.clock == "wall")     # the nodes apply it in wall mode only
        while True:
            self._poll(mon)
            members = self._running_members()
            if not members:
                raise RunError("every follower was lost: " + "; ".join(self.lost.values()))
            samples = min(int(mon.status.get(m.controller, {}).get("samples", 0)) for m in members)
            if samples != last_samples:
                last_samples, last_change = samples, time.monotonic()
            elif time.monotonic() - last_change > self.stall_timeout:
                if any(mon.status.get(m.follower, {}).get("waiting_for_recorder") == "True" for m in members):
                    raise RunError(f"run paused at sample {samples} for {self.stall_timeout:g} s waiting for the "
                                   f"recorder, which logged nothing meanwhile (see {self.out / 'logs' / 'recorder.log'})")
                raise RunError(f"run stalled at sample {samples} for {self.stall_timeout:g} s")
            if all(mon.status.get(k, {}).get("done") == "True" for m in members for k in (m.controller, m.follower)):
                break
            self._check_other_side(samples)
            if self.progress and time.monotonic() - last_print > 1.0:
                last_print = time.monotonic()
                self._print_progress(mon, samples, time.monotonic() - t_start)
            if not rt_told:
                rt_told = self._tell_rt_priority(mon)
        self.after_done(mon)
        self._summarize(mon, summary)
        if self.peer is not None:
            self._tell_other_side(mon, "done", samples=summary.samples)      # the other side stops its nodes

    def _check_other_side(self, samples: int, lost: bool = True) -> None:
        """A split run: the heartbeat (with ``lost``), and the other side's loss or abort as a named error."""
        peer = self.peer
        if peer is None:
            return
        other = peer.other or {}
        who = f"the other side ({', '.join(other.get('roles', []))} on {other.get('host', '?')})"
        if other.get("kind") == "abort":
            raise RunError(f"{who} stopped the run at sample {samples}: {other.get('why', '?')}")
        if other.get("kind") == "refuse":
            raise RunError(f"{who} refused to start: {other.get('why', '?')}")
        if lost and peer.lost():
            held = " (this side's controller held its output, adaptation frozen)" if self.starter else ""
            raise RunError(f"{who} was lost at sample {samples}: no word from it for "
                           f"{time.monotonic() - peer.heard:.1f} s{held}")

    def _follow_other_side(self, mon: Monitor, summary: RunSummary) -> None:
        """The side without the controller: its nodes run until the other side says the run is done."""
        last_print = 0.0
        t_start = time.monotonic()
        while self.peer.kind() != "done":
            self._poll(mon)
            samples = min(int(mon.status.get(m.controller, {}).get("samples", 0)) for m in self.layout.members)
            self._check_other_side(samples)
            if self.progress and time.monotonic() - last_print > 1.0:
                last_print = time.monotonic()
                self._print_progress(mon, samples, time.monotonic() - t_start)
        self._summarize(mon, summary)
        # The answer the other side waits for before it leaves (else for TELL_OTHER_SIDE_S); a short spin
        # lets it cross (resent if the link drops it).
        self.peer.say("done", samples=summary.samples)
        t_end = time.monotonic() + 0.3
        while time.monotonic() < t_end:
            mon.spin(0.05)

    def _summarize(self, mon: Monitor, summary: RunSummary) -> None:
        summary.published = self.published(mon)
        if self.record:
            summary.recorded = json.loads(mon.status.get("recorder", {}).get("counts", "{}"))
            lost_topics = self._lost_topics()
            summary.missing = {t: n - summary.recorded.get(t, 0) for t, n in summary.published.items()
                               if summary.recorded.get(t, 0) < n and t not in lost_topics}
        ctrls = {m.name: mon.status.get(m.controller, {}) for m in self.layout.members}
        running = [ctrls[m.name] for m in self._running_members()]
        walls = [float(c.get("wall_s", "nan")) for c in running]
        summary.samples = min(int(c.get("samples", 0)) for c in running)
        summary.wall_s = max(walls)
        summary.real_time_factor = ((summary.samples / self.sc.rate) / summary.wall_s if summary.wall_s > 0
                                    else float("nan"))
        summary.max_abs_e = max(float(c.get("max_abs_e", "nan")) for c in running)
        summary.max_abs_e_last_window = max(float(c.get("max_abs_e_window", "nan")) for c in running)
        summary.window_s = float(running[0].get("window_s", "nan"))
        keys = ("missed", "lost", "stale", "rejected", "frozen", "foreign")
        summary.counters = {k: sum(int(c[k]) for c in running if k in c) for k in keys if k in running[0]}
        if not self.formation:
            return
        for m in self.layout.members:
            c = ctrls[m.name]
            entry = {"tracks": m.tracks, "scheme": m.scheme, "samples": int(c.get("samples", 0)),
                     "max_abs_e": float(c.get("max_abs_e", "nan")),
                     "max_abs_e_last_window": float(c.get("max_abs_e_window", "nan")),
                     "counters": {k: int(c[k]) for k in keys if k in c},
                     "status": "lost: " + self.lost[m.name] if m.name in self.lost else "completed"}
            ahead = m.tracks
            while ahead != "leader" and ahead not in self.lost:
                ahead = self.layout.member(ahead).tracks
            if m.name not in self.lost and ahead in self.lost:
                entry["status"] = (f"completed, holding its output with adaptation frozen while {ahead} was lost "
                                   f"({entry['counters'].get('frozen', 0)} samples frozen)")
            summary.followers[m.name] = entry

    def after_done(self, mon: Monitor) -> None:
        """Let the recorder take every sample published before the nodes stop."""
        if not self.record:
            return

        want = self.published(mon)
        lost_topics = self._lost_topics()
        deadline = time.monotonic() + self.record_timeout
        while time.monotonic() < deadline:
            counts = json.loads(mon.status.get("recorder", {}).get("counts", "{}"))
            if all(counts.get(k, 0) >= v for k, v in want.items() if k not in lost_topics):
                break
            self._poll(mon)
        t_end = time.monotonic() + 0.3  # the last /diagnostics and /clock messages
        while time.monotonic() < t_end:
            self._poll(mon)

    def published(self, mon: Monitor) -> dict[str, int]:
        """Samples each node says it published, per topic."""
        return self.layout.published(mon.status)

    def _poll(self, mon: Monitor) -> None:
        if self.interrupted is not None and not self._winding_down:
            raise KeyboardInterrupt
        self._check_children(mon)
        if self.peer is not None:
            self.peer.beat()          # a split run: the other side knows this one is there
        mon.spin(0.05)
        self._recorder_failure(mon)

    def _recorder_failure(self, mon: Monitor) -> None:
        """The recorder's failure, if it reported one, as the run's error."""
        failure = mon.status.get("recorder", {}).get("failure", "")
        if failure:
            raise RunError(f"recorder stopped writing the log in {self.out}: {failure}")

    def _tell_rt_priority(self, mon: Monitor) -> bool:
        """Once every sample node has said whether SCHED_FIFO took, one console line (True when told)."""
        keys = [n.key for n in self.layout.nodes if n.role != "recorder"]
        said = {k: mon.status.get(k, {}).get("rt_priority_applied") for k in keys}
        if any(v is None for v in said.values()):
            return False
        refused = {k: v for k, v in said.items() if v != "yes"}
        if not refused:
            print(f"refmrac-run: --rt-priority {self.rt_priority}: SCHED_FIFO applied to {', '.join(keys)}",
                  file=sys.stderr, flush=True)
        else:
            print(f"refmrac-run: --rt-priority {self.rt_priority}: not applied to "
                  + "; ".join(f"{k} {v[3:] if v.startswith('no ') else v}" for k, v in refused.items())
                  + " (normal scheduling there)", file=sys.stderr, flush=True)
        return True

    def _print_progress(self, mon: Monitor, samples: int, elapsed: float) -> None:
        running = [mon.status.get(m.controller, {}) for m in self._running_members()]
        t = samples / self.sc.rate
        e = max(float(c.get("max_abs_e_window", "nan")) for c in running)
        window = float(running[0].get("window_s", 0))
        who = f"{len(running)} followers, " if self.formation else ""
        # Before the controllers' first status there is no error yet: say so rather than print nan.
        err = f"max|e| last {window:g} s {e:.2e}" if math.isfinite(e) else "max|e| (no status yet)"
        line = (f"[{self.clock}] t = {t:7.2f} s of {self.sc.duration:g} s   {who}"
                f"{err}   {t / max(elapsed, 1e-9):5.1f}x real time")
        print(line, file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="refmrac-run", description=__doc__.splitlines()[0])
    ap.add_argument("config", help="scenario YAML (see config/fig1.yaml)")
    ap.add_argument("--clock", choices=("sim", "wall"), default="sim", help="sim: lock-step on /clock; wall: real time")
    ap.add_argument("--duration", type=float, default=None, help="override the duration (s)")
    ap.add_argument("--rate", type=float, default=None, help="override the sample rate (Hz)")
    ap.add_argument("--out", default="auto",
                    help="run folder; auto (the default): a new runs/<name>-<date>-<time>. An existing folder "
                         "that holds a run is refused unless --overwrite")
    ap.add_argument("--overwrite", action="store_true", help="replace the previous run in --out")
    ap.add_argument("--domain-id", type=int, default=None, help="ROS domain id (default: $ROS_DOMAIN_ID or a free one)")
    ap.add_argument("--discovery-range", default="LOCALHOST", choices=DISCOVERY_RANGES,
                    help="ROS_AUTOMATIC_DISCOVERY_RANGE of the nodes (default LOCALHOST)")
    ap.add_argument("--expect-subscribers", type=int, default=0, metavar="N",
                    help="wait for N more subscribers on every sample topic before starting (e.g. a test's probe)")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="P",
                    help="wall clock: run the nodes with SCHED_FIFO priority P (1-99; needs the privilege)")
    ap.add_argument("--no-record", action="store_true", help="do not start the recorder (no run.mcap, no report)")
    ap.add_argument("--no-plots", action="store_true", help="report without its figures (tracking.png, estimates.png)")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    ap.add_argument("--compose", action="store_true",
                    help="run the leader, followers and controllers as nodes of one process with one executor "
                         "(same topics, same numbers; a process per node costs about 190 MB)")
    ap.add_argument("--keep-going", action="store_true",
                    help="formations: when a follower or controller dies, go on with the others (those behind it "
                         "hold their output, adaptation frozen); the run still exits 1, naming it")
    ap.add_argument("--roles", default=None, metavar="ROLE,...",
                    help=f"run only these nodes on this host ({','.join(ROLES)}), the others on another host "
                         "started with the complementary --roles and the same --run-id (docs/hosts.md)")
    ap.add_argument("--run-id", default=None, metavar="ID",
                    help="the run's id (default: a random one); a run split with --roles needs the same on both sides")
    ap.add_argument("--peers", default="", metavar="HOST,...",
                    help="ROS_STATIC_PEERS of the nodes: hosts to discover by unicast (with --discovery-range "
                         "LOCALHOST or SUBNET)")
    ap.add_argument("--record-timeout", type=float, default=20.0, metavar="S",
                    help="seconds to wait at the end for the recorder to take every published sample (default 20); "
                         "a log still missing samples then fails the run")
    args = ap.parse_args(argv)
    cfg = load_config(args.config)
    if args.duration is not None or args.rate is not None:
        cfg = cfg.with_overrides(rate=args.rate, duration=args.duration)
    sc = scenario_of(cfg)
    followers = len(cfg.members) if isinstance(cfg, Formation) else 1
    out = auto_folder(cfg.name) if args.out == "auto" else Path(args.out)
    if args.expect_subscribers < 0:
        raise ConfigError("--expect-subscribers", "must be 0 or more")
    if not 0 <= args.rt_priority <= 99:
        raise ConfigError("--rt-priority", "must be from 0 to 99")
    check_wall_rate(args.clock, sc.rate, "--rate" if args.rate is not None else "rate")
    if not args.no_record:
        check_log_fits(sc.steps, out, followers)
    if not 0 < args.record_timeout <= 3600:
        raise ConfigError("--record-timeout", f"must be above 0 and at most 3600 s, got {args.record_timeout:g}")
    rt = {n: {"rt_priority": args.rt_priority} for n in ("leader", "follower", "controller")} if args.rt_priority else {}
    if args.keep_going and not isinstance(cfg, Formation):
        raise ConfigError("--keep-going", "applies to formations (a followers: list); a one-follower run has "
                                          "nobody to keep going")
    roles = parse_roles(args.roles, not args.no_record) if args.roles is not None else None
    split = roles is not None and roles != parse_roles(None, not args.no_record)
    if split and isinstance(cfg, Formation):
        raise ConfigError("--roles", "applies to one-follower scenarios (a formation runs on one host)")
    if split and args.compose:
        raise ConfigError("--roles", "cannot be combined with --compose")
    if split and not args.run_id:
        raise ConfigError("--run-id", "a run split with --roles needs an id, the same on both sides "
                                      "(e.g. --run-id fig1a)")
    if args.run_id is not None:
        try:
            run_id_of({"run_id": args.run_id})
        except ConfigError as exc:
            raise exc.at("--run-id") from None
        if not args.run_id:
            raise ConfigError("--run-id", "must not be empty")
    peers = ",".join(h.strip() for h in args.peers.split(",") if h.strip())
    bad = next((h for h in peers.split(",") if h and not re.fullmatch(r"[A-Za-z0-9.:_\-\[\]]+", h)), None)
    if bad:
        raise ConfigError("--peers", f"must be host names or addresses separated by commas, got {bad!r:.40}")
    orch = Orchestrator(cfg, args.clock, out, args.domain_id, args.discovery_range, record=not args.no_record,
                        progress=not args.quiet, expect_subscribers=args.expect_subscribers, params_extra=rt,
                        record_timeout=args.record_timeout, compose=args.compose, keep_going=args.keep_going,
                        roles=roles if split else None, run_id=args.run_id, peers=peers)
    orch.fork_nodes = True          # this process has had no ROS context: the one run of refmrac-run
    with RunFolder(out, args.overwrite) as folder:      # held through the report too
        return _run_and_report(orch, folder, plots=not args.no_plots)


def _write_summary(out: Path, summary: RunSummary, replace: bool = False) -> None:
    write_output(out / "summary.json", json_text(summary.__dict__), replace=replace)


def _report_into(orch: Orchestrator, summary: RunSummary, out: Path, plots: bool):
    """The report of the run's log, and the summary rewritten with its figures (one definition per figure)."""
    from refmrac_ros.report.report import report

    rep = report(orch.log_path, out, plots=plots)
    summary.adopt_log_metrics(rep.metrics)
    _write_summary(out, summary, replace=True)
    return rep


def _run_and_report(orch: Orchestrator, folder: RunFolder, plots: bool = True) -> int:
    out = folder.path
    try:
        summary = orch.run(folder)
    except KeyboardInterrupt:
        name = signal.Signals(orch.interrupted).name if orch.interrupted else "SIGINT"
        code = 143 if name == "SIGTERM" else 130          # 128 + the signal, as a shell reports it
        part = orch.partial
        if part is None:
            print(f"refmrac-run: interrupted by {name} before the run started; all nodes stopped", file=sys.stderr)
            return code
        rep = None
        if orch.record_here and orch.log_path.exists():
            try:
                rep = _report_into(orch, part, out, plots)
            except Exception as exc:  # noqa: BLE001  (best effort: a log too short for a report; the summary stands)
                print(f"refmrac-run: no report of the interrupted run ({exc.__class__.__name__}: {exc})",
                      file=sys.stderr)
        print(part.text())
        if rep is not None:
            print(rep.text())
        print(f"refmrac-run: interrupted by {name} at sample {part.samples} of {part.steps}; all nodes stopped; "
              f"summary.json{' and the report' if orch.record_here else ''} cover the part that ran, in {out}",
              file=sys.stderr)
        return code
    except RunError as exc:
        print(f"refmrac-run: error: {exc}", file=sys.stderr)
        return 1
    if summary.missing:
        print(summary.text())
        lost = ", ".join(f"{t} {n} of {summary.published[t]}" for t, n in sorted(summary.missing.items()))
        print(f"refmrac-run: error: the log {orch.log_path} is missing samples: {lost} (the recorder did not "
              f"take them within {orch.record_timeout:g} s; see {out / 'logs' / 'recorder.log'})", file=sys.stderr)
        return 1
    try:
        rep = _report_into(orch, summary, out, plots) if orch.record_here else None
    except RefmracError as exc:
        if not orch.lost:
            raise
        rep = None                 # --keep-going: the lost members below are the run's error, not the report
        print(f"refmrac-run: no report ({exc})", file=sys.stderr)
    print(summary.text())
    if rep is not None:
        print(rep.text())
        figures = (", formation.png" if orch.formation else ", tracking.png, estimates.png") if plots else ""
        print(f"wrote {orch.log_path}, the report (report.txt, report.json{figures}), "
              f"summary.json, params.yaml, logs/ in {out}")
    else:
        print(f"wrote {out}/summary.json, params.yaml, logs/")
    if orch.lost:       # --keep-going: the others finished, but the run lost someone (as make -k exits)
        for name, what in orch.lost.items():
            print(f"refmrac-run: error: follower {name} was lost ({what}); the others finished (--keep-going)",
                  file=sys.stderr)
        return 1
    return 0


def entry() -> None:
    sys.exit(run_cli("refmrac-run", main))
