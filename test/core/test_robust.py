"""Robust modifications of the adaptive law (refmrac_ros.core.robust), off by default."""

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from refmrac_ros.bench.conditions import PROJECTION, noisy
from refmrac_ros.config import load_scenario
from refmrac_ros.core import kernels
from refmrac_ros.core.robust import PAPER, RobustLaw
from refmrac_ros.core.simulate import simulate
from refmrac_ros.errors import ConfigError
from refmrac_ros.params import build_controller, controller_params

GOLDEN = json.loads(Path("test/data/paper_laws_golden.json").read_text())


def _hashes(sc, robust=None):
    c = sc.make_controller()
    if robust is not None:
        c = dataclasses.replace(c, robust=robust)
    L, P = sc.make_leader(), sc.make_plant()
    mats = hashlib.sha256()
    for M in (c.bank.Phi, c.bank.G0, c.bank.G1, c.bank.Cw, c.bank.Dw, c.bank.Cz, c.bank.cv, P.Phi, P.Gam, L.Phi,
              L.Gam):
        mats.update(np.ascontiguousarray(M).tobytes())
    r = simulate(L, P, c, sc.steps)
    h = hashlib.sha256()
    for a in (r.y, r.y_m, r.u, r.u_m, r.e, r.epsilon, r.xi, r.m2, r.theta, r.rho):
        h.update(np.ascontiguousarray(a).tobytes())
    return mats.hexdigest(), h.hexdigest(), r


@pytest.mark.parametrize("fig", ["fig1", "fig2", "fig3", "fig4"])
def test_modifications_off_are_bit_identical_to_before(fig, record_property):
    """The golden file was computed before the modifications existed (commit 94665032).

    Where this machine discretises bit for bit as the golden run did, every bit must match;
    elsewhere (another BLAS rounds ``expm`` differently in the last bits) ``u``, ``e``,
    ``theta`` and ``rho`` must match to 1e-9.  The branch taken is recorded as a property.
    """
    g = GOLDEN[fig]
    sc = load_scenario(f"config/{fig}.yaml").with_overrides(duration=g["duration"])
    mats, traj, r = _hashes(sc)
    bitwise = mats == g["matrices_sha256"]
    record_property("golden_branch", "bitwise" if bitwise else "approx (matrices differ in the last bits)")
    for k, v in g["samples"].items():
        k = int(k)
        if bitwise:
            assert r.u[k].hex() == v["u"] and r.e[k].hex() == v["e"] and r.rho[k].hex() == v["rho"]
            assert [x.hex() for x in r.theta[k]] == v["theta"]
        else:
            close = {"rel": 1e-9, "abs": 1e-15}
            assert r.u[k] == pytest.approx(float.fromhex(v["u"]), **close)
            assert r.e[k] == pytest.approx(float.fromhex(v["e"]), rel=1e-9, abs=1e-12)
            assert r.rho[k] == pytest.approx(float.fromhex(v["rho"]), **close)
            assert list(r.theta[k]) == pytest.approx([float.fromhex(x) for x in v["theta"]], **close)
    if bitwise:
        assert traj == g["trajectories_sha256"]


def test_modifications_that_never_bind_change_nothing():
    sc = load_scenario("config/fig2.yaml").with_overrides(duration=30.0)
    _, off, _ = _hashes(sc, PAPER)
    loose = RobustLaw(theta_max=1e9, rho_min=1e-9, rho_max=1e3, sigma0=1.0, M0=1e8, M0_rho=1e3)
    _, on, _ = _hashes(sc, loose)
    assert on == off
    tight = RobustLaw(dead_zone=1e-3)
    _, dz, _ = _hashes(sc, tight)
    assert dz != off  # a modification that binds does change the run


def test_projection_keeps_rho_on_its_side_where_the_paper_law_crosses_zero():
    # Gamma = gamma = 500 with noise 1e-2 rad on y drives rho towards zero and through it without the floor
    # (a kernel vector with the floor taken out), the default floor |rho(0)| / 10 stops it there.
    sc = noisy(1e-2, 500.0, 600.0, None)
    c = sc.make_controller()
    c.mods[kernels.M_RHO_MIN] = 0.0
    bare = simulate(sc.make_leader(), sc.make_plant(), c, sc.steps)
    assert np.min(-bare.rho) < 0, "the law without a floor should cross zero here"
    off = simulate_noisy(None)
    assert np.min(-off.rho) == pytest.approx(0.1 * abs(sc.rho0)) and np.all(np.isfinite(off.u))
    on = simulate_noisy({"projection": PROJECTION})
    assert np.min(-on.rho) >= PROJECTION["rho_min"] - 1e-15
    assert np.max(-on.rho) <= PROJECTION["rho_max"] + 1e-15
    assert np.max(np.linalg.norm(on.theta, axis=1)) <= PROJECTION["theta_max"] * (1 + 1e-12)
    assert np.all(np.isfinite(on.u))
    assert on.max_abs_e(100) < off.max_abs_e(100)


def simulate_noisy(robust):
    sc = noisy(1e-2, 500.0, 600.0, robust)
    return simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)


def test_theta_projection_holds_the_ball_when_it_binds():
    # ||theta|| = 12270.1 moves by about 1e-6 here: put the boundary just above the start.
    sc0 = noisy(1e-2, 500.0, 100.0, None)
    tmax = float(np.linalg.norm(sc0.theta0)) + 1e-6
    sc = noisy(1e-2, 500.0, 100.0, {"projection": {"theta_max": tmax}})
    r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    norms = np.linalg.norm(r.theta, axis=1)
    assert np.max(norms) <= tmax + 1e-8
    assert np.sum(norms > tmax - 1e-8) >= 1   # it did bind
    free = simulate(sc0.make_leader(), sc0.make_plant(), sc0.make_controller(), sc0.steps)
    assert np.max(np.linalg.norm(free.theta, axis=1)) > tmax  # and would have left the ball


def _adapt(theta, rho, zeta, eps, xi, law, steps=1, Gam=None, gam=5.0, sgn=-1.0, h=0.01):
    Gam = np.eye(theta.size) * 5.0 if Gam is None else Gam
    m2 = 1.0 + zeta @ zeta + xi * xi
    for _ in range(steps):
        kernels._adapt(theta, rho, zeta, eps, xi, m2, Gam, np.zeros((0, 0)), np.zeros((0, 0)), gam, sgn, h, law.vector(),
                       np.empty(4 * (theta.size + 1)))
    return m2


def test_rho_projection_on_the_law_itself():
    # eps < 0, xi > 0 push rho (k_p < 0) up through zero: +h gamma xi |eps| / m^2 per step.
    rho = np.array([-0.01])
    _adapt(np.ones(3), rho, np.zeros(3), -1.0, 1.0, PAPER, steps=100)
    assert rho[0] > 0
    rho = np.array([-0.01])
    _adapt(np.ones(3), rho, np.zeros(3), -1.0, 1.0, RobustLaw(rho_min=0.002), steps=100)
    assert rho[0] == pytest.approx(-0.002, abs=1e-15)
    # pushed the other way it moves freely again, and rho_max stops it
    _adapt(np.ones(3), rho, np.zeros(3), 1.0, 1.0, RobustLaw(rho_min=0.002, rho_max=0.05), steps=10_000)
    assert rho[0] == pytest.approx(-0.05, abs=1e-15)


def test_theta_projection_removes_only_the_outward_part():
    Gam = np.diag([1.0, 2.0, 3.0])
    theta = np.array([3.0, 4.0, 0.0])          # on the ball of radius 5
    zeta = np.array([1.0, 0.5, 2.0])
    law = RobustLaw(theta_max=5.0)
    free = theta.copy()
    _adapt(free, np.array([-1.0]), zeta, 0.3, 0.0, PAPER, Gam=Gam)
    assert np.linalg.norm(free) > 5.0         # the free update leaves the ball
    th = theta.copy()
    _adapt(th, np.array([-1.0]), zeta, 0.3, 0.0, law, Gam=Gam)
    assert np.linalg.norm(th) == pytest.approx(5.0, rel=1e-12)
    d_free, d = free - theta, th - theta
    # Gamma tau - Gamma theta theta^T Gamma tau / (theta^T Gamma theta): theta^T d = 0 before the
    # radial clean-up, which only removes a second-order term.
    Gt = Gam @ theta
    expect = d_free - Gt * (theta @ d_free) / (theta @ Gt)
    assert np.allclose(d, expect, rtol=0, atol=np.linalg.norm(d_free) ** 2 / 5.0)   # second order: |d|^2 / ||theta||
    # an inward update is left alone
    th = theta.copy()
    _adapt(th, np.array([-1.0]), zeta, -0.3, 0.0, law, Gam=Gam)
    inward = theta.copy()
    _adapt(inward, np.array([-1.0]), zeta, -0.3, 0.0, PAPER, Gam=Gam)
    assert np.array_equal(th, inward) and np.linalg.norm(th) < 5.0


@pytest.mark.parametrize("norm,expect", [(5.0, 0.0), (10.0, 0.0), (15.0, 0.25), (20.0, 0.5), (35.0, 0.5)])
def test_switching_sigma_formula(norm, expect):
    assert kernels._switching_sigma(norm, 0.5, 10.0) == pytest.approx(expect, rel=1e-15)


def test_switching_sigma_leaks_theta_and_rho():
    theta = np.array([30.0, 40.0])             # ||theta|| = 50 > 2 M0: sigma = sigma0
    rho = np.array([-3.0])                     # |rho| = 3 in (M0_rho, 2 M0_rho): sigma_rho = sigma0 (3/2 - 1)
    Gam = np.diag([2.0, 4.0])
    law = RobustLaw(sigma0=0.1, M0=20.0, M0_rho=2.0)
    before_t, before_r = theta.copy(), rho.copy()
    _adapt(theta, rho, np.zeros(2), 0.0, 0.0, law, Gam=Gam, gam=5.0, h=0.01)   # zero error: leakage only
    assert np.allclose(theta, before_t - 0.01 * Gam @ (0.1 * before_t), rtol=1e-15)
    assert rho[0] == pytest.approx(before_r[0] - 0.01 * 5.0 * 0.05 * before_r[0], rel=1e-15)


def test_relative_dead_zone():
    zeta = np.array([3.0, 4.0])
    m = np.sqrt(1.0 + 25.0)
    law = RobustLaw(dead_zone=0.01)
    theta, rho = np.ones(2), np.array([-1.0])
    _adapt(theta, rho, zeta, 0.009 * m, 0.0, law)          # inside the zone: nothing moves
    assert np.array_equal(theta, np.ones(2)) and rho[0] == -1.0
    eps = 0.05 * m
    _adapt(theta, rho, zeta, eps, 0.0, law)
    shrunk = np.ones(2)
    _adapt(shrunk, np.array([-1.0]), zeta, eps - 0.01 * m, 0.0, PAPER)  # same as eps reduced by g0 m
    assert np.allclose(theta, shrunk, rtol=1e-14)


def test_robust_law_validation():
    with pytest.raises(ConfigError, match="M0"):
        RobustLaw(sigma0=0.1)
    with pytest.raises(ConfigError, match="rho_max"):
        RobustLaw(rho_min=0.1, rho_max=0.05)
    with pytest.raises(ConfigError, match="dead_zone"):
        RobustLaw(dead_zone=float("nan"))
    assert not PAPER.active and PAPER.names == []
    assert RobustLaw(theta_max=1, sigma0=1, M0=1, M0_rho=1, dead_zone=1).names == ["projection", "sigma", "dead_zone"]


def test_robust_config_reaches_the_controller_and_node_parameters(tmp_path):
    sc = load_scenario("config/damage.yaml")
    raw = dict(sc.raw)
    raw["controller"] = dict(raw["controller"], robust={"projection": PROJECTION, "dead_zone": 1e-5,
                                                        "sigma": {"sigma0": 0.1, "M0": 1.5e4, "M0_rho": 0.1}})
    from refmrac_ros.config import scenario_from_dict

    sc = scenario_from_dict(raw)
    assert sc.robust == RobustLaw(theta_max=2e4, rho_min=5e-3, rho_max=0.5, sigma0=0.1, M0=1.5e4, M0_rho=0.1,
                                  dead_zone=1e-5)
    p = controller_params(sc)
    p.update(rate=sc.rate)
    c = build_controller(p)
    assert c.robust == sc.robust
    assert np.array_equal(c.mods, sc.make_controller().mods)
    assert c.adaptive and not build_controller(dict(p, adaptive=False)).adaptive
