"""Recorder, report, replay and recovery of run logs."""

import json
import os
import shutil
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
import yaml
from helpers import refmrac_run

from refmrac_ros.config import load_scenario
from refmrac_ros.core.simulate import simulate
from refmrac_ros.record.mcapio import IncompleteLogError, open_log
from refmrac_ros.record.qos import parse_offered
from refmrac_ros.report.metrics import tracking_metrics
from refmrac_ros.ros.cdr import JointStateCodec, decode_joint_state
from refmrac_ros.ros.topics import sample_topics
from refmrac_ros.testing import Probe

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

T = sample_topics()
SAMPLE = [T["leader"], T["follower"], T["u"], T["diagnostics"]]


def record(args):
    """A recorded run on a domain of its own."""
    return refmrac_run(args, timeout=300)


def run(args, domain, timeout=300):
    return refmrac_run(args, domain, timeout=timeout)


#: 30 s of each figure: the report's numbers are compared with the simulator's over
#: whatever the run covers, and the log's counts with what was published.
DURATIONS = {"fig1": 30.0, "fig2": 30.0, "fig3": 30.0, "fig4": 30.0}


@pytest.fixture(scope="module")
def figure_runs(tmp_path_factory):
    """The Figure 1-4 scenarios through the nodes in sim mode, recorded."""
    out = {}
    for fig, dur in DURATIONS.items():
        d = tmp_path_factory.mktemp(fig)
        out[fig] = (d, record([f"config/{fig}.yaml", "--clock", "sim", "--out", str(d), "--duration", str(dur)]))
    return out


def test_log_opens_with_mcap_and_counts_match_what_was_published(figure_runs):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    d, p = figure_runs["fig1"]
    path = d / "run.mcap"
    summary = json.loads((d / "summary.json").read_text())
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        s = reader.get_summary()
        assert {sch.encoding for sch in s.schemas.values()} == {"ros2msg"}
        assert {ch.message_encoding for ch in s.channels.values()} == {"cdr"}
        types = {ch.topic: s.schemas[ch.schema_id].name for ch in s.channels.values()}
        for ch in s.channels.values():
            qos = parse_offered(ch.metadata["offered_qos_profiles"])
            assert qos and {"history", "depth", "reliability", "durability"} <= set(qos[0])
        assert s.chunk_indexes and {c.compression for c in s.chunk_indexes} == {"zstd"}
        counts = {}
        for _schema, channel, msg, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == T["u"]:
                assert list(decoded.name) == ["u"] and msg.publish_time == (decoded.header.stamp.sec * 10**9
                                                                           + decoded.header.stamp.nanosec)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    for t in SAMPLE:
        assert types[t] == "sensor_msgs/msg/JointState"
        assert counts[t] == summary["published"][t] == 3000
    assert types["/clock"] == "rosgraph_msgs/msg/Clock" and counts["/clock"] == summary["published"]["/clock"] == 3001
    assert types["/diagnostics"] == "diagnostic_msgs/msg/DiagnosticArray"
    run_meta = meta["refmrac_run"]
    assert run_meta["scenario"] == "fig1" and run_meta["scheme"] == "of_ym"
    assert json.loads(run_meta["scenario_config"])["controller"]["Gamma"] == 5.0
    assert run_meta["git_revision"] and run_meta["start_time"]
    assert schema_text(path, "sensor_msgs/msg/JointState").count("MSG: ") == 2  # Header, Time


def schema_text(path, name):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    return next(sch.data.decode() for sch in s.schemas.values() if sch.name == name)


def test_log_opens_with_rosbags_anyreader(figure_runs):
    from rosbags.highlevel import AnyReader

    d, _ = figure_runs["fig1"]
    counts = {}
    with AnyReader([d / "run.mcap"]) as reader:
        conns = {c.topic: c.msgtype for c in reader.connections}
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == T["leader"] and counts[conn.topic] == 1:
                assert list(msg.name)[:2] == ["y_m", "u_m"]
    assert all(conns[t] == "sensor_msgs/msg/JointState" for t in SAMPLE)
    assert all(counts[t] == 3000 for t in SAMPLE)
    assert counts == open_log(d / "run.mcap").counts


@pytest.mark.parametrize("fig", ["fig1", "fig2", "fig3", "fig4"])
def test_report_matches_offline_simulator(figure_runs, fig):
    d, p = figure_runs[fig]
    for f in ("report.txt", "report.json", "tracking.png", "estimates.png"):
        assert (d / f).stat().st_size > 0, f
    assert (d / "tracking.png").read_bytes()[:4] == b"\x89PNG"
    got = json.loads((d / "report.json").read_text())
    sc = load_scenario(f"config/{fig}.yaml").with_overrides(duration=DURATIONS[fig])
    ctrl = sc.make_controller()
    r = simulate(sc.make_leader(), sc.make_plant(), ctrl, sc.steps)
    want = tracking_metrics(r.t, r.e)
    for k in ("max_abs_e", "max_abs_e_first_window", "max_abs_e_last_window", "rms_e"):
        assert got["tracking"][k] == pytest.approx(want[k], rel=1e-9, abs=1e-15), k
    assert got["tracking"]["settling_time_1e-3"] == pytest.approx(want["settling_time_1e-3"], abs=1e-9, nan_ok=True)
    assert np.allclose(got["theta_final"], ctrl.theta, rtol=1e-9)  # after the last update
    assert got["samples"] == sc.steps and got["rate_hz"] == pytest.approx(100.0)
    assert got["message_counts"][T["u"]] == sc.steps
    assert "report of" in p.stdout and "max |e| last 10 s" in p.stdout


def test_replay_reproduces_recorded_sequence_and_spacing(domain, tmp_path):
    rec = tmp_path / "wall"
    record(["config/fig2.yaml", "--clock", "wall", "--duration", "4", "--out", str(rec)])
    log = open_log(rec / "run.mcap")
    want = [(lt, decode_joint_state(data)) for _, lt, _, data in log.messages([T["leader"]])]
    probe = Probe(domain, [T["leader"], T["u"]])
    try:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        p = subprocess.run([shutil.which("refmrac-replay"), str(rec / "run.mcap"), "--topics", T["leader"], T["u"],
                            "--wait-subscribers", "1"], capture_output=True, text=True, timeout=120, env=env)
        time.sleep(0.3)
        got = probe.samples[T["leader"]]
    finally:
        probe.close()
    assert p.returncode == 0, p.stderr
    assert len(got) == len(want) == 400
    assert [g[3] for g in got] == [w[1][2] for w in want]          # y_m, u_m, x_m values exactly
    assert [g[1] for g in got] == [w[1][0] for w in want]          # stamps as recorded
    # Pacing is wall time, so only what a loaded machine cannot break is asserted here: the typical
    # spacing matches the recording and the replay takes as long as the recording.  (Under load the
    # 90th percentile of the spacing error went from below 2 ms to 2.3 ms.)
    spacing_err = np.abs(np.diff([g[0] for g in got]) - np.diff([w[0] for w in want])) / 1e6
    assert np.percentile(spacing_err, 50) < 1.0, np.percentile(spacing_err, [50, 90, 99])
    span_got, span_want = (got[-1][0] - got[0][0]) / 1e9, (want[-1][0] - want[0][0]) / 1e9
    assert abs(span_got - span_want) < 0.1 * span_want, (span_got, span_want)


def test_controller_runs_against_replayed_topics(domain, tmp_path):
    from refmrac_ros.cli.params import render

    rec = tmp_path / "sim"
    record(["config/fig1.yaml", "--clock", "sim", "--duration", "20", "--out", str(rec)])
    log = open_log(rec / "run.mcap")
    recorded_u = [decode_joint_state(d)[2][0] for _, _, _, d in log.messages([T["u"]])]
    params = yaml.safe_load(render("config/fig1.yaml", "sim"))
    params["controller"]["ros__parameters"].update(steps=2000, use_sim_time=False)
    pf = tmp_path / "ctrl.yaml"
    pf.write_text(yaml.safe_dump(params))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    probe = Probe(domain, [T["u"]])
    ctrl = subprocess.Popen([shutil.which("refmrac-controller"), "--ros-args", "--params-file", str(pf)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        p = subprocess.run([shutil.which("refmrac-replay"), str(rec / "run.mcap"), "--topics", T["leader"],
                            T["follower"], "--wait-subscribers", "1", "--delay", "1.0", "--rate", "0.25"],
                           capture_output=True, text=True, timeout=120, env=env)
        assert p.returncode == 0, p.stderr
        deadline = time.time() + 60
        while time.time() < deadline and len(probe._raw[T["u"]]) < 2000:
            time.sleep(0.1)
        got = [s[3][0] for s in probe.samples[T["u"]]]
    finally:
        ctrl.send_signal(signal.SIGINT)
        out, _ = ctrl.communicate(timeout=20)
        probe.close()
    assert got == recorded_u, out[-2000:]  # the same controller on the same inputs: the same u, bit for bit


class Publisher:
    """A JointState publisher at a fixed rate in a thread (the recorder's input)."""

    def __init__(self, domain, topic, rate):
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState

        from refmrac_ros.ros.topics import SAMPLE_QOS

        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("pub", context=self.ctx)
        self.pub = self.node.create_publisher(JointState, topic, SAMPLE_QOS)
        self.codec = JointStateCodec(["v"])
        self.rate, self.sent, self.times, self._stop = rate, 0, [], False
        self.thread = threading.Thread(target=self._run, daemon=True)

    def start(self):
        self.thread.start()

    def _run(self):
        t0 = time.perf_counter()
        while not self._stop:
            self.pub.publish(self.codec.encode(time.time_ns(), [float(self.sent)]))
            self.sent += 1
            self.times.append(time.time())
            time.sleep(max(0.0, t0 + self.sent / self.rate - time.perf_counter()))

    def stop(self):
        self._stop = True
        self.thread.join()

    def close(self):
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def start_recorder(domain, out, topic):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    return subprocess.Popen([shutil.which("refmrac-recorder"), "--ros-args", "-p", f"output:={out}",
                             "-p", f"topics:=['{topic}']"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def wait_subscribed(pub, timeout=20):
    deadline = time.time() + timeout
    while time.time() < deadline and pub.pub.get_subscription_count() == 0:
        time.sleep(0.05)
    time.sleep(0.3)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_finishes_the_file_on_sigint_and_sigterm(domain, tmp_path, sig):
    out = tmp_path / "r.mcap"
    pub = Publisher(domain, "/test/v", 500)
    rec = start_recorder(domain, out, "/test/v")
    try:
        wait_subscribed(pub)
        pub.start()
        time.sleep(2.0)
        pub.stop()
        time.sleep(0.5)
        rec.send_signal(sig)
        rec.wait(timeout=20)
    finally:
        pub.close()
    assert rec.returncode == 0, rec.stdout.read()
    log = open_log(out)                       # complete: summary and index present
    assert log.complete and log.counts["/test/v"] == pub.sent > 500
    vals = [decode_joint_state(d)[2][0] for _, _, _, d in log.messages(["/test/v"])]
    assert vals == [float(i) for i in range(pub.sent)]   # every message, in order


def test_recorder_killed_loses_at_most_about_a_second(domain, tmp_path):
    out = tmp_path / "k.mcap"
    pub = Publisher(domain, "/test/v", 500)
    rec = start_recorder(domain, out, "/test/v")
    try:
        wait_subscribed(pub)
        pub.start()
        time.sleep(4.0)
        t_kill = time.time()
        rec.send_signal(signal.SIGKILL)
        rec.wait(timeout=20)
        pub.stop()
    finally:
        pub.close()
    with pytest.raises(IncompleteLogError) as exc:
        open_log(out)
    assert "refmrac-recover" in str(exc.value)
    p = subprocess.run([shutil.which("refmrac-report"), str(out)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "refmrac-recover" in p.stderr and "Traceback" not in p.stderr
    fixed = tmp_path / "fixed.mcap"
    q = subprocess.run([shutil.which("refmrac-recover"), str(out), "-o", str(fixed)], capture_output=True,
                       text=True, timeout=60)
    assert q.returncode == 0, q.stderr
    log = open_log(fixed)
    before_last_second = sum(1 for t in pub.times if t < t_kill - 1.2)
    n = log.counts["/test/v"]
    assert n >= before_last_second > 1000, (n, before_last_second)
    vals = [decode_joint_state(d)[2][0] for _, _, _, d in log.messages(["/test/v"])]
    assert vals == [float(i) for i in range(n)]          # a gap-free prefix


def test_zero_message_loss_at_1khz(domain, tmp_path):
    run(["config/fig1.yaml", "--clock", "wall", "--rate", "1000", "--duration", "3", "--out", str(tmp_path)],
            domain)
    s = json.loads((tmp_path / "summary.json").read_text())
    counts = open_log(tmp_path / "run.mcap").counts
    for t in SAMPLE:
        assert counts[t] == s["published"][t] > 2500, (t, counts[t], s["published"][t])
