"""Adaptive controller node: any of the four schemes (or the ``of_mrac`` baseline), chosen by ``scheme``.

Subscribes to what its scheme needs (``y``, ``y_m``, ``u_m``, and ``x`` or
``x_m``), publishes ``u`` and a diagnostics sample (``e``, ``epsilon``,
``rho``, ``theta`` and event counters) once per sample.  It knows nothing of
the leader's model.

* ``sim``: steps exactly once per sample index, as soon as every input of
  that sample has arrived (the stamps carry the sample time).
* ``wall``: ticks on its own timer half a period after the others and uses
  the newest samples; an input older than ``stale_periods`` periods is
  stale (the output is held and adaptation frozen); a period without a new
  follower sample is stepped on the held one (stale), and a follower sample
  never used counts as missed.

The event counters stop with the last step: samples that arrive after it
are not used and not counted, so the last diagnostics sample and the final
status agree.
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState

from refmrac_ros.core import kernels
from refmrac_ros.core.controller import DEFAULT_DESIGN
from refmrac_ros.core.laws import DEFAULT_LAW
from refmrac_ros.core.supervisor import SupervisedController
from refmrac_ros.names import u_channels
from refmrac_ros.params import build_controller, controller_node_settings, namespace_of
from refmrac_ros.ros.admission import StampGate
from refmrac_ros.ros.base import SampleNode, run_node
from refmrac_ros.ros.cdr import CdrError, ForeignSampleError, JointStateCodec
from refmrac_ros.ros.topics import SAMPLE_DEPTH, SAMPLE_QOS, follower_channels, join, leader_channels

#: Sim mode, --keep-going: a member still declared lost that falls silent again this long is held again (s).
LOST_SILENCE_S = 1.0
#: Wall mode: follower samples kept for use; beyond this the oldest is dropped (missed).
BACKLOG = 3
DIAG_HEAD = ["e", "epsilon", "xi", "m2", "rho", "u", "theta_omega", "samples", "missed", "lost", "stale",
             "rejected", "frozen"]


class ControllerNode(SampleNode):
    """The unified adaptive controller ``u = theta^T omega`` (Section 5) as a node."""

    PARAMS = {
        "leader_kind": ("leader", "leader: the leader's signals on <leader_ns>/signals; follower: leader_ns is the "
                                  "tracked follower's namespace, y_m and x_m from <leader_ns>/signals, u_m from "
                                  "<leader_ns>/u (a chain, issue #14)"),
        "phase": (0.5, "wall mode: fraction of the period at which the controller ticks (0 <= phase < 1)"),
        "scheme": ("of_ym", "sf_xm | sf_ym | of_xm | of_ym (Sections 3.1, 3.2, 4.1, 4.2) | ps_xm | ps_ym | ps_ym0 "
                            "(partial state, Section 5) | of_mrac (baseline)"),
        "n": (int, "plant order n"),
        "n_m": (int, "leader order n_m"),
        "n_0": (0, "partial-state schemes: entries of y_0 = C_0 x on the follower's signals (y_0.0 ..)"),
        "n_m0": (0, "ps_ym0: entries of y_m0 = C_m0 x_m on the leader's signals (y_m0.0 ..)"),
        "P_m": (list, "stable polynomial of degree n*, W_m = 1/P_m (highest power first)"),
        "Lambda": (list, "stable monic polynomial of degree n - 1 (output feedback) or n - n_0 (partial state)"),
        "Lambda_e": (list, "stable monic polynomial of degree n_m - 1 (y_m schemes) or n_m - n_m0 (ps_ym0)"),
        "Gamma": (list, "adaptation gain: 1 value (Gamma I), n_theta (diagonal) or n_theta^2 (matrix)"),
        "gamma": (float, "adaptation gain of rho (> 0)"),
        "sign_kp": (int, "sign of the plant's high-frequency gain, -1 or +1"),
        "theta0": (list, "theta(0), n_theta doubles"),
        "rho0": (float, "rho(0), with the sign of k_p"),
        "hold": ("foh", "hold of sampled signals in the filters: foh | zoh (continuous design)"),
        "design": (DEFAULT_DESIGN, "sampled (hold-compensated, docs/sampled_design.md) | continuous (the paper's design)"),
        "u_hold": ("zoh", "hold on u: zoh | ramp (design: sampled; u_slope is published with u, and the follower "
                          "must have u_hold: ramp too)"),
        "law": (DEFAULT_LAW, "adaptive law: least_squares | gradient (the paper's) (docs/adaptive_laws.md)"),
        "P0_scale": (0.0, "least_squares: P(0) of [rho theta; rho] = P0_scale diag((rho0 theta0)^2 of the follower's "
                          "entries, rho0^2, (leader_factor r)^2 of the leader's); 0 = P0, or with P0 = [0.0] "
                          "the default prior at this rate"),
        "leader_factor": (0.0, "least_squares: prior of the leader's entries, in r = the RMS size of the follower's "
                               "(rho0 theta0); 0 = each entry its own size"),
        "P0": ([0.0], "least_squares: P(0) = diag(P0), n_theta + 1 doubles (rho theta, then rho)"),
        "noise_offset": (0.0, "least_squares: c of the measurement variance (m^2 + c)/h: (noise / 3e-7)^2 for sensor "
                              "noise of that standard deviation; 0 = clean data"),
        "reset": (0.0, "least_squares: reset P to P(0) when zeta^T P zeta < reset zeta^T P(0) zeta; 0 = never"),
        "forgetting": (0.0, "least_squares: forgetting rate (1/s) while trace P < P_max_factor trace P(0); 0 = off"),
        "P_max_factor": (1.0, "least_squares: bound on trace P relative to trace P(0), for the forgetting"),
        "k_bar": (0.0, "gradient: bound on |k_p| for the implicit step beyond h k_bar lambda_max(Gamma) > 1; 0 = 2|rho0|"),
        "stale_periods": (5.0, "wall mode: an input older than this many periods is stale (on this node's clock)"),
        "max_clock_offset": (1.0, "wall mode: how far (s) the clock of an input's sender (another host) may be from "
                                  "this node's; the offset is estimated from the stamps; 0 = the same clock"),
        "safe_mode": ("hold", "output while inputs are invalid or stale: hold (last good u) | value (u_safe)"),
        "u_safe": (0.0, "safe output when safe_mode is value"),
        "metrics_window": (10.0, "seconds of the trailing window for max |e| in the status"),
        "adaptive": (True, "false: fixed controller u = theta0^T omega (the adaptive laws never run)"),
        "diff_tau": (0.0, "of_mrac only: time constant (s) of the differentiator P_m(s)/(tau s + 1)^n* of y_m"),
        # Robust modifications of the adaptive law (refmrac_ros.core.robust); 0 = off.
        "theta_max": (0.0, "projection: ||theta|| <= theta_max; 0 = off"),
        "rho_min": (0.0, "projection: sign(k_p) rho >= rho_min > 0; 0 = |rho0| / 10"),
        "rho_max": (0.0, "projection: sign(k_p) rho <= rho_max; 0 = off"),
        "sigma0": (0.0, "switching sigma-modification: leakage rate (1/s); 0 = off"),
        "M0": (0.0, "switching sigma: threshold on ||theta||"),
        "M0_rho": (0.0, "switching sigma: threshold on |rho|"),
        "dead_zone": (0.0, "relative dead zone: no adaptation while |epsilon|/m <= dead_zone; 0 = off"),
    }
    PHASE = 0.5

    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("controller", namespace)
        ctrl = build_controller(self.p)
        settings = controller_node_settings(self.p, self.rate)
        self.stale_periods = settings.stale_periods
        self.PHASE = settings.phase
        self.behind_follower = settings.leader_kind == "follower"
        win = settings.metrics_window
        self.sup = SupervisedController(ctrl, settings.u_safe)
        self.ctrl = ctrl
        ctrl.warm_up()
        t = self.topics
        self.leader_ns = namespace_of(self.p, "leader_ns")   # the leader's, or behind a follower that follower's
        # Two inputs, the leader's signals and the follower's; behind a follower, three: its signals and its u.
        rid = self.run_id
        self.codecs = {"leader": JointStateCodec(leader_channels(ctrl.n_m, ctrl.n_m0), rid),
                       "follower": JointStateCodec(follower_channels(ctrl.n, ctrl.needs_x, ctrl.n_0), rid,
                                                   also=[follower_channels(ctrl.n, True, ctrl.n_0)])}
        self.needed: tuple[str, ...] = ("leader", "follower")
        if self.behind_follower:
            t = dict(t, leader_u=join(self.leader_ns, "u"))
            self.topics = t
            self.codecs["leader"] = JointStateCodec(follower_channels(ctrl.n_m, ctrl.needs_x_m), rid,
                                                    also=[follower_channels(ctrl.n_m, True)])
            self.codecs["leader_u"] = JointStateCodec(["u"], rid)
            self.needed = ("leader", "leader_u", "follower")
        self.gates = {k: StampGate(self.h_ns, self.clock_mode == "sim", window=SAMPLE_DEPTH,
                                   max_offset_ns=round(settings.max_clock_offset * 1e9)) for k in self.needed}
        # --keep-going: the tracked member may be lost; then the output is held (sim mode; wall mode has staleness).
        self.leader_lost = False
        self.resume_at: int | None = None   # the first sample the lost member sent again
        self.silent_since: float | None = None   # waiting, after a resume, on a member still declared lost
        self._silence_timer = None
        self.leader_name = self.leader_ns.strip("/") or "leader"
        self.last_lead: tuple = (0.0,) * (2 + ctrl.n_m + ctrl.n_m0)
        if self.behind_follower and self.clock_mode == "sim":
            self.watch_lost_members()
        self.foreign = 0          # samples of another run, never used
        self.latest = {k: None for k in self.needed}      # wall: (values, stamp_ns)
        self.buffer = {k: {} for k in self.needed}        # sim: index -> values
        self.first_stamp = {k: None for k in self.needed}
        self.received = {k: 0 for k in self.needed}
        self.lost = 0
        self.missed = 0
        self.rejected_msgs = 0
        self.published = 0
        self.unused = deque()     # wall: follower samples not used yet, oldest first
        self.pending = False      # wall: this period's follower sample has not come yet
        self.ticks = 0
        for key in self.needed:
            self.sample_subscription(JointState, t[key], lambda data, key=key: self.on_sample(key, data), SAMPLE_QOS)
        self.pub_u = self.sample_publisher(JointState, t["u"], SAMPLE_QOS)
        self.pub_d = self.sample_publisher(JointState, t["diagnostics"], SAMPLE_QOS)
        self.codec_u = JointStateCodec(u_channels(ctrl.u_hold), rid)
        self.ramp = ctrl.bank.ramp
        self.codec_d = JointStateCodec(DIAG_HEAD + ctrl.theta_names, rid)
        self._warned: dict[str, float] = {}
        self.ring = np.zeros(max(1, int(round(win * self.rate))))
        self.max_e = 0.0
        self.e_last = float("nan")

    def peer_topics(self):
        return [self.topics["u"]], [self.topics[k] for k in self.needed]

    # -- inputs -------------------------------------------------------------------
    def on_sample(self, key: str, data: bytes) -> None:
        if self.done:
            return          # after the last step: not used, not counted (see the module docstring)
        try:
            ts, values = self.codecs[key].decode(data)
        except ForeignSampleError as exc:
            self.foreign += 1
            self.get_logger().warn(f"{self.topics[key]}: {exc}, not used", throttle_duration_sec=5.0)
            return
        except CdrError as exc:
            self.rejected_msgs += 1
            self.get_logger().warn(f"{self.topics[key]}: sample rejected: {exc}", throttle_duration_sec=5.0)
            return
        # Never step back in time, nor adopt a stamp from the future (it would block every genuine one).
        # (Sim mode needs only the step index: no clock read on the per-sample path.)
        now = 0 if self.clock_mode == "sim" else self.get_clock().now().nanoseconds
        why = self.gates[key].admit(ts, now, self.k)
        if why:
            self.rejected_msgs += 1
            self.get_logger().warn(f"{self.topics[key]}: {why}, sample dropped", throttle_duration_sec=5.0)
            return
        # Samples lost on the way: the periods elapsed since the first sample
        # minus the samples received (a sample counts as lost once the stamps
        # are 3/4 of a period behind the grid, so timer jitter alone is not).
        if self.first_stamp[key] is None:
            self.first_stamp[key] = ts
        self.received[key] += 1
        lost = int((ts - self.first_stamp[key]) / self.h_ns + 0.25) + 1 - self.received[key]
        if lost > self.lost:
            self.lost = lost
        if self.clock_mode == "sim":
            index = round(ts / self.h_ns)
            self.buffer[key][index] = values
            if (self.leader_lost and key != "follower" and index >= self.k
                    and all(index in self.buffer[k] for k in self.needed[:-1])
                    and (self.resume_at is None or index < self.resume_at)):
                self.resume_at = index      # it is back (restarted, or its log replayed): lock-step again from here
                self.get_logger().info(f"{self.leader_name} back at sample {index}; adapting again from there")
            if self.started:
                self._drain()
        else:
            local = self.gates[key].local_ns(ts)   # on this node's clock: the sender may be another host
            self.latest[key] = (values, local)
            if key == "follower":
                self._on_follower((values, local))

    # -- stepping -------------------------------------------------------------------
    def _leader_sample(self, values: dict) -> tuple:
        """``(y_m, u_m, x_m...)`` from this sample's leader inputs (behind a follower: its ``y, x`` and its ``u``)."""
        if not self.behind_follower:
            return values["leader"]
        sig = values["leader"]
        return (sig[0], values["leader_u"][0], *sig[1:])

    def _step(self, lead, foll, t_ns: int, stale: str = "") -> None:
        c = self.ctrl
        x = foll[1 + c.n_0:1 + c.n_0 + c.n] if c.needs_x else None      # signals: y, y_0, x
        x_m = lead[2:2 + c.n_m] if c.needs_x_m else None                # leader: y_m, u_m, x_m, y_m0
        y_0 = foll[1:1 + c.n_0] if c.n_0 else None
        y_m0 = lead[2 + c.n_m:2 + c.n_m + c.n_m0] if c.n_m0 else None
        u = self.sup.step(foll[0], lead[0], lead[1], x, x_m, stale=stale, y_0=y_0, y_m0=y_m0)
        e = c.e
        self.ring[self.k % self.ring.size] = abs(e)
        if abs(e) > self.max_e:
            self.max_e = abs(e)
        self.e_last = e
        self.pub_u.publish(self.codec_u.encode(t_ns, (u, c.slope) if self.ramp else (u,)))
        self.published += 1
        cnt = self.sup.counters
        head = (e, c.epsilon, c.xi, c.m2, c.rho[0], u, c.diag[kernels.D_V], self.k + 1, self.missed, self.lost,
                cnt.stale, cnt.rejected + self.rejected_msgs, cnt.frozen)
        self.pub_d.publish(self.codec_d.encode(t_ns, head + tuple(c.theta)))
        if not self.sup.ok:
            self._warn_reason(self.sup.last_reason)
        self.k += 1
        if self.steps and self.k >= self.steps:
            self.finish()

    def _warn_reason(self, reason: str) -> None:
        """Warn about a held/frozen sample, at most every 2 s *per reason*.

        (rclpy's throttle is per call site: one frequent reason, say a late
        follower sample, would otherwise hide another, say a stale leader.)
        """
        now = time.monotonic()
        if now - self._warned.get(reason, -math.inf) >= 2.0:
            self._warned[reason] = now
            self.get_logger().warn(f"sample {self.k}: {reason}; output held, adaptation frozen")

    def _drain(self) -> None:
        """Sim mode: step every sample whose inputs have all arrived.

        Behind a follower the orchestrator says is lost (``--keep-going``), a sample
        whose follower input is there is stepped without the leader inputs, on the
        last ones held, output held and adaptation frozen; it resumes lock-step at
        the first sample not stepped yet whose leader inputs have all come again
        (the member restarted, or its log replayed).
        """
        while not self.done:
            k = self.k
            if self.resume_at is not None and k >= self.resume_at:
                self.leader_lost, self.resume_at = False, None
            if all(k in self.buffer[key] for key in self.needed):
                values = {key: self.buffer[key].pop(k) for key in self.needed}
                self.last_lead = self._leader_sample(values)
                self._step(self.last_lead, values["follower"], k * self.h_ns)
            elif self.leader_lost and k in self.buffer["follower"]:
                for key in self.needed[:-1]:
                    self.buffer[key].pop(k, None)
                self._step(self.last_lead, self.buffer["follower"].pop(k), k * self.h_ns,
                           stale=f"{self.leader_name} lost")
            else:
                if self.silent_since is None and self.leader_ns in self.lost_members and k in self.buffer["follower"]:
                    self.silent_since = time.monotonic()   # resumed, and now waiting on a lost member again
                return
            self.silent_since = None

    def on_lost(self) -> None:
        was = self.leader_lost
        self.leader_lost = self.leader_ns in self.lost_members
        if self.leader_lost and self._silence_timer is None:
            # A lost member that "came back" may only have had its last samples late on the way: if it
            # goes silent again while still declared lost, hold again rather than wait for ever.
            self._silence_timer = self.create_timer(0.2, self._check_silence, clock=self._steady)
        if self.leader_lost and not was and self.started:
            self._drain()

    def _check_silence(self) -> None:
        if (self.silent_since is not None and not self.leader_lost and self.leader_ns in self.lost_members
                and time.monotonic() - self.silent_since > LOST_SILENCE_S):
            self.leader_lost, self.resume_at, self.silent_since = True, None, None
            self.get_logger().warn(f"{self.leader_name} silent again for {LOST_SILENCE_S:g} s; holding")
            self._drain()

    def start_sim(self) -> None:
        self._drain()

    def tick(self, now_ns: int) -> None:
        """Wall mode: one controller step per period (half a period after the follower's tick).

        Each step uses the oldest follower sample not used yet (so that every
        sample is used once even when two arrive within one period), with
        the newest leader sample.  When none has come, the step waits for it
        until the next tick (it runs on arrival, see :meth:`_on_follower`); a
        period that ends without one is stepped with the held inputs and the
        adaptation frozen (counted as stale), so the filters keep one step per
        period of real time.  A sample is *missed* only if it is never used.
        """
        self.ticks += 1
        if self.pending:
            self.pending = False
            self._step_wall(now_ns, None, "follower sample late")
        if self.steps and self.ticks > self.steps:
            self.finish()
            return
        if self.unused:
            self._step_wall(now_ns, self.unused.popleft())
        else:
            self.pending = True

    def _on_follower(self, sample) -> None:
        self.unused.append(sample)
        if len(self.unused) > BACKLOG:
            self.unused.popleft()
            self.missed += 1   # too far behind: the oldest is dropped unused
        if self.pending and self.started and not self.done:
            self.pending = False
            self._step_wall(self.get_clock().now().nanoseconds, self.unused.popleft())

    def _step_wall(self, now_ns: int, sample, late: str = "") -> None:
        if any(self.latest[key] is None for key in self.needed):
            self.k += 1   # still waiting for the first samples: the period counts
            return
        lead = self._leader_sample({key: self.latest[key][0] for key in self.needed})
        lead_ts = min(self.latest[key][1] for key in self.needed if key != "follower")
        foll, foll_ts = sample if sample is not None else self.latest["follower"]
        stale = late
        if not stale and now_ns - lead_ts > self.stale_periods * self.h_ns:
            stale = "leader stale"
        elif not stale and now_ns - foll_ts > self.stale_periods * self.h_ns:
            stale = "follower stale"
        self._step(lead, foll, now_ns, stale)

    # -- status -------------------------------------------------------------------------
    def status_values(self) -> dict:
        cnt = self.sup.counters
        filled = min(self.k, self.ring.size)
        vals = {"scheme": self.ctrl.scheme, "published": self.published, "e": self.e_last, "max_abs_e": self.max_e,
                "max_abs_e_window": float(np.max(self.ring[:filled])) if filled else float("nan"),
                "window_s": self.ring.size / self.rate, "rho": float(self.ctrl.rho[0]),
                "missed": self.missed, "lost": self.lost, "stale": cnt.stale,
                "rejected": cnt.rejected + self.rejected_msgs, "frozen": cnt.frozen,
                "nonfinite_u": cnt.nonfinite_u, "foreign": self.foreign}
        if self.clock_mode == "wall":
            # Each input's sender's clock minus this node's, less the one-way delay (estimated from the stamps).
            vals.update({f"clock_offset_ms.{k}": round(g.offset_ns / 1e6, 3) for k, g in self.gates.items()})
        if cnt.frozen or self.lost or self.missed:
            vals["_level"] = DiagnosticStatus.WARN
            vals["_message"] = ("done" if self.done else "running") + " with events"
        return vals


def main(args=None) -> int:
    return run_node("refmrac-controller", ControllerNode, args)


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
