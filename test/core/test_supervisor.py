"""SupervisedController: the ROS-free guard around the adaptive controller."""

import math

import numpy as np

from refmrac_ros.config import load_scenario
from refmrac_ros.core.supervisor import SupervisedController


def make():
    sc = load_scenario("config/fig1.yaml")
    return sc, SupervisedController(sc.make_controller())


def test_invalid_inputs_freeze_theta_and_hold_u():
    sc, sup = make()
    leader, plant = sc.make_leader(), sc.make_plant()
    for _k in range(300):
        y_m, u_m, _ = leader.step()
        u = sup.step(plant.output(), y_m, u_m)
        plant.advance(u)
    theta, rho, u_last = sup.ctrl.theta.copy(), sup.ctrl.rho.copy(), u
    for bad in (float("nan"), float("inf"), -float("inf"), 1e300):
        y_m, u_m, _ = leader.step()
        u = sup.step(bad, y_m, u_m)
        assert u == u_last and math.isfinite(u)
        assert np.array_equal(sup.ctrl.theta, theta) and np.array_equal(sup.ctrl.rho, rho)
        assert np.all(np.isfinite(sup.ctrl.z))
        plant.advance(u)
    assert sup.counters.rejected == 4 and sup.counters.frozen == 4
    y_m, u_m, _ = leader.step()
    sup.step(plant.output(), y_m, u_m)
    assert sup.ok and not np.array_equal(sup.ctrl.theta, theta)   # adapts again


def test_safe_value_mode_and_non_finite_u_is_never_output():
    sc = load_scenario("config/fig1.yaml")
    sup = SupervisedController(sc.make_controller(), u_safe=0.25)
    assert sup.step(float("nan"), 0.0, 0.0) == 0.25
    sup2 = SupervisedController(sc.make_controller())
    sup2.ctrl.theta[:] = 1e308      # finite, but theta^T omega overflows
    u = sup2.step(1e5, 1e5, 1e5)
    assert math.isfinite(u) and sup2.counters.nonfinite_u == 1
    assert np.all(np.isfinite(sup2.ctrl.z))                     # filters never see a non-finite value
    assert np.all(sup2.ctrl.theta == 1e308) and np.isfinite(sup2.ctrl.rho[0])   # restored, not corrupted


def test_a_discarded_step_also_restores_the_least_squares_covariance():
    sc = load_scenario("config/unknown_leader_20_fig2.yaml")
    sup = SupervisedController(sc.make_controller())
    leader, plant = sc.make_leader(), sc.make_plant()
    for _ in range(200):
        y_m, u_m, _ = leader.step()
        plant.advance(sup.step(plant.output(), y_m, u_m))
    assert not np.array_equal(sup.ctrl.P, sup.ctrl.P0)          # it has learnt something
    with np.errstate(over="ignore"):       # the overflow is the point: some entries become inf
        sup.ctrl.P[:] *= 1e300      # u stays finite, but the step overflows theta (and P)
    P = sup.ctrl.P.copy()
    y_m, u_m, _ = leader.step()
    assert math.isfinite(sup.step(plant.output() + 1.0, y_m, u_m)) and sup.counters.nonfinite_u == 1
    assert np.array_equal(sup.ctrl.P, P) and np.all(np.isfinite(sup.ctrl.theta))
