"""The Fast DDS profiles refmrac-run gives its nodes (refmrac_ros/orchestration/fastdds_*profile.xml)."""

from __future__ import annotations

import inspect
import xml.etree.ElementTree as ET

import pytest

from refmrac_ros.orchestration.domains import FASTDDS_LINK_PROFILE, FASTDDS_PROFILE, child_env

NS = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def _default_participant(path):
    parts = [p for p in ET.parse(path).getroot().findall("p:participant", NS) if p.get("is_default_profile") == "true"]
    assert len(parts) == 1, path
    return parts[0]


def _lease_s(path) -> float:
    lease = _default_participant(path).find("p:rtps/p:builtin/p:discovery_config/p:leaseDuration", NS)
    assert lease is not None, f"{path.name} sets no leaseDuration (Fast DDS's default is 20 s)"
    sec, nsec = lease.find("p:sec", NS), lease.find("p:nanosec", NS)
    return float(sec.text if sec is not None else 0) + float(nsec.text if nsec is not None else 0) * 1e-9


@pytest.mark.ros          # imports the orchestrator and the topics' QoS (rclpy), starts nothing
@pytest.mark.parametrize("path", [FASTDDS_PROFILE, FASTDDS_LINK_PROFILE], ids=["local", "link"])
def test_a_node_stalled_as_long_as_a_run_allows_is_not_dropped_by_its_peers(path):
    """A peer that drops a stalled node may never match it again (Fast DDS #155, #457): the lease outlasts what a
    run tolerates, refmrac-run's wait for a stalled run and the writers' history at 100 Hz (the recorder's test holds
    it 22 s, beyond Fast DDS's default of 20 s).
    """
    from refmrac_ros.cli.run import Orchestrator
    from refmrac_ros.ros.topics import SAMPLE_DEPTH

    stall = inspect.signature(Orchestrator.__init__).parameters["stall_timeout"].default
    assert _lease_s(path) > max(stall, SAMPLE_DEPTH / 100.0, 20.0), path.name


@pytest.mark.parametrize("discovery_range, peers, want", [("LOCALHOST", "", FASTDDS_PROFILE),
                                                          ("SUBNET", "", FASTDDS_LINK_PROFILE),
                                                          ("LOCALHOST", "10.0.0.2", FASTDDS_LINK_PROFILE)])
def test_the_children_get_the_profile_of_their_range(monkeypatch, discovery_range, peers, want):
    for k in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        monkeypatch.delenv(k, raising=False)
    env = child_env(7, discovery_range, peers)
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(want)
    assert "FASTDDS_DEFAULT_PROFILES_FILE" not in env


def test_a_callers_own_profile_file_wins(monkeypatch, tmp_path):
    own = tmp_path / "mine.xml"
    monkeypatch.setenv("FASTDDS_DEFAULT_PROFILES_FILE", str(own))
    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE", raising=False)
    env = child_env(7)
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(own) and "FASTRTPS_DEFAULT_PROFILES_FILE" not in env
