"""The set-up step's kernel warm-up (python -m refmrac_ros.cli.warmup)."""

from refmrac_ros.cli.warmup import CONFIG_DIR, warm


def test_warm_up_runs_every_shipped_scenario():
    shipped = [p for p in CONFIG_DIR.glob("*.yaml") if not p.name.endswith(".params.yaml")]
    assert len(shipped) >= 10
    assert warm(steps=3) == len(shipped)


def test_the_two_parts_compiled_side_by_side_run_every_scenario():
    """main() compiles the nodes' step code in a child process beside the offline loops: each part runs them all."""
    from refmrac_ros.cli.warmup import PARTS, warm_unlike_leaders

    assert [warm(steps=3, part=p) for p in PARTS] == [warm(steps=3)] * 2
    assert [warm_unlike_leaders(steps=3, part=p) for p in PARTS] == [12, 12]


def test_warm_up_refuses_arguments_with_one_line(capsys):
    from refmrac_ros.cli.warmup import main

    for bad in (["--fast"], ["--part", "everything"]):
        assert main(bad) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and bad[-1] in err


def test_the_step_pieces_the_law_tests_call_are_compiled_with_their_types():
    """The laws' tests call the adaptive step alone; the warm-up compiles it with the types they pass (one each)."""
    from refmrac_ros.cli.warmup import warm_step_pieces
    from refmrac_ros.core import kernels

    warm_step_pieces()
    assert len(kernels._adapt.signatures) == 1 and len(kernels._switching_sigma.signatures) == 1
