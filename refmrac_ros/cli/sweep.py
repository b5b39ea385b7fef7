"""``refmrac-sweep``: Monte Carlo and parameter studies over many offline runs, on a local pool or a Dask cluster.

    refmrac-sweep config/sweeps/gains.yaml --workers 2 --out runs/gains
    refmrac-sweep config/sweeps/gains.yaml --scheduler tcp://127.0.0.1:8786
    refmrac-sweep config/sweeps/gains.yaml --out runs/gains --resume     # after Ctrl-C: the missing runs only
    refmrac-sweep config/sweeps/gains.yaml --out runs/gains --only 17    # one run again: scenario, trajectories

Writes ``results.parquet`` (one row per run: the varied values, every
metric, ``ok | refused | diverged | unstable | failed`` with the reason),
``sweep.json`` (which sweep the folder belongs to), ``summary.json``,
``summary.txt`` and the plots (``ecdf.png``, ``vs_<parameter>.png``,
``worst_e.png``) into ``--out`` (default: a new dated folder). Ctrl-C keeps
every finished row (exit 130), as SIGTERM does; ``--resume`` completes the
table of the same sweep and refuses another's; the folder is locked while
the sweep writes.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from refmrac_ros.cli import run_cli
from refmrac_ros.errors import ConfigError, RefmracError
from refmrac_ros.files import ResultFolder, atomic_output, auto_folder, holds_results, output_folder, write_atomic
from refmrac_ros.jsontext import json_text
from refmrac_ros.sweep.engines import DaskEngine, LocalEngine, chunks
from refmrac_ros.sweep.runner import case, run_case
from refmrac_ros.sweep.spec import MAX_RUNS, SweepSpec, load_sweep
from refmrac_ros.sweep.summary import plot_sweep, summarize, summary_text
from refmrac_ros.sweep.table import TABLE, ResultTable, fingerprint, sweep_record, write_sweep_record

#: Most workers of a local pool.
MAX_WORKERS = 256


def _check_own(out: Path, spec: SweepSpec, fp: str) -> None:
    """``out`` holds no other sweep (its ``sweep.json``, if any, has this sweep's fingerprint)."""
    rec = sweep_record(out)
    if rec is not None and rec["fingerprint"] != fp:
        raise ConfigError("--out", f"{out} holds another sweep ({rec.get('name', '?')!s:.40}, fingerprint "
                                   f"{rec['fingerprint'][:12]}), not {spec.name} ({fp[:12]}); give its own sweep "
                                   "file, another --out, or --overwrite")


def _only(spec: SweepSpec, run: int, out: Path, fp: str, overwrite: bool) -> int:
    """Run ``run`` alone: its scenario YAML, trajectories and row (the table's, bit for bit)."""
    if not 0 <= run < spec.total:
        raise ConfigError("--only", f"run {run} is not in this sweep of {spec.total} runs (0 to {spec.total - 1})")
    if out.is_dir():
        _check_own(out, spec, fp)
    with ResultFolder(out / f"run-{run}", overwrite, "--only") as folder:
        c = case(spec, run)
        row, r = run_case(spec, run, trajectories=True)
        write_atomic(folder.path / "scenario.yaml", f"# Run {run} of sweep {spec.name} (seed {spec.seed}), by "
                                                    f"refmrac-sweep --only {run}\n" + yaml.safe_dump(c.raw, sort_keys=False))
        write_atomic(folder.path / "row.json", json_text(row))
        if r is not None:
            with atomic_output(folder.path / "trajectories.npz", "wb") as fh:
                np.savez_compressed(fh, t=r.t, y=r.y, y_m=r.y_m, u=r.u, e=r.e, theta=r.theta, rho=r.rho,
                                    theta_names=np.array(r.theta_names))
    print(json_text(row), end="")
    print(f"wrote {folder.path}/scenario.yaml, row.json" + (", trajectories.npz" if r is not None else ""))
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
    ap.add_argument("--scheduler-timeout", type=float, default=20.0, metavar="S",
                    help="seconds to wait for the Dask scheduler's connection and each handshake (default 20)")
    ap.add_argument("--runs", type=int, default=None, help="runs per grid point (overrides the file's runs)")
    ap.add_argument("--out", type=Path, default=None,
                    help="output folder (default: a new runs/<name>-sweep-<date>-<time>); a folder that holds "
                         "earlier results is refused unless --resume (the same sweep) or --overwrite")
    ap.add_argument("--resume", action="store_true", help="keep the rows already in --out and run the others")
    ap.add_argument("--overwrite", action="store_true", help="replace what --out holds")
    ap.add_argument("--only", type=int, default=None, metavar="RUN",
                    help="run RUN alone: write its scenario.yaml, row.json and trajectories.npz into --out/run-RUN")
    ap.add_argument("--no-plots", action="store_true", help="table and summary only")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise ConfigError("--workers", f"must be from 1 to {MAX_WORKERS}, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise ConfigError("--workers", "the Dask scheduler's workers run the sweep; give one of the two")
    if args.runs is not None and not 1 <= args.runs <= MAX_RUNS:
        raise ConfigError("--runs", f"must be from 1 to {MAX_RUNS:,}, got {args.runs}")
    if not 0 < args.scheduler_timeout <= 3600:
        raise ConfigError("--scheduler-timeout", f"must be above 0 and at most 3600 s, got {args.scheduler_timeout:g}")
    if args.resume and args.overwrite:
        raise ConfigError("--resume", "keeps the rows in --out, --overwrite removes them; give one of the two")
    if args.resume and args.out is None:
        raise ConfigError("--resume", "needs the --out of the sweep to complete")
    spec = load_sweep(args.sweep)
    if args.runs is not None:
        spec.runs_per_point = args.runs
        spec.raw["runs"] = args.runs
        if spec.total > MAX_RUNS:
            raise ConfigError("--runs", f"the grids and runs make {spec.total:,} runs, more than {MAX_RUNS:,}")
    fp = fingerprint(spec.portable())
    out = args.out or auto_folder(f"{spec.name}-sweep")
    output_folder(out, "--out", create=False)           # before any work
    if args.only is not None:
        return _only(spec, args.only, out, fp, args.overwrite)

    def own_sweep(names: list[str]) -> bool:          # --resume: only this sweep's files
        rec = sweep_record(out)
        if not args.resume:
            if rec is not None and rec["fingerprint"] == fp:
                raise ConfigError("--out", f"{out} holds this sweep's results ({holds_results(names)}); give "
                                           "--resume to complete it, --overwrite to replace it, or another --out")
            return False
        _check_own(out, spec, fp)
        if rec is None:
            raise ConfigError("--resume", f"{out} holds no sweep.json: not a sweep this version can complete; "
                                          "give another --out or --overwrite")
        return True
    # The engine first (a Dask scheduler that cannot be reached is refused before the folder is touched).
    engine = (DaskEngine(args.scheduler, args.scheduler_timeout) if args.scheduler
              else LocalEngine(args.workers or len(os.sched_getaffinity(0))))
    try:
        with ResultFolder(out, args.overwrite, "--out", accept=own_sweep) as folder:
            if args.resume and folder.left == []:
                raise ConfigError("--resume", f"{out} holds no sweep to complete")
            return _sweep(spec, args, folder.path, fp, engine, resume=bool(folder.left))
    finally:
        engine.close()


def _sweep(spec: SweepSpec, args, out: Path, fp: str, engine, resume: bool) -> int:
    """The sweep into ``out`` (held) on ``engine``, keeping the rows already there when ``resume``."""
    table = ResultTable(out, spec.columns(), fp)
    write_sweep_record(out, spec.name, fp, spec.total)
    done = table.done_runs() if resume else set()
    todo = [i for i in range(spec.total) if i not in done]
    failure: RefmracError | None = None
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
    except RefmracError as exc:          # a lost worker or scheduler: the finished rows are kept
        failure = exc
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
    write_atomic(out / "summary.json", json_text(s))
    write_atomic(out / "summary.txt", summary_text(s) + "\n")
    if interrupted or failure is not None:
        why = "interrupted" if interrupted else str(failure)
        print(f"refmrac-sweep: {why}; {merged.num_rows} of {spec.total} runs are in {out / TABLE} "
              f"(--resume --out {out} completes it)", file=sys.stderr)
        return 130 if interrupted else 1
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
