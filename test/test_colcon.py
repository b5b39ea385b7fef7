"""colcon build of the package (colcon-core and colcon-ros from PyPI), as a ROS user builds it."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

EXECUTABLES = ["refmrac-leader", "refmrac-follower", "refmrac-controller", "refmrac-run", "refmrac-sim",
               "refmrac-params"]


def test_colcon_build_installs_executables_and_ament_marker(tmp_path):
    src = tmp_path / "ws" / "src" / "refmrac_ros"
    files = subprocess.run(["git", "ls-files"], capture_output=True, text=True, check=True).stdout.split()
    if not files:  # not a git checkout: copy the package parts
        files = [str(p) for p in Path(".").rglob("*") if p.is_file() and ".venv" not in p.parts]
    for f in files:
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, src / f)
    colcon = Path(sys.executable).parent / "colcon"
    ws = tmp_path / "ws"
    p = subprocess.run([str(colcon), "build", "--base-paths", "src"], cwd=ws, capture_output=True, text=True,
                       timeout=600)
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
