"""Node parameters: generated from a scenario, and turned back into core objects.

ROS-free on purpose: the nodes read their parameters into plain dicts and
call :func:`build_leader`, :func:`build_plant` or :func:`build_controller`,
which validate every value and raise :class:`~refmrac_ros.errors.ConfigError`
naming the parameter.  :func:`params_for` writes the standard
``node_name: ros__parameters:`` form used with ``--params-file``.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass

import numpy as np
import yaml

from refmrac_ros.config import Scenario, parse_changes
from refmrac_ros.core.controller import DEFAULT_DESIGN, AdaptiveController, valid_rate
from refmrac_ros.core.disturbance import MeasurementNoise, parse_input_disturbance, parse_seed
from refmrac_ros.core.laws import DEFAULT_LAW, LAWS, AdaptiveLaw, default_law
from refmrac_ros.core.lti import U_HOLDS, StateSpace
from refmrac_ros.core.partial_state import check_sensors
from refmrac_ros.core.reference import parse_reference
from refmrac_ros.core.robust import RobustLaw
from refmrac_ros.core.schemes import (
    check_scheme,
    is_baseline,
    uses_leader_observer,
    uses_leader_partial_state,
    uses_state_feedback,
)
from refmrac_ros.core.systems import Leader, Plant
from refmrac_ros.errors import ConfigError, RefmracError
from refmrac_ros.names import CLOCK_TOPIC, START_TOPIC
from refmrac_ros.record.settings import RecorderSettings, recorder_settings  # noqa: F401  (re-exported)
from refmrac_ros.validators import (
    MAX_WALL_RATE,
    MAX_WINDOW_SAMPLES,
    boolean,
    choice,
    integer,
    number,
    run_id_of,  # noqa: F401  (re-exported)
    show,
)
from refmrac_ros.yamltext import MAX_TEXT_PARAM, load_yaml

CLOCK_MODES = ("wall", "sim")
NODE_NAMES = ("leader", "follower", "controller", "recorder")

#: Parameters every node of a run shares.
COMMON_DEFAULTS = {
    "rate": 100.0,            # Hz
    "clock": "wall",          # wall | sim
    "steps": 0,               # samples to run; 0 = until stopped
    "leader_ns": "/leader",
    "follower_ns": "/follower",
    "controller_ns": "/controller",
    "wait_for_start": False,  # wait for the start message (refmrac-run's, or refmrac-start's for nodes started by hand)
    "orchestrated": False,    # refmrac-run stops the node: it does not exit by itself after its steps
    "start_topic": START_TOPIC,  # a run split across hosts: each side's start message, in its own clock
    "rt_priority": 0,         # wall mode: SCHED_FIFO priority 1-99 of the node; 0 = normal scheduling
    "run_id": "",             # the run's id: written into every sample's frame_id; others' samples are foreign
    "scenario_hash": "",      # what the nodes run (refmrac-params): refmrac-start refuses nodes whose hashes differ
}


def _flat(A: np.ndarray) -> list[float]:
    return [float(v) for v in np.asarray(A, dtype=float).reshape(-1)]


def common_params(sc: Scenario, clock: str, steps: int | None = None) -> dict:
    if clock not in CLOCK_MODES:
        raise ConfigError("clock", f"must be one of {', '.join(CLOCK_MODES)}, got {clock!r}")
    return dict(COMMON_DEFAULTS, rate=float(sc.rate), clock=clock, steps=int(sc.steps if steps is None else steps),
                use_sim_time=(clock == "sim"))


def leader_params(sc: Scenario) -> dict:
    # Like the follower, the leader owns its sample times (it paces itself on
    # /clock in sim mode), so its node clock is not driven by /clock.
    return {"A": _flat(sc.leader.A), "b": _flat(sc.leader.b), "c": _flat(sc.leader.c),
            "x0": _flat(sc.leader_x0), "k_1m": _flat(sc.k_1m),
            "reference": json.dumps(sc.reference_desc), "window": 50, "use_sim_time": False,
            "noise_std": float(sc.leader_noise.std), "noise_seed": int(sc.leader_noise.seed),
            **_sensor_params(sc.C_m0, "C_m0", "n_m0")}


def _sensor_params(C, key: str, rows: str) -> dict:
    """``C_0``/``C_m0`` as node parameters: the matrix row-major and its row count (none: no keys)."""
    return {} if C is None else {key: _flat(C), rows: int(C.shape[0])}


def _sensors_of(p: dict, key: str, rows: str, n: int) -> np.ndarray | None:
    """The sensor matrix of :func:`_sensor_params` from node parameters (None when ``rows`` is 0)."""
    k = integer(p.get(rows, 0), rows, 0, 20)
    if k == 0:
        return None
    return _vec(p, key, k * n).reshape(k, n)


def follower_params(sc: Scenario) -> dict:
    # The follower is the source of sim time (it publishes /clock), so its own
    # clock stays on wall time, as a simulator's does.
    changes = [{"at": ch.at, "A": ch.model.A.tolist(), "b": ch.model.b.tolist(), "c": ch.model.c.tolist()}
               for ch in sc.changes]
    return {"A": _flat(sc.plant.A), "b": _flat(sc.plant.b), "c": _flat(sc.plant.c),
            "x0": _flat(sc.plant_x0), "publish_state": uses_state_feedback(sc.scheme), "use_sim_time": False,
            "clock_every": 1, "noise_std": float(sc.noise.std), "noise_seed": int(sc.noise.seed),
            "input_disturbance": json.dumps(sc.disturbance_desc) if sc.disturbance_desc is not None else "",
            "changes": json.dumps(changes) if changes else "", **_sensor_params(sc.C_0, "C_0", "n_0"),
            **_u_hold_params(sc)}


def _u_hold_params(sc: Scenario) -> dict:
    """``u_hold`` for the controller and the follower alike, given only when it is not the default ``zoh``."""
    return {"u_hold": sc.u_hold} if sc.u_hold != "zoh" else {}


def controller_params(sc: Scenario) -> dict:
    G = np.asarray(sc.Gamma, dtype=float)
    p = {"scheme": sc.scheme, "n": int(sc.plant.n), "n_m": int(sc.leader.n), "P_m": _flat(sc.P_m),
         "Gamma": _flat(G.reshape(-1)), "gamma": float(sc.gamma), "sign_kp": int(sc.sign_kp),
         "theta0": _flat(sc.theta0), "rho0": float(sc.rho0), "hold": sc.hold,
         "stale_periods": 5.0, "max_clock_offset": 1.0, "safe_mode": "hold", "u_safe": 0.0, "metrics_window": 10.0,
         "adaptive": bool(sc.adaptive), "design": sc.controller_design,
         **{k: float(v) for k, v in sc.robust.as_dict().items()}, **law_params(sc.law, sc.theta0, sc.rho0)}
    if sc.diff_tau is not None:
        p["diff_tau"] = float(sc.diff_tau)
    if sc.Lambda is not None:
        p["Lambda"] = _flat(sc.Lambda)
    if sc.Lambda_e is not None:
        p["Lambda_e"] = _flat(sc.Lambda_e)
    if sc.n_0:
        p["n_0"] = sc.n_0
    if sc.n_m0:
        p["n_m0"] = sc.n_m0
    p.update(_u_hold_params(sc))
    return p


def law_params(law: AdaptiveLaw, theta0: np.ndarray, rho0: float) -> dict:
    """Node parameters of the adaptive law (the node rebuilds ``P(0)`` from ``theta0``,
    ``rho0`` and ``P0_scale`` with the same function, so it runs the same ``P(0)`` bit for bit).
    """
    ls = law.kind == "least_squares"
    P0 = np.diag(law.covariance(theta0, rho0)) if ls and not law.P0_scale else np.zeros(1)
    return {"law": law.kind, "P0_scale": float(law.P0_scale), "P0": _flat(P0), "reset": float(law.reset),
            "forgetting": float(law.forgetting), "P_max_factor": float(law.P_max_factor), "k_bar": float(law.k_bar),
            "leader_factor": float(law.leader_factor), "noise_offset": float(law.noise_offset)}


def build_law(p: dict) -> AdaptiveLaw:
    """The adaptive law from the node parameters of :func:`law_params`.

    Least squares without ``P0_scale`` and ``P0`` (their defaults, 0 and ``[0.0]``) takes its default
    settings at the node's rate (:func:`refmrac_ros.core.laws.default_law`), as a scenario that names none.
    """
    kind = choice(p.get("law", DEFAULT_LAW), "law", LAWS)
    kw = {key: number(p.get(key, default), key, lo=0.0, hi=1e12)
          for key, default in (("P0_scale", 0.0), ("reset", 0.0), ("forgetting", 0.0), ("P_max_factor", 1.0),
                               ("k_bar", 0.0), ("leader_factor", 0.0))}
    kw["noise_offset"] = number(p.get("noise_offset", 0.0), "noise_offset", lo=0.0, hi=1e30)
    if kind == "least_squares" and not kw["P0_scale"]:
        P0 = _vec(p, "P0") if "P0" in p else np.zeros(1)
        if P0.size == 1 and P0[0] == 0.0:       # neither given: the defaults at this rate
            base = default_law(kind, 1.0 / rate_of(p))
            kw["P0_scale"] = base.P0_scale
            kw["leader_factor"] = kw["leader_factor"] or base.leader_factor
        else:
            kw["P0"] = P0.tolist()
    try:
        return AdaptiveLaw(kind, **kw)
    except RefmracError as exc:
        raise exc.at(exc.field or "law") from None


def params_for(sc: Scenario, clock: str = "sim", steps: int | None = None, nodes=NODE_NAMES[:3],
               extra: dict | None = None) -> dict:
    """``{node_name: {"ros__parameters": {...}}}`` for a scenario."""
    common = common_params(sc, clock, steps)
    # A sim-mode recorder logs in the run's sim time, following /clock itself (rosbag2's use_sim_time).
    recorder = {"time_base": "sim", "clock_topics": [CLOCK_TOPIC], "use_sim_time": False} if clock == "sim" else {}
    makers = {"leader": leader_params, "follower": follower_params, "controller": controller_params,
              "recorder": lambda s: recorder}
    out = {}
    for name in nodes:
        p = dict(common)
        p.update(makers[name](sc))
        p.update((extra or {}).get(name, {}))
        out[name] = {"ros__parameters": p}
    return out


def dump_params(params: dict) -> str:
    """The params dict as YAML for ``--params-file`` (flow lists, stable order)."""
    class _Dumper(yaml.SafeDumper):
        pass

    def _list(d, data):
        return d.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)

    def _str(d, data):
        # PyYAML quotes what YAML 1.1 reads as a number; rcl's parser also reads 1.2 forms such as 12e3
        # (a run id of hex digits can look so): quote those too, or the node gets a double.
        style = "'" if _YAML12_NOT_TEXT.fullmatch(data) else None
        return d.represent_scalar("tag:yaml.org,2002:str", data, style=style)

    _Dumper.add_representer(list, _list)
    _Dumper.add_representer(str, _str)
    return yaml.dump(params, Dumper=_Dumper, sort_keys=False, width=120)


#: Plain scalars that a YAML 1.2 reader (rcl's) takes for a number, a bool or null rather than text.
_YAML12_NOT_TEXT = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?|0o[0-7]+|0x[0-9a-fA-F]+"
                              r"|[-+]?\.(inf|Inf|INF)|\.(nan|NaN|NAN)|true|True|TRUE|false|False|FALSE|null|Null|NULL|~|")


# ---------------------------------------------------------------------------
# Node parameters -> core objects
# ---------------------------------------------------------------------------

def _get(p: dict, key: str):
    if key not in p or p[key] is None:
        raise ConfigError(key, "parameter is required")
    return p[key]


def _vec(p: dict, key: str, size: int | None = None) -> np.ndarray:
    v = _get(p, key)
    if isinstance(v, (str, bytes, bool)) or not hasattr(v, "__len__"):
        raise ConfigError(key, f"must be an array of doubles, got {type(v).__name__}")
    arr = np.asarray(list(v), dtype=float)
    if arr.size == 0:
        raise ConfigError(key, "must not be empty")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(key, "entries must be finite")
    if np.max(np.abs(arr)) > 1e9:
        raise ConfigError(key, "entries must be at most 1e9 in magnitude")
    if size is not None and arr.size != size:
        raise ConfigError(key, f"must have {size} entries, got {arr.size}")
    return arr


def _model(p: dict) -> StateSpace:
    A = _vec(p, "A")
    n = int(round(math.sqrt(A.size)))
    if n * n != A.size:
        raise ConfigError("A", f"must have n*n entries (row-major), got {A.size}")
    b = _vec(p, "b", n)
    c = _vec(p, "c", n)
    try:
        return StateSpace.from_arrays(A.reshape(n, n), b, c)
    except RefmracError as exc:
        raise exc.at("A") from None


def rate_of(p: dict) -> float:
    return valid_rate(_get(p, "rate"))


def clock_of(p: dict) -> str:
    """``clock``: wall or sim; wall mode at most :data:`~refmrac_ros.validators.MAX_WALL_RATE`."""
    clock = _get(p, "clock")
    if clock not in CLOCK_MODES:
        raise ConfigError("clock", f"must be one of {', '.join(CLOCK_MODES)}, got {clock!r:.40}")
    check_wall_rate(clock, rate_of(p), "rate")
    return clock


def check_wall_rate(clock: str, rate: float, field: str) -> None:
    """Wall mode runs in real time: refuse a rate the nodes cannot keep up with."""
    if clock == "wall" and rate > MAX_WALL_RATE:
        raise ConfigError(field, f"wall mode runs at most {MAX_WALL_RATE:g} Hz in real time, got {rate:g}; "
                                 "use the sim clock for faster rates")


def steps_of(p: dict) -> int:
    s = _get(p, "steps")
    if isinstance(s, bool) or not isinstance(s, int) or s < 0:
        raise ConfigError("steps", f"must be a non-negative integer, got {s!r:.40}")
    return s


def _json_param(p: dict, key: str):
    """A YAML/JSON string parameter as plain data (``""`` or absent: None); never evaluated."""
    text = p.get(key, "")
    if text is None or text == "":
        return None
    if not isinstance(text, str) or len(text) > MAX_TEXT_PARAM:
        raise ConfigError(key, f"must be a YAML/JSON string of at most {MAX_TEXT_PARAM} characters")
    return load_yaml(text, key)


def build_plant(p: dict) -> Plant:
    """The follower plant, with its noise, input disturbance and scheduled changes, from its node parameters."""
    model = _model(p)
    rate = rate_of(p)
    dist = _json_param(p, "input_disturbance")
    dist = parse_input_disturbance(dist, "input_disturbance") if dist is not None else None
    changes = _json_param(p, "changes")
    steps = p.get("steps", 0)
    duration = steps / rate if isinstance(steps, int) and not isinstance(steps, bool) and steps > 0 else math.inf
    changes = parse_changes(changes, model, None, duration, "changes") if changes is not None else ()
    C_0 = _sensors_of(p, "C_0", "n_0", model.n)
    if C_0 is not None:
        check_sensors(model, C_0, "C_0")
    return Plant(model, 1.0 / rate, _vec(p, "x0", model.n), changes, _noise(p), dist, C_0,
                 choice(p.get("u_hold", "zoh"), "u_hold", U_HOLDS))


def _noise(p: dict) -> MeasurementNoise:
    std = number(p.get("noise_std", 0.0), "noise_std", lo=0.0)
    return MeasurementNoise(std, parse_seed(p.get("noise_seed", 0), "noise_seed"))


def build_leader(p: dict) -> Leader:
    """The leader (model, loop gain, reference input) from its node parameters."""
    model = _model(p)
    text = _get(p, "reference")
    if not isinstance(text, str) or len(text) > MAX_TEXT_PARAM:
        raise ConfigError("reference", f"must be a YAML/JSON string of at most {MAX_TEXT_PARAM} characters")
    desc = load_yaml(text, "reference")  # plain data only; never evaluated
    ref = parse_reference(desc, "reference")
    k = _vec(p, "k_1m", model.n)
    if np.max(np.linalg.eigvals(model.A + np.outer(model.b, k)).real) >= 0:
        raise ConfigError("k_1m", "leader loop A_m + b_m k_1m^T is not stable")
    C_m0 = _sensors_of(p, "C_m0", "n_m0", model.n)
    if C_m0 is not None:
        check_sensors(model, C_m0, "C_m0")
    return Leader(model, k, ref, 1.0 / rate_of(p), _vec(p, "x0", model.n), _noise(p), C_m0)


def build_controller(p: dict) -> AdaptiveController:
    """The adaptive controller from its node parameters (no leader model needed)."""
    scheme = check_scheme(_get(p, "scheme"))
    n, n_m = _get(p, "n"), _get(p, "n_m")
    for key, v in (("n", n), ("n_m", n_m)):
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 20:
            raise ConfigError(key, f"must be an integer from 1 to 20, got {v!r:.40}")
    G = _vec(p, "Gamma")
    Lam = _vec(p, "Lambda") if not uses_state_feedback(scheme) else None
    Lam_e = _vec(p, "Lambda_e") if uses_leader_observer(scheme) or uses_leader_partial_state(scheme) else None
    n_0 = integer(p.get("n_0", 0), "n_0", 0, 20)
    n_m0 = integer(p.get("n_m0", 0), "n_m0", 0, 20)
    diff_tau = _get(p, "diff_tau") if is_baseline(scheme) else None
    adaptive = boolean(p.get("adaptive", True), "adaptive")
    robust_kw = {}
    for key in RobustLaw().as_dict():
        robust_kw[key] = number(p.get(key, 0.0), key, lo=0.0)
    try:
        robust = RobustLaw(**robust_kw)
    except RefmracError as exc:
        raise exc.at(exc.field or "robust") from None
    law = build_law(p)
    rho0 = number(_get(p, "rho0"), "rho0")
    theta0 = _vec(p, "theta0")
    nt = theta0.size
    if G.size == 1:
        Gamma = float(G[0])
    elif G.size == nt:
        Gamma = G
    elif G.size == nt * nt:
        Gamma = G.reshape(nt, nt)
    else:
        raise ConfigError("Gamma", f"must have 1, n_theta = {nt} or n_theta^2 entries, got {G.size}")
    try:
        return AdaptiveController(scheme=scheme, n=n, n_m=n_m, P_m=_vec(p, "P_m"), rate=_get(p, "rate"), Gamma=Gamma,
                                  gamma=_get(p, "gamma"), sign_kp=_get(p, "sign_kp"), theta0=theta0, rho0=rho0,
                                  Lambda=Lam, Lambda_e=Lam_e, hold=p.get("hold", "foh"), robust=robust,
                                  diff_tau=diff_tau, adaptive=adaptive, design=p.get("design", DEFAULT_DESIGN),
                                  law=law, n_0=n_0, n_m0=n_m0, u_hold=p.get("u_hold", "zoh"))
    except RefmracError as exc:
        # Node parameters are flat: a core path such as "plant.A" names the parameter "plant".
        raise exc.at(exc.field.split(".")[0] or "controller") from None


# ---------------------------------------------------------------------------
# Node-level settings (checked here, ROS-free, so that they are tested without rclpy)
# ---------------------------------------------------------------------------

def rt_priority_of(p: dict) -> int:
    """``rt_priority``: SCHED_FIFO priority 1-99 of a node, 0 = normal scheduling."""
    return integer(p.get("rt_priority", 0), "rt_priority", 0, 99)


@dataclass(frozen=True)
class ControllerNodeSettings:
    """What the controller node does around the controller: safe output, staleness, metrics."""

    u_safe: float | None        # None: hold the last good u
    stale_periods: float
    metrics_window: float
    leader_kind: str = "leader"   # leader | follower (a chain: leader_ns is the tracked follower's)
    phase: float = 0.5            # wall mode: fraction of the period at which it ticks
    max_clock_offset: float = 1.0  # wall mode: s an input's sender's clock may be from this node's


#: What a controller node tracks: the leader's signals, or a follower's signals and u.
LEADER_KINDS = ("leader", "follower")


def controller_node_settings(p: dict, rate: float = 100.0) -> ControllerNodeSettings:
    """``safe_mode``, ``u_safe``, ``stale_periods``, ``metrics_window``, ``leader_kind``, ``phase`` and ``max_clock_offset``
    of the controller node at ``rate`` (Hz).
    """
    mode = p.get("safe_mode", "hold")
    if mode not in ("hold", "value"):
        raise ConfigError("safe_mode", f"must be hold or value, got {mode!r:.40}")
    u_safe = number(p.get("u_safe", 0.0), "u_safe") if mode == "value" else None
    phase = number(p.get("phase", 0.5), "phase", lo=0.0, hi=0.999)
    return ControllerNodeSettings(u_safe, number(p.get("stale_periods", 5.0), "stale_periods", positive=True),
                                  number(p.get("metrics_window", 10.0), "metrics_window", positive=True,
                                         hi=min(1e5, MAX_WINDOW_SAMPLES / rate)),
                                  choice(p.get("leader_kind", "leader"), "leader_kind", LEADER_KINDS), phase,
                                  number(p.get("max_clock_offset", 1.0), "max_clock_offset", lo=0.0, hi=3600.0))


def follower_clock_every(p: dict) -> int:
    """``clock_every``: publish ``/clock`` every that many samples (sim mode)."""
    return integer(p.get("clock_every", 1), "clock_every", 1, 1000)


def follower_record_window(p: dict, max_window: int) -> int:
    """``record_window``: sim mode, how many samples the follower may be ahead of the recorder (0: no wait)."""
    return integer(p.get("record_window", 0), "record_window", 0, max_window)


NAMESPACE_RE = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]{0,63}){0,8}/?")


def namespace_of(p: dict, key: str) -> str:
    """A topic namespace parameter (``leader_ns`` ...): ``/a/b`` style, ROS name rules, or ``""``/``/``."""
    v = p.get(key, COMMON_DEFAULTS[key])
    if not isinstance(v, str) or not NAMESPACE_RE.fullmatch(v):
        raise ConfigError(key, f"must be a namespace like /leader (ROS name rules), got {show(v)}")
    return v


TOPIC_RE = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]{0,63}){1,9}")


def topic_of(p: dict, key: str) -> str:
    """A topic name parameter (``clock_topic``): absolute, ROS name rules."""
    v = p.get(key)
    if not isinstance(v, str) or not TOPIC_RE.fullmatch(v):
        raise ConfigError(key, f"must be an absolute topic name like /f1/clock (ROS name rules), got {show(v)}")
    return v


def topics_of(p: dict, key: str) -> list[str]:
    """A list of topic names (``pace_topics``): 1 to 64, each as :func:`topic_of`, none twice."""
    v = p.get(key)
    if not isinstance(v, list) or not 1 <= len(v) <= 64:
        raise ConfigError(key, f"must be a list of 1 to 64 topic names, got {show(v)}")
    for i, t in enumerate(v):
        topic_of({f"{key}[{i}]": t}, f"{key}[{i}]")
    if len(set(v)) != len(v):
        raise ConfigError(key, "names a topic twice")
    return list(v)


def leader_window(p: dict, max_window: int) -> int:
    """``window``: samples the leader may run ahead in sim mode."""
    return integer(p.get("window", 50), "window", 1, max_window)


