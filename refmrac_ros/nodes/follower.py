"""Follower aircraft node: the plant, integrated exactly under a zero-order hold.

Publishes ``y`` (and ``x`` when ``publish_state``) once per sample and holds
the last ``u`` received over each period.  In ``sim`` mode it is the source
of sim time: after applying ``u_k`` it publishes ``y_{k+1}`` and ``/clock``.
"""

from __future__ import annotations

import sys

from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from refmrac_ros.params import build_plant
from refmrac_ros.ros.base import SampleNode, run_node
from refmrac_ros.ros.messages import Sample, set_stamp, stamp_ns
from refmrac_ros.ros.topics import CLOCK_QOS, CLOCK_TOPIC, SAMPLE_QOS


class FollowerNode(SampleNode):
    """The plant ``dx/dt = A x + b u``, ``y = c x`` (eq. (1.1))."""

    PARAMS = {
        "A": (list, "A, row-major, n*n doubles"),
        "b": (list, "b, n doubles"),
        "c": (list, "c, n doubles"),
        "x0": (list, "x(0), n doubles"),
        "publish_state": (False, "also publish the state x (state-feedback schemes)"),
    }
    PHASE = 0.0

    def __init__(self) -> None:
        super().__init__("follower")
        self.plant = build_plant(self.p)
        t = self.topics
        self.pub_y = self.sample_publisher(JointState, t["y"], SAMPLE_QOS)
        self.msg_y = Sample(["y"])
        self.publish_state = bool(self.p["publish_state"])
        if self.publish_state:
            self.pub_x = self.sample_publisher(JointState, t["x"], SAMPLE_QOS)
            self.msg_x = Sample([f"x.{i}" for i in range(self.plant.model.n)])
        self.sample_subscription(JointState, t["u"], self.on_u, SAMPLE_QOS)
        self.u_last = 0.0
        self.u_received = 0
        self.u_rejected = 0
        if self.clock_mode == "sim":
            self.pub_clock = self.sample_publisher(ClockMsg, CLOCK_TOPIC, CLOCK_QOS)
            self.clock_msg = ClockMsg()

    def peer_topics(self):
        return [self.topics["y"]], [self.topics["u"]]

    def publish_sample(self, t_ns: int) -> None:
        self.pub_y.publish(self.msg_y.fill(t_ns, (self.plant.output(),)))
        if self.publish_state:
            self.pub_x.publish(self.msg_x.fill(t_ns, self.plant.x))

    def publish_clock(self, t_ns: int) -> None:
        set_stamp(self.clock_msg.clock, t_ns)
        self.pub_clock.publish(self.clock_msg)

    def start_sim(self) -> None:
        self.publish_sample(0)
        self.publish_clock(0)

    def _valid_u(self, msg: JointState) -> float | None:
        if len(msg.position) != 1:
            self.u_rejected += 1
            return None
        u = msg.position[0]
        if u != u or abs(u) > 1e9:  # NaN or absurd: keep holding the last u
            self.u_rejected += 1
            return None
        return u

    def on_u(self, msg: JointState) -> None:
        u = self._valid_u(msg)
        self.u_received += 1
        if self.clock_mode == "wall":
            if u is not None:
                self.u_last = u
            return
        # sim: u for sample k completes this sample; advance and publish k+1.
        if not self.started or self.done or round(stamp_ns(msg.header.stamp) / self.h_ns) != self.k:
            return
        if u is not None:
            self.u_last = u
        self.plant.advance(self.u_last)
        self.k += 1
        t_ns = self.k * self.h_ns
        if self.steps and self.k >= self.steps:
            self.publish_clock(t_ns)
            self.finish()
            return
        self.publish_sample(t_ns)
        self.publish_clock(t_ns)

    def tick(self, now_ns: int) -> None:
        if self.k > 0:
            self.plant.advance(self.u_last)  # ZOH of the newest u over the last period
        self.publish_sample(now_ns)
        self.k += 1
        if self.steps and self.k >= self.steps:
            self.finish()

    def status_values(self) -> dict:
        return {"u_received": self.u_received, "u_rejected": self.u_rejected, "y": self.plant.output()}


def main(args=None) -> int:
    return run_node("refmrac-follower", FollowerNode, args)


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
