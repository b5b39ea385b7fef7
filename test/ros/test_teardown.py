"""A node process ends even when its DDS teardown hangs, and never before its outputs are closed."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

import pytest

pytestmark = pytest.mark.ros  # needs rclpy

#: A node that is done at once (a hand-started node whose ``steps`` are run); its ``destroy_node`` and ``close_outputs``
#: do what the test says. ``ctypes.PyDLL`` calls keep the GIL, as Fast DDS's participant deadlock does.
NODE = textwrap.dedent("""
    import ctypes, sys, time
    from rclpy.node import Node
    from refmrac_ros.ros import node as N
    N.TEARDOWN_TIMEOUT_S = 1.0
    HANG, SLOW_CLOSE = {hang!r}, {slow_close!r}

    class Done(Node):
        standalone, steps = True, 1
        def __init__(self):
            super().__init__("done_node", start_parameter_services=False)
        def should_exit(self):
            return True
        def close_outputs(self):
            time.sleep(SLOW_CLOSE)       # longer than the teardown's limit: not under it
            print("closed outputs", flush=True)
        def destroy_node(self):
            if HANG:
                ctypes.PyDLL(None).sleep(600)
            super().destroy_node()

    code = N.run_node("done_node", Done, [])
    print("left run_node", flush=True)
    sys.exit(code)
""")


def _run(domain, hang: bool, slow_close: float) -> tuple[subprocess.CompletedProcess, float]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-c", NODE.format(hang=hang, slow_close=slow_close)], env=env,
                       capture_output=True, text=True, timeout=120)
    return p, time.monotonic() - t0


def test_a_hung_teardown_ends_the_process_with_where_it_hung(domain):
    p, _ = _run(domain, hang=True, slow_close=0.0)
    assert p.returncode == 1, (p.returncode, p.stdout, p.stderr)
    assert "closed outputs" in p.stdout and "left run_node" not in p.stdout
    assert "Timeout" in p.stderr and "destroy_node" in p.stderr, p.stderr     # faulthandler's dump says where


def test_a_slow_close_is_not_cut_short_by_the_teardown_limit(domain):
    p, took = _run(domain, hang=False, slow_close=2.0)
    assert p.returncode == 0, (p.stdout, p.stderr)
    assert p.stdout.splitlines()[-2:] == ["closed outputs", "left run_node"]
    assert took > 2.0 and "Timeout" not in p.stderr
