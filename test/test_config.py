"""Scenario configs and reference-input descriptions."""

import copy
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core.reference import parse_reference
from refmrac_ros.errors import AssumptionError, ConfigError, DimensionError, RefmracError

CONFIGS = sorted(p for p in Path("config").glob("fig*.yaml") if not p.name.endswith(".params.yaml"))


def base():
    return yaml.safe_load(Path("config/fig1.yaml").read_text())


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_shipped_configs_load(path):
    sc = load_scenario(path)
    assert sc.scheme == "of_ym" and sc.rate == 100.0 and sc.steps == 10_000
    assert np.allclose(sc.theta0, 1.1 * sc.design.theta)
    assert sc.rho0 == pytest.approx(1.1 * -0.022966)


def test_damage_scenario_loads():
    sc = load_scenario("config/damage.yaml")
    assert sc.duration == 150.0 and len(sc.changes) == 1 and sc.changes[0].at == 50.0
    assert np.allclose(sc.changes[0].model.b, 0.5 * sc.plant.b)
    assert not sc.noise.active and sc.disturbance_desc is None and not sc.robust.active


def _converges(sc) -> tuple[bool, str]:
    """The true error over the last 10 s below 1e-3 rad and 1 % of its peak: re-adapted after the damage."""
    from refmrac_ros.core.simulate import simulate

    r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    e = np.abs(r.e)
    last = e[-round(10 * sc.rate):].max()
    return bool(np.all(np.isfinite(e)) and last < 1e-3 and last < 0.01 * e.max()), f"last 10 s {last:.3g}"


#: An option line of config/damage.yaml: ``  # key: {flow mapping}  # meaning``.
OPTION = re.compile(r"^(\s+)# (\w+: \{.*\})(\s+#.*)?$")


def test_every_commented_option_of_the_damage_config_runs_and_converges():
    """Uncommented one at a time, each real-world option of ``config/damage.yaml`` loads with the value shown,
    is in effect, and the run still converges after the damage (issue #17: the values shown must work).
    """
    from refmrac_ros.yamltext import load_yaml

    lines = Path("config/damage.yaml").read_text().splitlines()
    options = [i for i, ln in enumerate(lines) if OPTION.match(ln)]
    keys = [OPTION.match(lines[i]).group(2).split(":")[0] for i in options]
    assert sorted(set(keys)) == ["input_disturbance", "noise", "robust"] and len(options) >= 10, keys
    for i in options:
        indent, option = OPTION.match(lines[i]).groups()[:2]
        sc = scenario_from_dict(load_yaml("\n".join(lines[:i] + [indent + option] + lines[i + 1:])))
        assert sc.noise.active or sc.leader_noise.active or sc.disturbance_desc is not None or sc.robust.active, option
        ok, how = _converges(sc)
        assert ok, (option, how)


def test_the_every_condition_config_has_every_condition_and_converges():
    sc = load_scenario("config/every_condition.yaml")
    assert len(sc.changes) == 1 and sc.noise.active and sc.leader_noise.active and sc.disturbance_desc is not None
    assert sc.robust.theta_max > 0 and sc.robust.sigma0 > 0 and sc.robust.dead_zone > 0
    ok, how = _converges(sc)
    assert ok, how


def test_conditions_config_forms():
    raw = base()
    from refmrac_ros.core.aircraft import aircraft

    A2 = aircraft().A.copy()
    A2[2, 2] *= 2.0   # twice the pitch damping M_q
    raw["plant"].update(noise={"std": 1e-4, "seed": 3},
                        input_disturbance={"sum": [{"step": {"time": 2, "value": 0.1}},
                                                   {"noise": {"std": 0.01, "bandwidth": 4.0}}]},
                        changes=[{"at": 20.0, "A": A2.tolist()},
                                 {"at": 40.0, "b_scale": 0.5}])
    raw["leader"]["noise"] = {"std": 2e-4}
    sc = scenario_from_dict(raw)
    assert sc.noise.std == 1e-4 and sc.noise.seed == 3 and sc.leader_noise.std == 2e-4
    assert [c.at for c in sc.changes] == [20.0, 40.0]
    # the second change starts from the first: A stays replaced, b is halved
    assert np.array_equal(sc.changes[1].model.A, A2)
    assert np.allclose(sc.changes[1].model.b, 0.5 * sc.plant.b)
    d = sc.make_disturbance()
    assert len(d.deterministic) == 1 and len(d.noise) == 1 and d.noise[0].bandwidth == 4.0


def test_reference_inputs_of_section6():
    t = np.linspace(0, 20, 7)
    assert np.allclose(parse_reference({"preset": "fig1"})(t), 300.0)
    assert np.allclose(parse_reference({"preset": "fig2"})(t), 300 * np.sin(0.3 * t))
    f4 = 300 * np.sin(0.3 * t) + 250 * np.sin(0.5 * t) + 200 * np.sin(0.7 * t)
    assert np.allclose(parse_reference({"preset": "fig4"})(t), f4)
    desc = {"sum": [{"constant": 10}, {"step": {"time": 5, "value": 2}}, {"sine": {"amplitude": 1, "frequency": 2, "phase": 0.5}}]}
    assert np.allclose(parse_reference(desc)(t), 10 + np.where(t >= 5, 2, 0) + np.sin(2 * t + 0.5))
    assert parse_reference(desc).at(6.0) == pytest.approx(12 + np.sin(12.5))


@pytest.mark.parametrize("desc,field", [
    ({"sine": {"amplitude": 1}}, "leader.reference.sine.frequency"),
    ({"cosine": 1}, "leader.reference.cosine"),
    ({"sum": []}, "leader.reference.sum"),
    ("__import__('os').system('true')", "leader.reference"),
    ({"constant": "1+1"}, "leader.reference.constant"),
    ({"preset": "fig9"}, "leader.reference.preset"),
])
def test_bad_reference_inputs_name_the_field(desc, field):
    with pytest.raises(ConfigError) as exc:
        parse_reference(desc)
    assert exc.value.field == field


def mutate(path, value):
    raw = base()
    d = raw
    keys = path.split(".")
    for k in keys[:-1]:
        d = d[k]
    if value is KeyError:
        del d[keys[-1]]
    else:
        d[keys[-1]] = value
    return raw


@pytest.mark.parametrize("path,value,field,reason,kind", [
    ("rate", 0, "rate", "positive", ConfigError),
    ("rate", "fast", "rate", "number", ConfigError),
    ("scheme", "pid", "scheme", "one of", ConfigError),
    ("controller.Gamma", -5, "controller.Gamma", "positive", ConfigError),
    ("controller.sign_kp", 1, "controller.sign_kp", "differs", AssumptionError),
    ("controller.sign_kp", 2, "controller.sign_kp", "-1 or +1", ConfigError),
    ("controller.P_m", [1, -2, 1], "controller.P_m", "stable", ConfigError),
    ("controller.P_m", [1, 1], "controller.P_m", "degree", DimensionError),
    ("controller.Lambda", {"roots": [-2, -2]}, "controller.Lambda", "degree", DimensionError),
    ("controller.Lambda", {"roots": [2, -2, -2]}, "controller.Lambda", "stable", ConfigError),
    ("controller.rho0", 1.0, "controller.rho0", "sign of k_p", ConfigError),
    ("controller.bogus", 1, "controller.bogus", "unknown key", ConfigError),
    ("plant.model", KeyError, "plant.A", "missing", ConfigError),
    ("name", "../../etc", "name", "letters", ConfigError),
])
def test_bad_scenarios_name_the_field(path, value, field, reason, kind):
    """One taxonomy: arguments are ConfigError, sizes DimensionError, (A1)/(A2) AssumptionError; all name the field."""
    with pytest.raises(RefmracError) as exc:
        scenario_from_dict(mutate(path, value))
    assert type(exc.value) is kind, repr(exc.value)
    assert exc.value.field == field, str(exc.value)
    assert reason in str(exc.value)
    assert str(exc.value) == f"{exc.value.field}: {exc.value.reason}"


def test_explicit_matrices_and_lqr_leader():
    raw = base()
    from refmrac_ros.core.aircraft import A_a, b_a, c_a

    raw["plant"] = {"A": A_a.tolist(), "b": b_a.tolist(), "c": c_a.tolist()}
    raw["leader"]["k_1m"] = {"lqr": {"Q": np.diag([0, 0, 0, 1.0]).tolist(), "R": 1e-6}}
    sc = scenario_from_dict(raw)
    assert np.allclose(sc.k_1m, [0.011282, -0.30691, 262.0565, 999.9435], atol=1e-3)
    assert np.max(np.linalg.eigvals(sc.leader.A + np.outer(sc.leader.b, sc.k_1m)).real) < 0


def test_non_minimum_phase_plant_is_rejected():
    raw = base()
    A = np.array([[0, 1.0], [-2, -3]])
    raw["plant"] = {"A": A.tolist(), "b": [0, 1], "c": [-1, 1]}  # zero at s = +1
    with pytest.raises(AssumptionError) as exc:
        scenario_from_dict(raw)
    assert exc.value.field == "plant" and "minimum phase" in str(exc.value)


def test_yaml_tags_cannot_build_objects(tmp_path):
    p = tmp_path / "evil.yaml"
    p.write_text("name: !!python/object/apply:os.system ['echo hacked']\n")
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    assert "not valid YAML" in str(exc.value)


def test_overrides_revalidate():
    sc = load_scenario("config/fig1.yaml")
    before = copy.deepcopy(sc.raw)
    fast = sc.with_overrides(rate=200.0)
    assert fast.steps == 20_000 and fast.raw["rate"] == 200.0
    with pytest.raises(ConfigError):
        sc.with_overrides(rate=-1.0)
    assert sc.raw == before and sc.rate == 100.0      # the original scenario is left as it was


def _assert_same_to_rounding(a, b, where: str) -> None:
    """``a == b`` with floats compared to a relative 1e-9 (structure, keys, strings and integers exactly)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            _assert_same_to_rounding(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same_to_rounding(x, y, f"{where}[{i}]")
    elif isinstance(a, float):
        assert isinstance(b, float) and math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-300), (where, a, b)
    else:
        assert type(a) is type(b) and a == b, (where, a, b)


@pytest.mark.parametrize("fig", ["fig1", "fig2", "fig3", "fig4", "damage", "partial_fig1"])
def test_shipped_params_files_are_generated_from_the_scenarios(fig):
    from refmrac_ros.cli.params import render

    shipped, fresh = Path(f"config/{fig}.params.yaml").read_text(), render(f"config/{fig}.yaml", "wall")
    # Same comments and keys, numbers equal to rounding: the designs' linear algebra (OpenBLAS) rounds
    # the last digits differently on different CPUs (the files were written on one with AVX-512).
    assert [ln for ln in shipped.splitlines() if ln.startswith("#")] == \
        [ln for ln in fresh.splitlines() if ln.startswith("#")]
    _assert_same_to_rounding(yaml.safe_load(shipped), yaml.safe_load(fresh), fig)
    params = yaml.safe_load(shipped)
    assert set(params) == {"leader", "follower", "controller"}
    assert all("ros__parameters" in v for v in params.values())


def test_yaml_text_is_read_safely_everywhere(tmp_path):
    """One safe YAML reader for configs and node text parameters (refmrac_ros.yamltext)."""
    import os

    from refmrac_ros.params import build_leader, params_for
    from refmrac_ros.yamltext import load_yaml

    assert load_yaml("robust: {projection: {theta_max: 1.0e9}}") == {"robust": {"projection": {"theta_max": 1e9}}}
    assert load_yaml("a: 1e-3\nb: 1E12") == {"a": 1e-3, "b": 1e12}            # YAML 1.2 numbers
    for text, reason in (("a: &x [1]\nb: *x", "anchors"), ("a: *x", "aliases"),
                         ("[" * 100 + "]" * 100, "nested deeper"), ("a: 1\na: 2", "duplicate key"),
                         ("a: " + "1" * 40, "40 digits"), ("? [1, 2]\n: 3", "plain value")):
        with pytest.raises(ConfigError, match=reason):
            load_yaml(text, "reference")
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="not a regular file"):      # would block forever
        load_scenario(fifo)
    with pytest.raises(ConfigError, match="not a regular file"):      # would be read until memory runs out
        load_scenario("/dev/zero")
    p = params_for(load_scenario("config/fig1.yaml"), nodes=("leader",))["leader"]["ros__parameters"]
    bomb = '{a: &a [1,1,1,1,1,1,1,1], b: [*a,*a,*a,*a,*a,*a,*a,*a]}'
    with pytest.raises(ConfigError, match="^reference: is refused at line 1: anchors"):
        build_leader(dict(p, reference=bomb))


def test_what_the_config_accepts_the_leader_node_accepts_and_what_it_cannot_take_is_refused_up_front():
    """One limit for the validator and the nodes: no reference passes the config only to fail in the leader."""
    from refmrac_ros.params import build_leader, params_for

    def nested(outer):
        return {"sum": [{"sum": [{"sine": {"amplitude": 1e-3, "frequency": 0.1 * (i + 1), "phase": 0.5 * j}}
                                 for i in range(64)]} for j in range(outer)]}

    raw = base()
    raw["leader"]["reference"] = nested(8)            # 512 sines: long, within the node limit
    sc = scenario_from_dict(raw)
    leader = build_leader(params_for(sc, nodes=("leader",))["leader"]["ros__parameters"])
    assert [leader.reference.at(t) for t in (0.0, 1.7, 33.3)] == [sc.reference.at(t) for t in (0.0, 1.7, 33.3)]
    raw["leader"]["reference"] = nested(64)           # 4096 sines: more than a node parameter holds
    with pytest.raises(ConfigError, match="^leader.reference: is longer than 200000 characters as a node parameter"):
        scenario_from_dict(raw)


# -- formations (issue #14, offline) ---------------------------------------------------------

FORMATIONS = {"star": "config/formation_star.yaml", "chain": "config/formation_chain.yaml"}


def formation_raw(which: str, duration: float | None = None) -> dict:
    from refmrac_ros.yamltext import read_yaml_file

    raw = read_yaml_file(Path(FORMATIONS[which]))
    return raw if duration is None else dict(raw, duration=duration)


@pytest.mark.parametrize("which", FORMATIONS)
def test_shipped_formations_track(which):
    """Star (3) and chain (4) of followers unlike the leader and each other, 200 s of Figure 2's input:
    every follower's max |e_i| over the last 10 s below 5e-4 rad and below its first 10 s / 20.
    """
    from refmrac_ros.config import formation_from_dict
    from refmrac_ros.core.formation import simulate_formation

    fm = formation_from_dict(formation_raw(which))
    assert len(fm.members) == {"star": 3, "chain": 4}[which] and fm.duration == 200.0
    r = simulate_formation(fm.make_leader(), fm.make_followers(), fm.steps)
    for m in fm.members:
        first, last = r.max_abs_e(m.name, 0.0, 10.0), r.max_abs_e(m.name, 190.0)
        assert last < 5e-4 and last < first / 20, (m.name, first, last)
    if which == "chain":
        assert [m.tracks for m in fm.members] == ["leader", "f1", "f2", "f3"]


def test_refmrac_sim_and_params_take_a_formation(tmp_path, capsys):
    import json

    from refmrac_ros.cli import run_cli
    from refmrac_ros.cli.params import main as params_main
    from refmrac_ros.cli.sim import main

    cfg = tmp_path / "chain.yaml"
    cfg.write_text(yaml.safe_dump(formation_raw("chain", duration=30.0)))
    assert run_cli("refmrac-sim", main, [str(cfg), "--out", str(tmp_path / "s")]) == 0
    out = capsys.readouterr().out
    assert "formation formation_chain: 4 followers, 3000 samples" in out
    s = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert list(s["followers"]) == ["f1", "f2", "f3", "f4"] and s["followers"]["f3"]["tracks"] == "f2"
    for f in s["followers"].values():
        assert f["max_abs_e_last_window"] < f["max_abs_e"] and f["max_abs_e"] < 0.1
    assert "l2_ratio_to_tracked" not in s["followers"]["f1"] and s["followers"]["f2"]["l2_ratio_to_tracked"] > 0
    assert (tmp_path / "s" / "formation.png").read_bytes()[:4] == b"\x89PNG"
    assert {"y_f1", "u_f4", "e_f2", "theta_f3", "y_m"} <= set(np.load(tmp_path / "s" / "trajectories.npz").files)
    # refmrac-params writes every node's parameters, keyed by its fully qualified name.
    assert run_cli("refmrac-params", params_main, [str(cfg), "-o", str(tmp_path / "p.yaml")]) == 0
    params = yaml.safe_load((tmp_path / "p.yaml").read_text())
    assert list(params)[:3] == ["leader", "/f1/follower", "/f1/controller"]
    c3 = params["/f3/controller"]["ros__parameters"]
    assert (c3["leader_kind"], c3["leader_ns"], c3["controller_ns"], c3["wait_for_start"]) == ("follower", "/f2",
                                                                                              "/f3", False)
    # A command that takes one follower says what it got.
    with pytest.raises(ConfigError, match="followers: this is a formation"):
        load_scenario(cfg)


def test_a_formation_of_one_means_the_one_follower_scenario():
    from refmrac_ros.config import formation_from_dict
    from refmrac_ros.core.formation import simulate_formation
    from refmrac_ros.core.simulate import simulate

    raw = base()
    raw.update(duration=10.0)
    sc = scenario_from_dict(raw)
    one = dict(raw)
    one["followers"] = [{"name": "f1", "tracks": "leader", "plant": one.pop("plant")}]
    fm = formation_from_dict(one)
    r = simulate_formation(fm.make_leader(), fm.make_followers(), fm.steps)
    ref = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    assert np.array_equal(r.y["f1"], ref.y) and np.array_equal(r.u["f1"], ref.u)
    assert np.array_equal(r.theta["f1"], ref.theta)


def _f3_of_relative_degree_one(raw):
    raw["followers"][2].update(plant={"A": [[0.0, 1.0], [-2.0, -3.0]], "b": [0.0, 1.0], "c": [-3.0, -1.0]},
                               controller={"P_m": {"roots": [-1]}, "Lambda": {"roots": [-2]}})
    raw["followers"][3]["controller"]["Lambda_e"] = {"roots": [-2]}


def _bad(edit):
    import copy

    raw = copy.deepcopy(formation_raw("chain", duration=10.0))
    edit(raw)
    return raw


@pytest.mark.parametrize("edit, field, reason", [
    (lambda r: r["followers"][0].update(tracks="f4"), "followers.f1.tracks", "cycle (f1 -> f4 -> f3 -> f2 -> f1)"),
    (lambda r: r["followers"][2].update(tracks="f9"), "followers.f3.tracks", "unknown 'f9'"),
    (lambda r: r["followers"][3].update(name="f2"), "followers[3].name", "duplicate name 'f2' (also followers[1])"),
    (lambda r: r["followers"][2].update(scheme="of_xm"), "followers[2].scheme",
     "of_xm needs the state x of 'f2', which does not publish it; give followers[1] publish_state: true"),
    (lambda r: r.update(followers=[dict(r["followers"][0], name=f"g{i}") for i in range(65)]), "followers",
     "more than the 64 supported"),
    # a pair's own assumptions: f4 (n* = 2) behind f3 made of relative degree 1 (n_m* = 1 < n*)
    (_f3_of_relative_degree_one, "followers[3].tracks (f3's plant as its leader)",
     "relative degree n_m* = 1 is below n* = 2 (assumption A2)"),
    (lambda r: r["followers"][1].update(controller={"sign_kp": 1}), "followers[1].controller.sign_kp",
     "stated sign +1 differs from the plant's k_p"),
])
def test_malformed_formations_are_one_line_naming_the_follower(edit, field, reason):
    from refmrac_ros.config import formation_from_dict

    with pytest.raises(RefmracError) as exc:
        formation_from_dict(_bad(edit))
    assert exc.value.field.startswith(field) and reason in exc.value.reason, str(exc.value)
    assert "\n" not in str(exc.value)


def test_parsed_controller_is_the_validating_one_once_then_fresh_ones():
    sc = load_scenario("config/fig1.yaml")
    first = sc.parsed_controller()
    fresh = sc.make_controller()
    assert first is not fresh and sc.parsed_controller() is not first      # handed out once
    for name in ("theta", "rho", "z", "Gam", "mods"):
        assert np.array_equal(getattr(first, name), getattr(fresh, name)), name
    assert first.k == 0
