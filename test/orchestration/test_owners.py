"""Naming the process behind a Fast DDS endpoint (refmrac_ros/orchestration/owners.py)."""

from __future__ import annotations

import os
import subprocess
import sys

from refmrac_ros.orchestration.owners import _shortened, describe_owner, gid_host_pid16, processes_with_pid16


def _gid(pid: int, host: bytes = b"\x78\xfd", vendor: bytes = b"\x01\x0f") -> bytes:
    # as measured: 01 0f | host (2) | pid mod 65536, little endian (2) | random (2) | participant (4) | entity (4)
    return vendor + host + (pid & 0xFFFF).to_bytes(2, "little") + b"\x7d\xea" + bytes(4) + b"\x00\x00\x13\x03"


def test_the_prefix_gives_the_host_and_the_low_bits_of_the_process_id():
    assert gid_host_pid16(bytes.fromhex("010f78fd1d1f7dea0000000000001303")) == (b"\x78\xfd", 7965)
    assert gid_host_pid16(_gid(70_000)) == (b"\x78\xfd", 70_000 - 65_536)
    assert gid_host_pid16(_gid(5, vendor=b"\x01\x10")) is None           # another vendor's GUID says nothing
    assert gid_host_pid16(b"\x01\x0f") is None


def test_a_live_process_is_named_with_its_command_line_and_an_ended_one_said_so():
    p = subprocess.Popen([sys.executable, "-c", "import time; print('up', flush=True); time.sleep(30)",
                          "marker-of-this-test"], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "up"      # past its exec: /proc has its command line
        assert any(pid == p.pid for pid, _ in processes_with_pid16(p.pid & 0xFFFF))
        text = describe_owner(_gid(p.pid), b"\x78\xfd")
        assert f"pid {p.pid}: " in text and "marker-of-this-test" in text, text
        assert describe_owner(_gid(p.pid), b"\x00\x01") == " (another host)"
    finally:
        p.kill()
        p.wait()
        p.stdout.close()
    assert f"pid {p.pid}: " not in describe_owner(_gid(p.pid), b"\x78\xfd")
    free = next(c for c in range(65_535, 0, -1) if not processes_with_pid16(c))
    assert describe_owner(_gid(free), b"\x78\xfd") == f" (a process that has ended, pid {free} modulo 65536)"
    assert describe_owner(b"\x00" * 16, None) == ""
    assert f"pid {os.getpid()}: " in describe_owner(_gid(os.getpid()), None)


def test_a_long_command_line_keeps_its_start_and_its_end():
    cmd = "/venv/bin/python -m refmrac_ros.nodes.controller --ros-args --params-file /tmp/some/run/params.yaml"
    assert _shortened(cmd, 200) == cmd
    short = _shortened(cmd, 60)
    assert len(short) == 60 and short.startswith("/venv/bin/python") and short.endswith("run/params.yaml"), short
