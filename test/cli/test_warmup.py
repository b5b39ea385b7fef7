"""The set-up step's kernel warm-up (python -m refmrac_ros.cli.warmup)."""

from refmrac_ros.cli.warmup import CONFIG_DIR, warm


def test_warm_up_runs_every_shipped_scenario():
    shipped = [p for p in CONFIG_DIR.glob("*.yaml") if not p.name.endswith(".params.yaml")]
    assert len(shipped) >= 10
    assert warm(steps=3) == len(shipped)
