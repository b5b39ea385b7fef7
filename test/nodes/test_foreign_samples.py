"""Trust inside the domain: a forged future stamp, an extra publisher and a replayed log never take over a run."""

import json
import os
import shutil
import subprocess
import threading
import time

import numpy as np
import pytest
from helpers import refmrac_run

from refmrac_ros.config import load_scenario
from refmrac_ros.core.simulate import simulate
from refmrac_ros.ros.cdr import JointStateCodec, decode_joint_state_full
from refmrac_ros.ros.topics import SAMPLE_QOS, sample_topics

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

T = sample_topics()
FIVE_YEARS_NS = 5 * 365 * 86400 * 10**9


class Forger:
    """Sniffs the run's follower samples (and so its run id), then publishes one copy stamped 5 years ahead.

    Its publisher is made only after the run has started, as a participant
    joining a running domain would (before the start the orchestrator refuses
    a second publisher).
    """

    def __init__(self, domain):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState

        self.rclpy, self.JointState = rclpy, JointState
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("forger", context=self.ctx, start_parameter_services=False)
        self.node.create_subscription(JointState, T["follower"], self._on, SAMPLE_QOS, raw=True)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.pub = None
        self.forged = None
        self.sent = 0
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on(self, data: bytes) -> None:
        if self.forged is None:
            ts, run_id, names, pos = decode_joint_state_full(data)
            self.forged = JointStateCodec(names, run_id).encode(ts + FIVE_YEARS_NS, pos)
            self.pub = self.node.create_publisher(self.JointState, T["follower"], SAMPLE_QOS)

    def _spin(self) -> None:
        while not self._stop:
            self.ex.spin_once(timeout_sec=0.01)
            if self.pub is not None and not self.sent and self.pub.get_subscription_count() >= 1:
                time.sleep(0.2)           # the controller's reader has matched the new writer too
                self.pub.publish(self.forged)
                self.sent = 1

    def close(self) -> None:
        self._stop = True
        self.thread.join(timeout=5)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


def offline_last_window(duration: float) -> float:
    sc = load_scenario("config/fig1.yaml").with_overrides(duration=duration)
    r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    return float(np.max(np.abs(np.asarray(r.e)[-1000:])))


def _forged_run(domain, tmp_path, clock, duration) -> dict:
    """A run of Figure 1 with one forged sample (the run's id, five years ahead) on /follower/signals: its summary."""
    forger = Forger(domain)
    rt = ["--rt-priority", "20"] if clock == "wall" else []
    try:
        refmrac_run(["config/fig1.yaml", "--clock", clock, "--duration", str(duration), "--no-record",
                     "--out", str(tmp_path / "run"), *rt], domain, timeout=120)
    finally:
        forger.close()
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert forger.sent == 1
    return s


# Sim mode runs about 20 times faster than real time: 40 s leave the forger's new writer time to be discovered
# (with 20 s a loaded machine once finished the run before it was, and nothing was sent).
@pytest.mark.parametrize("clock, duration", [("sim", 40.0), ("wall", 12.0)])
def test_one_future_stamped_sample_cannot_disable_the_controller(domain, tmp_path, clock, duration):
    """The forged sample is rejected, at most 3 steps are frozen, every sample is stepped; in sim mode (the offline
    run, bit for bit, on a clean run) within 1.2x of a clean run's max |e| over the last 10 s.

    In wall mode the error depends on the periods a loaded machine loses as well, so its bound against the clean
    run is the ``quiet`` test below (a 12 s run on a loaded machine once read 2x the offline error with the forged
    sample rejected and at most 3 steps frozen, as the counters showed).
    """
    s = _forged_run(domain, tmp_path, clock, duration)
    assert s["counters"]["rejected"] >= 1 and s["counters"]["frozen"] <= 3, s["counters"]
    assert s["samples"] == s["steps"]
    if clock == "sim":
        assert s["max_abs_e_last_window"] <= 1.2 * offline_last_window(duration), s["max_abs_e_last_window"]


@pytest.mark.quiet
def test_one_future_stamped_sample_leaves_wall_mode_tracking_within_1_2x_of_a_clean_run(domain, tmp_path):
    """Wall mode with SCHED_FIFO (``--rt-priority``) on a quiet machine: within 1.2x of the offline error."""
    s = _forged_run(domain, tmp_path, "wall", 12.0)
    assert s["max_abs_e_last_window"] <= 1.2 * offline_last_window(12.0), s["max_abs_e_last_window"]


def test_a_second_publisher_on_a_sample_topic_is_named_and_refused(domain, tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("impostor", context=ctx, start_parameter_services=False)
    node.create_publisher(JointState, T["u"], SAMPLE_QOS)
    try:
        p = refmrac_run(["config/fig1.yaml", "--clock", "sim", "--duration", "2", "--no-record",
                         "--out", str(tmp_path / "run")], domain, timeout=120, check=False)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert p.returncode == 1
    assert "/controller/u has 2 publishers, expected 1" in p.stderr and "/impostor" in p.stderr, p.stderr
    # with its process: this one (the GUID's low 16 bits of the process id, looked up on this machine)
    assert f"/impostor (pid {os.getpid()}: " in p.stderr, p.stderr


def _first_done_status(path) -> float:
    """Seconds from a log's first ``/diagnostics`` message to its first status saying ``done``."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from refmrac_ros.record.mcapio import open_log

    msgs = open_log(path).read(["/diagnostics"])["/diagnostics"]
    for _, stamp, data in msgs:      # a sim-mode log's statuses are stamped in sim time, its replay's default
        if any(kv.key == "done" and kv.value == "True" for st in deserialize_message(data, DiagnosticArray).status
               for kv in st.values):
            return stamp / 1e9
    raise AssertionError(f"{path}: no status says done")


def test_a_log_replayed_into_a_live_run_is_foreign_to_it(domain, tmp_path, figure_runs):
    """The replayed samples, statuses and start message carry the old run's id: the live run ignores them."""
    import os

    from refmrac_ros.ros.testing import Probe

    log = figure_runs["fig1"][0] / "run.mcap"
    done_at = _first_done_status(log)
    probe = Probe(domain, [T["u"]])
    replay = []

    def start_replay_once_the_run_is_live():
        deadline = time.time() + 60
        while time.time() < deadline and not probe.samples[T["u"]]:
            time.sleep(0.05)
        # The log is a sim-mode run, replayed in its sim time: its samples come at 100 Hz, its start
        # message at once, and its statuses from 1 s before the first "done" one.
        for args in (["--topics", T["leader"], T["follower"]],
                     ["--topics", "/refmrac/start"],
                     ["--topics", "/diagnostics", "--start-offset", f"{max(0.0, done_at - 1.0):.3f}"]):
            replay.append(subprocess.Popen([shutil.which("refmrac-replay"), str(log), *args],
                                           env=dict(os.environ, ROS_DOMAIN_ID=str(domain)),
                                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))

    t = threading.Thread(target=start_replay_once_the_run_is_live, daemon=True)
    t.start()
    try:
        # 6 s: the replayed "done" statuses come about 1 s into it
        p = refmrac_run(["config/fig1.yaml", "--clock", "wall", "--duration", "6", "--no-record",
                         "--out", str(tmp_path / "run"), "--rt-priority", "20"], domain, timeout=120)
    finally:
        t.join(timeout=60)
        probe.close()
        for r in replay:
            r.kill()
            r.communicate()
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    # Root here: SCHED_FIFO takes, and the console says so once (#17).
    assert p.stderr.count("--rt-priority 20: SCHED_FIFO applied to leader, follower, controller") == 1, p.stderr
    assert s["counters"]["foreign"] > 100, s["counters"]      # the replayed samples reached it, unused
    assert s["samples"] == s["steps"] == 600                   # not ended early by the replayed "done" statuses
    # Its own numbers: mixed with the log's samples it would read about 0.6 rad. The three replayers start
    # while the run is live, and their start-up on two cores costs wall-mode periods: a clean clone's run once
    # lost 32 samples to it and read 0.14 rad (7x the offline run), so the bound sits between that and mixing.
    assert s["max_abs_e_last_window"] < max(2 * offline_last_window(6.0), 0.3), p.stdout
