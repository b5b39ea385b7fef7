"""refmrac-replay: recorded topics back on the bus, in order and spacing, and a controller run on them."""

import os
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest
import yaml
from helpers import FIGURE_RUN_S, refmrac_run

from refmrac_ros.record.mcapio import open_log
from refmrac_ros.ros.cdr import decode_joint_state
from refmrac_ros.ros.testing import Probe
from refmrac_ros.ros.topics import sample_topics

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

T = sample_topics()
SAMPLE = [T["leader"], T["follower"], T["u"], T["diagnostics"]]


def record(args):
    """A recorded run on a domain of its own."""
    return refmrac_run(args, timeout=300)


def test_replay_reproduces_recorded_sequence_and_spacing(domain, tmp_path):
    rec = tmp_path / "wall"
    record(["config/fig2.yaml", "--clock", "wall", "--duration", "2", "--out", str(rec)])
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
    assert len(got) == len(want) == 200
    assert [g[3] for g in got] == [w[1][2] for w in want]          # y_m, u_m, x_m values exactly
    assert [g[1] for g in got] == [w[1][0] for w in want]          # stamps as recorded
    # Pacing is wall time, so only what a loaded machine cannot break is asserted here: the typical
    # spacing matches the recording and the replay takes as long as the recording.  (Under load the
    # 90th percentile of the spacing error went from below 2 ms to 2.3 ms.)
    spacing_err = np.abs(np.diff([g[0] for g in got]) - np.diff([w[0] for w in want])) / 1e6
    assert np.percentile(spacing_err, 50) < 1.0, np.percentile(spacing_err, [50, 90, 99])
    span_got, span_want = (got[-1][0] - got[0][0]) / 1e9, (want[-1][0] - want[0][0]) / 1e9
    assert abs(span_got - span_want) < 0.1 * span_want, (span_got, span_want)


def test_controller_runs_against_replayed_topics(domain, tmp_path, figure_runs):
    """A controller node alone, fed the leader's and follower's samples of a log, gives the log's u bit for bit.

    The log is Figure 1's figure run (30 s, sim mode), replayed in its sim time at 14x (as fast as it ran).
    """
    from refmrac_ros.cli.params import render

    rec = figure_runs["fig1"][0]
    steps = round(FIGURE_RUN_S["fig1"] * 100)
    log = open_log(rec / "run.mcap")
    recorded_u = [decode_joint_state(d)[2][0] for _, _, _, d in log.messages([T["u"]])]
    params = yaml.safe_load(render("config/fig1.yaml", "sim"))
    # The log's samples carry its run's id: a node driven by them takes that id (else they are foreign).
    run_id = log.metadata["refmrac_run"]["run_id"]
    params["controller"]["ros__parameters"].update(steps=steps, use_sim_time=False, run_id=run_id)
    pf = tmp_path / "ctrl.yaml"
    pf.write_text(yaml.safe_dump(params))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    probe = Probe(domain, [T["u"]])
    ctrl = subprocess.Popen([shutil.which("refmrac-controller"), "--ros-args", "--params-file", str(pf)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        p = subprocess.run([shutil.which("refmrac-replay"), str(rec / "run.mcap"), "--topics", T["leader"],
                            T["follower"], "--wait-subscribers", "1", "--delay", "1.0", "--rate", "14"],
                           capture_output=True, text=True, timeout=120, env=env)
        assert p.returncode == 0, p.stderr
        deadline = time.time() + 60
        while time.time() < deadline and len(probe._raw[T["u"]]) < steps:
            time.sleep(0.1)
        got = [s[3][0] for s in probe.samples[T["u"]]]
    finally:
        ctrl.send_signal(signal.SIGINT)
        out, _ = ctrl.communicate(timeout=20)
        probe.close()
    assert got == recorded_u, out[-2000:]  # the same controller on the same inputs: the same u, bit for bit


def test_a_sim_mode_log_replays_in_sim_time_from_an_offset(domain, figure_runs):
    """``--start-offset 10`` of a sim-mode log republishes every sample from t = 10 s on and none before,
    with ``/clock`` in the log's sim time (not wall epoch time).
    """
    from rosgraph_msgs.msg import Clock

    path = figure_runs["fig1"][0] / "run.mcap"
    log = open_log(path)
    assert log.time_base == "sim" and log.metadata["refmrac_run"]["time_base"] == "sim"
    want = {t: [s for s in (decode_joint_state(d)[0] for _, _, _, d in log.messages([t])) if s >= 10e9]
            for t in (T["leader"], T["follower"])}
    end = max(max(w) for w in want.values())
    probe = Probe(domain, list(want), types={"/clock": Clock})
    try:
        p = subprocess.run([shutil.which("refmrac-replay"), str(path), "--start-offset", "10", "--clock", "50",
                            "--rate", "4", "--topics", *want, "--wait-subscribers", "1"],
                           capture_output=True, text=True, timeout=120, env=dict(os.environ, ROS_DOMAIN_ID=str(domain)))
        time.sleep(0.3)
        got = probe.samples
        ticks = [int.from_bytes(d[4:8], "little") * 10**9 + int.from_bytes(d[8:12], "little")
                 for _, d in probe.raw["/clock"]]
    finally:
        probe.close()
    assert p.returncode == 0 and "(header time, from 10 s)" in p.stdout, p.stdout + p.stderr
    for t, stamps in want.items():
        assert len(stamps) == 2000 and [g[1] for g in got[t]] == stamps, t     # t = 10 s to the end, in order
    assert len(ticks) > 100 and ticks == sorted(ticks), ticks[:5]
    assert 10e9 <= ticks[0] < 11e9 and ticks[-1] <= end + 0.2e9, (ticks[0], ticks[-1], end)


def test_replay_of_another_tools_mcap_is_one_line(tmp_path):
    """It crashed with "not enough values to unpack" on a channel whose type is not pkg/msg/Type."""
    import shutil
    import subprocess

    from mcap.writer import Writer

    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("s", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        w.add_message(cid, log_time=1, data=b"{}", publish_time=1)
        w.finish()
    p = subprocess.run([shutil.which("refmrac-replay"), str(path)], capture_output=True, text=True, timeout=60)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1 and "not a refmrac log" in lines[0], p.stderr
