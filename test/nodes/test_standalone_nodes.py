"""Nodes started by hand (issue #17): with ``steps`` set, each prints a start and a finish line and exits 0."""

from __future__ import annotations

import os
import subprocess

import pytest
from helpers import ROOT

pytestmark = pytest.mark.ros


def test_a_hand_started_trio_with_steps_exits_by_itself(domain, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_LOCALHOST_ONLY", None)
    args = ["--ros-args", "--params-file", str(ROOT / "config/fig1.params.yaml"), "-p", "steps:=200"]
    procs = {exe: subprocess.Popen([exe, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for exe in ("refmrac-leader", "refmrac-follower", "refmrac-controller")}
    try:
        outs = {exe: p.communicate(timeout=120) for exe, p in procs.items()}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
    for exe, (out, err) in outs.items():
        assert procs[exe].returncode == 0, (exe, err[-2000:])
        name = exe.removeprefix("refmrac-")
        assert f"{name}: started: wall clock at 100 Hz, 200 samples; publishes " in out, out
        assert f"{name}: finished: 200 samples in " in out, out
