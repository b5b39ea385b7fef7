"""Leader aircraft node: the reference system with its own LQR loop (Section 6).

Publishes ``y_m``, ``u_m = k_1m^T x_m + v_m`` and ``x_m`` once per sample,
as the channels of one ``JointState`` on ``<leader_ns>/signals``.
In ``sim`` mode it depends on nobody, so it runs ahead of the follower by
up to ``window`` samples (paced by ``/clock``, or in a formation by the
slowest follower's clock, ``pace_topics``), which keeps it off the
per-sample critical path follower -> controller -> follower.

With ``noise_std`` > 0 the published ``y_m`` carries seeded white noise (a
sensor's view of the leader); the true ``y_m`` then goes to
``<leader_ns>/truth``.
"""

from __future__ import annotations

import sys

from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from refmrac_ros.params import build_leader, leader_window, topics_of
from refmrac_ros.ros.base import MODEL_PARAMS, SampleNode, run_node
from refmrac_ros.ros.cdr import JointStateCodec
from refmrac_ros.ros.messages import stamp_ns
from refmrac_ros.ros.topics import CLOCK_PACE_QOS, SAMPLE_DEPTH, SAMPLE_QOS, leader_channels


class LeaderNode(SampleNode):
    """The leader: ``dx_m/dt = A_m x_m + b_m u_m``, ``u_m = k_1m^T x_m + v_m(t)``."""

    PARAMS = {
        **MODEL_PARAMS,  # A_m, b_m, c_m, x_m(0)
        "k_1m": (list, "leader feedback gain k_1m, n_m doubles (u_m = k_1m^T x_m + v_m)"),
        "reference": (str, "reference input v_m(t) as YAML/JSON: constant, sine, step, sum or preset"),
        "window": (50, "sim mode: how many samples the leader may run ahead of its slowest pace topic"),
        "pace_topics": (["/clock"], "sim mode: the followers' clock topics; the leader runs ahead of the slowest"),
        "noise_std": (0.0, "standard deviation of white noise on the published y_m (rad); 0 = none"),
        "noise_seed": (0, "seed of the measurement noise"),
        "C_m0": ([0.0], "partial state y_m0 = C_m0 x_m, row-major, n_m0*n_m doubles (ps_ym0)"),
        "n_m0": (0, "rows of C_m0: y_m0 published as y_m0.0 .. after x_m (0 = none)"),
    }
    PHASE = 0.0

    def __init__(self, namespace: str | None = None) -> None:
        super().__init__("leader", namespace)
        self.leader = build_leader(self.p)
        self.leader.warm_up()
        self.window = leader_window(self.p, SAMPLE_DEPTH // 2)
        n = self.leader.model.n
        self.pub = self.sample_publisher(JointState, self.topics["leader"], SAMPLE_QOS)
        self.n_m0 = self.leader.C_m0.shape[0]
        self.codec = JointStateCodec(leader_channels(n, self.n_m0), self.run_id)
        self.truth = self.leader.noise.active
        if self.truth:
            self.pub_truth = self.sample_publisher(JointState, self.topics["leader_truth"], SAMPLE_QOS)
            self.truth_codec = JointStateCodec(["y_m"], self.run_id)
        self.truth_published = 0
        self.k_clock = -1
        self.pace_topics = topics_of(self.p, "pace_topics") if self.clock_mode == "sim" else []
        self.paced = {t: 0 for t in self.pace_topics}      # newest sample index of each follower's clock
        for topic in self.pace_topics:
            self.sample_subscription(ClockMsg, topic, lambda msg, t=topic: self.on_clock(t, msg), CLOCK_PACE_QOS,
                                     raw=False)
        if len(self.pace_topics) > 1:
            self.watch_lost_members()   # --keep-going: never wait for a follower that died

    def peer_topics(self):
        return [self.topics["leader"]], []

    def publish_sample(self, t_ns: int) -> None:
        if self.truth:
            self.truth_published += 1
            self.pub_truth.publish(self.truth_codec.encode(t_ns, (self.leader.output(),)))
        y_m, u_m, x_m = self.leader.step()
        y_m0 = tuple(self.leader.C_m0 @ x_m) if self.n_m0 else ()
        self.pub.publish(self.codec.encode(t_ns, (y_m, u_m, *x_m, *y_m0)))
        self.k += 1
        if self.steps and self.k >= self.steps:
            self.finish()

    def _run_ahead(self) -> None:
        limit = self.k_clock + self.window
        while not self.done and self.k <= limit:
            self.publish_sample(self.k * self.h_ns)

    def start_sim(self) -> None:
        self.k_clock = 0
        self._run_ahead()

    def on_clock(self, topic: str, msg: ClockMsg) -> None:
        k = round(stamp_ns(msg.clock) / self.h_ns)
        if k <= self.paced.get(topic, k):
            return                    # not newer, or a lost follower's
        self.paced[topic] = k
        # One clock: only the slowest follower's, so that none falls further behind than the window.
        slowest = min(self.paced.values())
        if slowest > self.k_clock:
            self.k_clock = slowest
            if self.started:
                self._run_ahead()

    def on_lost(self) -> None:
        for topic in list(self.paced):
            if topic.rsplit("/", 1)[0] in self.lost_members and len(self.paced) > 1:
                del self.paced[topic]
        slowest = min(self.paced.values())
        if slowest > self.k_clock:
            self.k_clock = slowest
            if self.started:
                self._run_ahead()

    def tick(self, now_ns: int) -> None:
        self.publish_sample(now_ns)

    def status_values(self) -> dict:
        return {"t_sample": round(self.k / self.rate, 6), "truth_published": self.truth_published}


def main(args=None) -> int:
    return run_node("refmrac-leader", LeaderNode, args)


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
