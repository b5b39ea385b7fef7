"""What every refmrac node process does: declare its parameters, and run (init, spin, shut down).

Kept free of the control maths (no :mod:`refmrac_ros.params`, no numba), so
that the recorder, which needs only this, starts fast.
"""

from __future__ import annotations

import faulthandler
import os
import sys

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from refmrac_ros.errors import ConfigError, RefmracError
from refmrac_ros.orchestration.domains import domain_from_env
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


def help_text(prog: str, node_class) -> str:
    """``--help`` of a node: how to set parameters, then each one with its default and meaning."""
    doc = (node_class.__doc__ or "").replace("``", "").strip().splitlines()
    lines = [f"usage: {prog} [--ros-args -p NAME:=VALUE ... | --params-file FILE]", ""]
    if doc:
        lines += [doc[0], ""]
    lines.append("parameters (name, default, meaning; read-only, set at start):")
    table = node_class.parameter_table()
    width = max(len(n) for n in table)
    for name, (default, meaning) in table.items():
        shown = "required" if isinstance(default, type) else repr(default)
        lines.append(f"  {name:<{width}}  {shown:<12}  {meaning}")
    lines += ["", "ros2 run and ros2 param need a system ROS 2 install; this package's nodes run without one."]
    return "\n".join(lines)


def _wants_help(args) -> bool:
    argv = list(sys.argv[1:] if args is None else args[1:])
    if "--ros-args" in argv:
        argv = argv[:argv.index("--ros-args")]
    return any(a in ("-h", "--help") for a in argv)


#: How long a node's DDS teardown may take before the process leaves without finishing it (s). Fast DDS 2.14 can
#: deadlock deleting its participant while a peer's endpoints are being removed (seen here with three hand-started
#: nodes finishing together: ``DomainParticipant::set_listener`` spinning, with the GIL held, for 43 minutes).
TEARDOWN_TIMEOUT_S = 10.0


def domain_line(prog: str, domain: int) -> str:
    """What a hand-started process says of its ROS domain (and a warning on the shared default 0)."""
    rng = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    line = f"{prog}: ROS domain {domain}, discovery {rng}"
    if domain == 0:
        line += (" (warning: 0 is the shared default; every ROS program on domain 0 sees these topics and its "
                 "samples reach this run: export ROS_DOMAIN_ID=1..232 for one of its own)")
    return line


def run_node(prog: str, make, args=None) -> int:
    """``rclpy.init``, build the node, spin, and shut down cleanly.

    ``make`` builds one node; a list of them builds several (a container),
    spun by one executor.  A bad parameter ends the process with one line on stderr and
    status 2.  ``-h``/``--help`` (before ``--ros-args``) prints the node's parameters and exits 0.
    """
    if _wants_help(args) and hasattr(make, "parameter_table"):
        print(help_text(prog, make))
        return 0
    # Started by hand as under refmrac-run: discovery on this machine unless the user says otherwise, and a
    # domain id that is one (rcl would take "abc" for 0).
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    try:
        domain_from_env()
    except RefmracError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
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
        if all(getattr(n, "standalone", False) for n in nodes):
            print(domain_line(prog, nodes[0].context.get_domain_id()), file=sys.stderr, flush=True)
        ex = SampleExecutor(nodes)
        # A hand-started node with ``steps`` set leaves by itself once done (SampleNode.should_exit); an
        # orchestrated one adds no check to the executor's loop.
        if all(getattr(n, "standalone", False) and n.steps for n in nodes):
            ex.stop_when = lambda: all(n.should_exit() for n in nodes)
        ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RefmracError as exc:      # a parameter the core rejects: its one-line message names it
        print(f"{prog}: error: parameter {exc}", file=sys.stderr)
        code = 2
    finally:
        teardown(nodes)
    return code


def teardown(nodes: list[Node], context=None) -> None:
    """Destroy the nodes and shut their rclpy context down, or end the process after :data:`TEARDOWN_TIMEOUT_S`.

    A node's ``close_outputs()``, if it has one (the recorder closing its log), runs first and without the time limit,
    so that no output is cut short.  A teardown that hangs does so in C with the GIL held, where no Python thread
    or signal handler runs: faulthandler's watchdog is a C thread, which prints where every thread is and exits
    with status 1.
    """
    for node in nodes:
        close_outputs = getattr(node, "close_outputs", None)
        if close_outputs is not None:
            close_outputs()
    sys.stdout.flush()
    sys.stderr.flush()
    faulthandler.dump_traceback_later(TEARDOWN_TIMEOUT_S, exit=True)
    try:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    finally:
        faulthandler.cancel_dump_traceback_later()
