"""The hostile-input corpus: malformed scenario configs and node parameters.

Each config under test/corpus/configs/ says on its first line which field
the error must name and why; each must give a one-line error, exit status
2, no traceback, and start nothing.
"""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros  # needs rclpy (and most start ROS processes)

CONFIGS = sorted(Path("test/corpus/configs").glob("*.yaml"))
PWNED = Path("/tmp/refmrac-pwned")


def expectation(path: Path) -> tuple[str, str]:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect: "), path
    field, reason = (s.strip() for s in first[len("# expect: "):].split("|"))
    return field, reason


def test_corpus_is_large_enough_and_its_size_is_the_documented_one():
    import re

    assert len(CONFIGS) >= 30
    doc = (Path(__file__).parent.parent / "docs" / "reliability.md").read_text()
    assert re.search(r"malformed scenario configs \(`test/corpus/configs/`\) \| (\d+) \|", doc)[1] == str(len(CONFIGS))
    assert re.search(r"malformed node parameters and `--ros-args` \| (\d+) \|", doc)[1] == str(len(PARAM_CASES))


def check_rejection(rc, stdout, stderr, path, out):
    field, reason = expectation(path)
    assert rc == 2, (rc, stderr)
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    line = lines[0]
    assert "Traceback" not in stderr
    assert line.startswith("refmrac-run: error: "), line
    assert f"error: {field}" in line or f"/{field}:" in line, line
    assert reason in line, line
    assert not out.exists()            # nothing started, nothing written
    assert not PWNED.exists()          # nothing evaluated
    assert stdout == ""


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_malformed_config_is_rejected_with_one_line(path, tmp_path, capsys):
    # In-process through the same entry point as the console script (run_cli + main);
    # the subprocess test below checks the installed executable end to end.
    from refmrac_ros.cli import run_cli
    from refmrac_ros.cli.run import main

    out = tmp_path / "run"
    PWNED.unlink(missing_ok=True)
    rc = run_cli("refmrac-run", main, [str(path), "--out", str(out)])
    got = capsys.readouterr()
    check_rejection(rc, got.out, got.err, path, out)


@pytest.mark.parametrize("name", ["yaml_python_tag", "reference_code_injection", "rate_zero", "change_flips_sign"])
def test_malformed_config_is_rejected_by_the_executable(name, tmp_path):
    path = Path(f"test/corpus/configs/{name}.yaml")
    out = tmp_path / "run"
    PWNED.unlink(missing_ok=True)
    p = subprocess.run([shutil.which("refmrac-run"), str(path), "--out", str(out)], capture_output=True, text=True,
                       timeout=120)
    check_rejection(p.returncode, p.stdout, p.stderr, path, out)


PARAM_CASES = [
    ("refmrac-controller", ["-p", "scheme:=pid"], "scheme", "must be one of"),
    ("refmrac-controller", ["-p", "rate:=-5.0"], "rate", "positive"),
    ("refmrac-controller", ["-p", "Gamma:=[-1.0]"], "Gamma", "positive"),
    ("refmrac-controller", ["-p", "Gamma:=[1.0, 2.0]"], "Gamma", "n_theta"),
    ("refmrac-controller", ["-p", "theta0:=[1.0]"], "theta0", "n_theta"),
    ("refmrac-controller", ["-p", "sign_kp:=0"], "sign_kp", "-1 or +1"),
    ("refmrac-controller", ["-p", "gamma:=0.0"], "gamma", "positive"),
    ("refmrac-controller", ["-p", "P_m:=[1.0, -2.0, 1.0]"], "P_m", "stable"),
    ("refmrac-controller", ["-p", "rho0:=0.5"], "rho0", "sign of k_p"),
    ("refmrac-controller", ["-p", "hold:=cubic"], "hold", "must be one of"),
    ("refmrac-controller", ["-p", "safe_mode:=panic"], "safe_mode", "hold or value"),
    ("refmrac-controller", ["-p", "stale_periods:=-1.0"], "stale_periods", "positive"),
    ("refmrac-controller", ["-p", "n:=0"], "n", "integer from 1 to 20"),
    ("refmrac-controller", ["-p", "rate:=0.0"], "rate", "positive"),
    ("refmrac-controller", ["-p", "rt_priority:=200"], "rt_priority", "0 to 99"),
    ("refmrac-leader", ["-p", "reference:=__import__('os').system('touch /tmp/refmrac-pwned')"], "reference",
     "must be a number or a mapping"),
    ("refmrac-leader", ["-p", 'reference:="{sine: {amplitude: 1}}"'], "reference.sine.frequency", "missing"),
    ("refmrac-leader", ["-p", 'reference:="{sine: [1, 2"'], "reference", "not valid YAML"),
    ("refmrac-leader", ["-p", 'reference:="{a: &a [1,1,1,1], b: [*a,*a,*a,*a]}"'], "reference", "anchors"),
    ("refmrac-follower", ["-p", 'changes:="[{at: 1.0, at: 2.0}]"'], "changes", "duplicate key"),
    ("refmrac-controller", ["-p", "leader_ns:=5"], "leader_ns", "must be"),
    ("refmrac-leader", ["-p", "k_1m:=[0.0, 0.0, 0.0, -1000.0]"], "k_1m", "not stable"),
    ("refmrac-leader", ["-p", "window:=0"], "window", "integer from 1"),
    ("refmrac-leader", ["-p", "A:=[1.0, 2.0, 3.0]"], "A", "n*n"),
    ("refmrac-follower", ["-p", "x0:=[0.0]"], "x0", "entries"),
    ("refmrac-follower", ["-p", "b:=[.nan, 0.0, 0.0, 0.0]"], "b", "finite"),
    ("refmrac-follower", ["-p", "clock:=moon"], "clock", "must be one of"),
    ("refmrac-follower", ["-p", "clock_every:=0"], "clock_every", "integer from 1"),
    ("refmrac-follower", ["-p", "steps:=-3"], "steps", "non-negative"),
    ("refmrac-follower", ["-p", "clock:=sim", "-p", "record_window:=20000"], "record_window", "integer from 0 to 5000"),
    ("refmrac-controller", ["-p", "sigma0:=0.1"], "M0", "switching sigma needs"),
    ("refmrac-controller", ["-p", "dead_zone:=-1.0"], "dead_zone", "at least 0"),
    ("refmrac-controller", ["-p", "theta_max:=1.0"], "theta_max", "outside the projection ball"),
    ("refmrac-controller", ["-p", "adaptive:=maybe"], "adaptive", "must be a bool"),
    ("refmrac-controller", ["-p", "scheme:=of_mrac"], "diff_tau", "positive"),
    ("refmrac-follower", ["-p", "noise_std:=-0.1"], "noise_std", "at least 0"),
    ("refmrac-follower", ["-p", "noise_seed:=-4"], "noise_seed", "integer from 0"),
    ("refmrac-follower", ["-p", 'input_disturbance:="{noise: {std: 1}}"'], "input_disturbance.noise.bandwidth",
     "missing"),
    ("refmrac-follower", ["-p", 'changes:="[{at: 1.0, b_scale: 0.0}]"'], "changes[0].b_scale", "must not be zero"),
    ("refmrac-leader", ["-p", "noise_std:=.inf"], "noise_std", "finite"),
    ("refmrac-recorder", ["-p", "compression:=rar"], "compression", "must be one of"),
    ("refmrac-recorder", ["-p", "metadata:=[1, 2]"], "metadata", "JSON object"),
    # Formations (issue #14): whom a controller tracks, its wall phase, the clocks the leader paces on.
    ("refmrac-controller", ["-p", "leader_kind:=predecessor"], "leader_kind", "must be one of leader, follower"),
    ("refmrac-controller", ["-p", "phase:=1.5"], "phase", "at most 0.999"),
    ("refmrac-leader", ["-p", "clock:=sim", "-p", "pace_topics:=['/f1/clock', 'f2 clock']"], "pace_topics[1]",
     "absolute topic name"),
    ("refmrac-leader", ["-p", "clock:=sim", "-p", "pace_topics:=['/f1/clock', '/f1/clock']"], "pace_topics",
     "names a topic twice"),
    ("refmrac-follower", ["-p", "clock:=sim", "-p", "clock_topic:=clock"], "clock_topic", "absolute topic name"),
    # Partial-state schemes (issue #16): the sizes and the sensors of y_0 and y_m0.
    ("refmrac-controller", ["-p", "n_0:=2"], "n_0", "of_ym has no measured signals y_0"),
    ("refmrac-controller", ["-p", "scheme:=ps_ym", "-p", "n_0:=4"], "n_0", "1 <= n_0 < 4"),
    ("refmrac-follower", ["-p", "n_0:=2", "-p", "C_0:=[0.0, 0.0, 1.0, 0.0]"], "C_0", "must have 8 entries"),
    ("refmrac-follower", ["-p", "n_0:=2", "-p", "C_0:=[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0, 0.0]"], "C_0", "rank 1"),
    ("refmrac-leader", ["-p", "n_m0:=1", "-p", "C_m0:=[.nan, 0.0, 0.0, 1.0]"], "C_m0", "finite"),
]


NODES = {"refmrac-leader": "leader", "refmrac-follower": "follower", "refmrac-controller": "controller",
         "refmrac-recorder": "recorder"}


class Accepted(Exception):
    """A node was built from parameters that should have been refused."""


def _argv(exe, args, tmp):
    extra = ["-p", f"output:={tmp / 'r.mcap'}"] if exe == "refmrac-recorder" else []
    return ["--ros-args", "--params-file", "config/fig1.params.yaml", *extra, *args]


def check_param_rejection(rc, err, field, reason):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1, err
    assert "Traceback" not in err
    assert f"parameter {field}:" in lines[0] and reason in lines[0], lines[0]
    assert not PWNED.exists()


@pytest.mark.parametrize("i", range(len(PARAM_CASES)),
                         ids=[f"{exe}-{field}-{reason}" for exe, _, field, reason in PARAM_CASES])
def test_malformed_parameter_is_rejected_with_one_line(i, domain, tmp_path, capfd, monkeypatch):
    """In-process through the node's own entry (``run_node`` with the node class), as the console script runs it.

    rcl parses the same ``--ros-args``; the node is built in this process, on the test's domain.
    The executables themselves are checked below, one case per node.
    """
    import importlib

    from refmrac_ros.ros.base import run_node

    exe, args, field, reason = PARAM_CASES[i]
    node_class = getattr(importlib.import_module(f"refmrac_ros.nodes.{NODES[exe]}"), f"{NODES[exe].title()}Node")

    def make():
        node = node_class()
        node.destroy_node()
        raise Accepted(f"{exe} accepted {args}")     # never spin: the case must be refused

    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    PWNED.unlink(missing_ok=True)
    rc = run_node(exe, make, [exe, *_argv(exe, args, tmp_path)])
    check_param_rejection(rc, capfd.readouterr().err, field, reason)


#: One case of each node, run as the installed executable (four at a time).
EXECUTABLE_CASES = [next(i for i, c in enumerate(PARAM_CASES) if c[0] == exe) for exe in NODES]


def test_malformed_parameters_are_rejected_by_the_executables(domain, tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))

    def one(i):
        exe, args, _, _ = PARAM_CASES[i]
        return subprocess.run([shutil.which(exe), *_argv(exe, args, tmp_path)], capture_output=True,
                              text=True, timeout=120, env=env)

    PWNED.unlink(missing_ok=True)
    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(one, EXECUTABLE_CASES))
    for i, p in zip(EXECUTABLE_CASES, results, strict=True):
        check_param_rejection(p.returncode, p.stderr, *PARAM_CASES[i][2:])


def test_unparsable_ros_arguments_are_one_line(domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    p = subprocess.run([shutil.which("refmrac-leader"), "--ros-args", "-p", "reference:={sine: {amplitude: 1}}"],
                       capture_output=True, text=True, timeout=60, env=env)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert "refmrac-leader: error: invalid ROS arguments" in p.stderr
