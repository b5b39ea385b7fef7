"""The ramp hold on ``u`` (``controller.u_hold: ramp``; docs/sampled_design.md, "The ramp hold").

For a follower of relative degree 1 no input *held* over each period gets below the ``O(h^2)``
floor of ``held_input_floor``; the ramp ``u_k + slope (t - t_k)`` does.  These tests check the
kernel against an independent dense reference, the claim on leaders unlike the follower, the
plant's exact ramp response, the loop check under the ramp, and the configuration's refusals.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from refmrac_ros.bench import ramp_reference
from refmrac_ros.bench.ramp_hold import largest_jump, ramp_run, rd1_cases
from refmrac_ros.bench.sampled import SINE, TWO_SINES, UNLIKE, controller, held_floor, random_case, rel, run
from refmrac_ros.config import formation_from_dict, scenario_from_dict
from refmrac_ros.core.aircraft import aircraft
from refmrac_ros.core.controller import check_sampled_loop, sampled_loop_radius
from refmrac_ros.core.laws import default_law
from refmrac_ros.core.lti import StateSpace, ramp
from refmrac_ros.core.simulate import simulate
from refmrac_ros.core.systems import Leader, Plant
from refmrac_ros.errors import AssumptionError, ConfigError


@pytest.fixture(scope="module")
def first_order_case():
    """Bench case 5: a random follower of ``n* = 1`` behind a third-order leader, its held sampled run at
    10 Hz and the held-input floor there (relative to max |y_m|).
    """
    plant, leader = random_case(5)
    assert plant.relative_degree == 1 and leader.n >= 2
    held = run(plant, leader, "sampled", 10)
    return plant, leader, held, held_floor(plant, held, 10) / float(np.max(np.abs(held.y_m)))


@pytest.mark.parametrize("case, rate, scheme", [(5, 10, None), (7, 100, None), ("example", 10, "sf_ym"),
                                                ("example", 10, "of_xm"), (4, 10, None), (10, 10, None)])
def test_the_kernel_is_the_dense_reference(case, rate, scheme):
    """The compiled step (sparse, pre-multiplied maps) and the per-sample dense reference agree to rounding,
    at and between the samples, in output feedback, state feedback and behind first-order leaders (random 4
    and 10).  Where the kernel removes slope jumps (``y`` for ``n* = 1`` with ``rho``, ``x_m`` of a first-order
    leader with its fit of ``b_m``, ``y_m`` with ``rho theta_34``) the reference removes the same (``estimated``).
    """
    plant, leader, ref = (aircraft(), UNLIKE, SINE) if case == "example" else (*random_case(case), TWO_SINES)
    T = 15.0 if rate == 100 else 30.0          # two implementations compared: any window after the start will do
    ours = ramp_run(plant, leader, rate, ref=ref, scheme=scheme, T=T, t_from=T / 2)
    theirs = ramp_reference.ramp_run(plant, leader, rate, ref=ref, p=3, scheme=scheme, T=T, t_from=T / 2,
                                     **_kinks_of(plant, leader, rate, scheme))
    assert ours == pytest.approx(theirs, rel=1e-6)


def _kinks_of(plant, leader, rate, scheme=None) -> dict:
    """The dense reference's ``kinks`` for the slope jumps the kernel removes, with the coefficients it uses."""
    bank = controller(plant, leader, "sampled", rate, scheme=scheme, u_hold="ramp").bank
    names = {3: "y", 4: "ym", 5 + plant.n: "xm"}
    return {"kinks": ",".join(names[int(c)] for _, c in bank.kinks), "estimated": True} if bank.kinks.size else {}


def test_the_adaptive_ramp_is_the_dense_reference():
    """Least squares from ``1.1 theta*``: the same laws on the same ``zeta``, so the same error (the covariance
    amplifies rounding, hence the looser tolerance).
    """
    plant, leader = random_case(5)
    law = default_law("least_squares", 1.0 / 100)
    ours = ramp_run(plant, leader, 100, T=12.0, adaptive=True, scale=1.1, law=law, t_from=6.0)
    theirs = ramp_reference.ramp_run(plant, leader, 100, T=12.0, p=3, adaptive=True, scale=1.1, law=law, t_from=6.0,
                                     **_kinks_of(plant, leader, 100))
    assert ours == pytest.approx(theirs, rel=2e-2)


def test_a_ramp_goes_below_the_floor_of_every_held_input(first_order_case):
    plant, leader, held, bound = first_order_case
    r = run(plant, leader, "sampled", 10, u_hold="ramp")
    floor = max(rel(r, 50))
    assert floor < bound / 10 and floor < 1e-4, (floor, bound)
    assert max(rel(held, 50)) >= 0.8 * bound          # the held design cannot
    # the continuous design is 100 times or more above it (the fallback; 8,495x measured)
    assert max(rel(run(plant, leader, "continuous", 10), 50)) > 100 * floor
    assert r.u_slope is not None and np.all(np.isfinite(r.u_slope))


def test_without_the_slope_the_reference_is_a_held_input_again(first_order_case):
    """The reference with ``ramp=False`` holds ``u_k`` (the mean alone): back at the held-input floor, so the slope
    is what helps.
    """
    plant, leader, _, bound = first_order_case
    assert ramp_reference.ramp_run(plant, leader, 10, p=3, ramp=False) >= 0.8 * bound


@pytest.mark.parametrize("seed", [7, 8, 11, 16])
def test_n_star_1_behind_leaders_of_higher_relative_degree_meets_the_targets(seed):
    """Below 1e-4 of max |y_m| at 10 Hz and 1e-6 at 100 Hz, at and between the samples (docs: 1.5e-5, 1.2e-8 worst)."""
    plant, leader = random_case(seed)
    assert plant.relative_degree == 1 and leader.relative_degree > 1
    assert ramp_run(plant, leader, 10) < 1e-4
    assert ramp_run(plant, leader, 100, T=60.0, t_from=30.0) < 1e-6


def test_the_ramp_is_continuous_at_the_samples_behind_a_leader_of_higher_relative_degree(first_order_case):
    """``u_k`` starts where the last ramp ended, to O(h^3): a held input jumps by ``O(h)`` at every sample."""
    plant, leader, held, _ = first_order_case
    r = run(plant, leader, "sampled", 10, u_hold="ramp")
    jump = largest_jump(r, 50)
    assert jump < 1e-3 * float(np.max(np.abs(np.diff(held.u[500:]))))


def test_behind_a_first_order_leader_the_kernel_removes_the_slope_jumps():
    """Random 4 (``n* = 1``, first-order leader, ``of_xm``): the measured ``y`` and ``x_m`` jump in slope at every
    sample.  The dense reference that keeps them stays near the held design at 10 Hz (5.4e-4); the kernel removes
    them with ``rho`` and its fit of ``b_m`` and gets below the target 1e-4 (7.0e-6; docs, "The slope jumps").
    """
    plant, leader = random_case(4)
    c = controller(plant, leader, "sampled", 10, u_hold="ramp")
    assert [int(ch) for _, ch in c.bank.kinks] == [3, 5 + plant.n]          # y by rho, x_m by the fit
    ours = ramp_run(plant, leader, 10, T=40.0, t_from=30.0)
    kept = ramp_reference.ramp_run(plant, leader, 10, p=3, T=40.0, t_from=30.0)
    held = max(rel(run(plant, leader, "sampled", 10, T=40.0), 30.0))
    assert ours < 1e-4 and ours < kept / 20 and kept > held / 2, (ours, kept, held)
    with pytest.raises(ValueError, match="kinks: unknown signals"):
        ramp_reference.ramp_run(plant, leader, 10, kinks="z")


def test_the_fit_of_the_leader_finds_its_input_vector():
    """The kernel's least-squares fit of ``x_m(k) = f x_m(k-1) + g u_m(k-1)`` gives the first-order leader's ``b_m``."""
    plant, leader = random_case(10)
    c = controller(plant, leader, "sampled", 10, u_hold="ramp")
    simulate(Leader(leader, np.zeros(1), TWO_SINES, 0.1), Plant(plant, 0.1, u_hold="ramp"), c, 100)
    assert c.kf[6] == pytest.approx(float(leader.b[0]), rel=1e-4)      # the prior FIT_P0 biases it slightly
    assert c.kf[0] == pytest.approx(float(np.exp(leader.A[0, 0] * 0.1)), rel=1e-5)


def test_no_slope_jump_is_removed_where_the_controller_cannot_know_it():
    """``x_m`` of a leader of higher order (its ``b_m`` unknown), the follower's ``x`` in state feedback, and the held
    input: no correction.  ``y`` of an ``n* = 1`` follower is corrected with ``rho``, in ``of_ym`` ``y_m`` too
    (``rho theta_34``).
    """
    plant, leader = random_case(5)
    for scheme in ("sf_ym", "sf_xm"):
        assert controller(plant, leader, "sampled", 10, u_hold="ramp", scheme=scheme).bank.ki.shape[0] == 0, scheme
    assert controller(plant, leader, "sampled", 10, u_hold="ramp", scheme="of_xm").bank.kinks.tolist() == [[0, 3]]
    assert controller(plant, leader, "sampled", 10, u_hold="ramp").bank.kinks.tolist() == [[0, 3], [2, 4]]
    plant, leader = random_case(4)
    assert controller(plant, leader, "sampled", 10).bank.ki.shape[0] == 0
    assert controller(aircraft(), UNLIKE, "sampled", 10, u_hold="ramp").bank.ki.shape[0] == 0     # n* = 2


@pytest.mark.parametrize("name, plant, leader, ref", rd1_cases(), ids=lambda v: v if isinstance(v, str) else "")
def test_behind_leaders_of_relative_degree_1_and_higher_order_of_ym_meets_the_targets(name, plant, leader, ref):
    """``n* = 1`` behind a leader of relative degree 1 and order 2-4: ``y`` and ``y_m`` jump in slope with ``u`` and
    ``u_m``; with them removed (``rho``, ``rho theta_34``) below 1e-4 at 10 Hz and 1e-6 at 100 Hz and 100 times below
    the continuous design (measured 1.1e-5 .. 3.6e-5 and 6.8e-9 .. 1.7e-8; they kept, 1.6e-4 .. 1.5e-3 and 1.5e-5).
    """
    ours = ramp_run(plant, leader, 10, ref=ref)
    assert ours < 1e-4 and 100 * ours < max(rel(run(plant, leader, "continuous", 10, ref=ref), 50)), ours
    assert ramp_run(plant, leader, 100, ref=ref, T=40.0, t_from=20.0) < 1e-6


def test_the_plant_integrates_the_ramp_exactly():
    plant = aircraft()
    h, u0, slope = 0.1, 0.3, -2.0
    x0 = np.array([1.0, -0.5, 0.2, 0.1])
    Phi, G, G1 = ramp(plant.A, plant.b.reshape(-1, 1), h)
    sol = solve_ivp(lambda t, x: plant.A @ x + plant.b * (u0 + slope * t), (0.0, h), x0, rtol=1e-12, atol=1e-14)
    exact = sol.y[:, -1]
    assert Phi @ x0 + G[:, 0] * u0 + G1[:, 0] * slope * h == pytest.approx(exact, rel=1e-9, abs=1e-12)
    p = Plant(plant, h, x0, u_hold="ramp")
    p.advance(u0, slope)
    assert p.x == pytest.approx(exact, rel=1e-9, abs=1e-12)


def test_a_held_plant_refuses_a_slope():
    p = Plant(aircraft(), 0.01)
    with pytest.raises(ValueError, match="holds u"):
        p.advance(0.0, 1.0)
    p.advance(0.0, 0.0)


def test_the_simulator_refuses_a_plant_with_another_hold():
    plant, leader = random_case(5)
    c = controller(plant, leader, "sampled", 10, u_hold="ramp")
    with pytest.raises(ValueError, match="u_hold"):
        simulate(Leader(leader, np.zeros(leader.n), TWO_SINES, 0.1), Plant(plant, 0.1), c, 10)


#: The follower of test/corpus/configs/u_hold_ramp_loop_unstable.yaml (``n* = 1``, zeros as fast as the filters).
FAST_ZEROS = StateSpace.from_arrays([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [-0.42300864, -2.52878, -4.8065, -3.7]],
                                    [0, 0, 0, 1], [59.33194904, 71.187532, 29.0966, 4.03])


def test_the_loop_check_refuses_a_rate_at_which_the_ramp_diverges():
    """A fast-zero ``n* = 1`` follower in state feedback (``sf_ym``: its ``x`` jumps in slope with an unknown ``b``):
    under the ramp its loop is unstable at 8 Hz (and diverges), not at 16 Hz; the held design's is stable at 8 Hz.
    With ``of_ym`` (``y``'s slope jumps removed with ``rho``) the ramp's loop is stable at 8 Hz, as every random
    ``n* = 1`` case's is down to 5 Hz, as stable as held (it was refused at 5-6 Hz on three of seven while they
    were kept).
    """
    plant, leader = FAST_ZEROS, UNLIKE
    assert ramp_run(plant, leader, 8, ref=SINE, scheme="sf_ym") == float("inf")
    c8 = controller(plant, leader, "sampled", 8, u_hold="ramp", scheme="sf_ym")
    assert sampled_loop_radius(c8, plant) > 1.0
    with pytest.raises(AssumptionError, match=r"design: sampled with u_hold: ramp at 8 Hz .* use rate >= [0-9.]+ Hz "
                                              r"or u_hold: zoh$"):
        check_sampled_loop(c8, plant)
    check_sampled_loop(controller(plant, leader, "sampled", 16, u_hold="ramp", scheme="sf_ym"), plant)
    check_sampled_loop(controller(plant, leader, "sampled", 8, scheme="sf_ym"), plant)
    check_sampled_loop(controller(plant, leader, "sampled", 8, u_hold="ramp"), plant)
    for seed in (4, 8, 11):
        plant, leader = random_case(seed)
        ramped, held = (sampled_loop_radius(controller(plant, leader, "sampled", 5, u_hold=u), plant) for u in ("ramp", "zoh"))
        assert ramped < 1.0 and ramped == pytest.approx(held, abs=0.01), seed


def load_raw(name: str) -> dict:
    with open(f"config/{name}.yaml") as f:
        return yaml.safe_load(f)


def _fig1(**ctrl):
    raw = load_raw("fig1")
    raw["controller"] = dict(raw["controller"], **ctrl)
    return raw


def test_u_hold_ramp_needs_the_sampled_design():
    with pytest.raises(ConfigError, match=r"controller.u_hold: u_hold: ramp needs design: sampled"):
        scenario_from_dict(_fig1(u_hold="ramp"))
    with pytest.raises(ConfigError, match=r"controller.u_hold"):
        scenario_from_dict(_fig1(u_hold="foh", design="sampled"))
    sc = scenario_from_dict(_fig1(u_hold="ramp", design="sampled"))
    assert sc.make_plant().ramp and sc.make_controller().bank.ramp


def test_figure_1_tracks_with_the_ramp():
    """The paper's own case (leader = follower) stays at the held design's error with the ramp."""
    sc = scenario_from_dict(_fig1(u_hold="ramp", design="sampled"))
    held = scenario_from_dict(_fig1(design="sampled"))
    steps = int(sc.duration * sc.rate)
    results = [simulate(s.make_leader(), s.make_plant(), s.make_controller(), steps) for s in (sc, held)]
    e_ramp, e_held = (r.max_abs_e(sc.duration - 10) for r in results)
    assert e_ramp <= 1.05 * e_held, (e_ramp, e_held)


def test_a_chain_refuses_a_ramp_on_a_tracked_follower():
    raw = load_raw("formation_chain")
    raw["controller"] = dict(raw["controller"], design="sampled")
    tracked = next(f["tracks"] for f in raw["followers"] if f["tracks"] != "leader")
    for f in raw["followers"]:
        if f["name"] == tracked:
            f["controller"] = dict(f.get("controller", {}), u_hold="ramp")
    with pytest.raises(ConfigError, match=rf"controller.u_hold: ramp: the u of '{tracked}' is the leader input u_m"):
        formation_from_dict(raw)


def test_a_star_formation_ramps_its_followers_and_tracks():
    """config/formation_star.yaml with the sampled design and the ramp for every follower (no one tracks a
    follower in a star): the formation simulator applies each one's slope, and all track as with the held design.
    """
    from refmrac_ros.core.formation import simulate_formation

    raw = load_raw("formation_star")
    raw["duration"] = 60.0
    last = {}
    for u_hold in ("zoh", "ramp"):
        raw["controller"] = dict(raw["controller"], design="sampled", u_hold=u_hold)
        fm = formation_from_dict(raw)
        followers = fm.make_followers()
        assert all(f.plant.ramp == (u_hold == "ramp") for f in followers)
        r = simulate_formation(fm.make_leader(), followers, fm.steps)
        last[u_hold] = {m.name: r.max_abs_e(m.name, 50.0) for m in fm.members}
    for name, e in last["ramp"].items():
        assert np.isfinite(e) and e <= 1.05 * last["zoh"][name], (name, last)


@pytest.mark.parametrize("case", ["rd1", 4])
def test_the_simulator_and_the_step_api_remove_the_slope_jumps_alike(case):
    """The compiled loop (``simulate``) and ``AdaptiveController.step`` (the nodes' path) give the same ``u`` bit for
    bit with every kind of slope-jump coefficient: ``rho`` and ``rho theta_34`` (an rd1 pair, ``of_ym``), ``rho``
    and the leader fit (random 4, ``of_xm``).
    """
    plant, leader = rd1_cases()[0][1:3] if case == "rd1" else random_case(case)
    h = 0.1
    c1, c2 = (controller(plant, leader, "sampled", 10, u_hold="ramp") for _ in range(2))
    assert c1.bank.kinks.shape[0] == 2
    r = simulate(Leader(leader, np.zeros(leader.n), TWO_SINES, h), Plant(plant, h, u_hold="ramp"), c1, 40)
    lead, foll, us = Leader(leader, np.zeros(leader.n), TWO_SINES, h), Plant(plant, h, u_hold="ramp"), []
    for _ in range(40):
        _, y_m, u_m = lead.sample()
        us.append(c2.step(float(plant.c @ foll.x), y_m, u_m, x_m=lead.x.copy()))
        foll.advance(us[-1], c2.slope)
        lead.advance(u_m)
    assert np.array_equal(np.array(us), r.u)
    assert np.array_equal(c1.kf, c2.kf)
