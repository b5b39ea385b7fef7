"""The set-up step's kernel warm-up (python -m refmrac_ros.cli.warmup)."""

from refmrac_ros.cli.warmup import CONFIG_DIR, warm


def test_warm_up_runs_every_shipped_scenario():
    shipped = [p for p in CONFIG_DIR.glob("*.yaml") if not p.name.endswith(".params.yaml")]
    assert len(shipped) >= 10
    assert warm(steps=3) == len(shipped)


def test_the_two_parts_compiled_side_by_side_cover_every_scenario_once():
    """main() compiles the first-order leaders' part in a child process beside the others: together they are all."""
    from refmrac_ros.cli.warmup import PARTS, warm_unlike_leaders

    counts = [warm(steps=3, part=p) for p in PARTS]
    assert min(counts) >= 1 and sum(counts) == warm(steps=3)
    assert [warm_unlike_leaders(steps=3, part=p) for p in PARTS] == [6, 6]


def test_warm_up_refuses_arguments_with_one_line(capsys):
    from refmrac_ros.cli.warmup import main

    assert main(["--fast"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--fast" in err
