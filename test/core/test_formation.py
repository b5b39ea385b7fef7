"""Formations offline (refmrac_ros.core.formation): order of the tracks links, one follower, a chain."""

import numpy as np
import pytest

from refmrac_ros.config import load_scenario
from refmrac_ros.core.controller import AdaptiveController
from refmrac_ros.core.design import nominal_design
from refmrac_ros.core.formation import Follower, formation_order, simulate_formation
from refmrac_ros.core.lti import StateSpace
from refmrac_ros.core.simulate import simulate
from refmrac_ros.core.systems import Plant
from refmrac_ros.errors import ConfigError


def test_a_formation_of_one_is_the_simulator_bit_for_bit():
    sc = load_scenario("config/fig2.yaml").with_overrides(duration=20.0)
    ref = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    r = simulate_formation(sc.make_leader(), [Follower("f1", "leader", sc.make_plant(), sc.make_controller())],
                           sc.steps)
    assert np.array_equal(r.y["f1"], ref.y) and np.array_equal(r.u["f1"], ref.u)
    assert np.array_equal(r.theta["f1"], ref.theta) and np.array_equal(r.e["f1"], ref.e)
    assert np.array_equal(r.y_m, ref.y_m) and np.array_equal(r.u_m, ref.u_m)


@pytest.mark.parametrize("tracks, order", [
    ({"a": "leader", "b": "a", "c": "b"}, ["a", "b", "c"]),
    ({"c": "b", "b": "a", "a": "leader"}, ["a", "b", "c"]),          # listed backwards: sorted by the links
    ({"a": "leader", "b": "leader", "c": "a", "d": "c"}, ["a", "b", "c", "d"]),
])
def test_followers_come_after_whom_they_track(tracks, order):
    got = formation_order(tracks)
    assert sorted(got) == sorted(tracks)
    for name, whom in tracks.items():
        assert whom == "leader" or got.index(whom) < got.index(name)
    assert got == order                   # and stable: in the config's order where the links allow


@pytest.mark.parametrize("tracks, field, reason", [
    ({"a": "b", "b": "a"}, "followers.a.tracks", "cycle (a -> b -> a)"),
    ({"a": "a"}, "followers.a.tracks", "cycle (a -> a)"),
    ({"a": "leader", "b": "zed"}, "followers.b.tracks", "unknown 'zed'"),
    ({}, "followers", "at least one follower"),
    ({f"f{i}": "leader" for i in range(65)}, "followers", "more than the 64 supported"),
    ({"leader": "leader"}, "followers.leader", "the leader's name"),
])
def test_bad_tracks_links_are_one_line_naming_the_follower(tracks, field, reason):
    with pytest.raises(ConfigError) as exc:
        formation_order(tracks)
    assert exc.value.field == field and reason in exc.value.reason, str(exc.value)


def _behind(plant_model: StateSpace, ahead: StateSpace, sc, scale: float = 1.1) -> AdaptiveController:
    """A controller of ``plant_model`` tracking a member with plant ``ahead`` (no loop of its own)."""
    nd = nominal_design(sc.scheme, plant_model, ahead, sc.P_m, sc.Lambda, sc.Lambda_e)
    return AdaptiveController(scheme=sc.scheme, n=plant_model.n, n_m=ahead.n, P_m=sc.P_m, rate=sc.rate,
                              Gamma=sc.Gamma, gamma=sc.gamma, sign_kp=sc.sign_kp, theta0=scale * nd.theta,
                              rho0=scale * nd.rho, Lambda=sc.Lambda, Lambda_e=sc.Lambda_e, hold=sc.hold)


def test_a_chain_of_followers_unlike_each_other_tracks():
    """Leader -> f1 (the aircraft) -> f2 (elevator effectiveness 0.8) -> f3 (1.2): each tracks the one ahead.

    f2 and f3 are unlike the member they track, so theta* does not give u = u_m there; each starts
    from 1.1 theta* of its own pair. Figure 2's input, 100 s.
    """
    sc = load_scenario("config/fig2.yaml")
    A, b, c = sc.plant.A, sc.plant.b, sc.plant.c
    models = {"f1": sc.plant, "f2": StateSpace.from_arrays(A, 0.8 * b, c), "f3": StateSpace.from_arrays(A, 1.2 * b, c)}
    followers = [Follower("f1", "leader", sc.make_plant(), sc.make_controller()),
                 Follower("f3", "f2", Plant(models["f3"], sc.h), _behind(models["f3"], models["f2"], sc)),
                 Follower("f2", "f1", Plant(models["f2"], sc.h), _behind(models["f2"], models["f1"], sc))]
    r = simulate_formation(sc.make_leader(), followers, sc.steps)
    assert r.order == ["f1", "f2", "f3"]
    for name in ("f1", "f2", "f3"):
        assert np.all(np.isfinite(r.u[name]))
        first, last = r.max_abs_e(name, 0.0, 10.0), r.max_abs_e(name, 90.0)
        assert last < first / 10, (name, first, last)
    # each error is its own pair's: f1's against the leader equals the one-follower run
    ref = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    assert np.array_equal(r.e["f1"], ref.e)
    assert np.array_equal(r.e["f2"], r.y["f2"] - r.y["f1"])
