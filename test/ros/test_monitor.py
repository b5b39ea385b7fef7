"""The orchestrator's monitor node: what it says about other participants in the run's domain."""

from types import SimpleNamespace

import pytest

from refmrac_ros.ros.monitor import UNKNOWN_NODE_NAME, Monitor

pytestmark = pytest.mark.ros  # needs rclpy


class Graph:
    """A node's graph that knows a publisher's endpoint for ``unknown_for`` spins before it knows its node's name."""

    def __init__(self, unknown_for):
        self.unknown_for, self.spins = unknown_for, 0

    def get_publishers_info_by_topic(self, topic):
        name = UNKNOWN_NODE_NAME if self.spins < self.unknown_for else "impostor"
        return [SimpleNamespace(node_namespace="/", node_name=name, endpoint_gid=b"")]


def _names(graph, wait):
    def spin(timeout):
        graph.spins += 1
    monitor = SimpleNamespace(node=graph, spin=spin, _host_id=lambda: None)
    monitor.spin_until = lambda done, timeout: Monitor.spin_until(monitor, done, timeout)
    return Monitor.publisher_names(monitor, "/controller/u", wait)


def test_a_publisher_whose_node_name_comes_late_is_named_once_the_graph_has_it():
    # Fast DDS gives the endpoint first and the node names after (ros_discovery_info): the error waits for them
    graph = Graph(unknown_for=3)
    assert _names(graph, wait=10.0) == ["/impostor"] and graph.spins == 3


def test_a_name_that_never_comes_is_reported_as_the_graph_has_it_after_the_wait():
    graph = Graph(unknown_for=10**9)
    assert _names(graph, wait=0.0) == [f"/{UNKNOWN_NODE_NAME}"] and graph.spins == 0
