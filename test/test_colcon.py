"""colcon build of the package (colcon-core and colcon-ros from PyPI), as a ROS user builds it."""

import os
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

EXECUTABLES = ["refmrac-leader", "refmrac-follower", "refmrac-controller", "refmrac-run", "refmrac-sim",
               "refmrac-params", "refmrac-container"]


def test_colcon_build_installs_executables_and_ament_marker(background_job):
    runs, ws = background_job           # helpers.colcon_build, started in the background at collection
    p = runs["build"]
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    prefix = ws / "install" / "refmrac_ros"
    for exe in EXECUTABLES:
        path = prefix / "lib" / "refmrac_ros" / exe
        assert path.is_file() and os.access(path, os.X_OK), exe
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "refmrac_ros").is_file()
    assert (prefix / "share" / "refmrac_ros" / "package.xml").is_file()
    assert (prefix / "share" / "refmrac_ros" / "config" / "fig1.yaml").is_file()
    # What `ros2 run refmrac_ros refmrac-sim` does: find the package prefix in the
    # ament index, then run <prefix>/lib/refmrac_ros/<executable>.
    q = runs["prefix"]
    assert q.returncode == 0, q.stderr
    assert Path(q.stdout.strip()) == prefix
    r = runs["sim"]
    assert r.returncode == 0, r.stderr
    assert (ws / "o" / "summary.json").is_file()
    w = runs["module"]
    assert Path(w.stdout.strip()).is_relative_to(prefix)  # the installed copy, not the source tree
