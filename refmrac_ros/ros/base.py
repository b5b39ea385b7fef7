"""Shared behaviour of the sample nodes: parameters, start gate, status.

A node declares its parameters with descriptors, validates them through the
ROS-free builders in :mod:`refmrac_ros.params`, and starts stepping either
when the orchestrator's start message arrives (``wait_for_start``) or,
run alone, when its peers are discovered.  In ``wall`` mode the node ticks
on its own timer at a fixed phase of the sample period; in ``sim`` mode it
steps once per sample, when the inputs of that sample have arrived.
"""

from __future__ import annotations

import gc
import os
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from std_msgs.msg import Header, String

from refmrac_ros.errors import ConfigError
from refmrac_ros.params import (
    COMMON_DEFAULTS,
    clock_of,
    namespace_of,
    rate_of,
    rt_priority_of,
    run_id_of,
    steps_of,
)
from refmrac_ros.ros.messages import lost_of, period_ns, set_stamp, stamp_ns
from refmrac_ros.ros.node import declare_params, run_node  # noqa: F401  (run_node re-exported)
from refmrac_ros.ros.topics import DIAGNOSTICS_TOPIC, LATCHED_QOS, LOST_TOPIC, START_TOPIC, sample_topics

COMMON_DOCS = {
    "rate": "sample rate in Hz (> 0)",
    "clock": "wall: own timer in real time; sim: lock-step on /clock",
    "steps": "number of samples to run; 0 runs until stopped",
    "leader_ns": "namespace of the leader's topics",
    "follower_ns": "namespace of the follower's topics",
    "controller_ns": "namespace of the controller's topics",
    "wait_for_start": "once the peers are matched, wait for the start message on /refmrac/start "
                      "(refmrac-run sends it, or refmrac-start for nodes started by hand)",
    "orchestrated": "set by refmrac-run, which stops the node: it does not exit by itself after its steps",
    "start_topic": "topic of the start message (a run split across hosts: each side's own, on its own clock)",
    "rt_priority": "wall mode: real-time (SCHED_FIFO) priority 1-99 for the node's process; 0 = normal",
    "run_id": "the run's id (refmrac-run sets a random one): in every sample's header.frame_id, every status "
              "and the start message; samples and start messages with another id are another run's, never used",
    "scenario_hash": "a hash of what the nodes of one params file run (refmrac-params writes it): in the status; "
                     "refmrac-start refuses to start nodes whose hashes differ",
}

#: Parameters of an LTI model (leader or follower).
MODEL_PARAMS = {
    "A": (list, "state matrix, row-major, n*n doubles"),
    "b": (list, "input vector, n doubles"),
    "c": (list, "output row, n doubles"),
    "x0": (list, "initial state, n doubles"),
}


class SampleNode(Node):
    """Base of the leader, follower and controller nodes.

    Subclasses set ``PARAMS`` (name -> (default or type, description)),
    ``PHASE`` (fraction of the period at which the wall timer ticks) and
    implement :meth:`start_sim`, :meth:`tick` and :meth:`status_values`.
    """

    PARAMS: dict = {}
    PHASE = 0.0

    @classmethod
    def parameter_table(cls) -> dict:
        """Every parameter the node declares: ``{name: (default or type, description)}`` (``--help`` prints it)."""
        return {k: (v, COMMON_DOCS[k]) for k, v in COMMON_DEFAULTS.items()} | cls.PARAMS

    def __init__(self, name: str, namespace: str | None = None) -> None:
        # ``namespace``: set by a container (several nodes in one process), where a ``__ns`` remap would
        # apply to every node; a node process of its own takes it from its command line.
        super().__init__(name, **({"namespace": namespace} if namespace else {}))
        #: The node's name in statuses: ``leader``, or ``f2/follower`` for a formation's member.
        self.status_key = self.get_fully_qualified_name().lstrip("/")
        self.p = self._declare(self.parameter_table())
        self.rate = rate_of(self.p)
        self.clock_mode = clock_of(self.p)
        self.steps = steps_of(self.p)
        self.h_ns = period_ns(self.rate)
        self.rt_priority = rt_priority_of(self.p)
        self.topics = sample_topics(*(namespace_of(self.p, k) for k in ("leader_ns", "follower_ns", "controller_ns")))
        self.run_id = run_id_of(self.p)
        self.scenario_hash = str(self.p.get("scenario_hash", ""))[:64]
        self.k = 0
        self.started = False
        self.done = False
        self.t_start = None
        self.t_done = None
        self.exit_at: float | None = None     # a hand-started node leaves at this monotonic time (finish())
        self.rt_applied = ""                  # rt_priority: "yes", or "no (why)"; "" when not asked for
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._status_timer = self.create_timer(1.0, self.publish_status, clock=self._steady)
        self._tick_timer = None
        self.ready = False      # every peer topic matched, seen from this node
        self._last_status = 0.0
        self.start_ns = None
        if self.p["wait_for_start"]:
            topic = self.p.get("start_topic") or START_TOPIC
            if not isinstance(topic, str) or not topic.startswith("/"):
                raise ConfigError("start_topic", f"must be an absolute topic name like {START_TOPIC}, "
                                                 f"got {topic!r:.40}")
            self._start_sub = self.create_subscription(Header, topic, self._on_start, LATCHED_QOS)
        self._gate_timer = self.create_timer(0.02, self._check_peers, clock=self._steady)
        #: Namespaces of the formation members the orchestrator says are lost (--keep-going).
        self.lost_members: set[str] = set()

    def watch_lost_members(self) -> None:
        """Hear the orchestrator's ``/refmrac/lost`` notices (a node that depends on other members, sim mode)."""
        self.create_subscription(String, LOST_TOPIC, self._on_lost, LATCHED_QOS)

    def _on_lost(self, msg: String) -> None:
        lost = lost_of(msg.data, self.run_id)
        if lost is not None and lost != self.lost_members:
            self.lost_members = lost
            self.get_logger().warn(f"lost: {', '.join(sorted(lost))}")
            self.on_lost()

    def on_lost(self) -> None:
        """Called when :attr:`lost_members` changes."""

    # -- entities on the per-sample path ----------------------------------------------
    def sample_publisher(self, msg_type, topic: str, qos):
        # No QoS-event handlers: each one is a waitable the executor rebuilds
        # into its wait set at every wake-up, which dominates the per-sample cost.
        return self.create_publisher(msg_type, topic, qos,
                                     event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))

    def sample_subscription(self, msg_type, topic: str, callback, qos, raw: bool = True):
        # Samples are taken serialized and decoded by refmrac_ros.ros.cdr.
        return self.create_subscription(msg_type, topic, callback, qos, raw=raw,
                                        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))

    # -- parameters ---------------------------------------------------------
    def _declare(self, spec: dict) -> dict:
        return declare_params(self, spec)

    # -- start ----------------------------------------------------------------
    def peer_topics(self) -> tuple[list[str], list[str]]:
        """(topics this node publishes, topics it subscribes to) that must be matched."""
        return [], []

    def _check_peers(self) -> None:
        """Start once every peer topic is matched (and, with the orchestrator, the start message came)."""
        if not self.ready:
            pubs, subs = self.peer_topics()
            if all(self.count_subscribers(t) > 0 for t in pubs) and all(self.count_publishers(t) > 0 for t in subs):
                self.ready = True
                self.publish_status()  # tells the orchestrator at once
                # Also pays the logger's first-call cost (~20 ms) before the run, not in it.
                self.get_logger().info(f"peers matched; {self.clock_mode} clock at {self.rate:g} Hz"
                                       + (", waiting for the start message" if self.p["wait_for_start"] else ""))
        if self.ready and not self.started:
            # Until the start, repeat the status often: the orchestrator's reader may match this
            # node's writer after the first "ready" went out, and it waits for every node's.
            now = time.monotonic()
            if now - self._last_status > 0.1:
                self.publish_status()
            if not self.p["wait_for_start"]:
                self.start_ns = time.time_ns() + 100_000_000
            if self.start_ns is not None:
                self._gate_timer.cancel()
                self._begin(self.start_ns)

    def _on_start(self, msg: Header) -> None:
        if msg.frame_id != (self.run_id or "refmrac_run"):
            return               # another run's start message (e.g. a replayed log)
        if self.start_ns is None:
            self.start_ns = stamp_ns(msg.stamp)
            self._check_peers()

    def _begin(self, start_ns: int) -> None:
        # Everything built so far lives for the whole run: move it out of the
        # collector's way so that its passes stay short (no multi-ms pauses).
        gc.collect()
        gc.freeze()
        if self.rt_priority and self.clock_mode == "wall":
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.rt_priority))
                self.rt_applied = "yes"
            except (OSError, AttributeError) as exc:
                self.rt_applied = f"no ({exc.__class__.__name__}: {exc})"
                self.get_logger().warn(f"rt_priority {self.rt_priority} not applied ({exc}); normal scheduling")
        self.started = True
        self.t_start = time.monotonic()
        self.get_logger().info(f"run {self.run_id or '(no id)'} started")   # before the first sample, not in it
        if self.standalone:
            pubs, subs = self.peer_topics()
            print(f"{self.get_name()}: started: {self.clock_mode} clock at {self.rate:g} Hz, "
                  f"{self.steps or 'unlimited'} samples; publishes {', '.join(pubs)}; subscribes {', '.join(subs)}",
                  flush=True)
        if self.clock_mode == "sim":
            self.start_sim()
            return
        # Tick at start + PHASE*h + j*h on the wall clock, so that nodes keep a
        # fixed order within each period (leader and follower at 0, controller at 1/2).
        first = start_ns + int(self.PHASE * self.h_ns)
        delay = (first - self.h_ns - time.time_ns()) / 1e9
        if 0 < delay < 10:
            time.sleep(delay)
        self._tick_timer = self.create_timer(self.h_ns / 1e9, self._tick)

    def _tick(self) -> None:
        if self.done:
            return
        self.tick(self.get_clock().now().nanoseconds)

    def start_sim(self) -> None:
        raise NotImplementedError

    def tick(self, now_ns: int) -> None:
        raise NotImplementedError

    #: A node started by hand (not ``orchestrated``) with ``steps`` set leaves this
    #: long after its last sample, so that its peers get its last messages.
    STANDALONE_GRACE_S = 0.5

    @property
    def standalone(self) -> bool:
        """True when started by hand: no orchestrator to stop it (it may still wait for refmrac-start)."""
        return not self.p["orchestrated"]

    def should_exit(self) -> bool:
        """True once a hand-started node with ``steps`` set has finished and its grace period is over."""
        return self.exit_at is not None and time.monotonic() >= self.exit_at

    def finish(self) -> None:
        """Mark the run complete (all ``steps`` samples done) and report it.

        A hand-started node then prints its finish line and leaves after :data:`STANDALONE_GRACE_S`
        (``run_node`` stops the executor); an orchestrated one waits to be stopped.
        """
        if not self.done:
            self.done = True
            self.t_done = time.monotonic()
            if self._tick_timer is not None:
                self._tick_timer.cancel()
            self.publish_status()
            if self.standalone and self.steps:
                counters = ", ".join(f"{k} {v}" for k, v in self.status_values().items()
                                     if isinstance(v, int) and not k.startswith("_"))
                print(f"{self.get_name()}: finished: {self.k} samples in "
                      f"{self.t_done - (self.t_start or self.t_done):.2f} s" + (f" ({counters})" if counters else ""),
                      flush=True)
                self.exit_at = time.monotonic() + self.STANDALONE_GRACE_S

    # -- status -----------------------------------------------------------------
    def status_values(self) -> dict:
        return {}

    def publish_status(self) -> None:
        self._last_status = time.monotonic()
        st = DiagnosticStatus()
        st.name = f"refmrac/{self.status_key}"
        st.hardware_id = self.get_fully_qualified_name()
        values = {"run_id": self.run_id, "scenario_hash": self.scenario_hash, "samples": self.k, "steps": self.steps, "ready": self.ready,
                  "started": self.started,
                  "done": self.done,
                  "clock": self.clock_mode, "rate": self.rate}
        if self.t_start is not None:
            values["wall_s"] = round((self.t_done or time.monotonic()) - self.t_start, 6)
        if self.rt_applied:
            values["rt_priority_applied"] = self.rt_applied
        values.update(self.status_values())
        level = values.pop("_level", DiagnosticStatus.OK)
        st.level = bytes([level]) if isinstance(level, int) else level
        st.message = values.pop("_message", "done" if self.done else ("running" if self.started else "waiting"))
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray()
        if self.clock_mode == "sim":   # the node's sample time: every stamp of a sim-mode log is sim time
            set_stamp(arr.header.stamp, self.k * self.h_ns)
        else:
            arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self._diag_pub.publish(arr)
