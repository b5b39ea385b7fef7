"""Run every shell example of the README and docs as written, with short durations (issue #17).

Usage: ``python test/examples.py [--list] [--only FILE] [--keep DIR]`` (from the repository root, in the
venv). ``test/test_examples.py`` runs it in the suite.

Every ```` ```bash ```` block of ``README.md`` and ``docs/*.md`` runs, in file
order, in one scratch workspace that holds ``config/`` and ``.venv`` of this
checkout (so ``runs/...`` never lands in the checkout): each block as one
``bash -euo pipefail`` script, its background jobs killed when it ends.
```` ```text ```` blocks are synopses and are not run.

What is changed, and only that (``rewrite``):

- durations are a fiftieth: ``refmrac-run``/``refmrac-sim`` get ``--duration``
  of a fiftieth of the one given or of the config's; ``--start-offset`` and
  ``refmrac-compare --after`` likewise (a run lasts at least 2 s past its last
  plant change); nodes started by hand run
  ``SHORT_STEPS`` samples (``-p steps:=``, ``refmrac-params --steps``);
  ``refmrac-sweep`` runs a fiftieth of its runs per grid point (``--runs``);
- ``refmrac-run`` gets ``--no-plots`` (the report's metrics still run);
- ``./scripts/demo`` gets the short duration and an ``--out`` in the workspace.

Not run: ``./scripts/test`` (the suite itself) and ``./scripts/bench`` (the
benchmarks, minutes each, rerun by ``./scripts/bench results``).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCALE = 1.0 / 50.0
SHORT_STEPS = 100
SKIPPED = {"./scripts/test": "the test suite itself", "./scripts/bench": "a benchmark (./scripts/bench results reruns it)"}


@dataclass
class Block:
    """A shell example: where it is, and its lines."""

    file: str
    line: int
    text: str

    @property
    def where(self) -> str:
        return f"{self.file}:{self.line}"


def blocks(root: Path = ROOT) -> list[Block]:
    """Every ```` ```bash ```` block of README.md and docs/*.md, in file order."""
    out = []
    for path in [root / "README.md", *sorted((root / "docs").glob("*.md"))]:
        text = path.read_text()
        for m in re.finditer(r"^```bash\n(.*?)^```", text, re.S | re.M):
            out.append(Block(str(path.relative_to(root)), text[:m.start()].count("\n") + 2, m.group(1)))
    return out


def _config_duration(path: str, cwd: Path) -> tuple[float, float]:
    """The config's duration, and the least a run of it may be shortened to (2 s past its last plant change)."""
    sys.path.insert(0, str(ROOT))
    from refmrac_ros.config import load_config

    cfg = load_config(cwd / path)
    changes = [ch.at for ch in getattr(cfg, "changes", ())]
    return float(cfg.duration), (max(changes) + 2.0 if changes else 0.0)


def _short(x: float) -> str:
    return f"{max(x * SCALE, 0.5):g}"


def _rewrite_command(cmd: str, cwd: Path, ws: Path) -> str:
    """One simple command (no ``;``, ``&``, ``|``) with short durations."""
    words = cmd.split()
    if not words:
        return cmd
    exe = words[0].removeprefix(".venv/bin/")
    tail = " ".join(words[1:])
    tail = re.sub(r"--start-offset (\S+)", lambda m: f"--start-offset {float(m.group(1)) * SCALE:g}", tail)
    if exe in ("refmrac-run", "refmrac-sim", "./scripts/demo"):
        m = re.search(r"--duration (\S+)", tail)
        config = "config/fig1.yaml" if exe == "./scripts/demo" else next(w for w in words[1:] if w.endswith(".yaml"))
        duration, least = _config_duration(config, cwd)
        duration = float(m.group(1)) if m else duration
        tail = re.sub(r"--duration \S+", "", tail) + f" --duration {max(float(_short(duration)), least):g}"
        if exe != "refmrac-sim":
            tail += " --no-plots"
        if exe == "./scripts/demo":
            tail += f" --out {ws}/runs/demo"
    elif exe == "refmrac-compare":
        tail = re.sub(r"--after (\S+)", lambda m: f"--after {float(m.group(1)) * SCALE:g}", tail)
    elif exe == "refmrac-sweep":
        import yaml

        spec = next(w for w in words[1:] if w.endswith(".yaml"))
        runs = int(yaml.safe_load((cwd / spec).read_text()).get("runs", 1))
        tail += f" --runs {max(1, math.ceil(runs * SCALE))} --quiet"
    elif exe == "refmrac-params" and "--steps" in tail:
        tail = re.sub(r"--steps \S+", f"--steps {SHORT_STEPS}", tail)
    elif re.fullmatch(r"refmrac-\S+", exe) and "--ros-args" in tail and "--help" not in tail:
        tail += f" -p steps:={SHORT_STEPS}"
    return f"{words[0]} {tail}".rstrip()


def rewrite(text: str, cwd: Path, ws: Path) -> tuple[str, list[str]]:
    """``text`` with short durations (see the module docstring), and the lines left out with why."""
    out, skipped = [], []
    for line in text.splitlines():
        code = line.split(" #", 1)[0].rstrip() if not line.lstrip().startswith("#") else ""
        skip = next((why for start, why in SKIPPED.items() if code.lstrip().startswith(start)), None)
        if skip:
            skipped.append(f"{code.strip()}: {skip}")
            continue
        # Split on the shell's separators, keeping them; rewrite each simple command.
        parts = re.split(r"(\s*(?:&&|\|\||;|&|\|)\s*|\bdo\b|\bdone\b)", code)
        out.append("".join(p if i % 2 else _rewrite_segment(p, cwd, ws) for i, p in enumerate(parts)))
    return "\n".join(out) + "\n", skipped


def _rewrite_segment(seg: str, cwd: Path, ws: Path) -> str:
    lead = seg[:len(seg) - len(seg.lstrip())]
    body = seg.strip()
    if body.startswith("for ") or not body:
        return seg
    return lead + _rewrite_command(body, cwd, ws)


def workspace(base: Path) -> Path:
    """A scratch folder with this checkout's ``config``, ``scripts`` and ``.venv`` (symlinks): examples write only here."""
    base.mkdir(parents=True, exist_ok=True)
    for name in ("config", ".venv", "scripts"):
        if not (base / name).exists():
            os.symlink(ROOT / name, base / name)
    return base


def run_block(b: Block, ws: Path, env: dict | None = None, timeout: float = 600) -> tuple[int, str, float]:
    """Run one block in ``ws``: ``(exit status, output, seconds)``."""
    script, _ = rewrite(b.text, ws, ws)
    body = ("set -euo pipefail\n"
            "trap 'jobs -p | xargs -r kill 2>/dev/null; wait 2>/dev/null || true' EXIT\n" + script)
    t0 = time.monotonic()
    p = subprocess.run(["bash", "-c", body], cwd=ws, env=env, capture_output=True, text=True, timeout=timeout)
    return p.returncode, f"$ {script}\n{p.stdout}{p.stderr}", time.monotonic() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--list", action="store_true", help="print the blocks as they would run, and stop")
    ap.add_argument("--only", default=None, metavar="FILE", help="only the blocks of FILE (e.g. README.md)")
    ap.add_argument("--keep", type=Path, default=None, metavar="DIR", help="workspace to use and keep")
    args = ap.parse_args(argv)
    chosen = [b for b in blocks() if args.only is None or b.file == args.only]
    ws = workspace(args.keep or Path(tempfile.mkdtemp(prefix="refmrac-examples-")))
    failed = 0
    try:
        for b in chosen:
            script, skipped = rewrite(b.text, ws, ws)
            if args.list:
                print(f"== {b.where}\n{script}" + "".join(f"# not run: {s}\n" for s in skipped))
                continue
            code, out, secs = run_block(b, ws)
            print(f"{'ok  ' if code == 0 else 'FAIL'} {b.where} ({secs:.1f} s)", flush=True)
            if code:
                failed += 1
                print(out[-3000:])
    finally:
        if args.keep is None:
            shutil.rmtree(ws, ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
