"""The orchestrator's own rclpy node: discovery, the start message, progress."""

from __future__ import annotations

import rclpy
import rclpy.executors
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Header

from refmrac_ros.ros.topics import DIAGNOSTICS_TOPIC, LATCHED_QOS, START_TOPIC


class Monitor:
    """Discovery, the start message and progress, seen from an rclpy node in the run's domain."""

    def __init__(self, domain_id: int, expect: dict[str, tuple[int, int]]) -> None:
        self.rclpy = rclpy
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("refmrac_run", context=self.ctx, start_parameter_services=False)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.status: dict[str, dict] = {}
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diag, 50)
        self.start_pub = self.node.create_publisher(Header, START_TOPIC, LATCHED_QOS)
        self.expect = expect
        self.Header = Header

    def _on_diag(self, msg) -> None:
        for st in msg.status:
            if st.name.startswith("refmrac/"):
                self.status[st.name.split("/", 1)[1]] = {kv.key: kv.value for kv in st.values} | {"_message": st.message}

    def spin(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def discovered(self, nodes: list[str]) -> bool:
        """Every node reports its peers matched, and the graph has the expected readers and writers."""
        if not all(self.status.get(name, {}).get("ready") == "True" for name in nodes):
            return False
        n = self.node
        for topic, (pubs, subs) in self.expect.items():
            if n.count_publishers(topic) < pubs or n.count_subscribers(topic) < subs:
                return False
        return True

    def start(self, at_ns: int) -> None:
        msg = self.Header()
        msg.stamp.sec, msg.stamp.nanosec = divmod(at_ns, 1_000_000_000)
        msg.frame_id = "refmrac_run"
        self.start_pub.publish(msg)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)
