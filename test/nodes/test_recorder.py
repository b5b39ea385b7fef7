"""The recorder node: MCAP logs that open in mcap and rosbags, zero loss, clean finish, recovery."""

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest
from helpers import FIGURE_2_RECORDER_STOP_S, node_of_run, refmrac_run

from refmrac_ros.record.mcapio import IncompleteLogError, open_log
from refmrac_ros.record.qos import parse_offered
from refmrac_ros.ros.cdr import JointStateCodec, decode_joint_state
from refmrac_ros.ros.topics import sample_topics

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

T = sample_topics()
SAMPLE = [T["leader"], T["follower"], T["u"], T["diagnostics"]]


def record(args):
    """A recorded run on a domain of its own."""
    return refmrac_run(args, timeout=300)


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
        time.sleep(1.0)
        pub.stop()
        time.sleep(0.5)
        rec.send_signal(sig)
        rec.wait(timeout=20)
    finally:
        pub.close()
    assert rec.returncode == 0, rec.stdout.read()
    log = open_log(out)                       # complete: summary and index present
    assert log.complete and log.counts["/test/v"] == pub.sent > 250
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
    refmrac_run(["config/fig1.yaml", "--clock", "wall", "--rate", "1000", "--duration", "3", "--out", str(tmp_path)],
                domain)
    s = json.loads((tmp_path / "summary.json").read_text())
    counts = open_log(tmp_path / "run.mcap").counts
    for t in SAMPLE:
        assert counts[t] == s["published"][t] > 2500, (t, counts[t], s["published"][t])


def test_a_stalled_recorder_fails_the_run_with_the_missing_counts(domain, tmp_path):
    """No silent loss: a recorder that has not taken every published sample in time makes the run exit 1."""
    out = tmp_path / "run"
    # A 3 s run with a 5 s stall once passed on a loaded clean clone (exit 0, every sample recorded): the stall
    # began late, or the run's end was seen so late that the resumed recorder caught up within the 1 s wait.
    # 6 s and 11 s leave 3 s for the first and 4 s for the second.
    proc = subprocess.Popen([shutil.which("refmrac-run"), "config/fig1.yaml", "--clock", "wall", "--duration", "6",
                             "--out", str(out), "--domain-id", str(domain), "--quiet", "--record-timeout", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pid = node_of_run(out, "recorder")
    os.kill(pid, signal.SIGSTOP)                 # stalled from about the start of the run
    try:
        time.sleep(11.0)                         # past the end of the 6 s run and the 1 s wait
    finally:
        os.kill(pid, signal.SIGCONT)
    _, err = proc.communicate(timeout=90)
    assert proc.returncode == 1, err
    assert "is missing samples: " in err and "/controller/u " in err and " of 600" in err, err
    s = json.loads((out / "summary.json").read_text())
    assert s["missing"] and all(s["recorded"].get(t, 0) + n == s["published"][t] for t, n in s["missing"].items())


def test_a_full_disk_stops_the_run_with_one_line_and_leaves_a_recoverable_log(domain, tmp_path):
    """ENOSPC through the recorder node on a real 4 MiB file system that fills mid-run.

    The file system is a tmpfs in a mount namespace of the run's own (``unshare --map-root-user
    --mount``, which needs no root), so nothing is mounted on the host and it disappears with the
    run; the folder is copied out before that.
    """
    script = tmp_path / "full.sh"
    script.write_text(f"""set -u
mount -t tmpfs -o size=4m tmpfs {tmp_path}/disk
{shutil.which('refmrac-run')} config/fig1.yaml --clock wall --duration 8 --out {tmp_path}/disk/run --quiet \\
    --domain-id {domain} 2>{tmp_path}/err.txt &
run=$!
until grep -qs " started" {tmp_path}/disk/run/logs/controller.log; do sleep 0.05; done
# fill once a few chunks of samples are on the disk (flushed every second), or after 6 s
i=0; until [ "$(stat -c %s {tmp_path}/disk/run/run.mcap)" -gt 30000 ] || [ $i -ge 120 ]; do sleep 0.05; i=$((i+1)); done
stat -c %s {tmp_path}/disk/run/run.mcap >{tmp_path}/size_at_fill
dd if=/dev/zero of={tmp_path}/disk/filler bs=4k 2>/dev/null
wait $run; echo $? >{tmp_path}/rc
cp -a {tmp_path}/disk/run {tmp_path}/copy
""")
    (tmp_path / "disk").mkdir()
    subprocess.run(["unshare", "--map-root-user", "--mount", "sh", str(script)], check=True, timeout=120)
    err = (tmp_path / "err.txt").read_text()
    assert (tmp_path / "rc").read_text().strip() == "1", err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"refmrac-run: error: recorder stopped writing the log in {tmp_path}/disk/run: ") and \
        "No space left on device" in err and "refmrac-recover" in err, err
    p = subprocess.run([shutil.which("refmrac-recover"), str(tmp_path / "copy" / "run.mcap"), "-o",
                        str(tmp_path / "fixed.mcap")], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    n = open_log(tmp_path / "fixed.mcap").counts.get(T["u"], 0)
    # what was on the disk when it filled (over 30 kB: the first flushed chunks), over half a second of samples
    assert n > 50, (n, (tmp_path / "size_at_fill").read_text(), p.stdout)


FLUSH_FAILS = """
import errno, json, sys, time
import rclpy
from rclpy.executors import SingleThreadedExecutor
import refmrac_ros.record.mcapio as mcapio

class FullDisk:
    # the log file, whose disk fills once ``full`` is set: every write and flush fails with ENOSPC
    def __init__(self, fh):
        self.fh, self.full = fh, False
    def _check(self):
        if self.full:
            raise OSError(errno.ENOSPC, "No space left on device")
    def write(self, data):
        self._check()
        return self.fh.write(data)
    def flush(self):
        self._check()
        self.fh.flush()
    def __getattr__(self, name):
        return getattr(self.fh, name)

files = []
real_fdopen = mcapio.os.fdopen
mcapio.os.fdopen = lambda *a, **k: files.append(FullDisk(real_fdopen(*a, **k))) or files[-1]
rclpy.init(args=["--ros-args", "-p", "output:=" + sys.argv[1], "-p", "flush_period:=0.2",
                 "-p", "topics:=['/probe']"], domain_id=int(sys.argv[2]))
from diagnostic_msgs.msg import DiagnosticArray
from refmrac_ros.nodes.recorder import RecorderNode
rec = RecorderNode()
seen = []
probe = rclpy.create_node("probe")
probe.create_subscription(DiagnosticArray, "/diagnostics",
                          lambda m: seen.extend(kv.value for st in m.status for kv in st.values if kv.key == "failure"), 10)
ex = SingleThreadedExecutor()
ex.add_node(rec)
ex.add_node(probe)
files[0].full = True          # no message comes: only the flush timer writes
t_end = time.monotonic() + 5.0
while time.monotonic() < t_end and not any(seen):
    ex.spin_once(timeout_sec=0.05)
print(json.dumps({"failure": rec.failure, "seen": [v for v in seen if v]}))
rec.destroy_node()
probe.destroy_node()
rclpy.try_shutdown()
"""


def test_a_full_disk_met_by_the_flush_timer_is_reported_not_a_crash(domain, tmp_path):
    """The disk fills between messages, so the recorder's flush timer is the first to write (a run once lost the
    recorder that way: status 1, its traceback in a log on the full disk).  It stops writing and says why on
    /diagnostics, as when a message's write fails.
    """
    p = subprocess.run([sys.executable, "-c", FLUSH_FAILS, str(tmp_path / "run.mcap"), str(domain)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert "No space left on device" in out["failure"] and "refmrac-recover" in out["failure"], out
    assert out["seen"] and out["seen"][0] == out["failure"], out


def test_a_recorder_stopped_for_22_s_in_sim_mode_still_gives_a_complete_log(figure_runs):
    """Sim mode waits for a stalled recorder: 12,000 samples (more than the writers' 10,000-deep history), a stop
    of 22 s or more (until the follower has paused), longer than Fast DDS's default participant lease (20 s).

    The follower, which paces every node, pauses 5,000 samples ahead of the recorder's count (its
    ``record_window``), so the writers never drop a sample from their history; the orchestrator waits
    at the end. Every published sample is in the log and the run exits 0. (Without the pause the
    writers overwrote about 1,800 samples of each topic. With the default lease the other nodes dropped the
    stopped recorder, and in 2 of 7 runs with a 25 s stop it never matched them again: no sample logged after
    the stop; refmrac-run's profile sets 120 s.) The run is Figure 2's figure run, whose
    numbers the report tests compare with the offline simulator's.
    """
    out, proc = figure_runs["fig2"]
    assert figure_runs.recorder_stop_s >= FIGURE_2_RECORDER_STOP_S > 20.0, figure_runs.recorder_stop_s
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = json.loads((out / "summary.json").read_text())
    counts = open_log(out / "run.mcap").counts
    assert not s["missing"]
    for t in SAMPLE:
        assert counts[t] == s["published"][t] == 12000, (t, counts[t], s["published"][t])
    assert "waiting for the recorder (5000 samples behind)" in (out / "logs" / "follower.log").read_text()
