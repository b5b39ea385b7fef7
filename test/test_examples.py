"""Every shell example of the README and docs runs as written (short durations), each into its own output.

The runner is ``test/examples.py`` (``python test/examples.py`` runs them by hand).
"""

from __future__ import annotations

import os
import re
import shlex
from collections import Counter

import pytest
from examples import SKIPPED, blocks, rewrite, run_block, workspace
from helpers import ROOT

FILES = sorted({b.file for b in blocks()})


def _commands():
    for b in blocks():
        for line in b.text.splitlines():
            code = line.split(" #", 1)[0].strip()
            if code and not code.startswith("#"):
                for cmd in re.split(r"\s*(?:&&|\|\||;|&|\|)\s*", code):
                    yield b, cmd


def test_the_examples_are_commands_not_synopses():
    """A runnable block holds no ``[optional]`` parts or placeholders: synopses go in ```text blocks."""
    assert len(blocks()) >= 10 and "README.md" in FILES and "docs/interface.md" in FILES
    for b, cmd in _commands():
        assert not re.search(r"\[--|\bLOG\b|\bDIR\b|\.\.\.$", cmd), f"{b.where}: {cmd}"


def test_no_example_writes_where_another_does():
    """Each run, simulation and sweep writes its own folder (a sweep's --resume and --only go back to its own)."""
    outs = []
    for _, cmd in _commands():
        words = shlex.split(cmd)
        exe = words[0].removeprefix(".venv/bin/") if words else ""
        if exe not in ("refmrac-run", "refmrac-sim", "refmrac-sweep") or "--resume" in words or "--only" in words:
            continue
        if "--out" in words:
            outs.append(words[words.index("--out") + 1])
        elif exe == "refmrac-sim":                         # its default: runs/<config name>-sim
            outs.append(f"runs/{os.path.basename(words[1]).removesuffix('.yaml')}-sim")
        # refmrac-run without --out: a new runs/<name>-<date>-<time> each time
    dup = [o for o, n in Counter(outs).items() if n > 1]
    assert not dup and len(outs) >= 15, dup


def test_the_rewrite_only_shortens():
    script, skipped = rewrite("./scripts/test\nrefmrac-run config/damage.yaml --clock sim --out runs/d  # why\n"
                              "refmrac-replay runs/d/run.mcap --start-offset 60 --rate 10\n"
                              "for n in a b; do refmrac-$n --ros-args --params-file p.yaml & done; wait\n",
                              ROOT, ROOT)
    assert skipped == [f"./scripts/test: {SKIPPED['./scripts/test']}"]
    lines = script.splitlines()
    # The damage at 50 s stays in the run: 2 s past it, not a fiftieth of 150 s.
    assert lines[0] == "refmrac-run config/damage.yaml --clock sim --out runs/d --duration 52 --no-plots"
    assert lines[1] == "refmrac-replay runs/d/run.mcap --start-offset 1.2 --rate 10"
    assert lines[2] == ("for n in a b; do refmrac-$n --ros-args --params-file p.yaml -p steps:=100 & done; wait")


#: The files whose examples take longest first, so that the two lanes finish together.
SLOW_FIRST = ("docs/interface.md", "README.md", "docs/sweeps.md", "docs/conditions.md")


@pytest.mark.ros
def test_every_example_runs_as_written(tmp_path):
    """Each file's blocks in order in a workspace of its own, two files at a time (nodes started by hand on
    the block's own domain). Most of an example's time is process start-up and discovery: two lanes share
    the two cores well.
    """
    from concurrent.futures import ThreadPoolExecutor

    from refmrac_ros.orchestration.domains import lease_domain

    def run_file(file: str) -> str:
        ws = workspace(tmp_path / file.replace("/", "_"))
        for b in [b for b in blocks() if b.file == file]:
            # A domain of its own for each block: a node of the block before, still leaving the graph,
            # cannot then count as a second publisher in this one (seen once: "/follower/signals has 2").
            lease = lease_domain()
            try:
                env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
                env.pop("ROS_LOCALHOST_ONLY", None)
                code, out, _ = run_block(b, ws, env, timeout=600)
            finally:
                lease.close()
            if code:
                return f"{b.where} exited {code}\n{out[-4000:]}"
        return ""

    order = [f for f in SLOW_FIRST if f in FILES] + [f for f in FILES if f not in SLOW_FIRST]
    with ThreadPoolExecutor(2) as pool:
        failures = [f for f in pool.map(run_file, order) if f]
    assert not failures, "\n\n".join(failures)
