"""Run logs: recovery that never loses the input, CRC-checked reading, non-MCAP and foreign files, no symlinks."""

import os
import random

import pytest

from refmrac_ros.cli import run_cli
from refmrac_ros.cli.recover import main as recover_main
from refmrac_ros.errors import ConfigError, OutputError
from refmrac_ros.record.mcapio import (
    RUN_METADATA,
    IncompleteLogError,
    LogError,
    RunWriter,
    open_log,
    recover,
    require_run_log,
    scan,
)

TOPIC = "/t"


def write_log(path, n=400, run_meta=True, chunk_size=512):
    """A small log: ``n`` messages on one channel, many chunks."""
    w = RunWriter(path, compression="none", chunk_size=chunk_size, flush_period=1e9)
    w.add_channel(TOPIC, "std_msgs/msg/String", "", schema_data=b"string data\n")
    if run_meta:
        w.add_metadata(RUN_METADATA, {"scenario": "t"})
    for k in range(n):
        w.add(TOPIC, 1000 + k, f"message {k:05d}".encode() * 3, 1000 + k)
    w.close()
    return path


def test_a_complete_log_reads_with_its_counts(tmp_path):
    log = open_log(write_log(tmp_path / "a.mcap"))
    assert log.complete and log.counts == {TOPIC: 400} and RUN_METADATA in log.metadata
    assert [m[1] for m in log.messages()] == list(range(1000, 1400))


@pytest.mark.parametrize("how", ["same path", "symlink", "hard link"])
def test_recover_over_its_own_input_keeps_it_byte_for_byte(tmp_path, capsys, how):
    src = write_log(tmp_path / "run.mcap")
    before = src.read_bytes()
    dst = {"same path": src, "symlink": tmp_path / "link.mcap", "hard link": tmp_path / "hard.mcap"}[how]
    if how == "symlink":
        os.symlink(src, dst)
    elif how == "hard link":
        os.link(src, dst)
    rc = run_cli("refmrac-recover", recover_main, [str(src), "-o", str(dst)])
    err = capsys.readouterr().err
    assert rc == 2 and "is the input log" in err and err.count("\n") == 1, err
    assert src.read_bytes() == before


def test_recover_refuses_an_existing_output_and_leaves_no_part_file(tmp_path):
    src = write_log(tmp_path / "run.mcap")
    other = tmp_path / "other.mcap"
    other.write_bytes(b"keep me")
    with pytest.raises(ConfigError, match="exists"):
        recover(src, other)
    assert other.read_bytes() == b"keep me"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


def flip_a_bit_in_a_chunk(path):
    data = bytearray(path.read_bytes())
    i = data.index(b"message 00200")        # inside a chunk (compression none), not in a length field
    data[i + 3] ^= 0x01
    path.write_bytes(bytes(data))


def test_a_flipped_bit_is_reported_with_its_offset_and_recover_salvages_the_rest(tmp_path, capsys):
    src = write_log(tmp_path / "run.mcap")
    flip_a_bit_in_a_chunk(src)
    with pytest.raises(LogError, match=r"corrupt: CRC mismatch in the record at byte \d+") as exc:
        open_log(src)
    assert "refmrac-recover" in str(exc.value)
    rc = run_cli("refmrac-recover", recover_main, [str(src), "-o", str(tmp_path / "fixed.mcap")])
    out = capsys.readouterr().out
    assert rc == 0 and "was damaged: dropped" in out and "CRC mismatch" in out, out
    fixed = open_log(tmp_path / "fixed.mcap")
    n = fixed.counts[TOPIC]
    assert 300 < n < 400                                     # one chunk lost, every other one kept
    kept = [m[1] - 1000 for m in fixed.messages()]
    assert 200 not in kept and kept[:100] == list(range(100)) and kept[-1] == 399


def test_random_bytes_are_not_mistaken_for_a_killed_recorder(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(random.Random(1).randbytes(5000))
    for call in (lambda: open_log(junk), lambda: open_log(junk, allow_incomplete=True),
                 lambda: recover(junk, tmp_path / "out.mcap")):
        with pytest.raises(LogError, match="not an MCAP file"):
            call()
    assert not (tmp_path / "out.mcap").exists()


def test_a_truncated_log_says_how_to_recover_and_recovers(tmp_path):
    src = write_log(tmp_path / "run.mcap")
    data = src.read_bytes()
    src.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(IncompleteLogError, match="refmrac-recover"):
        open_log(src)
    assert scan(src).end == "truncated"
    log, sc = recover(src, tmp_path / "fixed.mcap")
    assert not log.complete and not sc.dropped
    assert 100 < open_log(tmp_path / "fixed.mcap").counts[TOPIC] < 400


def test_a_foreign_mcap_is_named_as_such(tmp_path):
    log = open_log(write_log(tmp_path / "foreign.mcap", run_meta=False))
    with pytest.raises(LogError, match="not a refmrac log: no 'refmrac_run' metadata"):
        require_run_log(log)


def test_the_writer_never_writes_through_a_symlink_or_over_a_file(tmp_path):
    target = tmp_path / "victim"
    target.write_bytes(b"precious")
    os.symlink(target, tmp_path / "run.mcap")
    with pytest.raises(OutputError, match="symlink"):
        RunWriter(tmp_path / "run.mcap")
    with pytest.raises(OutputError, match="exists already"):
        RunWriter(target)
    assert target.read_bytes() == b"precious"


def test_the_report_on_a_foreign_or_damaged_log_is_one_line(tmp_path, capsys):
    from refmrac_ros.cli.report import main as report_main

    foreign = write_log(tmp_path / "foreign.mcap", run_meta=False)
    assert run_cli("refmrac-report", report_main, [str(foreign)]) == 2
    assert "not a refmrac log" in capsys.readouterr().err
    damaged = write_log(tmp_path / "damaged.mcap")
    flip_a_bit_in_a_chunk(damaged)
    assert run_cli("refmrac-report", report_main, [str(damaged)]) == 2
    err = capsys.readouterr().err
    assert "CRC mismatch" in err and err.count("\n") == 1 and "Traceback" not in err


def test_a_full_disk_is_one_line_naming_the_file_and_leaves_a_recoverable_log(tmp_path):
    """ENOSPC mid-run: the writer says which file and that it is recoverable; what reached the disk is."""
    import errno

    path = tmp_path / "run.mcap"
    w = RunWriter(path, compression="none", chunk_size=512, flush_period=1e9)
    w.add_channel(TOPIC, "std_msgs/msg/String", "", schema_data=b"string data\n")
    w.add_metadata(RUN_METADATA, {"scenario": "t"})
    for k in range(100):
        w.add(TOPIC, 1000 + k, f"message {k:05d}".encode() * 3, 1000 + k)
    real_write = w._fh.write

    def full(data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    w._fh.write = full
    with pytest.raises(OutputError, match=r"run.mcap: cannot write \(No space left on device\).*refmrac-recover"):
        for k in range(100, 400):
            w.add(TOPIC, 1000 + k, f"message {k:05d}".encode() * 3, 1000 + k)
    with pytest.raises(OutputError):
        w.close()
    w._fh.write = real_write
    log, _ = recover(path, tmp_path / "fixed.mcap")
    assert 50 < open_log(tmp_path / "fixed.mcap").counts[TOPIC] <= 100 and not log.complete


def test_a_stop_signal_waits_for_the_record_being_written(tmp_path, monkeypatch):
    """SIGINT half-way through a chunk (inside mcap's compression of it) is held until the chunk is
    written, then raised: without that the chunk's data was lost while its index was kept.
    """
    import signal

    import mcap.writer

    from refmrac_ros.record import mcapio

    w = RunWriter(tmp_path / "s.mcap", compression="zstd", chunk_size=1 << 20, flush_period=1e9)
    w.add_channel(TOPIC, "std_msgs/msg/String", "", schema_data=b"string data\n")
    for k in range(50):
        w.add(TOPIC, k, b"m%03d" % k, k)
    real = mcap.writer.zstandard.compress

    def compress_interrupted(data, *a, **kw):
        mcapio._HeldInterrupts.handler(signal.SIGINT, None)     # the signal lands inside the chunk's write
        return real(data, *a, **kw)

    monkeypatch.setattr(mcap.writer.zstandard, "compress", compress_interrupted)
    w.flush_period = 0.0
    with pytest.raises(KeyboardInterrupt):
        w.maybe_flush()                                         # raised only once the chunk is out
    monkeypatch.setattr(mcap.writer.zstandard, "compress", real)
    w.close()
    log = open_log(tmp_path / "s.mcap")
    assert log.complete and log.counts == {TOPIC: 50}
