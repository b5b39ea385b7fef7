"""The offline simulator's speed benchmark (refmrac_ros/bench/sim.py): what it measures, not how fast."""

from __future__ import annotations

import math

from refmrac_ros.bench.sim import Cost, accuracy_costs, print_accuracy_costs


def test_the_accuracy_costs_measure_both_designs_floor_and_speed_at_each_rate():
    costs = accuracy_costs(repeat=1, rates=(10.0,))
    by = {c.design: c for c in costs}
    assert sorted(by) == ["continuous", "sampled"] and all(c.rate == 10.0 for c in costs)
    assert all(math.isfinite(c.loop) and c.loop > 0 and c.wall_per_s == 10.0 / c.loop for c in costs)
    # docs/sampled_design.md's floor table at 10 Hz: 1.1e-2 rad continuous, 2.2e-6 sampled (between the samples)
    assert 5e-3 < by["continuous"].floor < 2e-2, by
    assert by["sampled"].floor < 1e-5, by


def test_the_saving_compares_the_cheapest_sampled_rate_that_tracks_as_well_as_the_best_continuous_one(capsys):
    print_accuracy_costs([Cost("continuous", 100.0, 1e-3, 2e6), Cost("continuous", 1000.0, 1e-4, 2e6),
                          Cost("sampled", 10.0, 2e-6, 1e6), Cost("sampled", 100.0, 3e-9, 1e6)])
    out = capsys.readouterr().out
    # continuous at 1 kHz: 0.5 ms per simulated second; sampled at 10 Hz: 0.01 ms
    assert "the sampled design at 10 Hz tracks to 2.0e-06 rad, below the continuous design's 1.0e-04 at 1000 Hz, " \
           "in 50 times less wall time" in out, out
    print_accuracy_costs([Cost("continuous", 1000.0, 1e-4, 2e6), Cost("sampled", 10.0, 2e-4, 1e6)])
    assert "times less" not in capsys.readouterr().out      # no sampled rate tracks as well: no claim
