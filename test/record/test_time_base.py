"""Time bases of run logs: sim-time logs, the replay's --time-base and --start-offset, ordering by stamp.

Synthetic logs written with :class:`RunWriter` the way the recorder writes
them (no ROS needed): a sim-mode log's log times are the run's sim time at
receipt, so a leader that runs ahead has stamps later than its log times.
"""

import pytest

from refmrac_ros.cli import run_cli
from refmrac_ros.cli.replay import main as replay_main
from refmrac_ros.cli.replay import time_base_of, time_window
from refmrac_ros.errors import ConfigError
from refmrac_ros.record.mcapio import RECORDING_METADATA, RUN_METADATA, RunWriter, open_log

H = 10_000_000            # 100 Hz, ns
WALL = 1_765_000_000 * 10**9


def sim_log(path, n=300, ahead=50, wall_diag=False):
    """``/leader`` stamped up to ``ahead`` samples ahead of the sim time it is logged at, ``/follower`` and
    ``/clock`` in step, one ``/diagnostics`` (stamped in wall time with ``wall_diag``).
    """
    w = RunWriter(path, compression="none", chunk_size=4096, flush_period=1e9)
    w.add_metadata(RUN_METADATA, {"scenario": "t", "time_base": "sim", "run_id": "r"})
    for t in ("/leader", "/follower", "/clock", "/diagnostics"):
        w.add_channel(t, "std_msgs/msg/String", "", schema_data=b"string data\n")
    lead = 0
    for k in range(n):
        while lead < n and lead <= k + ahead:
            w.add("/leader", k * H, b"L%05d" % lead, lead * H)      # received at sim time k
            lead += 1
        w.add("/follower", k * H, b"F%05d" % k, k * H)
        w.add("/clock", k * H, b"C%05d" % k, k * H)
        if k == n // 2:
            w.add("/diagnostics", k * H, b"D", WALL if wall_diag else k * H)
    w.add_metadata(RECORDING_METADATA, {"time_base": "sim", "wall_spans_ns": '{"/follower": [0, 500000000]}'})
    w.close()
    return path


def test_a_sim_log_knows_its_time_base_spans_and_wall_clock(tmp_path):
    log = open_log(sim_log(tmp_path / "s.mcap"))
    assert log.time_base == "sim"
    assert log.spans["/leader"] == (0, 249 * H, 0, 299 * H)        # logged by sim time 249, stamped to 299
    assert log.spans["/follower"] == (0, 299 * H, 0, 299 * H)
    assert log.wall_span("/follower") == 0.5
    assert log.wall_span("/leader") != log.wall_span("/leader")     # not recorded: nan, never a made-up figure


def test_messages_come_in_stamp_order_across_topics_with_a_bounded_lookahead(tmp_path):
    log = open_log(sim_log(tmp_path / "s.mcap"))
    out = list(log.in_time_order(["/leader", "/follower"], publish=True))
    assert len(out) == 600
    stamps = [t for t, _, _ in out]
    assert stamps == sorted(stamps)
    # Ties keep file order; each topic keeps its own order.
    assert [d for _, t, d in out if t == "/leader"] == [b"L%05d" % k for k in range(300)]
    # By log time the file order is already time order: nothing reordered.
    by_log = [(t, tp) for t, tp, _ in log.in_time_order(["/leader", "/follower"])]
    assert by_log == [(m[1], m[0]) for m in log.messages(["/leader", "/follower"])]


def test_default_time_bases_and_what_a_log_does_not_have(tmp_path):
    log = open_log(sim_log(tmp_path / "s.mcap"))
    assert time_base_of(log, None) == "header" and time_base_of(log, "sim") == "sim"
    with pytest.raises(ConfigError, match="recorded in sim mode.*use sim or header"):
        time_base_of(log, "receive")
    assert time_window(log, ["/leader"], "header", 1.0) == (0, 299 * H)
    with pytest.raises(ConfigError, match=r"--start-offset.*3.5 s is past the end.*header time runs 2.99 s"):
        time_window(log, ["/leader"], "header", 3.5)
    # The leader's log times end earlier than its stamps: the same offset is past the end in sim time.
    with pytest.raises(ConfigError, match="sim time runs 2.49 s"):
        time_window(log, ["/leader"], "sim", 2.6)


def test_header_stamps_of_two_clocks_are_refused(tmp_path):
    log = open_log(sim_log(tmp_path / "s.mcap", wall_diag=True))
    with pytest.raises(ConfigError, match="stamps of /diagnostics are wall-clock times and those of /clock"):
        time_window(log, ["/clock", "/diagnostics"], "header", 0.0)
    assert time_window(log, ["/clock", "/diagnostics"], "sim", 0.0) == (0, 299 * H)


def test_a_receive_time_log_replays_in_receive_or_header_time(tmp_path):
    w = RunWriter(tmp_path / "w.mcap", compression="none")
    w.add_metadata(RUN_METADATA, {"scenario": "t"})           # a log from before time_base existed
    w.add_channel("/a", "std_msgs/msg/String", "", schema_data=b"string data\n")
    for k in range(10):
        w.add("/a", WALL + k * H + 3000, b"a", WALL + k * H)
    w.close()
    log = open_log(tmp_path / "w.mcap")
    assert log.time_base == "receive" and time_base_of(log, None) == "receive"
    with pytest.raises(ConfigError, match="recorded in wall time.*use receive or header"):
        time_base_of(log, "sim")
    assert time_window(log, ["/a"], "receive", 0.05) == (WALL + 3000, WALL + 9 * H + 3000)
    assert log.wall_span("/a") == 0.09


@pytest.mark.parametrize("args, says", [
    (["--start-offset", "4"], "--start-offset: 4 s is past the end"),
    (["--time-base", "receive"], "--time-base: receive:"),
])
def test_replay_refuses_with_one_line_before_touching_ros(tmp_path, capsys, args, says):
    path = sim_log(tmp_path / "s.mcap")
    rc = run_cli("refmrac-replay", replay_main, [str(path), *args])
    err = capsys.readouterr().err
    assert rc == 2 and says in err and err.count("\n") == 1, err
