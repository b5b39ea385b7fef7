"""Partial-state schemes through the nodes (issue #16): named y_0 and y_m0 channels, bit for bit in sim mode."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from helpers import ROOT, refmrac_run

from refmrac_ros.config import scenario_from_dict
from refmrac_ros.core.simulate import simulate
from refmrac_ros.record.mcapio import open_log
from refmrac_ros.report.report import read_series

pytestmark = pytest.mark.ros


def test_ps_ym0_through_the_nodes_equals_the_simulator_bit_for_bit(tmp_path):
    """``ps_ym0`` uses both partial states: the follower's y_0 = [q, theta] and the leader's y_m0 = [q, theta]."""
    raw = yaml.safe_load((ROOT / "config/partial_fig1.yaml").read_text())
    raw.update(scheme="ps_ym0", duration=10.0)
    raw["leader"]["C_m0"] = ["q", "theta"]
    raw["controller"]["Lambda_e"] = {"roots": [-4, -4]}
    cfg = tmp_path / "ps_ym0.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    d = tmp_path / "run"
    refmrac_run([cfg, "--clock", "sim", "--out", d, "--no-plots"])
    log = open_log(d / "run.mcap")
    foll = read_series(log, "/follower/signals")
    lead = read_series(log, "/leader/signals")
    assert foll.names == ["y", "y_0.0", "y_0.1"]                      # no x: the scheme does not need it
    assert lead.names[-2:] == ["y_m0.0", "y_m0.1"] and lead.names[:2] == ["y_m", "u_m"]
    assert np.array_equal(foll.channel("y_0.1"), foll.channel("y"))    # C_0's second row is the pitch angle
    u = read_series(log, "/controller/u").channel("u")
    theta = read_series(log, "/controller/diagnostics")
    sc = scenario_from_dict(raw)
    r = simulate(sc.make_leader(), sc.make_plant(), sc.make_controller(), sc.steps)
    assert u.size == sc.steps
    assert np.array_equal(u, r.u)
    assert np.array_equal(foll.channel("y")[:sc.steps], r.y)
    names = sc.make_controller().theta_names
    assert len(names) == sc.theta0.size == 17
    est = np.column_stack([theta.channel(n) for n in names])
    assert np.array_equal(est[:-1], r.theta[1:])                       # theta after each sample's update
