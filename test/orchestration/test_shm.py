"""Shared memory that Fast DDS leaves behind when a process dies by a signal (orchestration/shm.py)."""

import contextlib
import fcntl
import os
import signal
import subprocess
import sys
import time

import pytest
from helpers import shm_files_of

from refmrac_ros.orchestration import shm


def _files(d, *names, age_s=60.0):
    old = time.time() - age_s
    for n in names:
        (d / n).write_bytes(b"x")
        os.utime(d / n, (old, old))


def test_the_files_of_dead_owners_go_and_the_others_stay(tmp_path):
    seg, live, young, port = "fastrtps_0123456789abcdef", "fastrtps_fedcba9876543210", "fastrtps_00000000000000aa", "fastrtps_port7411"
    _files(tmp_path, seg, f"{seg}_el", live, f"{live}_el", port, f"{port}_el", f"sem.{port}_mutex", "unrelated_el", "fastrtps_x_el")
    _files(tmp_path, young, f"{young}_el", age_s=0.0)
    fd = os.open(tmp_path / f"{live}_el", os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)      # an owner that is alive holds its lock
    try:
        dead = {p.name for p in shm.dead_owner_files(tmp_path)}
        assert dead == {seg, f"{seg}_el", port, f"{port}_el", f"sem.{port}_mutex"}
        assert shm.remove_dead_owner_files(tmp_path) == 5
    finally:
        os.close(fd)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [live, f"{live}_el", young, f"{young}_el", "unrelated_el", "fastrtps_x_el"])
    assert shm.dead_owner_files(tmp_path / "missing") == [] and shm.remove_dead_owner_files(tmp_path / "missing") == 0


PARTICIPANT = """
import sys, time
import rclpy
from rclpy.context import Context
ctx = Context()
rclpy.init(context=ctx, domain_id=int(sys.argv[1]))
node = rclpy.create_node("shm_probe", context=ctx, start_parameter_services=False)
print("up", flush=True)
time.sleep(600)
"""


@pytest.mark.ros
def test_a_participant_killed_by_a_signal_is_found_and_a_live_one_is_not(monkeypatch):
    from refmrac_ros.orchestration.domains import child_env, lease_domain

    monkeypatch.setattr(shm, "MIN_AGE_S", 0.0)       # the two processes below have just made their files
    lease = lease_domain()
    env = dict(child_env(lease.domain_id), **lease.env())
    procs = []
    own: set[str] = set()
    try:
        for _ in range(2):
            p = subprocess.Popen([sys.executable, "-c", PARTICIPANT, str(lease.domain_id)], stdout=subprocess.PIPE, text=True, env=env)
            procs.append(p)
            assert p.stdout.readline().strip() == "up"
        killed, alive = (shm_files_of(p.pid) for p in procs)
        own |= killed | alive
        assert any(n.endswith("_el") for n in killed), "Fast DDS made no shared memory here"
        procs[0].send_signal(signal.SIGKILL)
        procs[0].wait(10)
        dead = {p.name for p in shm.dead_owner_files()}
        segments = {n for n in killed if n.endswith("_el") and not n.startswith("fastrtps_port")}
        assert segments and segments <= dead                      # the killed participant's segment, found
        assert not (alive & dead)                                 # nothing of the live one
    finally:
        for p in procs:
            with contextlib.suppress(OSError):
                own |= shm_files_of(p.pid)
            p.kill()
            p.wait(10)
        lease.close()
        for f in shm.dead_owner_files():                          # this test's own leftovers only
            if f.name in own:
                f.unlink(missing_ok=True)


def test_faketime_leftovers_of_gone_processes_go(tmp_path):
    from netns import remove_faketime_leftovers

    gone = 2 ** 22 + 12345                                  # above pid_max's default: no such process
    for n in (f"faketime_shm_{gone}", f"sem.faketime_sem_{gone}", f"faketime_shm_{os.getpid()}", "faketime_shm_x"):
        (tmp_path / n).write_bytes(b"x")
    assert remove_faketime_leftovers(str(tmp_path)) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([f"faketime_shm_{os.getpid()}", "faketime_shm_x"])
