"""The gates: lint (ruff), types of the core (mypy), and the import layers (import-linter)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(*cmd: str, cwd: Path = ROOT, env: dict | None = None) -> subprocess.CompletedProcess:
    exe = shutil.which(cmd[0], path=str(Path(sys.executable).parent)) or cmd[0]
    return subprocess.run([exe, *cmd[1:]], cwd=cwd, capture_output=True, text=True, timeout=300, env=env)


def test_ruff_is_clean():
    p = _run("ruff", "check", "--no-cache", ".")
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]


def test_mypy_on_the_core_is_clean():
    p = _run("mypy", "--no-incremental")
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]


def test_import_contracts_are_kept():
    p = _run("lint-imports", "--no-cache")
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]
    assert "0 broken" in p.stdout


def test_a_core_module_importing_rclpy_breaks_the_contract(tmp_path):
    """The contract is not vacuous: the same tree with ``import rclpy`` in the core fails it."""
    import os

    shutil.copytree(ROOT / "refmrac_ros", tmp_path / "refmrac_ros", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    lti = tmp_path / "refmrac_ros" / "core" / "lti.py"
    lti.write_text(lti.read_text().replace("import numpy as np\n", "import numpy as np\nimport rclpy  # noqa: F401\n", 1))
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    p = _run("lint-imports", "--no-cache", cwd=tmp_path, env=env)
    assert p.returncode != 0
    assert "refmrac_ros.core.lti -> rclpy" in p.stdout, p.stdout[-3000:]


def test_a_cycle_in_the_core_breaks_the_contract(tmp_path):
    import os

    shutil.copytree(ROOT / "refmrac_ros", tmp_path / "refmrac_ros", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    schemes = tmp_path / "refmrac_ros" / "core" / "schemes.py"
    # A function-local import counts too: schemes -> design -> schemes.
    schemes.write_text(schemes.read_text() + "\n\ndef _late():\n    from refmrac_ros.core import design  # noqa: F401\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    p = _run("lint-imports", "--no-cache", cwd=tmp_path, env=env)
    assert p.returncode != 0 and "cycle" in p.stdout.lower(), p.stdout[-3000:]
