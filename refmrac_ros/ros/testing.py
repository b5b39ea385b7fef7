"""Helpers for launch-free integration tests of a run.

:class:`Probe` is an outside rclpy node, on its own context and domain, that
records sample topics in a background thread; :func:`refmrac_ros.orchestration.domains.lease_domain`
gives each test its own ``ROS_DOMAIN_ID``::

    lease = lease_domain()
    probe = Probe(lease.domain_id, ["/controller/u"])
    subprocess.run(["refmrac-run", "config/fig1.yaml", "--domain-id", str(lease.domain_id),
                    "--expect-subscribers", "1"], env=dict(os.environ, **lease.env()))
    samples = probe.samples["/controller/u"]   # [(receive_ns, stamp_ns, names, values), ...]
"""

from __future__ import annotations

import threading
import time

import rclpy
from rclpy.context import Context
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from refmrac_ros.ros.cdr import decode_joint_state
from refmrac_ros.ros.executor import SampleExecutor
from refmrac_ros.ros.topics import SAMPLE_DEPTH, SAMPLE_QOS


class Probe:
    """Subscribe (raw) to JointState topics on a domain and keep every sample.

    ``samples[topic]`` is a list of ``(receive_ns, stamp_ns, names, values)``.
    ``types`` subscribes further topics of other types (``{"/clock": Clock}``),
    kept as ``(receive_ns, bytes)`` in ``raw[topic]``.
    """

    def __init__(self, domain_id: int, topics: list[str], qos=SAMPLE_QOS, types: dict | None = None) -> None:
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("probe", context=self.ctx, start_parameter_services=False)
        self._raw = {t: [] for t in topics}
        for t in topics:
            # Keep the bytes only: decoding later keeps the probe fast enough
            # not to lose samples from a sim-mode run (thousands per second).
            self.node.create_subscription(JointState, t, lambda data, t=t: self._raw[t].append((time.time_ns(), data)),
                                          qos, raw=True)
        self.raw: dict[str, list] = {t: [] for t in (types or {})}
        for t, kind in (types or {}).items():
            # Volatile, so that it matches any reliable writer (a transient-local reader would not a volatile one).
            self.node.create_subscription(kind, t, lambda data, t=t: self.raw[t].append((time.time_ns(), data)),
                                          QoSProfile(depth=SAMPLE_DEPTH), raw=True)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    @property
    def samples(self) -> dict:
        out = {}
        for t, items in self._raw.items():
            out[t] = [(rx, *decode_joint_state(data)) for rx, data in items]
        return out

    def _spin(self) -> None:
        ex = SampleExecutor(self.node)
        ex.stop_when = lambda: self._stop
        ex.spin()

    def topic_types(self) -> dict[str, list[str]]:
        return dict(self.node.get_topic_names_and_types())

    def close(self) -> None:
        self._stop = True
        self.thread.join(timeout=5)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


class LossyRelay:
    """Republishes topics with random loss and delay, for fault tests.

    Each ``(in_topic, out_topic)`` pair is relayed raw; a message is dropped
    with probability ``drop`` and otherwise delayed by ``delay_s`` with
    probability ``delay_p`` (seeded, so a test is repeatable).
    """

    def __init__(self, domain_id: int, pairs: list[tuple[str, str]], drop: float = 0.1, delay_p: float = 0.05,
                 delay_s: float = 0.015, seed: int = 1) -> None:
        import heapq
        import random

        self._heapq = heapq
        self.rng = random.Random(seed)
        self.drop, self.delay_p, self.delay_s = drop, delay_p, delay_s
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("lossy_relay", context=self.ctx, start_parameter_services=False)
        self.counts = {"relayed": 0, "dropped": 0, "delayed": 0}
        self._due: list = []
        self._n = 0
        for src, dst in pairs:
            pub = self.node.create_publisher(JointState, dst, SAMPLE_QOS)
            self.node.create_subscription(JointState, src, lambda data, pub=pub: self._on(pub, data), SAMPLE_QOS,
                                          raw=True)
        self.node.create_timer(0.001, self._flush)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on(self, pub, data: bytes) -> None:
        r = self.rng.random()
        if r < self.drop:
            self.counts["dropped"] += 1
        elif r < self.drop + self.delay_p:
            self.counts["delayed"] += 1
            self._n += 1
            self._heapq.heappush(self._due, (time.monotonic() + self.delay_s, self._n, pub, data))
        else:
            self.counts["relayed"] += 1
            pub.publish(data)

    def _flush(self) -> None:
        now = time.monotonic()
        while self._due and self._due[0][0] <= now:
            _, _, pub, data = self._heapq.heappop(self._due)
            pub.publish(data)

    def _spin(self) -> None:
        ex = SampleExecutor(self.node)
        ex.stop_when = lambda: self._stop
        ex.spin()

    def close(self) -> None:
        self._stop = True
        self.thread.join(timeout=5)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)
