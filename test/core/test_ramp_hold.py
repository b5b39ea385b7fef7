"""The ramp-hold study (``scripts/bench ramp``, docs/sampled_design.md "A ramp hold").

The study's prototype is what the docs' claim rests on: for a follower of
relative degree 1 a ramp on ``u`` goes below the floor that *every* held input
leaves.  These tests keep that claim true of the code that measures it.
"""

from __future__ import annotations

import numpy as np
import pytest

from refmrac_ros.bench.ramp_hold import ramp_run
from refmrac_ros.bench.sampled import held_floor, random_case, rel, run


@pytest.fixture(scope="module")
def first_order_case():
    """Bench case 5: a random follower of ``n* = 1`` behind a third-order leader, its sampled run at 10 Hz
    and the held-input floor there (relative to max |y_m|).
    """
    plant, leader = random_case(5)
    assert plant.relative_degree == 1 and leader.n >= 2
    held = run(plant, leader, "sampled", 10)
    return plant, leader, held, held_floor(plant, held, 10) / float(np.max(np.abs(held.y_m)))


def test_a_ramp_goes_below_the_floor_of_every_held_input(first_order_case):
    plant, leader, held, bound = first_order_case
    ramp = ramp_run(plant, leader, 10, p=3)
    assert ramp < bound / 10 and ramp < 1e-4, (ramp, bound)
    assert max(rel(held, 50)) >= 0.8 * bound          # the product's held design cannot


def test_without_the_slope_the_prototype_is_a_held_input_again(first_order_case):
    """``ramp=False`` holds ``u_k`` (the mean alone): back at the held-input floor, so the slope is what helps."""
    plant, leader, _, bound = first_order_case
    assert ramp_run(plant, leader, 10, p=3, ramp=False) >= 0.8 * bound
