"""The orchestrator's own rclpy node: discovery, the start message, progress."""

from __future__ import annotations

import time
from collections.abc import Callable

import rclpy
import rclpy.executors
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Header, String

from refmrac_ros.orchestration.domains import RunError
from refmrac_ros.orchestration.owners import describe_owner, gid_host_pid16
from refmrac_ros.ros.messages import lost_notice, run_statuses, set_stamp
from refmrac_ros.ros.node import teardown
from refmrac_ros.ros.topics import DIAGNOSTICS_TOPIC, LATCHED_QOS, LOST_TOPIC, START_TOPIC

#: The name the graph gives a node it knows an endpoint of but not yet the name (rmw's placeholder).
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"
#: How long an error that names the publishers of a topic waits for names the graph does not know yet (s).
NAME_WAIT_S = 2.0


class Monitor:
    """Discovery, the start message and progress, seen from an rclpy node in the run's domain."""

    def __init__(self, domain_id: int, expect: dict[str, tuple[int, int]], run_id: str = "") -> None:
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("refmrac_run", context=self.ctx, start_parameter_services=False)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.status: dict[str, dict] = {}
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diag, 50)
        self.start_pubs: dict = {}     # topic -> latched publisher, made at the start (a split run: its side's)
        self.lost_pub = None      # made at the first loss: a run without one has no such topic in its log
        self.diag_pub = None      # made for the first link status (a run split across hosts)
        self.expect = expect
        self.run_id = run_id
        self.foreign_status = 0      # statuses of another run (e.g. a replayed log): never taken
        self.Header = Header

    def _on_diag(self, msg) -> None:
        ours, foreign = run_statuses(msg, self.run_id)
        self.status.update(ours)
        self.foreign_status += foreign

    def spin(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def spin_until(self, done: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``done()`` or ``timeout`` seconds have passed; whether ``done()`` came true."""
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() >= deadline:
                return False
            self.spin(0.05)
        return True

    def discovered(self, nodes: list[str]) -> bool:
        """Every node reports its peers matched, and the graph has the expected readers and writers."""
        if not all(self.status.get(name, {}).get("ready") == "True" for name in nodes):
            return False
        n = self.node
        for topic, (pubs, subs) in self.expect.items():
            have = n.count_publishers(topic)
            if have > pubs:
                raise RunError(f"{topic} has {have} publishers, expected {pubs}: "
                               f"{', '.join(self.publisher_names(topic))}; another run or node shares the domain")
            if have < pubs or n.count_subscribers(topic) < subs:
                return False
        return True

    def missing(self, nodes: list[str]) -> str:
        """What discovery still waits for, in words (for the timeout error)."""
        out = [f"{n} not ready" for n in nodes if self.status.get(n, {}).get("ready") != "True"]
        for topic, (pubs, subs) in self.expect.items():
            have_p, have_s = self.node.count_publishers(topic), self.node.count_subscribers(topic)
            if have_p < pubs or have_s < subs:
                out.append(f"{topic} has {have_p}/{pubs} publishers and {have_s}/{subs} subscribers")
        if self.foreign_status:
            out.append(f"{self.foreign_status} statuses of another run seen")
        return "; ".join(out) or "nothing"

    def publisher_names(self, topic: str, wait: float = NAME_WAIT_S) -> list[str]:
        """Fully qualified names of the nodes publishing ``topic``, each with its process where this machine has it
        (:func:`refmrac_ros.orchestration.owners.describe_owner`).

        The graph learns a participant's endpoints before the names of its nodes (which come after, on
        ``ros_discovery_info``), so this spins up to ``wait`` seconds for names it does not know yet.
        """
        def named() -> bool:
            return all(i.node_name != UNKNOWN_NODE_NAME for i in self.node.get_publishers_info_by_topic(topic))

        self.spin_until(named, wait)
        infos = self.node.get_publishers_info_by_topic(topic)
        host = self._host_id()
        return sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}{describe_owner(i.endpoint_gid, host)}"
                      for i in infos)

    def _host_id(self) -> bytes | None:
        """The id of this machine in a Fast DDS GUID, read off this node's own subscription to the statuses."""
        for i in self.node.get_subscriptions_info_by_topic(DIAGNOSTICS_TOPIC):
            if i.node_name == self.node.get_name():
                hp = gid_host_pid16(i.endpoint_gid)
                return hp[0] if hp else None
        return None

    def start(self, at_ns: int, topic: str = START_TOPIC) -> None:
        """The start message: start at ``at_ns`` (the nodes' clock; 0 in sim mode), on ``topic``."""
        msg = self.Header()
        set_stamp(msg.stamp, at_ns)
        msg.frame_id = self.run_id or "refmrac_run"
        if topic not in self.start_pubs:
            self.start_pubs[topic] = self.node.create_publisher(Header, topic, LATCHED_QOS)
        self.start_pubs[topic].publish(msg)

    def announce_lost(self, namespaces: list[str]) -> None:
        """Tell the nodes which formation members are lost (--keep-going): the leader stops pacing on them,
        the controllers behind them hold their output.
        """
        if self.lost_pub is None:
            self.lost_pub = self.node.create_publisher(String, LOST_TOPIC, LATCHED_QOS)
        self.lost_pub.publish(String(data=lost_notice(self.run_id, namespaces)))

    def publish_link(self, link: dict) -> None:
        """The link to the other side of a split run (clock offset, one-way delay) as the status ``refmrac/link``."""
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        if self.diag_pub is None:
            self.diag_pub = self.node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        st = DiagnosticStatus(name=f"refmrac/link/{link.get('side', '')}", hardware_id=self.node.get_name(),
                              message=f"clock of {link.get('other_side')} {link.get('clock_offset_ms', 0):+.3f} ms, "
                                      f"{link.get('one_way_ms', 0):.3f} ms one way")
        st.values = [KeyValue(key="run_id", value=self.run_id)] + [KeyValue(key=k, value=str(v)) for k, v in link.items()]
        arr = DiagnosticArray()
        set_stamp(arr.header.stamp, time.time_ns())
        arr.status = [st]
        self.diag_pub.publish(arr)

    def close(self) -> None:
        """Leave the domain; a DDS teardown that hangs ends the process instead (:func:`~refmrac_ros.ros.node.teardown`)."""
        self.executor.shutdown()
        teardown([self.node], context=self.ctx)
