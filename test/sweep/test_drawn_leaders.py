"""Regression tests on leaders the package draws itself (issue #39): the random family of the shipped studies,
from the start a user can compute, never diverges under any law, design or rate, and the defaults track it.

The seeds are the tests' own, not the shipped sweeps', so that these are draws the studies never saw.
"""

import statistics

import numpy as np
import pytest
import yaml

from refmrac_ros.sweep.runner import run_case
from refmrac_ros.sweep.spec import sweep_from_dict

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def _spec(name: str, seed: int, runs: int, **set_):
    raw = yaml.safe_load((ROOT / "config/sweeps" / f"{name}.yaml").read_text())
    raw.update(seed=seed, runs=runs)
    raw["set"] = dict(raw["set"], **set_)
    return sweep_from_dict(raw, folder=ROOT / "config/sweeps")


def _rows(spec) -> list[dict]:
    return [run_case(spec, i)[0] for i in range(spec.total)]


@pytest.mark.parametrize("family", ["never_diverge", "never_diverge_complex"])
def test_drawn_leaders_never_diverge_under_either_law_or_design_at_10_to_1000_hz(family):
    """Both laws x both designs x 10, 20, 100, 1000 Hz on two fresh leaders of the family, 20 s: every run is
    valid (not refused: the start exists for every order), finite and bounded (|e| below 10 max |y_m|), least
    squares tracks (``ok``) under both designs, and with the sampled design it is already below 1e-3 of max |y_m|
    over the last 10 s.
    """
    rows = _rows(_spec(family, seed=390 + len(family), runs=2, duration=20.0))
    assert len(rows) == 2 * 16
    for r in rows:
        what = (r["v.rate"], r["v.controller.law"], r["v.controller.design"], r["reason"])
        # the paper's gradient law is slow from this start: bounded, but it may end above max |y_m| (unstable)
        assert r["status"] == "ok" or (r["status"] == "unstable" and r["v.controller.law"] == "gradient"), what
        assert np.isfinite(r["max_abs_e"]) and r["max_abs_e"] < 10.0 * r["y_m_peak"], what
        if (r["v.controller.law"], r["v.controller.design"]) == ("least_squares", "sampled"):
            assert r["e_last_relative"] <= 1e-3, what


@pytest.mark.parametrize("family", ["unknown_leaders", "unknown_leaders_complex"])
def test_the_defaults_track_drawn_leaders_of_every_order_to_the_issues_figures(family):
    """The defaults from {nominal_of: follower} at 100 Hz, 100 s, on 8 fresh leaders of orders 2-6: none refused
    or diverged, all below 1e-3 of max |y_m| over the last 10 s, the median at or below 1e-6.
    """
    raw = yaml.safe_load((ROOT / "config/sweeps" / f"{family}.yaml").read_text())
    raw["vary"]["rate"] = {"grid": [100.0]}
    raw.update(seed=3939, runs=8)
    rows = _rows(sweep_from_dict(raw, folder=ROOT / "config/sweeps"))
    assert [r["status"] for r in rows] == ["ok"] * 8, [r["reason"] for r in rows]
    e = [r["e_last_relative"] for r in rows]
    assert max(e) <= 1e-3 and statistics.median(e) <= 1e-6, e


@pytest.mark.parametrize("family", ["unknown_leaders_noise", "unknown_leaders_complex_noise"])
def test_under_noise_of_1e_4_of_the_leaders_peak_the_defaults_stay_below_2e_3(family):
    """Noise of 1e-4 of max |y_m| on y and y_m, 4 fresh leaders, 100 s: none diverged, all below 2e-3."""
    rows = _rows(_spec(family, seed=4040, runs=4))
    assert [r["status"] for r in rows] == ["ok"] * 4, [r["reason"] for r in rows]
    assert max(r["e_last_relative"] for r in rows) <= 2e-3


def test_the_damping_option_draws_complex_pairs_of_that_damping_and_records_the_least():
    """``damping: [0.1, 1]``: the drawn leader's poles (eigenvalues of its A) come in pairs whose damping lies in the
    range, natural frequencies within the poles' range, and the table has the least damping of each draw.
    """
    from refmrac_ros.sweep.runner import case

    spec = _spec("unknown_leaders_complex", seed=77, runs=40)
    assert "v.leader.least_damping" in spec.columns()
    odd_or_complex = 0
    for i in range(40):
        c = case(spec, i)
        poles = np.linalg.eigvals(np.array(c.raw["leader"]["A"]))
        zeta = -poles.real / np.abs(poles)
        assert np.all(zeta >= 0.1 - 1e-6) and np.all(zeta <= 1.0 + 1e-9), zeta
        assert np.all((np.abs(poles) >= 0.3 - 1e-6) & (np.abs(poles) <= 3.0 + 1e-6)), poles
        assert c.values["v.leader.least_damping"] == pytest.approx(float(np.min(zeta)), rel=1e-5, abs=1e-6)
        odd_or_complex += bool(np.any(np.abs(poles.imag) > 1e-9))
    assert odd_or_complex >= 30           # nearly every draw has a complex pair (damping 1 gives a double root)
