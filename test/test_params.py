"""The nodes' own settings are checked ROS-free (refmrac_ros.params), with the nodes' one-line messages."""

import pytest

from refmrac_ros.errors import ConfigError
from refmrac_ros.params import (
    controller_node_settings,
    follower_clock_every,
    leader_window,
    recorder_settings,
    rt_priority_of,
)

COMPRESSIONS = ("zstd", "lz4", "none")
RECORDER = {"output": "run.mcap", "compression": "zstd", "chunk_size": 4096, "flush_period": 1.0,
            "discovery_period": 0.1, "metadata": '{"scenario": "fig1"}'}


def test_defaults_and_values():
    s = controller_node_settings({"safe_mode": "value", "u_safe": 0.25, "stale_periods": 3.0, "metrics_window": 5.0})
    assert (s.u_safe, s.stale_periods, s.metrics_window) == (0.25, 3.0, 5.0)
    assert controller_node_settings({"safe_mode": "hold", "u_safe": 9.0}).u_safe is None
    assert follower_clock_every({"clock_every": 7}) == 7 and leader_window({"window": 50}, 5000) == 50
    assert rt_priority_of({"rt_priority": 0}) == 0
    r = recorder_settings(RECORDER, COMPRESSIONS)
    assert r.chunk_size == 4096 and r.metadata == {"scenario": "fig1"}


@pytest.mark.parametrize("call, field, reason", [
    (lambda: controller_node_settings({"safe_mode": "panic"}), "safe_mode", "must be hold or value"),
    (lambda: controller_node_settings({"safe_mode": "value", "u_safe": float("nan")}), "u_safe", "finite"),
    (lambda: controller_node_settings({"stale_periods": 0.0}), "stale_periods", "positive"),
    (lambda: controller_node_settings({"metrics_window": 1e9}), "metrics_window", "at most"),
    (lambda: follower_clock_every({"clock_every": 0}), "clock_every", "integer from 1 to 1000"),
    (lambda: follower_clock_every({"clock_every": True}), "clock_every", "integer"),
    (lambda: leader_window({"window": 6000}, 5000), "window", "integer from 1 to 5000"),
    (lambda: rt_priority_of({"rt_priority": 100}), "rt_priority", "integer from 0 to 99"),
    (lambda: recorder_settings(dict(RECORDER, output=""), COMPRESSIONS), "output", "required"),
    (lambda: recorder_settings(dict(RECORDER, compression="rar"), COMPRESSIONS), "compression", "must be one of"),
    (lambda: recorder_settings(dict(RECORDER, chunk_size=10), COMPRESSIONS), "chunk_size", "1024 to 2^30"),
    (lambda: recorder_settings(dict(RECORDER, flush_period=-1.0), COMPRESSIONS), "flush_period", "positive"),
    (lambda: recorder_settings(dict(RECORDER, metadata="[1]"), COMPRESSIONS), "metadata", "JSON object"),
])
def test_bad_node_settings_are_one_line_errors(call, field, reason):
    with pytest.raises(ConfigError) as exc:
        call()
    assert str(exc.value).startswith(f"{field}: ") and reason in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("text", ["8359019771e1", "835901977140", "1e5", "0x1f", "0o17", ".5", "true", "null", ""])
def test_params_files_keep_number_like_text_as_text(text):
    # rcl reads params files as YAML 1.2: a run id of hex digits such as 8359019771e1 written plain
    # reached a node as a double (seen once in CI); every string is written so that it reads back as one.
    import yaml

    from refmrac_ros.params import dump_params

    out = dump_params({"leader": {"ros__parameters": {"run_id": text, "scheme": "of_ym"}}})
    assert f"run_id: '{text}'" in out and "scheme: of_ym" in out
    assert yaml.safe_load(out)["leader"]["ros__parameters"]["run_id"] == text
