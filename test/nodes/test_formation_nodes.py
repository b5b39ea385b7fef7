"""A chain controller in sim mode: lock-step on its three inputs, held behind a lost follower, resumed when it comes back."""

import shutil
import subprocess
import time

import numpy as np
import pytest
import yaml
from helpers import ROOT

from refmrac_ros.config import formation_from_dict
from refmrac_ros.core.formation import simulate_formation
from refmrac_ros.layout import layout_of
from refmrac_ros.ros.testing import Probe

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

H_NS = 10_000_000


def _chain3():
    raw = yaml.safe_load((ROOT / "config/formation_chain.yaml").read_text())
    raw["followers"] = raw["followers"][:3]
    raw["duration"] = 3.0
    return formation_from_dict(raw)


class Predecessor:
    """Publishes what f3's controller needs: f2's signals and u, f3's own signals; and the orchestrator's notices."""

    def __init__(self, domain):
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String

        from refmrac_ros.ros.cdr import JointStateCodec
        from refmrac_ros.ros.topics import LATCHED_QOS, LOST_TOPIC, SAMPLE_QOS

        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("predecessor", context=self.ctx)
        self.pubs = {t: self.node.create_publisher(JointState, t, SAMPLE_QOS)
                     for t in ("/f2/signals", "/f2/u", "/f3/signals")}
        self.lost = self.node.create_publisher(String, LOST_TOPIC, LATCHED_QOS)
        self.String = String
        self.codecs = {"/f2/signals": JointStateCodec(["y"]), "/f2/u": JointStateCodec(["u"]),
                       "/f3/signals": JointStateCodec(["y"])}

    def publish(self, topic, k, value):
        self.pubs[topic].publish(self.codecs[topic].encode(k * H_NS, (float(value),)))

    def announce_lost(self, namespaces):
        from refmrac_ros.ros.messages import lost_notice

        self.lost.publish(self.String(data=lost_notice("", namespaces)))

    def close(self):
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def _wait(cond, timeout=30.0):
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.02)
    return cond()


def test_chain_controller_waits_holds_behind_a_lost_follower_and_resumes(domain, tmp_path):
    fm = _chain3()
    r = simulate_formation(fm.make_leader(), fm.make_followers(), fm.steps)   # f2's and f3's signals, offline
    params = layout_of(fm, "sim").params_file()["/f3/controller"]
    params["ros__parameters"].update(wait_for_start=False, steps=0)
    pf = tmp_path / "p.yaml"
    pf.write_text(yaml.safe_dump({"/f3/controller": params}))
    world = Predecessor(domain)
    probe = Probe(domain, ["/f3/u", "/f3/diagnostics"])
    env = {"ROS_DOMAIN_ID": str(domain)}
    import os

    ctrl = subprocess.Popen([shutil.which("refmrac-controller"), "--ros-args", "--params-file", str(pf),
                             "-r", "__node:=controller", "-r", "__ns:=/f3"], env=dict(os.environ, **env),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert _wait(lambda: all(p.get_subscription_count() > 0 for p in world.pubs.values())
                     and world.node.count_publishers("/f3/u") > 0)
        n_u = lambda: len(probe._raw["/f3/u"])  # noqa: E731

        def feed(ks, f2=True):
            for k in ks:
                if f2:
                    world.publish("/f2/signals", k, r.y["f2"][k])
                    world.publish("/f2/u", k, r.u["f2"][k])
                world.publish("/f3/signals", k, r.y["f3"][k])

        feed(range(100))
        assert _wait(lambda: n_u() == 100), n_u()
        feed(range(100, 150), f2=False)               # f3's own samples only: sample 100 lacks f2's
        time.sleep(1.0)
        assert n_u() == 100                           # lock-step: no step without every input of the sample
        world.announce_lost(["/f2"])                  # the orchestrator: f2 is lost (--keep-going)
        assert _wait(lambda: n_u() == 150), n_u()
        for k in range(150, 200):                     # f2 comes back (restarted, or its log replayed) ...
            world.publish("/f2/signals", k, r.y["f2"][k])
            world.publish("/f2/u", k, r.u["f2"][k])
        time.sleep(0.5)
        feed(range(150, 200), f2=False)               # ... ahead of f3's own samples
        assert _wait(lambda: n_u() == 200), n_u()
        time.sleep(0.3)
        u = np.array([s[3][0] for s in probe.samples["/f3/u"]])
        diag = probe.samples["/f3/diagnostics"]
        # A last sample of f2's that was only late on the way, then silence (f2 is still declared lost):
        # the controller steps on it, then holds again instead of waiting for ever.
        world.publish("/f2/signals", 200, r.y["f2"][200])
        world.publish("/f2/u", 200, r.u["f2"][200])
        time.sleep(0.3)
        feed(range(200, 220), f2=False)
        assert _wait(lambda: n_u() == 220, timeout=20), n_u()
        late = probe.samples["/f3/diagnostics"]
    finally:
        ctrl.terminate()
        out, _ = ctrl.communicate(timeout=20)
        probe.close()
        world.close()
    names = diag[0][2]
    frozen = np.array([d[3][names.index("frozen")] for d in diag])
    theta = np.array([d[3][names.index("frozen") + 1:] for d in diag])
    # Before the loss: the offline chain's u of f3, bit for bit (the same step code on the same inputs).
    assert np.array_equal(u[:100], r.u["f3"][:100])
    # Lost: output held at the last good u, adaptation frozen, counted.
    assert np.all(u[100:150] == u[99]) and np.array_equal(theta[149], theta[99])
    assert frozen[99] == 0 and frozen[149] == 50
    # Back: stepping on f2's samples again, adapting, nothing more frozen.
    assert frozen[-1] == 50 and not np.all(u[150:] == u[99]) and not np.array_equal(theta[-1], theta[149])
    frozen_late = np.array([d[3][names.index("frozen")] for d in late])
    assert frozen_late[200] == 50 and frozen_late[219] == 69        # 200 stepped on f2's sample, 201-219 held
    assert "f2 silent again for 1 s; holding" in out
    assert "f2 lost; output held, adaptation frozen" in out and "lost: /f2" in out and "f2 back at sample 150; adapting again" in out
