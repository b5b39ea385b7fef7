"""``--help`` of every node executable (issue #17): exit 0, every parameter with its default and meaning."""

from __future__ import annotations

import importlib

import pytest
from helpers import tool

pytestmark = pytest.mark.ros

NODES = {"refmrac-leader": ("leader", "LeaderNode"), "refmrac-follower": ("follower", "FollowerNode"),
         "refmrac-controller": ("controller", "ControllerNode"), "refmrac-recorder": ("recorder", "RecorderNode")}


@pytest.mark.parametrize("exe", sorted(NODES))
def test_node_help_lists_every_parameter(exe):
    module, cls = NODES[exe]
    table = getattr(importlib.import_module(f"refmrac_ros.nodes.{module}"), cls).parameter_table()
    p = tool(exe, "--help")
    assert p.returncode == 0 and p.stderr == "", p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].startswith(f"usage: {exe} [--ros-args")
    for name, (default, meaning) in table.items():
        row = next((ln for ln in lines if ln.split() and ln.split()[0] == name), None)
        assert row is not None, name
        assert meaning in row and ("required" in row if isinstance(default, type) else repr(default) in row), row
    assert "need a system ROS 2 install" in p.stdout


def test_help_after_ros_args_is_a_ros_argument_not_ours():
    """``--ros-args ... --help`` belongs to rcl: it is not taken for our help (the node then runs or fails)."""
    from refmrac_ros.ros.node import _wants_help

    assert _wants_help(["refmrac-leader", "-h"]) and _wants_help(["refmrac-leader", "--help", "--ros-args"])
    assert not _wants_help(["refmrac-leader", "--ros-args", "-p", "rate:=5.0", "--help"])
