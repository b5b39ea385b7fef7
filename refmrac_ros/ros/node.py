"""What every refmrac node process does: declare its parameters, and run (init, spin, shut down).

Kept free of the control maths (no :mod:`refmrac_ros.params`, no numba), so
that the recorder, which needs only this, starts fast.
"""

from __future__ import annotations

import sys

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from refmrac_ros.errors import ConfigError, RefmracError
from refmrac_ros.ros.executor import SampleExecutor


def declare_params(node: Node, spec: dict) -> dict:
    """Declare read-only parameters with descriptors; return their values.

    ``spec`` maps a name to ``(default, description)``; a type instead of a
    default marks a parameter without default (its value is then ``None``
    unless given).  Values are validated by the callers, which name the
    parameter in their errors.
    """
    values = {}
    for name, (default, doc) in spec.items():
        desc = ParameterDescriptor(description=doc, read_only=True, dynamic_typing=True)
        try:
            node.declare_parameter(name, None if isinstance(default, type) else default, desc)
            values[name] = node.get_parameter(name).value
        except ParameterUninitializedException:
            values[name] = None
        except Exception as exc:  # rclpy type errors etc.
            raise ConfigError(name, f"invalid value ({exc.__class__.__name__})") from None
    return values


def run_node(prog: str, make, args=None) -> int:
    """``rclpy.init``, build the node, spin, and shut down cleanly.

    ``make`` builds one node; a list of them builds several (a container),
    spun by one executor.  A bad parameter ends the process with one line on stderr and
    status 2.
    """
    try:
        rclpy.init(args=args)
    except Exception as exc:  # rcl rejects the command line (e.g. a -p value it cannot parse)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else exc.__class__.__name__
        print(f"{prog}: error: invalid ROS arguments ({first})", file=sys.stderr)
        return 2
    nodes: list[Node] = []
    code = 0
    try:
        for maker in make if isinstance(make, list) else [make]:
            nodes.append(maker())
        SampleExecutor(nodes).spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RefmracError as exc:      # a parameter the core rejects: its one-line message names it
        print(f"{prog}: error: parameter {exc}", file=sys.stderr)
        code = 2
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
