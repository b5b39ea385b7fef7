"""The controller node under hostile samples: never a non-finite u, theta never corrupted."""

import os
import shutil
import signal
import subprocess
import threading
import time
from array import array

import numpy as np
import pytest
import yaml

from refmrac_ros.config import load_scenario
from refmrac_ros.ros.cdr import JointStateCodec
from refmrac_ros.ros.testing import Probe
from refmrac_ros.ros.topics import SAMPLE_QOS, follower_channels, leader_channels, sample_topics

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

T = sample_topics()
N = 300
# index -> what goes wrong in that period
FAULTS = {50: "y nan", 60: "y_m inf", 70: "u_m huge", 80: "wrong names", 90: "wrong length",
          100: "duplicate stamp", 110: "stamp back in time", 120: "y inf"}


class FakeWorld:
    """Publishes leader and follower samples at 100 Hz, with the faults above."""

    def __init__(self, domain):
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState

        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("fake_world", context=self.ctx)
        self.pl = self.node.create_publisher(JointState, T["leader"], SAMPLE_QOS)
        self.pf = self.node.create_publisher(JointState, T["follower"], SAMPLE_QOS)
        self.cl = JointStateCodec(leader_channels(4))
        self.cf = JointStateCodec(follower_channels(4, False))
        self.JointState = JointState
        sc = load_scenario("config/fig1.yaml")
        self.leader = sc.make_leader()
        self.leader.warm_up()  # compile before the clock starts (a fresh checkout has no numba cache)
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _bad_length(self, t_ns):
        from rclpy.serialization import serialize_message

        m = self.JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 10**9)
        m.name = leader_channels(4)
        m.position = array("d", [1.0, 2.0, 3.0])
        return serialize_message(m)

    def _run(self):
        t0 = time.perf_counter()
        last_f = 0
        for k in range(N):
            now = time.time_ns()
            y_m, u_m, x_m = self.leader.step()
            y = 0.9 * y_m
            f = FAULTS.get(k, "")
            lead = [y_m, u_m, *x_m]
            if f == "y_m inf":
                lead[0] = float("inf")
            if f == "u_m huge":
                lead[1] = 1e12
            self.pl.publish(self._bad_length(now) if f == "wrong length" else self.cl.encode(now, lead))
            stamp = now
            if f == "duplicate stamp":
                stamp = last_f
            elif f == "stamp back in time":
                stamp = last_f - 5_000_000
            if f == "wrong names":
                self.pf.publish(JointStateCodec(["z"]).encode(stamp, [y]))
            else:
                self.pf.publish(self.cf.encode(stamp, [float("nan") if f == "y nan" else
                                                       float("inf") if f == "y inf" else y]))
            if f not in ("duplicate stamp", "stamp back in time"):
                last_f = stamp
            time.sleep(max(0.0, t0 + (k + 1) * 0.01 - time.perf_counter()))

    def close(self):
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def test_controller_survives_hostile_samples(domain, tmp_path):
    params = yaml.safe_load(open("config/fig1.params.yaml"))
    params["controller"]["ros__parameters"].update(steps=0, clock="wall")
    pf = tmp_path / "p.yaml"
    pf.write_text(yaml.safe_dump(params))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    probe = Probe(domain, [T["u"], T["diagnostics"]])
    world = FakeWorld(domain)
    ctrl = subprocess.Popen([shutil.which("refmrac-controller"), "--ros-args", "--params-file", str(pf)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.time() + 30
        while time.time() < deadline and world.pl.get_subscription_count() == 0:
            time.sleep(0.05)
        time.sleep(1.0)
        world.thread.start()
        world.thread.join()
        time.sleep(0.5)
        diag = probe.samples[T["diagnostics"]]
        u = probe.samples[T["u"]]
    finally:
        ctrl.send_signal(signal.SIGINT)
        out, _ = ctrl.communicate(timeout=20)
        world.close()
        probe.close()
    assert ctrl.returncode == 0, out[-2000:]
    assert len(u) > 200
    uu = np.array([s[3][0] for s in u])
    assert np.all(np.isfinite(uu)) and np.max(np.abs(uu)) < 1e4
    names = diag[0][2]
    vals = np.array([s[3] for s in diag])
    theta = vals[:, names.index("frozen") + 1:]
    assert np.all(np.isfinite(vals))
    rejected = vals[-1, names.index("rejected")]
    # Wall time: on a loaded machine the controller's sample backlog can pass over a faulty sample
    # or reject a late one as out of order (5 and 9 seen for 8 faults); the exact count per bad
    # value is asserted without ROS in test/core/test_supervisor.py.
    assert 0 < rejected <= len(FAULTS) + 2, (rejected, out[-1500:])
    frozen = vals[:, names.index("frozen")]
    steps_frozen = np.flatnonzero(np.diff(frozen) > 0) + 1
    assert len(steps_frozen) >= 4
    for k in steps_frozen:  # the adaptive law froze: theta did not move on a bad sample
        assert np.array_equal(theta[k], theta[k - 1])
        assert vals[k, names.index("u")] == vals[k - 1, names.index("u")]   # held output
    assert np.any(theta[-1] != theta[0])  # and adapted again afterwards
    warnings = [ln for ln in out.splitlines() if "WARN" in ln]
    assert 1 <= len(warnings) <= 12      # throttled, not one per sample
