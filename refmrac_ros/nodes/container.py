r"""Container: several refmrac nodes in one process with one executor (``refmrac-run --compose``).

In the way of a ROS 2 component container, but without the ``LoadNode``
service: the nodes are named on the command line, each as
``ROLE:NAMESPACE`` (``leader:``, ``follower:/f2``, ``controller:/f2``), and
take their parameters from the one ``--params-file`` by their fully
qualified names.  They publish and subscribe the same topics as when each
runs in its own process, and run the same step code, so a run gives the
same numbers; what it saves is a process (about 190 MB: rclpy, numba and
the compiled kernels) per node.

    python -m refmrac_ros.nodes.container --node leader: --node follower:/f1 \
        --node controller:/f1 --ros-args --params-file params.yaml
"""

from __future__ import annotations

import argparse
import sys

from refmrac_ros.params import NAMESPACE_RE
from refmrac_ros.ros.base import run_node

#: Roles a container runs (the recorder keeps a process of its own: its job is the disk).
ROLES = ("leader", "follower", "controller")


def _node_class(role: str):
    if role == "leader":
        from refmrac_ros.nodes.leader import LeaderNode
        return LeaderNode
    if role == "follower":
        from refmrac_ros.nodes.follower import FollowerNode
        return FollowerNode
    from refmrac_ros.nodes.controller import ControllerNode
    return ControllerNode


def parse_nodes(specs: list[str]) -> list[tuple[str, str]]:
    """``["follower:/f2", ...]`` -> ``[("follower", "/f2"), ...]``; a bad one raises ValueError naming it."""
    out = []
    for spec in specs:
        role, sep, ns = spec.partition(":")
        if not sep or role not in ROLES or (ns and not NAMESPACE_RE.fullmatch(ns)):
            raise ValueError(f"--node {spec!r}: give ROLE:NAMESPACE, ROLE one of {', '.join(ROLES)}")
        out.append((role, ns))
    if len(set(out)) != len(out):
        raise ValueError("--node: a node is named twice")
    return out


def main(args=None) -> int:
    argv = list(sys.argv if args is None else args)
    ros_at = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    ap = argparse.ArgumentParser(prog="refmrac-container", description=__doc__.splitlines()[0])
    ap.add_argument("--node", action="append", default=[], metavar="ROLE:NAMESPACE", required=True,
                    help="a node to run (repeat): leader:, follower:/f2, controller:/f2")
    own = ap.parse_args(argv[1:ros_at])
    try:
        nodes = parse_nodes(own.node)
    except ValueError as exc:
        ap.error(str(exc))
    makers = [lambda role=role, ns=ns: _node_class(role)(namespace=ns or None) for role, ns in nodes]
    return run_node("refmrac-container", makers, [argv[0], *argv[ros_at:]])


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
