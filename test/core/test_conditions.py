"""Real-world conditions: noise, input disturbances, plant changes, and the MRAC baseline."""

import math

import numpy as np
import pytest
import scipy.signal

from refmrac_ros.bench.conditions import variant
from refmrac_ros.config import load_scenario, scenario_from_dict
from refmrac_ros.core.controller import nominal_closed_loop
from refmrac_ros.core.disturbance import (
    BLOCK,
    BandLimitedNoise,
    MeasurementNoise,
    PlantChange,
    parse_input_disturbance,
    white_noise,
)
from refmrac_ros.core.lti import StateSpace
from refmrac_ros.core.simulate import simulate
from refmrac_ros.core.systems import Plant
from refmrac_ros.params import build_leader, build_plant, follower_params, leader_params


def run(sc):
    return simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)


# -- sequences ------------------------------------------------------------------------

def test_white_noise_does_not_depend_on_how_it_is_cut():
    whole = white_noise(42, 0, 3 * BLOCK + 17)
    parts = np.concatenate([white_noise(42, 0, 1000), white_noise(42, 1000, BLOCK), white_noise(42, 1000 + BLOCK, 2 * BLOCK + 17 - 1000)])
    assert np.array_equal(whole, parts)
    assert not np.array_equal(white_noise(43, 0, 100), whole[:100])


def test_measurement_noise_has_its_standard_deviation():
    n = MeasurementNoise(1e-3, 5).sequence(0, 100_000)
    assert np.std(n) == pytest.approx(1e-3, rel=0.02)
    assert abs(np.mean(n)) < 2e-5
    assert np.all(MeasurementNoise().sequence(0, 10) == 0)


def test_band_limited_noise_statistics_and_chunks():
    bl = BandLimitedNoise(0.01, 5.0, 3)
    h = 0.01
    d = bl.sequence(h, 0, 200_000)
    a = math.exp(-5.0 * h)
    assert np.std(d) == pytest.approx(0.01, rel=0.05)
    lag1 = np.corrcoef(d[:-1], d[1:])[0, 1]
    assert lag1 == pytest.approx(a, abs=0.01)                 # first-order low-pass of bandwidth 5 rad/s
    chunked = np.concatenate([bl.sequence(h, 0, 700), bl.sequence(h, 700, 5000, d[699])])
    assert np.array_equal(chunked, d[:5700])
    assert np.array_equal(bl.sequence(h, 700, 50), d[700:750])  # from scratch: the same numbers
    # the exact recursion is scipy's first-order filter
    w = white_noise(3, 0, 2000)
    ref, _ = scipy.signal.lfilter([0.01 * math.sqrt(1 - a * a)], [1.0, -a], w[1:], zi=[a * 0.01 * w[0]])
    assert np.allclose(d[1:2000], ref, rtol=1e-12, atol=1e-15)


def test_input_disturbance_sequential_chunks_equal_one_call():
    desc = {"sum": [{"sine": {"amplitude": 0.02, "frequency": 2.0}}, {"step": {"time": 1.0, "value": 0.01}},
                    {"noise": {"std": 0.01, "bandwidth": 5.0, "seed": 3}}]}
    once = parse_input_disturbance(desc).sequence(0.01, 0, 3000)
    dist = parse_input_disturbance(desc)
    parts = np.concatenate([dist.sequence(0.01, k, 1000) for k in (0, 1000, 2000)])
    assert np.array_equal(once, parts)
    t = np.arange(3000) * 0.01
    det = 0.02 * np.sin(2.0 * t) + np.where(t >= 1.0, 0.01, 0.0)
    assert np.std(once - det) == pytest.approx(0.01, rel=0.3)


# -- plant change and the one implementation ---------------------------------------------

def test_plant_change_switches_at_its_sample():
    sc = load_scenario("config/fig1.yaml")
    new = StateSpace.from_arrays(sc.plant.A, 0.5 * sc.plant.b, sc.plant.c)
    p = Plant(sc.plant, 0.01, None, [PlantChange(0.125, new)])   # between samples 12 and 13
    assert p.segments[1][0] == 13
    for _ in range(12):
        p.advance(1.0)
    assert p.current_segment == 0
    p.advance(1.0)
    assert p.current_segment == 1 and np.array_equal(p.Gam, p.segments[1][2])


def test_stepping_like_the_nodes_equals_the_simulator_bit_for_bit():
    """Leader, follower and controller stepped one sample at a time (as the nodes do) give the offline run."""
    raw = dict(load_scenario("config/fig2.yaml").raw, duration=20.0)
    raw["plant"] = dict(raw["plant"], noise={"std": 1e-3, "seed": 7}, changes=[{"at": 10.0, "b_scale": 0.5}],
                        input_disturbance={"sum": [{"sine": {"amplitude": 0.02, "frequency": 2.0}},
                                                   {"noise": {"std": 0.01, "bandwidth": 5.0, "seed": 3}}]})
    raw["leader"] = dict(raw["leader"], noise={"std": 1e-4, "seed": 9})
    raw["controller"] = dict(raw["controller"], robust={"projection": {"theta_max": 2e4, "rho_min": 5e-3},
                                                        "dead_zone": 2e-5})
    sc = scenario_from_dict(raw)
    ref = run(sc)
    # the nodes build their systems from their parameters
    lead = build_leader(dict(leader_params(sc), rate=sc.rate))
    plant = build_plant(dict(follower_params(sc), rate=sc.rate, steps=sc.steps))
    ctrl = sc.make_controller()
    u = np.empty(sc.steps)
    y = np.empty(sc.steps)
    for k in range(sc.steps):
        y_m, u_m, _ = lead.step()
        y[k] = plant.measured_output()
        u[k] = ctrl.step(y[k], y_m, u_m)
        plant.advance(u[k])
    assert np.array_equal(u, ref.u)
    assert np.array_equal(y, ref.y_meas)
    assert not np.array_equal(ref.y_meas, ref.y)        # the noise is there
    assert np.max(np.abs(ref.d)) > 0.02


# -- the acceptance: a damaged elevator ---------------------------------------------

def test_halved_elevator_adaptive_reconverges_fixed_does_not():
    adaptive = run(load_scenario("config/damage.yaml"))
    fixed = run(variant("fig1", duration=150.0, b_scale_at=(50.0, 0.5), fixed=True))
    assert adaptive.max_abs_e(140, 150) < 1e-3
    assert fixed.max_abs_e(140, 150) > 1e-2
    assert fixed.max_abs_e(40, 50) < 1e-12      # theta* is exact before the change
    assert adaptive.max_abs_e(50, 60) > 1e-2    # the change is felt


@pytest.mark.parametrize("fig", ["fig2", "fig3", "fig4"])
def test_halved_elevator_sinusoidal_inputs_adaptive_beats_fixed(fig):
    # Slower than for a constant input (README table): after 600 s the adaptive error is below the fixed one.
    adaptive = run(variant(fig, duration=600.0, b_scale_at=(50.0, 0.5)))
    fixed = run(variant(fig, duration=600.0, b_scale_at=(50.0, 0.5), fixed=True))
    assert adaptive.max_abs_e(590, 600) < 0.5 * fixed.max_abs_e(590, 600)


@pytest.mark.parametrize("std", [1e-4, 1e-3])
def test_noise_on_y_stays_bounded_with_the_paper_laws(std):
    r = run(variant("fig1", duration=300.0, noise_y=std))
    assert np.all(np.isfinite(r.u))
    assert r.max_abs_e(100) < 1.0 * std            # the follower's true error, well inside the noise
    assert r.max_abs_e(100) > 0.1 * std            # but the noise is felt
    assert np.linalg.norm(r.theta[-1] - r.theta[10_000]) < 1e-3


# -- the baseline ------------------------------------------------------------------------------

def test_baseline_nominal_parameters_match_the_plant():
    sc = variant("fig1", scheme="of_mrac", diff_tau=0.01)
    assert sc.design.theta.size == 2 * 3 + 1 + 1
    assert sc.design.theta[-1] == pytest.approx(1 / sc.design.rho)
    # with theta* and a fast differentiator the loop's y follows y_m: e = (F - 1)[y_m], F = 1/(tau s + 1)^2
    A, B, C = nominal_closed_loop("of_mrac", sc.plant, sc.leader, sc.design.theta, sc.P_m, sc.Lambda, None, 1e-3)
    num, den = scipy.signal.ss2tf(A, B.reshape(-1, 1), (C[0] - C[1]).reshape(1, -1), np.zeros((1, 1)))
    w = np.array([0.1, 1.0, 3.0])
    _, e_resp = scipy.signal.freqs(num[0], den, w)
    # u_m -> y_m of the open-loop leader (nominal_closed_loop drives the leader by u_m)
    ym_num, ym_den = scipy.signal.ss2tf(sc.leader.A, sc.leader.b.reshape(-1, 1), sc.leader.c.reshape(1, -1),
                                        np.zeros((1, 1)))
    _, ym_resp = scipy.signal.freqs(ym_num[0], ym_den, w)
    F = 1.0 / (1e-3 * 1j * w + 1) ** 2
    assert np.allclose(e_resp, (F - 1) * ym_resp, rtol=1e-5)


def test_baseline_with_theta_star_lags_as_its_differentiator_predicts():
    tau = 0.2
    sc = variant("fig2", duration=200.0, scheme="of_mrac", diff_tau=tau, fixed=True)
    r = run(sc)
    # y_m is the leader loop's response to 300 sin(0.3 t); in steady state e = (F - 1)[y_m]
    w = 0.3
    Acl = sc.leader.A + np.outer(sc.leader.b, sc.k_1m)
    G = sc.leader.c @ np.linalg.solve(1j * w * np.eye(4) - Acl, sc.leader.b)
    F = 1.0 / (tau * 1j * w + 1) ** 2
    predicted = 300.0 * abs(G) * abs(F - 1)
    assert r.max_abs_e(150, 200) == pytest.approx(predicted, rel=0.01)


def test_baseline_adapts_and_converges_for_a_constant_input():
    r = run(variant("fig1", duration=150.0, scheme="of_mrac"))
    assert r.max_abs_e(140, 150) < 1e-3
    assert np.all(np.isfinite(r.u))
