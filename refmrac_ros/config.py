"""Scenario configs: one YAML file per scenario, validated with clear errors.

A scenario names the plant (follower), the leader with its own loop and
reference input, the scheme, the controller's design choices and gains,
and the sample rate and duration.  See ``config/fig1.yaml`` for the full
form; every error names the dotted field and the reason.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from refmrac_ros.core import aircraft as _aircraft
from refmrac_ros.core.assumptions import check_partial_sensors, check_plant, sign_of_kp
from refmrac_ros.core.controller import DEFAULT_DESIGN, DESIGNS, HOLDS, U_HOLDS, AdaptiveController, check_sampled_loop, valid_rate
from refmrac_ros.core.design import NominalDesign, lqr_gain, nominal_design
from refmrac_ros.core.disturbance import (
    InputDisturbance,
    MeasurementNoise,
    PlantChange,
    parse_input_disturbance,
    parse_noise,
)
from refmrac_ros.core.laws import (
    DEFAULT_LAW,
    DEFAULT_LEADER_PRIOR,
    DEFAULT_NOISE,
    DEFAULT_PRIOR,
    LAWS,
    PAPER_GAIN,
    AdaptiveLaw,
    default_law,
    least_squares,
    scaled_gain,
)
from refmrac_ros.core.lti import StateSpace, poly_from_roots, transfer_function_of
from refmrac_ros.core.reference import Reference, parse_reference
from refmrac_ros.core.robust import PAPER, RobustLaw
from refmrac_ros.core.schemes import (
    check_scheme,
    is_baseline,
    uses_leader_observer,
    uses_leader_partial_state,
    uses_partial_state,
    uses_state_feedback,
)
from refmrac_ros.core.start import assumed_start
from refmrac_ros.core.systems import Leader, Plant, leader_peak
from refmrac_ros.errors import ConfigError, RefmracError
from refmrac_ros.validators import (  # noqa: F401  (re-exported)
    MAX_ABS,
    MAX_DURATION,
    MAX_ORDER,
    MAX_RATE,
    MAX_STEPS,
    array,
    boolean,
    check_keys,
    choice,
    number,
)
from refmrac_ros.validators import show as _show
from refmrac_ros.yamltext import MAX_TEXT_PARAM, load_yaml, read_yaml_file  # noqa: F401  (load_yaml re-exported)

#: Limits that keep a run sane on one machine.
NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
#: A formation follower's name: its nodes' ROS namespace ``/<name>``.
FOLLOWER_NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")
MODELS = {"aircraft": _aircraft.aircraft}

_TOP = {"name": True, "description": False, "scheme": True, "rate": True, "duration": True,
        "plant": True, "leader": True, "controller": True}
_MODEL = {"model": False, "A": False, "b": False, "c": False, "x0": False, "states": False}
_PLANT = dict(_MODEL, noise=False, input_disturbance=False, changes=False, C_0=False)
_LEADER = dict(_MODEL, k_1m=True, reference=True, noise=False, C_m0=False)
#: Names of the states of the built-in models, for ``C_0: [q, theta]`` (the aircraft: forward and vertical
#: speed, pitch rate, pitch angle, eq. (6.2)).
MODEL_STATES = {"aircraft": ["u", "w", "q", "theta"]}
_CTRL = {"P_m": True, "Lambda": False, "Lambda_e": False, "Gamma": False, "gamma": False,
         "sign_kp": True, "theta0": False, "rho0": False, "hold": False, "diff_tau": False, "adaptive": False,
         "robust": False, "design": False, "law": False, "u_hold": False}
_ROBUST = {"projection": False, "sigma": False, "dead_zone": False}
#: The keys of each section of a scenario (True: required), for tools that edit scenarios (sweeps).
SECTION_KEYS = {"": _TOP, "plant": _PLANT, "leader": _LEADER, "controller": _CTRL}


# ---------------------------------------------------------------------------
# Field readers
# ---------------------------------------------------------------------------

def polynomial(value, path: str) -> np.ndarray:
    """Coefficients (highest power first) or ``{roots: [...]}``; complex roots as ``[re, im]`` pairs."""
    if isinstance(value, dict):
        check_keys(value, path, {"roots": True})
        roots = value["roots"]
        if not isinstance(roots, list) or not roots:
            raise ConfigError(f"{path}.roots", "must be a non-empty list")
        rs = []
        for i, r in enumerate(roots):
            if isinstance(r, list):
                if len(r) != 2:
                    raise ConfigError(f"{path}.roots[{i}]", "a complex root is [real, imag]")
                re_, im = number(r[0], f"{path}.roots[{i}][0]"), number(r[1], f"{path}.roots[{i}][1]")
                rs += [complex(re_, im), complex(re_, -im)] if im else [re_]
            else:
                rs.append(number(r, f"{path}.roots[{i}]"))
        return poly_from_roots(rs)
    p = array(value, path, 1)
    if p[0] == 0:
        raise ConfigError(path, "leading coefficient must be non-zero")
    return p / p[0]


def _guard(path: str, fn, *args):
    """Run a core check, re-labelling its error with the config path (see :func:`_config_field`)."""
    try:
        return fn(*args)
    except RefmracError as exc:
        raise exc.at(_config_field(exc.field, path)) from None


def _config_field(field: str, path: str) -> str:
    """The config path of a core error's ``field``, raised while checking the config entry ``path``.

    The one table of re-labelling: a full path or a top-level key stays, a
    setting checked under ``controller`` gains that prefix, a core name of
    :data:`_CORE_FIELDS` maps to its entry, anything else is ``path``.
    """
    if field.startswith(path + ".") or field in _TOP:
        return field
    if path == "controller" and field in _CTRL:
        return f"controller.{field}"          # e.g. the core's "Gamma" is the config's controller.Gamma
    return _CORE_FIELDS.get(field, path)


#: Core field names that are not config keys of their own, and the config path they come from.
_CORE_FIELDS = {"P0": "controller.law", "law": "controller.law", "C_0": "plant.C_0", "C_m0": "leader.C_m0",
                "theta_max": "controller.robust.projection.theta_max",
                "rho_min": "controller.robust.projection.rho_min",
                "rho_max": "controller.robust.projection.rho_max", "sigma0": "controller.robust.sigma.sigma0",
                "M0": "controller.robust.sigma.M0", "M0_rho": "controller.robust.sigma.M0_rho",
                "dead_zone": "controller.robust.dead_zone"}


# ---------------------------------------------------------------------------
# Scenario
# ---------------------------------------------------------------------------

class _Timed:
    """``h`` and ``steps`` of a run of ``rate`` (Hz) for ``duration`` (s)."""

    rate: float
    duration: float

    @property
    def h(self) -> float:
        return 1.0 / self.rate

    @property
    def steps(self) -> int:
        return int(round(self.duration * self.rate))


@dataclass(kw_only=True)
class Scenario(_Timed):
    """A validated scenario (see module docstring)."""

    name: str
    scheme: str
    rate: float
    duration: float
    plant: StateSpace
    plant_x0: np.ndarray
    leader: StateSpace
    leader_x0: np.ndarray
    k_1m: np.ndarray
    reference: Reference
    reference_desc: object
    P_m: np.ndarray
    Lambda: np.ndarray | None
    Lambda_e: np.ndarray | None
    Gamma: object
    gamma: float
    sign_kp: int
    theta0: np.ndarray
    rho0: float
    hold: str
    description: str = ""
    raw: dict = field(default_factory=dict)
    design: NominalDesign | None = None
    robust: RobustLaw = PAPER
    diff_tau: float | None = None
    adaptive: bool = True
    changes: tuple[PlantChange, ...] = ()
    noise: MeasurementNoise = field(default_factory=MeasurementNoise)
    disturbance_desc: object = None
    leader_noise: MeasurementNoise = field(default_factory=MeasurementNoise)
    #: ``controller.design``: ``continuous`` (the paper's design) or ``sampled``.
    controller_design: str = DEFAULT_DESIGN
    #: ``controller.law``: least squares or the paper's gradient law (None: the default law at this rate).
    law: AdaptiveLaw | None = None
    #: ``controller.u_hold``: ``zoh`` (``u`` held) or ``ramp`` (the sampled design's ramp hold; the follower
    #: applies the slope sent with each ``u``).
    u_hold: str = "zoh"
    #: Partial-state sensors: ``y_0 = C_0 x`` (n_0, n) of the ``ps_*`` schemes, ``y_m0 = C_m0 x_m`` (n_m0, n_m)
    #: of ``ps_ym0``; None for the other schemes.
    C_0: np.ndarray | None = None
    C_m0: np.ndarray | None = None
    #: The controller built to validate the scenario as parsed, never stepped (see :meth:`parsed_controller`).
    _unused_controller: AdaptiveController | None = field(default=None, init=False, repr=False, compare=False)

    def make_leader(self) -> Leader:
        return Leader(self.leader, self.k_1m, self.reference, self.h, self.leader_x0, self.leader_noise, self.C_m0)

    def make_plant(self) -> Plant:
        return Plant(self.plant, self.h, self.plant_x0, self.changes, self.noise, self.make_disturbance(), self.C_0,
                     self.u_hold)

    @property
    def n_0(self) -> int:
        """Signals in ``y_0 = C_0 x`` (0 without partial-state sensors)."""
        return 0 if self.C_0 is None else int(self.C_0.shape[0])

    @property
    def n_m0(self) -> int:
        """Signals in ``y_m0 = C_m0 x_m`` (0 without)."""
        return 0 if self.C_m0 is None else int(self.C_m0.shape[0])

    def make_disturbance(self) -> InputDisturbance:
        """A fresh input disturbance (it keeps its own noise state)."""
        if self.disturbance_desc is None:
            return InputDisturbance()
        return parse_input_disturbance(self.disturbance_desc, "plant.input_disturbance")

    def parsed_controller(self) -> AdaptiveController:
        """The controller that validated this scenario, handed out once (then :meth:`make_controller`).

        For a scenario used exactly as parsed, with no field assigned since (a
        sweep's run): it saves building the same controller twice.
        """
        spare, self._unused_controller = self._unused_controller, None
        return spare if spare is not None else self.make_controller()

    def make_controller(self) -> AdaptiveController:
        """A fresh controller of this scenario's current fields, at its initial estimates."""
        return AdaptiveController(scheme=self.scheme, n=self.plant.n, n_m=self.leader.n, P_m=self.P_m,
                                  rate=self.rate, Gamma=self.Gamma, gamma=self.gamma, sign_kp=self.sign_kp,
                                  theta0=self.theta0, rho0=self.rho0, Lambda=self.Lambda, Lambda_e=self.Lambda_e,
                                  hold=self.hold, robust=self.robust, diff_tau=self.diff_tau, adaptive=self.adaptive,
                                  design=self.controller_design, law=self.law, n_0=self.n_0, n_m0=self.n_m0,
                                  u_hold=self.u_hold)

    def with_overrides(self, *, rate: float | None = None, duration: float | None = None,
                       scheme: str | None = None) -> Scenario:
        """The same scenario with a different rate, duration or scheme (re-validated)."""
        return scenario_from_dict(_overridden(self.raw, rate, duration, scheme))


def _overridden(raw: dict, rate, duration, scheme) -> dict:
    """``raw`` with the top-level ``rate``, ``duration``, ``scheme`` that are not None replaced."""
    return dict(raw) | {k: v for k, v in (("rate", rate), ("duration", duration), ("scheme", scheme)) if v is not None}


def _model(d: dict, path: str) -> StateSpace:
    if "model" in d:
        if any(k in d for k in ("A", "b", "c")):
            raise ConfigError(f"{path}.model", "give either model or A, b, c, not both")
        name = d["model"]
        if not isinstance(name, str) or name not in MODELS:
            raise ConfigError(f"{path}.model", f"unknown model {_show(name)}; known: {', '.join(MODELS)}")
        return MODELS[name]()
    for k in ("A", "b", "c"):
        if k not in d:
            raise ConfigError(f"{path}.{k}", "missing required key (or give model)")
    A = array(d["A"], f"{path}.A", 2)
    if A.shape[0] > MAX_ORDER:
        raise ConfigError(f"{path}.A", f"order {A.shape[0]} is above the limit {MAX_ORDER}")
    b = array(d["b"], f"{path}.b", 1)
    c = array(d["c"], f"{path}.c", 1)
    return _guard(path, StateSpace.from_arrays, A, b, c, path)


def _state_names(d: dict, path: str, n: int) -> list[str] | None:
    """``states:`` (a name per state) or the built-in model's names; None when the states have no names."""
    if "states" in d:
        names = d["states"]
        if not isinstance(names, list) or len(names) != n or not all(isinstance(x, str) and NAME_RE.fullmatch(x)
                                                                     for x in names):
            raise ConfigError(f"{path}.states", f"must be a list of n = {n} names (letters, digits, '_', '.', '-')")
        if len(set(names)) != n:
            raise ConfigError(f"{path}.states", "names must differ")
        return list(names)
    return MODEL_STATES.get(d.get("model")) if isinstance(d.get("model"), str) else None


def _sensors(value, path: str, n: int, names: list[str] | None) -> np.ndarray:
    """``C_0``/``C_m0``: a matrix (rows of n entries), one row, or a list of state names (a row selecting each)."""
    if isinstance(value, list) and value and all(isinstance(v, str) for v in value):
        if names is None:
            raise ConfigError(path, "names states, but the model has none: give states: [...] beside A, b, c, "
                                    "or a matrix")
        rows = []
        for v in value:
            if v not in names:
                raise ConfigError(path, f"state {_show(v)} is not a state of the model (its states: {', '.join(names)})")
            rows.append(np.eye(n)[names.index(v)])
        if len(set(value)) != len(value):
            raise ConfigError(path, "names a state twice (rank C = n_0 is assumed)")
        return np.array(rows)
    if isinstance(value, list) and value and not isinstance(value[0], list):
        value = [value]
    C = array(value, path, 2)
    if C.shape[1] != n:
        raise ConfigError(path, f"rows must have n = {n} entries, got {C.shape[1]}")
    return C


def _x0(d: dict, path: str, n: int) -> np.ndarray:
    if "x0" not in d:
        return np.zeros(n)
    x0 = array(d["x0"], f"{path}.x0", 1)
    if x0.size != n:
        raise ConfigError(f"{path}.x0", f"must have {n} entries, got {x0.size}")
    return x0


def _k_1m(value, leader: StateSpace, check_loop: bool = True) -> np.ndarray:
    path = "leader.k_1m"
    if value == "paper":
        k = _aircraft.k_1m.copy()
    elif isinstance(value, dict):
        check_keys(value, path, {"lqr": True})
        lq = check_keys(value["lqr"], f"{path}.lqr", {"Q": True, "R": True})
        Q = array(lq["Q"], f"{path}.lqr.Q", 2)
        R = number(lq["R"], f"{path}.lqr.R", positive=True)
        k = _guard(f"{path}.lqr", lqr_gain, leader, Q, R)
    else:
        k = array(value, path, 1)
    if k.size != leader.n:
        raise ConfigError(path, f"must have n_m = {leader.n} entries, got {k.size}")
    eig = np.linalg.eigvals(leader.A + np.outer(leader.b, k))
    if check_loop and np.max(eig.real) >= 0:
        raise ConfigError(path, f"leader loop A_m + b_m k_1m^T is not stable (eigenvalues {np.round(eig, 4).tolist()})")
    return k


def _initial(value, path: str, nominal, what: str, assumed=None):
    """``theta0``/``rho0``: numbers, ``{nominal_scale: s}`` (``s`` times the true leader's
    nominal design; for ``theta0`` ``s`` may be a list, one scale per entry) or ``{nominal_of: follower}``
    / ``{nominal_of: <a model>}`` (the realistic start for a leader assumed to be the follower's own model,
    or the model given: :mod:`refmrac_ros.core.start`), optionally with ``scale`` (one number, or for ``theta0``
    one per entry) times that start.
    """
    if isinstance(value, dict):
        if "nominal_of" in value:
            check_keys(value, path, {"nominal_of": True, "scale": False})
            own = assumed(value["nominal_of"], f"{path}.nominal_of")
            start = own[0].copy() if what == "vector" else own[1]
            return start if "scale" not in value else _scaled(value["scale"], f"{path}.scale", start, what)
        check_keys(value, path, {"nominal_scale": True})
        return _scaled(value["nominal_scale"], f"{path}.nominal_scale", nominal, what)
    if what == "vector":
        v = array(value, path, 1)
        if v.size != nominal.size:
            raise ConfigError(path, f"must have n_theta = {nominal.size} entries, got {v.size}")
        return v
    return number(value, path)


def _scaled(scale, path: str, base, what: str):
    """``scale`` times ``base``: one number, or for ``theta0`` one per entry (e.g. a sweep's random errors)."""
    if what == "vector" and isinstance(scale, list):
        v = array(scale, path, 1)
        if v.size != np.size(base):
            raise ConfigError(path, f"must be one number or n_theta = {np.size(base)} numbers, got {v.size}")
        return v * base
    return number(scale, path) * base


#: Keys of a guessed leader in ``nominal_of: {...}``: a model as the leader's (``model`` or ``A, b, c``),
#: or a transfer function ``num``/``den`` (coefficients, highest power first).
_GUESS = {"model": False, "A": False, "b": False, "c": False, "num": False, "den": False}


def _guess(value, path: str, plant: StateSpace):
    """``nominal_of``: ``follower`` (its own model), a model (``model``/``A, b, c``) or ``{num, den}``."""
    if value == "follower":
        return plant
    if not isinstance(value, dict):
        raise ConfigError(path, f"must be follower, a model ({{model: ...}} or {{A, b, c}}) or a transfer "
                                f"function {{num: [...], den: [...]}}, got {_show(value)}")
    g = check_keys(value, path, _GUESS)
    if "num" in g or "den" in g:
        if any(k in g for k in ("model", "A", "b", "c")):
            raise ConfigError(path, "give either a model (model or A, b, c) or num and den, not both")
        for k in ("num", "den"):
            if k not in g:
                raise ConfigError(f"{path}.{k}", "missing required key (a transfer function needs num and den)")
        num = array(g["num"], f"{path}.num", 1)
        den = polynomial(g["den"], f"{path}.den")
        return _guard(path, transfer_function_of, num, den, path)
    return _model(g, path)


def _assumed_design(scheme, plant, leader, P_m, Lambda, Lambda_e, guess, path: str, C_0=None, C_m0=None):
    """``(theta0, rho0)`` of the realistic start for a leader assumed to be ``guess``; one line naming ``path``
    when the assumed leader breaks the paper's assumptions (:func:`refmrac_ros.core.start.assumed_start`).
    """
    g = _guess(guess, path, plant)
    try:
        return assumed_start(scheme, plant, g, leader.n, P_m, Lambda, Lambda_e, C_0, C_m0)
    except RefmracError as exc:
        raise exc.at(path) from None


#: ``theta0`` and ``rho0`` of a scenario that gives none: the realistic start (:mod:`refmrac_ros.core.start`).
REALISTIC_START = {"nominal_of": "follower"}

#: Settings of each adaptive law in ``controller.law: {kind: {...}}``.
_LAW_KEYS = {"gradient": {"k_bar": False},
             "least_squares": {"P0": False, "reset": False, "forgetting": False, "P_max_factor": False}}


def _law(value, h: float, noise: float = DEFAULT_NOISE) -> AdaptiveLaw:
    """``controller.law``: ``gradient`` | ``least_squares`` or ``{kind: {settings}}`` (:mod:`refmrac_ros.core.laws`).

    ``noise`` is the default of ``P0.noise``: the scenario's measurement noise when it declares one.
    """
    path = "controller.law"
    if isinstance(value, str):
        kind = choice(value, path, LAWS)
        value = {kind: {}}
    if not isinstance(value, dict) or len(value) != 1:
        raise ConfigError(path, f"must be one of {', '.join(LAWS)} or a mapping of one of them to its settings")
    (kind, settings), = value.items()
    choice(kind, path, LAWS)
    settings = check_keys({} if settings is None else settings, f"{path}.{kind}", _LAW_KEYS[kind])
    kw = default_law(kind, h, noise).as_dict()
    for key, v in settings.items():
        where = f"{path}.{kind}.{key}"
        if key == "P0":
            if isinstance(v, dict) and "scaled" in v:
                check_keys(v, where, {"scaled": True, "leader_prior": False})
                kw["P0_scale"] = number(v["scaled"], f"{where}.scaled", positive=True, hi=1e12)
                kw["leader_factor"] = number(v.get("leader_prior", DEFAULT_LEADER_PRIOR), f"{where}.leader_prior",
                                             lo=0.0, hi=1e6) / DEFAULT_PRIOR
            elif isinstance(v, dict):
                check_keys(v, where, {"prior": False, "noise": False, "leader_prior": False})
                kw.update(least_squares(
                    h, number(v.get("noise", noise), f"{where}.noise", lo=1e-12, hi=1e3),
                    number(v.get("prior", DEFAULT_PRIOR), f"{where}.prior", positive=True, hi=1e3),
                    number(v.get("leader_prior", DEFAULT_LEADER_PRIOR), f"{where}.leader_prior", lo=0.0, hi=1e6),
                ).as_dict())
            else:
                kw["P0"] = number(v, where, positive=True, hi=1e15) if not isinstance(v, list) else \
                    array(v, where, 1).tolist()
                kw["P0_scale"] = 0.0
        else:
            kw[key] = number(v, where, lo=0.0, hi=1e12)
    try:
        return AdaptiveLaw(**kw)
    except RefmracError as exc:
        raise exc.at(f"{path}.{kind}.{exc.field}") from None


def _robust(value) -> RobustLaw:
    """``controller.robust``: any of projection, sigma, dead_zone (see :mod:`refmrac_ros.core.robust`)."""
    path = "controller.robust"
    r = check_keys(value, path, _ROBUST)
    kw = {}
    if "projection" in r:
        pr = check_keys(r["projection"], f"{path}.projection", {"theta_max": False, "rho_min": False,
                                                                "rho_max": False})
        if not pr:
            raise ConfigError(f"{path}.projection", "give at least one of theta_max, rho_min, rho_max")
        for k in pr:
            kw[k] = number(pr[k], f"{path}.projection.{k}", positive=True)
    if "sigma" in r:
        sg = check_keys(r["sigma"], f"{path}.sigma", {"sigma0": True, "M0": True, "M0_rho": True})
        for k in sg:
            kw[k] = number(sg[k], f"{path}.sigma.{k}", positive=True)
    if "dead_zone" in r:
        kw["dead_zone"] = number(r["dead_zone"], f"{path}.dead_zone", positive=True)
    return _guard(path, lambda: RobustLaw(**kw))


def parse_changes(value, plant: StateSpace, sign: int | None, duration: float,
                  path: str = "plant.changes") -> tuple[PlantChange, ...]:
    """``plant.changes``: ``[{at: t, b_scale: s, A: [[...]], b: [...], c: [...]}, ...]``.

    Each change starts from the plant in force before it: ``b_scale``
    scales its ``b``; ``A``, ``b``, ``c`` replace matrices.  Every new plant
    must still satisfy (A1) with the same ``n*`` and ``sign[k_p]``, which
    the controller assumes known (``sign`` None: the follower node, which
    does not know it, checks only the order and ``n*``).
    """
    if not isinstance(value, list) or len(value) > 64:
        raise ConfigError(path, "must be a list of at most 64 changes")
    out, current, last = [], plant, 0.0
    for i, ch in enumerate(value):
        sub = f"{path}[{i}]"
        m = check_keys(ch, sub, {"at": True, "b_scale": False, "A": False, "b": False, "c": False})
        if len(m) == 1:
            raise ConfigError(sub, "changes nothing; give b_scale or any of A, b, c")
        at = number(m["at"], f"{sub}.at", positive=True)
        if at <= last:
            raise ConfigError(f"{sub}.at", "changes must be after the start and in increasing time order")
        if at >= duration:
            raise ConfigError(f"{sub}.at", f"is at or after the end of the run ({duration:g} s)")
        last = at
        A = array(m["A"], f"{sub}.A", 2) if "A" in m else current.A
        b = array(m["b"], f"{sub}.b", 1) if "b" in m else current.b
        c = array(m["c"], f"{sub}.c", 1) if "c" in m else current.c
        if "b_scale" in m:
            scale = number(m["b_scale"], f"{sub}.b_scale")
            if scale == 0:
                raise ConfigError(f"{sub}.b_scale", "must not be zero (the plant would lose its input)")
            b = scale * b
        new = _guard(sub, StateSpace.from_arrays, A, b, c, sub)
        if new.n != plant.n:
            raise ConfigError(sub, f"must keep the order n = {plant.n}, got {new.n}")
        if sign is None:
            if new.relative_degree != plant.relative_degree:
                raise ConfigError(sub, f"relative degree is {new.relative_degree}, not n* = {plant.relative_degree}")
        else:
            _guard(sub, check_plant, new, sign, plant.relative_degree)
        out.append(PlantChange(at, new))
        current = new
    return tuple(out)


class _PeakOf:
    """``max |y_m|`` over the run of the leader with its loop (noise-free), computed once when asked."""

    def __init__(self, leader, k_1m, reference, x0, rate, duration) -> None:
        self.args = (leader, k_1m, reference, x0, rate, duration)
        self.value: float | None = None

    def __call__(self) -> float:
        if self.value is None:
            leader, k_1m, reference, x0, rate, duration = self.args
            self.value = leader_peak(leader, k_1m, reference, x0, 1.0 / rate, int(round(duration * rate)))
        return self.value


def scenario_from_dict(raw, *, leader_loop: bool = True) -> Scenario:
    """Validate a parsed YAML mapping and build a :class:`Scenario`.

    Without ``leader_loop`` the leader's own loop ``A_m + b_m k_1m^T`` may be
    unstable: a formation's follower tracking another follower, whose input
    (its controller's) keeps it bounded (the remark after Theorem 5.1).
    """
    check_keys(raw, "", _TOP)
    name = raw["name"]
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):
        raise ConfigError("name", "must be 1-64 characters of letters, digits, '_', '.', '-' (it names the run folder)")
    desc = raw.get("description", "")
    if not isinstance(desc, str) or len(desc) > 2000:
        raise ConfigError("description", "must be a string of at most 2000 characters")
    scheme = _guard("scheme", check_scheme, raw["scheme"])
    rate = _guard("rate", valid_rate, raw["rate"])
    duration = number(raw["duration"], "duration", positive=True, hi=MAX_DURATION)
    if duration * rate < 1:
        raise ConfigError("duration", "is shorter than one sample period")
    if duration * rate > MAX_STEPS:
        raise ConfigError("duration", f"rate x duration = {duration * rate:,.0f} samples is above the limit of "
                                      f"{MAX_STEPS:,}; shorten the run or lower the rate")

    p = check_keys(raw["plant"], "plant", _PLANT)
    plant = _model(p, "plant")
    plant_x0 = _x0(p, "plant", plant.n)
    ld = check_keys(raw["leader"], "leader", _LEADER)
    leader = _model(ld, "leader")
    leader_x0 = _x0(ld, "leader", leader.n)
    k_1m = _k_1m(ld["k_1m"], leader, leader_loop)
    reference = parse_reference(ld["reference"], "leader.reference")
    for where, value in (("leader.reference", ld["reference"]), ("plant.input_disturbance", p.get("input_disturbance")),
                         ("plant.changes", p.get("changes"))):
        if value is not None and len(json.dumps(value, default=str)) > MAX_TEXT_PARAM:
            raise ConfigError(where, f"is longer than {MAX_TEXT_PARAM} characters as a node parameter")
    peak = _PeakOf(leader, k_1m, reference, leader_x0, rate, duration)
    leader_noise = parse_noise(ld["noise"], "leader.noise", peak) if "noise" in ld else MeasurementNoise()

    C_0 = _sensors(p["C_0"], "plant.C_0", plant.n, _state_names(p, "plant", plant.n)) if "C_0" in p else None
    C_m0 = _sensors(ld["C_m0"], "leader.C_m0", leader.n, _state_names(ld, "leader", leader.n)) \
        if "C_m0" in ld else None
    _guard("", check_partial_sensors, scheme, plant, leader, C_0, C_m0)

    c = check_keys(raw["controller"], "controller", _CTRL)
    P_m = polynomial(c["P_m"], "controller.P_m")
    sf = uses_state_feedback(scheme)
    ym = uses_leader_observer(scheme) or uses_leader_partial_state(scheme)
    Lambda = Lambda_e = None
    if not sf:
        if "Lambda" not in c:
            raise ConfigError("controller.Lambda", f"missing required key for {scheme}")
        Lambda = polynomial(c["Lambda"], "controller.Lambda")
    if ym:
        if "Lambda_e" not in c:
            raise ConfigError("controller.Lambda_e", f"missing required key for {scheme}")
        Lambda_e = polynomial(c["Lambda_e"], "controller.Lambda_e")
    sign = _guard("controller.sign_kp", sign_of_kp, c["sign_kp"])
    _guard("controller", check_plant, plant, sign)   # (A1); a stated sign that differs is controller.sign_kp
    Gamma = c.get("Gamma", PAPER_GAIN)
    Gamma_scaled = None
    if isinstance(Gamma, dict):
        check_keys(Gamma, "controller.Gamma", {"scaled": True})
        Gamma_scaled = number(Gamma["scaled"], "controller.Gamma.scaled", positive=True, hi=1e12)
    else:
        Gamma = number(Gamma, "controller.Gamma", positive=True) if not isinstance(Gamma, list) else \
            array(Gamma, "controller.Gamma", 2 if Gamma and isinstance(Gamma[0], list) else 1)
    gamma = number(c.get("gamma", PAPER_GAIN), "controller.gamma", positive=True)
    hold = choice(c.get("hold", "foh"), "controller.hold", HOLDS)
    diff_tau = None
    if is_baseline(scheme):
        if "diff_tau" not in c:
            raise ConfigError("controller.diff_tau", f"missing required key for {scheme} (differentiator time constant, s)")
        diff_tau = number(c["diff_tau"], "controller.diff_tau", positive=True, hi=1e3)
    elif "diff_tau" in c:
        raise ConfigError("controller.diff_tau", "only the of_mrac baseline has a differentiator")
    adaptive = boolean(c.get("adaptive", True), "controller.adaptive")
    ctrl_design = choice(c.get("design", DEFAULT_DESIGN), "controller.design", DESIGNS)
    u_hold = choice(c.get("u_hold", "zoh"), "controller.u_hold", U_HOLDS)   # its pairing with design: the core's
    robust = _robust(c.get("robust", {}))
    noise = parse_noise(p["noise"], "plant.noise", peak) if "noise" in p else MeasurementNoise()
    # Least squares takes the declared measurement noise as its default noise level.
    law = _law(c.get("law", DEFAULT_LAW), 1.0 / rate, max(DEFAULT_NOISE, noise.std, leader_noise.std))
    dist_desc = p.get("input_disturbance")
    if dist_desc is not None:
        parse_input_disturbance(dist_desc, "plant.input_disturbance")
    changes = parse_changes(p.get("changes", []), plant, sign, duration)

    design = _guard("controller", nominal_design, scheme, plant, leader, P_m, Lambda, Lambda_e, C_0, C_m0)
    def assumed(guess, path: str) -> tuple[np.ndarray, float]:
        return _assumed_design(scheme, plant, leader, P_m, Lambda, Lambda_e, guess, path, C_0, C_m0)

    theta0 = _initial(c.get("theta0", REALISTIC_START), "controller.theta0", design.theta, "vector", assumed)
    rho0 = _initial(c.get("rho0", REALISTIC_START), "controller.rho0", design.rho, "scalar", assumed)
    if Gamma_scaled is not None:
        Gamma = scaled_gain(np.asarray(theta0, float), Gamma_scaled)
    sc = Scenario(name=name, scheme=scheme, rate=rate, duration=duration, plant=plant, plant_x0=plant_x0,
                  leader=leader, leader_x0=leader_x0, k_1m=k_1m, reference=reference,
                  reference_desc=ld["reference"], P_m=P_m, Lambda=Lambda, Lambda_e=Lambda_e, Gamma=Gamma,
                  gamma=gamma, sign_kp=sign, theta0=np.asarray(theta0, float), rho0=float(rho0), hold=hold,
                  description=desc, raw=raw, design=design, robust=robust, diff_tau=diff_tau, adaptive=adaptive,
                  changes=changes, noise=noise, disturbance_desc=dist_desc, leader_noise=leader_noise,
                  controller_design=ctrl_design, law=law, C_0=C_0, C_m0=C_m0, u_hold=u_hold)
    # gains, initial estimates and robust bounds, checked by the core
    sc._unused_controller = _guard("controller", sc.make_controller)
    if ctrl_design == "sampled":     # the loop of the follower at theta*, at this rate, and after each change
        # at theta* (the design), not at the start: a start a few per cent off theta* is the law's to correct
        _guard("rate", check_sampled_loop, sc._unused_controller, plant, C_0, "this follower's loop",
               sc.design.theta)
        for i, ch in enumerate(changes):
            after = _guard(f"plant.changes[{i}]", nominal_design, scheme, ch.model, leader, P_m, Lambda, Lambda_e,
                           C_0, C_m0)
            _guard("rate", check_sampled_loop, sc._unused_controller, ch.model, C_0,
                   f"the follower's loop after plant.changes[{i}]", after.theta)
    return sc


def is_formation(raw) -> bool:
    """A parsed config is a formation when it has a ``followers:`` list (in place of ``plant:``)."""
    return isinstance(raw, dict) and "followers" in raw


def _read_config(path) -> dict:
    raw = read_yaml_file(Path(path))  # plain data only, never objects
    if raw is None:
        raise ConfigError(str(path), "is empty")
    return raw


def load_scenario(path) -> Scenario:
    """Read and validate a scenario YAML file (one follower)."""
    raw = _read_config(path)
    if is_formation(raw):
        raise ConfigError("followers", "this is a formation (refmrac-run, refmrac-sim and refmrac-params take "
                                       "it); this needs a one-follower scenario")
    return scenario_from_dict(raw)


# ---------------------------------------------------------------------------
# Formations (issue #14): one leader, followers that track it or each other
# ---------------------------------------------------------------------------

_FORMATION_TOP = {k: v for k, v in _TOP.items() if k != "plant"} | {"followers": True}
_FOLLOWER = {"name": True, "tracks": True, "plant": True, "scheme": False, "controller": False,
             "publish_state": False}


@dataclass
class FormationMember:
    """One follower of a formation: whom it tracks, and its pair as a one-follower :class:`Scenario`.

    In ``pair`` the tracked member is the leader: the real leader, or the
    tracked follower's plant with no loop of its own (``k_1m = 0``).
    """

    name: str
    tracks: str
    publish_state: bool
    pair: Scenario


@dataclass
class Formation(_Timed):
    """A validated formation: the members in the order their ``tracks`` links allow."""

    name: str
    description: str
    rate: float
    duration: float
    members: list[FormationMember]
    raw: dict = field(default_factory=dict)

    def with_overrides(self, *, rate: float | None = None, duration: float | None = None,
                       scheme: str | None = None) -> Formation:
        """The same formation with a different rate, duration or top-level scheme (re-validated)."""
        return formation_from_dict(_overridden(self.raw, rate, duration, scheme))

    @property
    def leader_pair(self) -> Scenario:
        """The pair of a follower that tracks the leader itself: its leader is the formation's."""
        stars = [m.pair for m in self.members if m.tracks == "leader"]
        # the leader publishes y_m0 when any follower measures it: prefer a pair that has the leader's C_m0
        return next((p for p in stars if p.C_m0 is not None), stars[0])

    def make_leader(self) -> Leader:
        return self.leader_pair.make_leader()

    def make_followers(self):
        """Fresh :class:`refmrac_ros.core.formation.Follower` objects, in the order of the links."""
        from refmrac_ros.core.formation import Follower

        return [Follower(m.name, m.tracks, m.pair.make_plant(), m.pair.make_controller()) for m in self.members]


def _uses_x_m(scheme: str) -> bool:
    return scheme.endswith("_xm")


def formation_from_dict(raw) -> Formation:
    """Validate a parsed formation mapping (a ``followers:`` list in place of ``plant:``).

    Each follower has ``name``, ``tracks`` (``leader`` or another follower's
    name), its ``plant``, and optionally its ``scheme``, ``controller``
    (entries over the top-level ``controller``) and ``publish_state``. Every
    error names the follower: unknown names, cycles, duplicate names, more
    than 64 followers, an ``x_m`` scheme behind a follower that does not
    publish its state, and every pair's own checks (assumptions (A1), (A2),
    relative degrees, the tracked member's order as ``n_m``).
    """
    from refmrac_ros.core.formation import LEADER, MAX_FOLLOWERS, formation_order

    check_keys(raw, "", _FORMATION_TOP)
    name = raw["name"]
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):
        raise ConfigError("name", "must be 1-64 characters of letters, digits, '_', '.', '-' (it names the run folder)")
    fl = raw["followers"]
    if not isinstance(fl, list) or not fl:
        raise ConfigError("followers", "must be a list of one or more followers")
    if len(fl) > MAX_FOLLOWERS:
        raise ConfigError("followers", f"{len(fl)} followers, more than the {MAX_FOLLOWERS} supported")
    entries: dict[str, tuple[int, dict]] = {}
    for i, f in enumerate(fl):
        f = check_keys(f, f"followers[{i}]", _FOLLOWER)
        name = f["name"]
        if not isinstance(name, str) or not FOLLOWER_NAME_RE.fullmatch(name) or name == LEADER:
            raise ConfigError(f"followers[{i}].name", f"must be 1-32 letters, digits and '_', starting with a letter, "
                                                      f"and not 'leader' (it is the follower's ROS namespace), "
                                                      f"got {_show(name)}")
        if name in entries:
            raise ConfigError(f"followers[{i}].name", f"duplicate name {name!r} (also followers[{entries[name][0]}])")
        if not isinstance(f["tracks"], str):
            raise ConfigError(f"followers[{i}].tracks", f"must be 'leader' or a follower's name, got {_show(f['tracks'])}")
        entries[name] = (i, f)
    order = formation_order({n: f["tracks"] for n, (_, f) in entries.items()})
    schemes = {n: _guard(f"followers[{i}].scheme", check_scheme, f.get("scheme", raw["scheme"]))
               for n, (i, f) in entries.items()}
    members: list[FormationMember] = []
    for name in order:
        i, f = entries[name]
        where = f"followers[{i}]"
        publish = boolean(f.get("publish_state", uses_state_feedback(schemes[name])), f"{where}.publish_state")
        ctrl = f.get("controller", {})
        if not isinstance(ctrl, dict):
            raise ConfigError(f"{where}.controller", "must be a mapping (entries over the top-level controller)")
        whom = f["tracks"]
        if whom == LEADER:
            leader_raw = raw["leader"]
            if "C_m0" in leader_raw and not uses_leader_partial_state(schemes[name]):
                leader_raw = {k: v for k, v in leader_raw.items() if k != "C_m0"}   # for another follower's ps_ym0
        else:
            j, g = entries[whom]
            tracked = next(m for m in members if m.name == whom)
            if _uses_x_m(schemes[name]) and not tracked.publish_state:
                raise ConfigError(f"{where}.scheme", f"{schemes[name]} needs the state x of {whom!r}, which does "
                                                     f"not publish it; give followers[{j}] publish_state: true")
            if uses_leader_partial_state(schemes[name]):
                raise ConfigError(f"{where}.scheme", f"{schemes[name]} measures the leader's y_m0 = C_m0 x_m: it "
                                                     f"tracks the leader only, not the follower {whom!r}")
            if _uses_x_m(schemes[name]) and uses_partial_state(schemes[whom]):
                raise ConfigError(f"{where}.scheme", f"{schemes[name]} needs the state x of {whom!r}, a "
                                                     f"partial-state follower (its signals carry y_0 before x); "
                                                     f"use a y_m scheme behind it")
            if tracked.pair.u_hold == "ramp":
                raise ConfigError(f"followers[{j}].controller.u_hold",
                                  f"ramp: the u of {whom!r} is the leader input u_m of {name!r}, which the sampled "
                                  f"design takes as held; use u_hold: ramp only on followers no one tracks")
            pred = check_keys(g["plant"], f"followers[{j}].plant", _PLANT)
            n_pred = _model(pred, f"followers[{j}].plant").n
            leader_raw = {k: pred[k] for k in ("model", "A", "b", "c", "x0", "states") if k in pred}
            leader_raw.update(k_1m=[0.0] * n_pred, reference=0.0)
            leader_raw.pop("C_m0", None)
        pair_raw = {"name": f"{raw['name']}.{name}"[:64], "description": raw.get("description", ""),
                    "scheme": schemes[name], "rate": raw["rate"], "duration": raw["duration"], "plant": f["plant"],
                    "leader": leader_raw, "controller": {**raw["controller"], **ctrl}}
        try:
            pair = scenario_from_dict(pair_raw, leader_loop=whom == LEADER)
        except RefmracError as exc:
            what = exc.field
            if whom != LEADER and what.startswith("leader"):
                what = f"tracks ({whom}'s plant as its leader){what[len('leader'):]}"
            raise exc.at(f"{where}.{what}" if what else where) from None
        members.append(FormationMember(name, whom, publish, pair))
    return Formation(raw["name"], raw.get("description", ""), members[0].pair.rate, members[0].pair.duration, members, raw)


def scenario_of(cfg: Scenario | Formation) -> Scenario:
    """The scenario that stands for ``cfg``: itself, or a formation's leader pair (rate, duration, leader)."""
    return cfg.leader_pair if isinstance(cfg, Formation) else cfg


def load_config(path) -> Scenario | Formation:
    """Read and validate a scenario or a formation YAML file (a formation has a ``followers:`` list)."""
    raw = _read_config(path)
    return formation_from_dict(raw) if is_formation(raw) else scenario_from_dict(raw)
