"""The run layout: which nodes a scenario or a formation runs as, their parameters and the graph to wait for."""

import pytest

from refmrac_ros.config import load_config, load_scenario
from refmrac_ros.layout import FORMATION_CLOCK_EVERY, layout_of
from refmrac_ros.params import params_for


def test_a_scenario_runs_as_the_three_nodes_with_the_scenarios_params():
    sc = load_scenario("config/fig1.yaml")
    lay = layout_of(sc, "sim", record=True)
    assert lay.keys() == ["leader", "follower", "controller", "recorder"]
    got = lay.params_file()
    want = params_for(sc, "sim", nodes=("leader", "follower", "controller", "recorder"))
    for name, p in want.items():
        assert got[name]["ros__parameters"] == p["ros__parameters"] | {"wait_for_start": True, "orchestrated": True}, name
    g = lay.expected_graph("sim", extra=1)
    assert g == {"/leader/signals": (1, 2), "/follower/signals": (1, 2), "/controller/u": (1, 2),
                 "/controller/diagnostics": (1, 1), "/clock": (1, 2)}
    # Recorded: the recorder on /clock too (volatile: it would miss ticks sent before it subscribed).
    assert lay.expected_graph("sim", extra=1, recorders=1)["/clock"] == (1, 3)


def test_a_chain_runs_each_follower_in_its_namespace_behind_whom_it_tracks():
    fm = load_config("config/formation_chain.yaml")
    lay = layout_of(fm, "sim")
    assert lay.keys() == ["leader", "f1/follower", "f1/controller", "f2/follower", "f2/controller",
                          "f3/follower", "f3/controller", "f4/follower", "f4/controller"]
    pf = lay.params_file()
    assert list(pf) == ["leader", "/f1/follower", "/f1/controller", "/f2/follower", "/f2/controller",
                        "/f3/follower", "/f3/controller", "/f4/follower", "/f4/controller"]
    lead = pf["leader"]["ros__parameters"]
    # One time source: the leader, paced by the slowest follower's clock.
    assert lead["pace_topics"] == ["/f1/clock", "/f2/clock", "/f3/clock", "/f4/clock"]
    c1, c2, c4 = (pf[f"/{n}/controller"]["ros__parameters"] for n in ("f1", "f2", "f4"))
    assert (c1["leader_kind"], c1["leader_ns"]) == ("leader", "/leader")
    assert (c2["leader_kind"], c2["leader_ns"], c2["follower_ns"], c2["controller_ns"]) == ("follower", "/f1", "/f2",
                                                                                            "/f2")
    assert c4["n"] == 3 and c4["n_m"] == 4       # f4 (third order) behind f3 (the aircraft, n_m = 4)
    assert c2["n_m"] == 4
    f3 = pf["/f3/follower"]["ros__parameters"]
    assert f3["clock_topic"] == "/f3/clock" and f3["clock_every"] == FORMATION_CLOCK_EVERY
    assert f3["follower_ns"] == "/f3" and f3["controller_ns"] == "/f3"
    # Wall mode: a chain's controllers tick one after the other within the period.
    phases = [pf[f"/f{i}/controller"]["ros__parameters"]["phase"] for i in range(1, 5)]
    assert phases == sorted(phases) and phases[0] == 0.5 and phases[-1] == 0.9
    g = lay.expected_graph("sim", extra=1)
    assert g["/leader/signals"] == (1, 2)            # f1's controller and the recorder
    assert g["/f1/signals"] == (1, 3) and g["/f1/u"] == (1, 3)   # its own node, f2's controller, the recorder
    assert g["/f4/signals"] == (1, 2) and g["/f4/u"] == (1, 2)   # nobody behind f4
    assert g["/f2/clock"] == (1, 1) and "/clock" not in g
    assert lay.expected_graph("sim", extra=1, recorders=1)["/f2/clock"] == (1, 2)


def test_a_star_has_every_controller_on_the_leader():
    fm = load_config("config/formation_star.yaml")
    lay = layout_of(fm, "wall")
    pf = lay.params_file()
    for m in fm.members:
        c = pf[f"/{m.name}/controller"]["ros__parameters"]
        assert (c["leader_kind"], c["leader_ns"], c["phase"]) == ("leader", "/leader", 0.5)
    g = lay.expected_graph("wall", extra=0)
    assert g["/leader/signals"] == (1, 3)
    assert not any(t.endswith("/clock") for t in g)    # wall mode: no sim clocks


def test_published_counts_come_from_each_members_statuses():
    lay = layout_of(load_config("config/formation_chain.yaml"), "sim")
    status = {"leader": {"samples": "100"}, "f1/follower": {"published": "99", "clock_published": "10"},
              "f1/controller": {"published": "98"}}
    got = lay.published(status)
    assert got["/leader/signals"] == 100 and got["/f1/signals"] == 99 and got["/f1/clock"] == 10
    assert got["/f1/u"] == got["/f1/diagnostics"] == 98
    assert got["/f2/u"] == 0      # nothing heard from f2 yet
    assert lay.member("f3").own_topics() == {"/f3/signals", "/f3/truth", "/f3/u", "/f3/diagnostics", "/f3/clock"}


@pytest.mark.parametrize("clock", ["sim", "wall"])
def test_every_node_waits_for_the_orchestrators_start(clock):
    lay = layout_of(load_config("config/formation_star.yaml"), clock, record=True)
    assert all(p["ros__parameters"]["wait_for_start"] for p in lay.params.values())
    assert lay.keys("recorder") == ["recorder"]
