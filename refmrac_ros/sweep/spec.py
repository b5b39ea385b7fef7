"""A sweep file, validated: the base scenario, its variations, the metrics and the success criterion.

A sweep file is plain YAML, parsed safely and never evaluated::

    name: gains
    base: ../fig2.yaml            # a scenario file (relative to this file) or an inline scenario
    seed: 2026                    # every run's random numbers: SeedSequence(seed, spawn_key=(run,))
    runs: 20                      # runs per grid point (default 1)
    paired: true                  # every grid point sees the same random draws (default false)
    initial: base                 # theta(0), rho(0) of the base for every run (default: each run's own)
    set: {duration: 30}           # fields set on the base for every run (dotted paths)
    vary:
      controller.Gamma: {grid: [1, 5, 25]}
      controller.gamma: {log_uniform: [1, 100]}
      plant.A: {relative: 0.2}            # every entry times 1 + U(-0.2, 0.2)
      plant.b: {relative: {normal: 0.05}} # every entry times 1 + N(0, 0.05^2)
      controller.theta0: {relative: {log_uniform: [0.001, 0.1]}}  # r per run, then each entry +-r
      plant.noise.seed: {seed: true}      # a fresh seed per run
      leader: {random: {order: [1, 6], relative_degree: [2, 3], poles: [-3, -0.3], zeros: [-3, -0.3]}}
    success: max_abs_e_last_window <= 1e-3

The runs are the product of the grids, times ``runs`` draws of the random
variations at each grid point; run ``i`` is grid point ``i // runs``.
"""

from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from refmrac_ros.config import SECTION_KEYS, Scenario, is_formation, scenario_from_dict
from refmrac_ros.errors import ConfigError, RefmracError
from refmrac_ros.validators import check_keys, integer, number, show
from refmrac_ros.yamltext import read_yaml_file

#: Most runs in one sweep.
MAX_RUNS = 1_000_000
#: Most values in one grid.
MAX_GRID = 10_000
#: The metrics of every run (the columns of the table), from :func:`refmrac_ros.sweep.runner.run_case`.
METRICS = ("max_abs_e", "max_abs_e_first_window", "max_abs_e_last_window", "rms_e", "settling_time_1e-3",
           "settling_time_1e-4", "y_m_peak", "e_last_relative", "theta_final_norm", "rho_final")
SUCCESS_RE = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_.-]*)\s*(<=|<|>=|>)\s*([-+0-9.eE]+)\s*")
_TOP = {"name": True, "description": False, "base": True, "seed": False, "runs": False, "set": False,
        "vary": True, "success": True, "metrics": False, "paired": False, "initial": False}
#: Fields a variation may not touch (they name the run, not the physics).
_FIXED = ("name", "description")
_DISTS = ("grid", "uniform", "normal", "log_uniform", "relative", "seed", "random")


@dataclass(frozen=True)
class Variation:
    """One varied field: its dotted ``path``, the ``kind`` (one of grid, uniform, normal,
    log_uniform, relative, seed, random) and its checked arguments.
    """

    path: str
    kind: str
    args: object


@dataclass(frozen=True)
class Success:
    """``metric op bound``, e.g. ``max_abs_e_last_window <= 1e-3``."""

    metric: str
    op: str
    bound: float

    def holds(self, value: float) -> bool:
        """True when ``value`` meets the criterion (never for NaN)."""
        if not math.isfinite(value):
            return False
        return {"<=": value <= self.bound, "<": value < self.bound, ">=": value >= self.bound,
                ">": value > self.bound}[self.op]

    def __str__(self) -> str:
        return f"{self.metric} {self.op} {self.bound:g}"


@dataclass
class SweepSpec:
    """A validated sweep (see module docstring)."""

    name: str
    description: str
    base_raw: dict                  # the base scenario, with `set` applied and model presets made explicit
    base: Scenario
    seed: int
    runs_per_point: int
    variations: list[Variation]
    success: Success
    metrics: tuple[str, ...]
    text: str = ""                  # the sweep file as given (a worker rebuilds the spec from it)
    folder: str = ""                # where relative paths in it start
    grids: list[Variation] = field(default_factory=list)
    raw: dict = field(default_factory=dict)
    #: The same random draws at every grid point (common random numbers): run i draws as replicate i % runs.
    paired: bool = False

    def portable(self) -> dict:
        """The sweep as plain data with its base inlined (``set`` applied): what a worker is sent."""
        out = {k: v for k, v in self.raw.items() if k not in ("base", "set")}
        out["base"] = copy.deepcopy(self.base_raw)
        return out

    def columns(self) -> dict[str, str]:
        """The result table's columns in order, with their kinds (``int``, ``float``, ``bool``, ``text``,
        ``json``): fixed by the sweep, so that every engine writes the same table.
        """
        cols = {"run": "int", "seed": "int", "status": "text", "reason": "text", "success": "bool"}
        for v in self.variations:
            if v.kind == "random":
                cols |= {"v.leader.order": "int", "v.leader.relative_degree": "int", "v.leader.slowest_pole": "float"}
                if "damping" in v.args:  # type: ignore[operator]
                    cols["v.leader.least_damping"] = "float"
            elif v.kind == "seed":
                cols[f"v.{v.path}"] = "int"
            elif v.kind == "grid":
                vals = v.args  # type: ignore[assignment]
                kinds = {type(x) for x in vals}  # type: ignore[union-attr]
                cols[f"v.{v.path}"] = ("int" if kinds == {int} else "float" if kinds <= {int, float} and bool not in
                                       kinds else "text" if kinds == {str} else "json")
            else:
                cols[f"v.{v.path}"] = "float"
        return cols | {m: "float" for m in METRICS}

    @property
    def points(self) -> int:
        """Grid points: the product of the grids' sizes (1 without grids)."""
        return math.prod(len(v.args) for v in self.grids)  # type: ignore[arg-type]

    @property
    def total(self) -> int:
        """Runs of the sweep: grid points times runs per point."""
        return self.points * self.runs_per_point


def _get(raw: dict, path: str):
    cur = raw
    for part in path.split("."):
        if not isinstance(cur, dict) or part not in cur:
            return None, False
        cur = cur[part]
    return cur, True


def set_path(raw: dict, path: str, value) -> None:
    """Set ``raw[a][b][c] = value`` for ``path = "a.b.c"``, making the mappings on the way."""
    parts = path.split(".")
    cur = raw
    for part in parts[:-1]:
        nxt = cur.get(part)
        if not isinstance(nxt, dict):
            nxt = {}
            cur[part] = nxt
        cur = nxt
    cur[parts[-1]] = value


def _explicit_models(raw: dict, sc: Scenario) -> dict:
    """The base with ``model:`` presets of the plant and the leader replaced by their matrices (so that a
    variation can perturb them).
    """
    raw = copy.deepcopy(raw)
    for key, m in (("plant", sc.plant), ("leader", sc.leader)):
        part = raw[key]
        if "model" in part:
            part.pop("model")
            part.update(A=m.A.tolist(), b=m.b.tolist(), c=m.c.tolist())
    return raw


def _pair(value, path: str, *, positive: bool = False) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(path, f"must be [low, high], got {show(value)}")
    lo, hi = (number(v, f"{path}[{i}]", positive=positive) for i, v in enumerate(value))
    if not lo <= hi:
        raise ConfigError(path, f"low {lo:g} is above high {hi:g}")
    return lo, hi


def _int_pair(value, path: str, lo: int, hi: int) -> tuple[int, int]:
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(path, f"must be [low, high], got {show(value)}")
    a, b = (integer(v, f"{path}[{i}]", lo, hi) for i, v in enumerate(value))
    if a > b:
        raise ConfigError(path, f"low {a} is above high {b}")
    return a, b


def _variation(path: str, desc, base_raw: dict) -> Variation:
    where = f"vary.{path}"
    if not isinstance(desc, dict) or len(desc) != 1 or next(iter(desc)) not in _DISTS:
        raise ConfigError(where, f"must be one of {{{', '.join(k + ': ...' for k in _DISTS)}}}, got {show(desc)}")
    kind, arg = next(iter(desc.items()))
    where = f"{where}.{kind}"
    if path.split(".")[0] in _FIXED:
        raise ConfigError(f"vary.{path}", "names the run, it cannot be varied")
    current, exists = _get(base_raw, path)
    if kind == "random":
        if path != "leader":
            raise ConfigError(where, "random models are drawn for the leader only (vary: leader: {random: ...})")
        args = check_keys(arg, where, {"order": True, "relative_degree": False, "poles": False, "zeros": False,
                                       "gain": False, "damping": False})
        out = {"order": _int_pair(args["order"], f"{where}.order", 1, 12)}
        out["relative_degree"] = _int_pair(args.get("relative_degree", [1, 12]), f"{where}.relative_degree", 1, 12)
        for key, default in (("poles", [-3.0, -0.3]), ("zeros", [-3.0, -0.3])):
            lo, hi = _pair(args.get(key, default), f"{where}.{key}")
            if hi >= 0:
                raise ConfigError(f"{where}.{key}", f"must lie in the left half plane (high below 0), got {hi:g}")
            out[key] = (lo, hi)
        out["gain"] = _pair(args.get("gain", [0.2, 5.0]), f"{where}.gain", positive=True)
        if "damping" in args:          # poles in complex pairs of this damping, natural frequencies in the poles' range
            lo, hi = _pair(args["damping"], f"{where}.damping", positive=True)
            if hi > 1.0:
                raise ConfigError(f"{where}.damping", f"must lie in (0, 1] (a pair of complex poles), got {hi:g}")
            out["damping"] = (lo, hi)
        return Variation(path, kind, out)
    if not exists and not _addable(base_raw, path):
        raise ConfigError(f"vary.{path}", "no such field in the base scenario")
    if kind == "grid":
        if not isinstance(arg, list) or not 1 <= len(arg) <= MAX_GRID:
            raise ConfigError(where, f"must be a list of 1 to {MAX_GRID} values, got {show(arg)}")
        return Variation(path, kind, list(arg))
    if kind in ("uniform", "log_uniform"):
        return Variation(path, kind, _pair(arg, where, positive=kind == "log_uniform"))
    if kind == "normal":
        if not isinstance(arg, list) or len(arg) != 2:
            raise ConfigError(where, f"must be [mean, std], got {show(arg)}")
        mean, std = number(arg[0], f"{where}[0]"), number(arg[1], f"{where}[1]", lo=0.0)
        return Variation(path, kind, (mean, std))
    if kind == "seed":
        if arg is not True:
            raise ConfigError(where, f"must be true (a fresh seed per run), got {show(arg)}")
        return Variation(path, kind, True)
    # relative: r (uniform +-r) or {uniform: r} or {normal: std}
    how, r = ("uniform", arg) if not isinstance(arg, dict) else (None, None)
    if how is None:
        check = check_keys(arg, where, {"uniform": False, "normal": False, "log_uniform": False})
        if len(check) != 1:
            raise ConfigError(where, "give one of uniform: r, normal: std or log_uniform: [r_low, r_high]")
        how, r = next(iter(check.items()))
    if how == "log_uniform":       # a magnitude r per run, then every entry uniform within +-r
        r = _pair(r, f"{where}.log_uniform", positive=True)
        if r[1] >= 1:
            raise ConfigError(f"{where}.log_uniform", f"a uniform relative perturbation must be below 1 (it would "
                                                      f"flip signs), got {r[1]:g}")
    else:
        r = number(r, f"{where}" if not isinstance(arg, dict) else f"{where}.{how}", lo=0.0, hi=10.0)
    if how == "uniform" and r >= 1:
        raise ConfigError(where, f"a uniform relative perturbation must be below 1 (it would flip signs), got {r:g}")
    if not _numeric(current) and not (path.endswith("theta0") and isinstance(current, dict)):
        raise ConfigError(f"vary.{path}", f"a relative perturbation needs numbers there, got {show(current)}")
    return Variation(path, kind, (how, r))


#: Fields a variation may add below an optional mapping (noise seeds and levels, which default to off).
_ADDABLE = ("seed", "std", "bandwidth")


def _parses(raw: dict) -> bool:
    """The scenario mapping ``raw`` is valid."""
    try:
        scenario_from_dict(copy.deepcopy(raw))
    except RefmracError:
        return False
    return True


def _addable(base_raw: dict, path: str) -> bool:
    """A field the base leaves at its default but the scenario format has (``controller.design``,
    ``plant.noise.seed``): a variation may set it. Anything else must exist, so that a typo is an
    error, not runs that ignore it.
    """
    parts = path.split(".")
    if len(parts) == 1:
        return parts[0] in SECTION_KEYS[""]
    if len(parts) == 2:
        return parts[0] in SECTION_KEYS and parts[1] in SECTION_KEYS[parts[0]]
    return (len(parts) == 3 and parts[0] in ("plant", "leader") and parts[1] == "noise" and parts[2] in _ADDABLE)


def _numeric(v) -> bool:
    if isinstance(v, bool):
        return False
    if isinstance(v, (int, float)):
        return True
    return isinstance(v, list) and bool(v) and all(_numeric(x) for x in v)


def _success(value) -> Success:
    if not isinstance(value, str) or len(value) > 200:
        raise ConfigError("success", f"must be a text like 'max_abs_e_last_window <= 1e-3', got {show(value)}")
    m = SUCCESS_RE.fullmatch(value)
    if not m:
        raise ConfigError("success", f"must be '<metric> <op> <number>' (op one of <=, <, >=, >), got {value!r:.60}")
    metric, op, bound = m[1], m[2], m[3]
    if metric not in METRICS:
        raise ConfigError("success", f"unknown metric {metric!r:.40}: one of {', '.join(METRICS)}")
    try:
        b = float(bound)
    except ValueError:
        raise ConfigError("success", f"{bound!r:.40} is not a number") from None
    return Success(metric, op, number(b, "success"))


def sweep_from_dict(raw, text: str = "", folder: Path | str = ".") -> SweepSpec:
    """Validate a parsed sweep mapping (see module docstring); every error names its field."""
    raw = check_keys(raw, "", _TOP)
    name = raw["name"]
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}", name):
        raise ConfigError("name", "must be 1-64 characters of letters, digits, '_', '.', '-'")
    desc = raw.get("description", "")
    if not isinstance(desc, str) or len(desc) > 2000:
        raise ConfigError("description", "must be a string of at most 2000 characters")
    folder = Path(folder)
    base = raw["base"]
    if isinstance(base, str):
        path = (folder / base) if not Path(base).is_absolute() else Path(base)
        if not path.is_file():
            raise ConfigError("base", f"no such scenario file {base!r:.80}")
        base_raw = read_yaml_file(path)
        where = f"base ({base})"
    elif isinstance(base, dict):
        base_raw, where = copy.deepcopy(base), "base"
    else:
        raise ConfigError("base", f"must be a scenario file or an inline scenario, got {show(base)}")
    if is_formation(base_raw):
        raise ConfigError("base", "is a formation; a sweep varies a one-follower scenario")
    sets = raw.get("set", {})
    if not isinstance(sets, dict):
        raise ConfigError("set", f"must be a mapping of dotted paths to values, got {show(sets)}")
    unset = base_raw
    base_raw = copy.deepcopy(base_raw)
    for path in sets:
        if not isinstance(path, str) or not path or any(not p.strip() for p in path.split(".")):
            raise ConfigError(f"set.{path}", "must be a dotted path of field names (e.g. controller.Gamma)")
        if path.split(".")[0] in _FIXED:
            raise ConfigError(f"set.{path}", "cannot be set")
        parent, has_parent = _get(base_raw, path.rsplit(".", 1)[0]) if "." in path else (base_raw, True)
        if not (_get(base_raw, path)[1] or _addable(base_raw, path) or (has_parent and isinstance(parent, dict))):
            raise ConfigError(f"set.{path}", "is not a field of the base scenario, nor one it leaves at its default")
    for path, value in sets.items():
        set_path(base_raw, path, copy.deepcopy(value))
    try:
        sc = scenario_from_dict(base_raw)
    except RefmracError as exc:
        # A field that a set path made or is under is the set's fault, not the base file's.
        mine = [p for p in sets if exc.field and (exc.field == p or exc.field.startswith(p + ".")
                                                   or p.startswith(exc.field + "."))]
        if not mine and sets and _parses(unset):
            mine = [""]                        # the base alone is valid: the set made it wrong
        raise exc.at((f"set.{mine[0]}: {exc.field}" if mine[0] and mine[0] != exc.field else f"set.{mine[0]}"
                      if mine[0] else f"set: {exc.field}") if mine else
                     f"{where}.{exc.field}" if exc.field else where) from None
    base_raw = _explicit_models(base_raw, sc)
    initial = raw.get("initial", "per_run")
    if initial not in ("per_run", "base"):
        raise ConfigError("initial", f"must be per_run or base, got {show(initial)}")
    if initial == "base":     # what the engineer designed for the nominal follower, whatever the run's truth
        base_raw["controller"]["theta0"] = sc.theta0.tolist()
        base_raw["controller"]["rho0"] = float(sc.rho0)
    paired = raw.get("paired", False)
    if not isinstance(paired, bool):
        raise ConfigError("paired", f"must be true or false, got {show(paired)}")
    seed = integer(raw.get("seed", 0), "seed", 0, 2**63 - 1)
    runs = integer(raw.get("runs", 1), "runs", 1, MAX_RUNS)
    vary = raw["vary"]
    if not isinstance(vary, dict) or not vary:
        raise ConfigError("vary", "must map one or more dotted paths to variations")
    variations = []
    for path, desc in vary.items():
        if not isinstance(path, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*){0,6}",
                                                         path):
            raise ConfigError("vary", f"{show(path)} is not a dotted path like controller.Gamma")
        variations.append(_variation(path, desc, base_raw))
    grids = [v for v in variations if v.kind == "grid"]
    points = 1
    for g in grids:
        points *= len(g.args)  # type: ignore[arg-type]
        if points * runs > MAX_RUNS:
            raise ConfigError(f"vary.{g.path}.grid", f"the grids and runs make more than {MAX_RUNS:,} runs")
    metrics = raw.get("metrics", list(METRICS))
    if not isinstance(metrics, list) or not all(m in METRICS for m in metrics):
        raise ConfigError("metrics", f"must be a list of {', '.join(METRICS)}")
    return SweepSpec(name, desc, base_raw, sc, seed, runs, variations, _success(raw["success"]), tuple(metrics),
                     text, str(folder), grids, copy.deepcopy(raw), paired)


def load_sweep(path) -> SweepSpec:
    """Read and validate a sweep file."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(path), "no such sweep file")
    text = p.read_text()
    raw = read_yaml_file(p)
    if raw is None:
        raise ConfigError(str(path), "is empty")
    return sweep_from_dict(raw, text, p.parent)
