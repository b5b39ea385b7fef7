"""Follower aircraft node: the plant, integrated exactly under a zero-order hold.

Publishes ``y`` (and ``x`` when ``publish_state``) once per sample, as the
channels of one ``JointState`` on ``<follower_ns>/signals``, and holds
the last ``u`` received over each period.  With ``u_hold: ramp`` (the
sampled design's ramp hold) ``u`` comes with its slope, ``u_slope``, and the
follower applies ``u + u_slope (t - t_k)`` instead; a ``u`` whose channels
are the other hold's ends the node with a one-line error naming ``u_hold``
(holding ``u`` against a controller that ramps it, or the reverse, would
track with the wrong input).  In ``sim`` mode it is the source
of sim time: after applying ``u_k`` it publishes ``y_{k+1}`` and ``/clock``.
With ``record_window`` > 0 (``refmrac-run`` sets it when it records a sim-mode
run) it also waits whenever it is that many samples ahead of the recorder,
as the recorder's status says: since every node paces on this one, a stalled
recorder then pauses the run instead of losing samples from the writers'
histories.

Real-world conditions (all off by default, see :mod:`refmrac_ros.core.disturbance`):
``noise_std`` adds seeded white noise to the published ``y``; an
``input_disturbance`` is added to ``u`` at the plant input; ``changes``
switch the plant's model at given times.  With noise or a disturbance the
node also publishes the true ``y`` and ``d`` on ``<follower_ns>/truth``.
"""

from __future__ import annotations

import json
import sys

from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from refmrac_ros.errors import ConfigError
from refmrac_ros.names import u_channels
from refmrac_ros.params import build_plant, follower_clock_every, follower_record_window, topic_of
from refmrac_ros.ros.base import MODEL_PARAMS, SampleNode, run_node
from refmrac_ros.ros.cdr import CdrError, ForeignSampleError, JointStateCodec, decode_joint_state
from refmrac_ros.ros.messages import run_statuses, set_stamp
from refmrac_ros.ros.topics import (
    CLOCK_QOS,
    DIAGNOSTICS_TOPIC,
    SAMPLE_DEPTH,
    SAMPLE_QOS,
    TRUTH_CHANNELS,
    follower_channels,
)


class FollowerNode(SampleNode):
    """The plant ``dx/dt = A x + b u``, ``y = c x`` (eq. (1.1))."""

    PARAMS = {
        **MODEL_PARAMS,  # A, b, c, x(0)
        "publish_state": (False, "also publish the state x (state-feedback schemes)"),
        "C_0": ([0.0], "partial-state sensors y_0 = C_0 x, row-major, n_0*n doubles (partial-state schemes)"),
        "n_0": (0, "rows of C_0: the partial state y_0 published as y_0.0 .. (0 = none)"),
        "clock_every": (1, "sim mode: publish the clock every this many samples"),
        "clock_topic": ("/clock", "sim mode: topic of this follower's sim time (a formation's followers: <ns>/clock)"),
        "noise_std": (0.0, "standard deviation of white noise on the published y (rad); 0 = none"),
        "noise_seed": (0, "seed of the measurement noise"),
        "input_disturbance": ("", "d(t) added to u: YAML/JSON description (constant, sine, step, noise, sum); '' = none"),
        "changes": ("", "scheduled plant changes: YAML/JSON list of {at, A, b, c, b_scale}; '' = none"),
        "record_window": (0, "sim mode: wait while this many samples ahead of the recorder's count; 0 = never wait"),
        "u_hold": ("zoh", "how u acts over each period: zoh (held) | ramp (u + u_slope (t - t_k); the controller's "
                          "u_hold: ramp, design: sampled)"),
    }
    PHASE = 0.0

    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("follower", namespace)
        self.plant = build_plant(self.p)
        self.plant.warm_up()
        t = self.topics
        self.publish_state = bool(self.p["publish_state"])
        self.pub = self.sample_publisher(JointState, t["follower"], SAMPLE_QOS)
        self.n_0 = self.plant.C_0.shape[0]
        self.codec = JointStateCodec(follower_channels(self.plant.model.n, self.publish_state, self.n_0), self.run_id)
        self.truth = self.plant.noise.active or self.plant.disturbance.active
        if self.truth:
            self.pub_truth = self.sample_publisher(JointState, t["truth"], SAMPLE_QOS)
            self.truth_codec = JointStateCodec(TRUTH_CHANNELS, self.run_id)
        self.truth_published = 0
        self.clock_published = 0
        self.u_codec = JointStateCodec(u_channels(self.plant.u_hold), self.run_id)
        self.other_u = u_channels("zoh" if self.plant.ramp else "ramp")
        self.foreign = 0
        self.sample_subscription(JointState, t["u"], self.on_u, SAMPLE_QOS)
        self.u_last = 0.0
        self.slope_last = 0.0          # the ramp hold's slope sent with u_last (0 for the zero-order hold)
        self.published = 0
        self.u_received = 0
        self.u_rejected = 0
        self.clock_every = follower_clock_every(self.p)
        # The recorder's writers keep SAMPLE_DEPTH samples for it: never run further ahead than half that.
        self.record_window = follower_record_window(self.p, SAMPLE_DEPTH // 2) if self.clock_mode == "sim" else 0
        self.recorded = 0              # samples of our topic in the log, per the recorder's newest status
        self.waiting = False           # a step held back until the recorder catches up
        self.recorder_waits = 0
        if self.clock_mode == "sim":
            self.pub_clock = self.sample_publisher(ClockMsg, topic_of(self.p, "clock_topic"), CLOCK_QOS)
            self.clock_msg = ClockMsg()
        if self.record_window:
            self.sample_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self.on_status, 10, raw=False)

    def peer_topics(self):
        return [self.topics["follower"]], [self.topics["u"]]

    def publish_sample(self, t_ns: int) -> None:
        y = self.plant.measured_output()
        self.published += 1
        y_0 = tuple(self.plant.partial_state()) if self.n_0 else ()
        self.pub.publish(self.codec.encode(t_ns, (y, *y_0, *self.plant.x) if self.publish_state else (y, *y_0)))
        if self.truth:
            self.truth_published += 1
            self.pub_truth.publish(self.truth_codec.encode(t_ns, (self.plant.output(), self.plant.input_disturbance())))

    def publish_clock(self, t_ns: int) -> None:
        set_stamp(self.clock_msg.clock, t_ns)
        self.pub_clock.publish(self.clock_msg)
        self.clock_published += 1

    def start_sim(self) -> None:
        self.publish_sample(0)
        self.publish_clock(0)

    def _decode_u(self, data: bytes) -> tuple[int, tuple[float, float] | None]:
        """``(stamp, (u, slope))`` of a ``u`` message, or ``(stamp or -1, None)`` when it is not used."""
        try:
            t_ns, values = self.u_codec.decode(data)
        except ForeignSampleError as exc:
            self.foreign += 1
            self.get_logger().warn(f"{self.topics['u']}: {exc}, not used", throttle_duration_sec=5.0)
            return -1, None
        except CdrError as exc:
            self._check_hold(data)
            self.u_rejected += 1
            self.get_logger().warn(f"{self.topics['u']}: {exc}", throttle_duration_sec=5.0)
            return -1, None
        u = values[0]
        slope = values[1] if self.plant.ramp else 0.0
        if not (abs(u) <= 1e9 and abs(slope) <= 1e12):  # NaN or absurd: keep holding the last u
            self.u_rejected += 1
            self.get_logger().warn(f"{self.topics['u']}: u = {u!r}, slope {slope!r} rejected, holding {self.u_last}",
                                   throttle_duration_sec=5.0)
            return t_ns, None
        return t_ns, (u, slope)

    def _check_hold(self, data: bytes) -> None:
        """Refuse the run when ``u`` carries the other hold's channels (the controller's ``u_hold`` differs)."""
        try:
            names = decode_joint_state(data)[1]
        except CdrError:
            return
        if names == self.other_u:
            has = "carries a slope (the controller's u_hold: ramp)" if not self.plant.ramp else \
                "carries no slope (the controller's u_hold: zoh)"
            raise ConfigError("u_hold", f"is {self.plant.u_hold} but {self.topics['u']} {has}; start this follower "
                                        f"with -p u_hold:={'zoh' if self.plant.ramp else 'ramp'}")

    def on_u(self, data: bytes) -> None:
        t_ns, u = self._decode_u(data)
        self.u_received += 1
        if self.clock_mode == "wall":
            if u is not None:
                self.u_last, self.slope_last = u
            return
        # sim: u for sample k completes this sample; advance and publish k+1.
        if not self.started or self.done or round(t_ns / self.h_ns) != self.k:
            return
        if u is not None:
            self.u_last, self.slope_last = u
        if self.record_window and self.k - self.recorded >= self.record_window:
            self.waiting = True            # stepped by on_status once the recorder has caught up
            self.recorder_waits += 1
            self.get_logger().info(f"waiting for the recorder ({self.k - self.recorded} samples behind)",
                                   throttle_duration_sec=5.0)
            return
        self._advance_sim()

    def on_status(self, msg: DiagnosticArray) -> None:
        recorder = run_statuses(msg, self.run_id)[0].get("recorder")
        if recorder is None:
            return
        try:
            self.recorded = int(json.loads(recorder.get("counts", "{}")).get(self.topics["follower"], 0))
        except (ValueError, TypeError, AttributeError):
            return
        if self.waiting and self.k - self.recorded < self.record_window and not self.done:
            self.waiting = False
            self._advance_sim()

    def _advance_sim(self) -> None:
        """Apply the held ``u`` over sample ``k``, then publish sample ``k + 1`` (and ``/clock``)."""
        self.plant.advance(self.u_last, self.slope_last)
        self.k += 1
        t_ns = self.k * self.h_ns
        if self.steps and self.k >= self.steps:
            self.publish_clock(t_ns)
            self.finish()
            return
        self.publish_sample(t_ns)
        if self.k % self.clock_every == 0:
            self.publish_clock(t_ns)

    def tick(self, now_ns: int) -> None:
        if self.k > 0:
            self.plant.advance(self.u_last, self.slope_last)  # the newest u (and slope) over the last period
        self.publish_sample(now_ns)
        self.k += 1
        if self.steps and self.k >= self.steps:
            self.finish()

    def status_values(self) -> dict:
        return {"published": self.published, "u_received": self.u_received, "u_rejected": self.u_rejected,
                "y": self.plant.output(), "truth_published": self.truth_published,
                "clock_published": self.clock_published,
                "model": self.plant.current_segment, "foreign": self.foreign,
                "waiting_for_recorder": self.waiting, "recorder_waits": self.recorder_waits}


def main(args=None) -> int:
    return run_node("refmrac-follower", FollowerNode, args)


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
