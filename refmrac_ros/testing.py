"""Helpers for launch-free integration tests of a run.

:class:`Probe` is an outside rclpy node, on its own context and domain, that
records sample topics in a background thread; :func:`refmrac_ros.run.lease_domain`
gives each test its own ``ROS_DOMAIN_ID``::

    lease = lease_domain()
    probe = Probe(lease.domain_id, ["/controller/u"])
    subprocess.run(["refmrac-run", "config/fig1.yaml", "--domain-id", str(lease.domain_id),
                    "--expect-subscribers", "1"])
    samples = probe.samples["/controller/u"]   # [(receive_ns, stamp_ns, names, values), ...]
"""

from __future__ import annotations

import threading
import time

import rclpy
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from refmrac_ros.ros.cdr import decode_joint_state
from refmrac_ros.ros.executor import SampleExecutor
from refmrac_ros.ros.topics import SAMPLE_QOS


class Probe:
    """Subscribe (raw) to JointState topics on a domain and keep every sample.

    ``samples[topic]`` is a list of ``(receive_ns, stamp_ns, names, values)``.
    """

    def __init__(self, domain_id: int, topics: list[str], qos=SAMPLE_QOS) -> None:
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("probe", context=self.ctx, start_parameter_services=False)
        self._raw = {t: [] for t in topics}
        for t in topics:
            # Keep the bytes only: decoding later keeps the probe fast enough
            # not to lose samples from a sim-mode run (thousands per second).
            self.node.create_subscription(JointState, t, lambda data, t=t: self._raw[t].append((time.time_ns(), data)),
                                          qos, raw=True)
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
