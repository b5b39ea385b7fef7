"""``refmrac-sweep``: Monte Carlo and parameter studies over many offline runs, on a local pool or a Dask cluster.

    refmrac-sweep config/sweeps/gains.yaml --workers 2 --out runs/gains
    refmrac-sweep config/sweeps/gains.yaml --scheduler tcp://127.0.0.1:8786
    refmrac-sweep config/sweeps/gains.yaml --resume          # after Ctrl-C: the missing runs only
    refmrac-sweep config/sweeps/gains.yaml --only 17         # one run again: its scenario and trajectories

Writes ``results.parquet`` (one row per run: the varied values, every
metric, ``ok | refused | diverged | failed`` with the reason),
``summary.json``, ``summary.txt`` and the plots (``ecdf.png``,
``vs_<parameter>.png``, ``worst_e.png``) into ``--out``. Ctrl-C keeps every
finished row (exit 130), as SIGTERM does; ``--resume`` completes the table.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from refmrac_ros.cli import run_cli
from refmrac_ros.errors import ConfigError
from refmrac_ros.files import open_output, output_folder, write_output
from refmrac_ros.sweep.engines import DaskEngine, LocalEngine, chunks
from refmrac_ros.sweep.runner import case, run_case
from refmrac_ros.sweep.spec import MAX_RUNS, SweepSpec, load_sweep
from refmrac_ros.sweep.summary import plot_sweep, summarize, summary_text
from refmrac_ros.sweep.table import TABLE, ResultTable

#: Most workers of a local pool.
MAX_WORKERS = 256


def _only(spec: SweepSpec, run: int, out: Path) -> int:
    """Run ``run`` alone: its scenario YAML, trajectories and row (the table's, bit for bit)."""
    if not 0 <= run < spec.total:
        raise ConfigError("--only", f"run {run} is not in this sweep of {spec.total} runs (0 to {spec.total - 1})")
    folder = output_folder(out / f"run-{run}")
    c = case(spec, run)
    write_output(folder / "scenario.yaml", f"# Run {run} of sweep {spec.name} (seed {spec.seed}), by refmrac-sweep "
                                            f"--only {run}\n" + yaml.safe_dump(c.raw, sort_keys=False),
                 replace=True)
    row, r = run_case(spec, run, trajectories=True)
    write_output(folder / "row.json", json.dumps(row, indent=2, default=float) + "\n", replace=True)
    if r is not None:
        with open_output(folder / "trajectories.npz", "wb", replace=True) as fh:
            np.savez_compressed(fh, t=r.t, y=r.y, y_m=r.y_m, u=r.u, e=r.e, theta=r.theta, rho=r.rho,
                                theta_names=np.array(r.theta_names))
    print(json.dumps(row, indent=2, default=float))
    print(f"wrote {folder}/scenario.yaml, row.json" + (", trajectories.npz" if r is not None else ""))
    return 0


def _worst_trajectories(spec: SweepSpec, summary: dict) -> list[tuple[int, np.ndarray, np.ndarray]]:
    out = []
    for w in summary["worst"]:
        _, r = run_case(spec, w["run"], trajectories=True)
        if r is not None:
            out.append((w["run"], r.t, r.e))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="refmrac-sweep", description=__doc__.splitlines()[0])
    ap.add_argument("sweep", help="sweep YAML (see config/sweeps/)")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default: every core)")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="a Dask distributed scheduler, tcp://host:port, instead of the local pool")
    ap.add_argument("--runs", type=int, default=None, help="runs per grid point (overrides the file's runs)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default runs/<name>-sweep)")
    ap.add_argument("--resume", action="store_true", help="keep the rows already in --out and run the others")
    ap.add_argument("--only", type=int, default=None, metavar="RUN",
                    help="run RUN alone: write its scenario.yaml, row.json and trajectories.npz")
    ap.add_argument("--no-plots", action="store_true", help="table and summary only")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise ConfigError("--workers", f"must be from 1 to {MAX_WORKERS}, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise ConfigError("--workers", "the Dask scheduler's workers run the sweep; give one of the two")
    if args.runs is not None and not 1 <= args.runs <= MAX_RUNS:
        raise ConfigError("--runs", f"must be from 1 to {MAX_RUNS:,}, got {args.runs}")
    spec = load_sweep(args.sweep)
    if args.runs is not None:
        spec.runs_per_point = args.runs
        spec.raw["runs"] = args.runs
        if spec.total > MAX_RUNS:
            raise ConfigError("--runs", f"the grids and runs make {spec.total:,} runs, more than {MAX_RUNS:,}")
    out = args.out or Path("runs") / f"{spec.name}-sweep"
    output_folder(out, "--out", create=False)           # before any work
    if args.only is not None:
        return _only(spec, args.only, output_folder(out, "--out"))
    out = output_folder(out, "--out")
    table = ResultTable(out, spec.columns())
    if (out / TABLE).exists() and not args.resume:
        raise ConfigError("--out", f"{out} holds the results of a sweep; give --resume to complete it or another "
                                   f"--out")
    done = table.done_runs() if args.resume else set()
    todo = [i for i in range(spec.total) if i not in done]
    engine = DaskEngine(args.scheduler) if args.scheduler else LocalEngine(args.workers or len(os.sched_getaffinity(0)))
    from tqdm import tqdm

    tqdm.monitor_interval = 0        # no monitor thread (the pool forks)
    bar = tqdm(total=spec.total, initial=len(done), unit="run", disable=True if args.quiet else None,
               desc=spec.name, file=sys.stderr)
    t0 = time.perf_counter()
    steps = 0
    interrupted = False

    def _stop(signum, frame):        # SIGTERM as Ctrl-C: keep the finished rows
        raise KeyboardInterrupt

    # SIGINT explicitly too, as refmrac-run does: a sweep started from a script with `&` or `nohup` inherits
    # SIGINT ignored, and Python then never raises KeyboardInterrupt, so `kill -INT` did nothing.
    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        for rows in engine.run(spec, chunks(todo, engine.workers)):
            table.add(rows)
            bar.update(len(rows))
            steps += len(rows) * spec.base.steps
    except KeyboardInterrupt:
        interrupted = True
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        engine.close()
        bar.close()
        merged = table.merge()
    wall = time.perf_counter() - t0
    s = summarize(spec, merged, spec.total)
    s.update(engine=engine.name, wall_s=round(wall, 3), runs_this_call=merged.num_rows - len(done),
             scenario_steps_per_s=round(steps / wall) if wall > 0 else None)
    write_output(out / "summary.json", json.dumps(s, indent=2, default=float) + "\n", replace=True)
    write_output(out / "summary.txt", summary_text(s) + "\n", replace=True)
    if interrupted:
        print(f"refmrac-sweep: interrupted; {merged.num_rows} of {spec.total} runs are in {out / TABLE} "
              f"(--resume completes it)", file=sys.stderr)
        return 130
    if not args.no_plots:
        plot_sweep(out, spec, merged, _worst_trajectories(spec, s))
    print(summary_text(s))
    print(f"wrote {out}/{TABLE}, summary.json, summary.txt" + ("" if args.no_plots else ", the plots")
          + f" ({merged.num_rows} runs, {wall:.1f} s, {engine.name})")
    return 0


def entry() -> None:
    sys.exit(run_cli("refmrac-sweep", main))


if __name__ == "__main__":
    entry()
