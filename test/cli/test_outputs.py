"""Output paths in every command that writes: a file, a read-only file system, a planted symlink.

Each is one line naming the option and the path, exit 2, before any work is done, and nothing is
written anywhere else.
"""

import json
import subprocess
import sys

import pytest

from refmrac_ros.cli import run_cli

#: Every command that writes files, with arguments whose output is ``{out}`` (inputs need not exist:
#: the output is checked first).
WRITERS = {
    "refmrac-sim": ("sim", ["config/fig1.yaml", "--duration", "1", "--out", "{out}"], "--out"),
    "refmrac-report": ("report", ["{base}/run.mcap", "--out", "{out}"], "--out"),
    "refmrac-compare": ("compare", ["{base}/a", "{base}/b", "--out", "{out}"], "--out"),
    "refmrac-recover": ("recover", ["{base}/run.mcap", "-o", "{out}/fixed.mcap"], "--output"),
    "refmrac-params": ("params", ["config/fig1.yaml", "-o", "{out}/p.yaml"], "--output"),
    "refmrac-run": ("run", ["config/fig1.yaml", "--duration", "1", "--no-record", "--out", "{out}"], "--out"),
}
ROS = {"refmrac-run"}       # imports rclpy


def _params(name):
    return pytest.param(name, marks=[pytest.mark.ros] if name in ROS else [])


def _argv(name, base, out):
    return [a.format(base=base, out=out) for a in WRITERS[name][1]]


#: Runs writers in-process and prints ``[[prog, rc, stderr], ...]``.
DRIVER = """
import contextlib, importlib, io, json, sys
from refmrac_ros.cli import run_cli
res = []
for prog, mod, argv in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = run_cli(prog, importlib.import_module("refmrac_ros.cli." + mod).main, argv)
    res.append([prog, rc, err.getvalue()])
print(json.dumps(res))
"""


@pytest.mark.parametrize("name", [_params(n) for n in WRITERS])
def test_an_output_that_is_a_file_is_one_line(name, tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("keep me\n")
    module = __import__(f"refmrac_ros.cli.{WRITERS[name][0]}", fromlist=["main"])
    rc = run_cli(name, module.main, _argv(name, tmp_path, target))
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"{name}: error: {WRITERS[name][2]}: ") and f"{target} is a file, not a folder" in err, err
    assert target.read_text() == "keep me\n"


@pytest.mark.parametrize("ros", [False, pytest.param(True, marks=pytest.mark.ros)], ids=["core", "ros"])
def test_an_output_on_a_read_only_file_system_is_one_line_in_every_command(tmp_path, ros):
    """A read-only tmpfs in a mount namespace of the test's own (so root is refused too), as the folder and above it."""
    ro = tmp_path / "ro"
    ro.mkdir()
    names = [n for n in WRITERS if (n in ROS) == ros]
    cases = [(n, WRITERS[n][0], _argv(n, tmp_path, out)) for out in (ro, ro / "new" / "folder") for n in names]
    p = subprocess.run(["unshare", "--map-root-user", "--mount", "sh", "-c",
                        f'mount -t tmpfs -o ro,size=64k tmpfs "{ro}" && exec "$0" -c "$1" "$2"',
                        sys.executable, DRIVER, json.dumps(cases)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    res = json.loads(p.stdout)
    assert len(res) == 2 * len(names)
    whys = [f"{ro} is on a read-only file system"] * len(names) + [f"cannot create {ro / 'new' / 'folder'}"] * len(names)
    for (name, rc, err), why in zip(res, whys, strict=True):
        assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err, (name, err)
        assert err.startswith(f"{name}: error: {WRITERS[name][2]}: ") and why in err, (name, err)
        assert "read-only file system" in err.lower(), (name, err)


def test_planted_symlinks_in_an_output_folder_are_never_written_through(tmp_path, capsys):
    from refmrac_ros.cli.sim import main

    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me\n")
    (out / "summary.json").symlink_to(victim)
    rc = run_cli("refmrac-sim", main, ["config/fig1.yaml", "--duration", "1", "--between", "0", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and f"{out} holds earlier results (summary.json); use --overwrite" in err, err
    rc = run_cli("refmrac-sim", main, ["config/fig1.yaml", "--duration", "0.2", "--between", "0", "--out", str(out),
                                       "--overwrite"])
    assert rc == 0, capsys.readouterr().err
    assert victim.read_text() == "keep me\n" and not (out / "summary.json").is_symlink()
    (tmp_path / "link").symlink_to(out)
    rc = run_cli("refmrac-sim", main, ["config/fig1.yaml", "--duration", "1", "--out", str(tmp_path / "link")])
    assert rc == 2 and "is a symlink; give the folder itself" in capsys.readouterr().err


def test_a_reader_that_goes_away_is_no_traceback():
    """``refmrac-... | head``: every command's wrapper (run_cli) ends quietly with 141 (128 + SIGPIPE)."""
    code = ("import sys\nfrom refmrac_ros.cli import run_cli\n"
            "def main(argv):\n    for _ in range(20000):\n        print('x' * 100)\n    return 0\n"
            "sys.exit(run_cli('refmrac-x', main))")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout.read(10) == b"x" * 10
    p.stdout.close()                               # the reader goes away
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 141 and err == "", err
