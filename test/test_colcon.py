"""colcon build of the package (colcon-core and colcon-ros from PyPI), as a ROS user builds it."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

EXECUTABLES = ["refmrac-leader", "refmrac-follower", "refmrac-controller", "refmrac-run", "refmrac-sim",
               "refmrac-params"]


def test_colcon_build_installs_executables_and_ament_marker(background_job, tmp_path):
    p, ws = background_job              # helpers.colcon_build, started in the background at collection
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
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix), PYTHONPATH=str(site))
    q = subprocess.run([sys.executable, "-c",
                        "from ament_index_python.packages import get_package_prefix as g; print(g('refmrac_ros'))"],
                       capture_output=True, text=True, env=env, cwd=tmp_path)
    assert q.returncode == 0, q.stderr
    assert Path(q.stdout.strip()) == prefix
    r = subprocess.run([str(prefix / "lib" / "refmrac_ros" / "refmrac-sim"), str(prefix / "share/refmrac_ros/config/fig1.yaml"),
                        "--duration", "2", "--out", str(tmp_path / "o")], capture_output=True, text=True, env=env,
                       cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o" / "summary.json").is_file()
    w = subprocess.run([sys.executable, "-c", "import refmrac_ros; print(refmrac_ros.__file__)"],
                       capture_output=True, text=True, env=env, cwd=tmp_path)
    assert Path(w.stdout.strip()).is_relative_to(prefix)  # the installed copy, not the source tree
