"""Unknown leaders from the start a user can compute (issue #39): success shares, rates, noise, 0 diverged.

Usage: ``scripts/bench leaders [--only families|noise|diverge] [--runs N]`` (also a section of
``scripts/bench results``). Prints Markdown; never a test. Every table comes from ``refmrac-sweep``
runs of the shipped sweep files made now:

* families: ``config/sweeps/unknown_leaders.yaml`` (real poles) and ``unknown_leaders_complex.yaml``
  (complex pairs of damping 0.1-1), 1,000 random leaders each at 10, 20, 100 and 1000 Hz, with the
  defaults from ``{nominal_of: follower}``: refused, diverged, the share below 1e-3 of max |y_m| over
  the last 10 s of 100 s, the median and the worst.
* noise: ``unknown_leaders_noise.yaml`` and ``unknown_leaders_complex_noise.yaml`` (1e-4 of max |y_m|
  on ``y`` and ``y_m``, 100 Hz): the share below 2e-3.
* diverge: ``never_diverge.yaml`` and ``never_diverge_complex.yaml``, rates x laws x designs on 100
  leaders of each family: diverged runs (the study's claim is 0) and the largest error over the run
  relative to max |y_m|.

``--runs N`` draws ``N`` leaders instead of the files' counts (a quicker look; the page quotes the files').
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

import yaml

from refmrac_ros.bench.sweeps import ROOT, _study

FAMILIES = {"real poles": "unknown_leaders", "complex pairs (damping 0.1-1)": "unknown_leaders_complex"}
NOISE = {"real poles": "unknown_leaders_noise", "complex pairs (damping 0.1-1)": "unknown_leaders_complex_noise"}
DIVERGE = {"real poles": "never_diverge", "complex pairs (damping 0.1-1)": "never_diverge_complex"}


def _sweep(name: str, d: str, runs: int | None) -> tuple[dict, dict, float]:
    """Run ``config/sweeps/<name>.yaml`` (with ``runs`` draws when given); its summary, table and threshold."""
    path = ROOT / "config/sweeps" / f"{name}.yaml"
    raw = yaml.safe_load(path.read_text())
    if runs is not None:
        raw["runs"] = runs
        raw["base"] = str((path.parent / raw["base"]).resolve())
        path = Path(d) / f"{name}.yaml"
        path.write_text(yaml.safe_dump(raw))
    s, t = _study(path, d)
    return s, t, float(raw["success"].split("<=")[1])


def _groups(t: dict, keys: tuple[str, ...]) -> dict[tuple, list[int]]:
    """Row indices of the table ``t`` grouped by the columns ``keys``."""
    out: dict[tuple, list[int]] = {}
    for i in range(len(t["status"])):
        out.setdefault(tuple(t[k][i] for k in keys), []).append(i)
    return out


def _cells(t: dict, rows: list[int], threshold: float) -> tuple[int, int, int, int, str, str, str]:
    """Counts refused, diverged (non-finite or beyond 1e6 max |y_m|), unstable (bounded, but the last 10 s above max
    |y_m|: not tracking at the end) and, of the valid draws, the success share, median and worst ``e_last_relative``.
    """
    st = [t["status"][i] for i in rows]
    refused, diverged, unstable = st.count("refused"), st.count("diverged"), st.count("unstable")
    e = [t["e_last_relative"][i] for i in rows if t["status"][i] in ("ok", "unstable")]
    valid = len(rows) - refused
    wins = sum(x <= threshold for x in e)
    share = f"{100 * wins / valid:.1f} %" if valid else "-"
    return (len(rows), refused, diverged, unstable, share, f"{statistics.median(e):.1e}" if e else "-",
            f"{max(e):.1e}" if e else "-")


def _head(*cols: str) -> list[str]:
    """A Markdown table's header and rule."""
    return ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]


def families(d: str, runs: int | None) -> list[str]:
    out = ["### By pole family and rate", "",
           "The aircraft follower with `of_ym`, Figure 2's input, 100 s, the defaults (sampled-data design, least "
           "squares) from `{nominal_of: follower}`; random leaders of orders 2-6, relative degree 2 up to the order, "
           "poles and zeros in [-3, -0.3], gain 0.2-5 either sign (`config/sweeps/unknown_leaders*.yaml`). Success: "
           "max |e| over the last 10 s at most 1e-3 of max |y_m|; the share is of the valid draws (those not "
           "refused). Diverged: non-finite or beyond 1e6 max |y_m|; unstable: bounded, but the last 10 s above max "
           "|y_m| (not tracking at the end; [sweeps.md](sweeps.md)).", "",
           *_head("leader poles", "rate (Hz)", "runs", "refused", "diverged", "unstable", "success (<= 1e-3)",
                  "median", "worst")]
    for label, name in FAMILIES.items():
        _, t, thr = _sweep(name, d, runs)
        for (rate,), rows in sorted(_groups(t, ("v.rate",)).items()):
            n, ref, div, uns, share, med, worst = _cells(t, rows, thr)
            out.append(f"| {label} | {rate:g} | {n} | {ref} | {div} | {uns} | {share} | {med} | {worst} |")
    return out


def noise(d: str, runs: int | None) -> list[str]:
    out = ["### With measurement noise", "",
           "As above at 100 Hz, with white noise of 1e-4 of each leader's max |y_m| on `y` and on `y_m` "
           "(`unknown_leaders*_noise.yaml`). Success: at most 2e-3 of max |y_m| over the last 10 s.", "",
           *_head("leader poles", "runs", "refused", "diverged", "unstable", "success (<= 2e-3)", "median", "worst")]
    for label, name in NOISE.items():
        _, t, thr = _sweep(name, d, runs)
        n, ref, div, uns, share, med, worst = _cells(t, list(range(len(t["status"]))), thr)
        out.append(f"| {label} | {n} | {ref} | {div} | {uns} | {share} | {med} | {worst} |")
    return out


def diverge(d: str, runs: int | None) -> list[str]:
    out = ["### Never diverge: rates x laws x designs", "",
           "The same 100 random leaders of each family under both laws (the paper's gradient law with `Gamma = 5`, "
           "least squares) and both designs at 10 to 1000 Hz, from `{nominal_of: follower}`, 100 s "
           "(`never_diverge*.yaml`). Bounded: the largest \\|e\\| over the whole run relative to max |y_m|. The paper's "
           "gradient law with `Gamma = 5` is slow from this start: on a few leaders its error after 100 s is still "
           "above max |y_m| (unstable), bounded.", "",
           *_head("leader poles", "rate (Hz)", "law", "design", "runs", "diverged", "unstable", "success (<= 1e-3)",
                  "median", "largest \\|e\\| / max \\|y_m\\|")]
    for label, name in DIVERGE.items():
        _, t, thr = _sweep(name, d, runs)
        keys = ("v.rate", "v.controller.law", "v.controller.design")
        for (rate, law, design), rows in sorted(_groups(t, keys).items()):
            n, _, div, uns, share, med, _ = _cells(t, rows, thr)
            peak = [t["max_abs_e"][i] / t["y_m_peak"][i] for i in rows if t["status"][i] in ("ok", "unstable")]
            out.append(f"| {label} | {rate:g} | {law} | {design} | {n} | {div} | {uns} | {share} | {med} | "
                       f"{max(peak) if peak else float('nan'):.2g} |")
    return out


def tables(only: str | None = None, runs: int | None = None) -> list[str]:
    parts: list[list[str]] = []
    with tempfile.TemporaryDirectory() as d:
        for what, fn in (("families", families), ("noise", noise), ("diverge", diverge)):
            if only in (None, what):
                parts.append(fn(d, runs))
    return [line for p in parts for line in (p + [""])][:-1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench-leaders", description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("families", "noise", "diverge"), default=None)
    ap.add_argument("--runs", type=int, default=None, help="leaders per sweep instead of the files' counts")
    args = ap.parse_args(argv)
    print("\n".join(tables(args.only, args.runs)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
