"""Run folders and domain leases: nothing overwritten by accident, nothing written through a symlink."""

import os
import stat

import pytest

from refmrac_ros.errors import ConfigError, OutputError
from refmrac_ros.files import write_output
from refmrac_ros.orchestration import domains
from refmrac_ros.orchestration.runfolder import LOCK_NAME, RunFolder, auto_folder


def test_a_previous_run_is_refused_unless_overwrite(tmp_path):
    out = tmp_path / "run"
    with RunFolder(out):
        write_output(out / "run.mcap", b"first run")
    with pytest.raises(ConfigError, match="holds earlier results \\(run.mcap\\); use --overwrite"):
        RunFolder(out).open()
    assert (out / "run.mcap").read_bytes() == b"first run"
    with RunFolder(out, overwrite=True):
        assert [p.name for p in out.iterdir()] == [LOCK_NAME]


def test_two_runs_cannot_hold_one_folder(tmp_path):
    with RunFolder(tmp_path / "run"):
        with pytest.raises(ConfigError, match="in use by another run"):
            RunFolder(tmp_path / "run").open()


def test_overwrite_unlinks_planted_symlinks_and_never_follows_them(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out = tmp_path / "run"
    out.mkdir()
    os.symlink(victim, out / "summary.json")
    os.symlink(tmp_path, out / "logs")
    with pytest.raises(OutputError, match="symlink"):
        write_output(out / "summary.json", "{}", replace=True)
    with RunFolder(out, overwrite=True):
        write_output(out / "summary.json", "{}")
    assert victim.read_text() == "precious" and (tmp_path / "victim.txt").exists()


def test_bad_folders_are_one_line_errors_and_an_early_failure_leaves_nothing(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        RunFolder(tmp_path / "file").open()
    os.symlink(tmp_path, tmp_path / "link")
    with pytest.raises(OutputError, match="is a symlink"):
        RunFolder(tmp_path / "link").open()
    RunFolder(tmp_path / "new").open().close()      # created, nothing written: removed again
    assert not (tmp_path / "new").exists()


def test_auto_folders_are_new_each_time(tmp_path):
    a = auto_folder("fig1", tmp_path)
    a.mkdir()
    b = auto_folder("fig1", tmp_path)
    assert a != b and not b.exists() and b.name.startswith("fig1-")


def test_domain_locks_are_private_and_every_requested_id_is_leased(tmp_path, monkeypatch):
    monkeypatch.setenv("REFMRAC_DOMAIN_LOCKS", str(tmp_path / "locks"))
    monkeypatch.delenv(domains.HELD_VAR, raising=False)
    first = domains.lease_domain(42)
    d = tmp_path / "locks"
    assert stat.S_IMODE(d.stat().st_mode) == 0o700 and stat.S_IMODE((d / "42.lock").stat().st_mode) == 0o600
    with pytest.raises(ConfigError, match="domain 42 is held by another refmrac run"):
        domains.lease_domain(42)                        # --domain-id: forced
    other = domains.lease_domain(42, forced=False)      # $ROS_DOMAIN_ID: another id, and why
    assert other.domain_id != 42 and "ROS_DOMAIN_ID=42 is held" in other.note
    monkeypatch.setenv(domains.HELD_VAR, "42")          # a caller holding the lease for its child
    assert domains.lease_domain(42).domain_id == 42
    first.close()
    other.close()


def test_a_lock_folder_others_can_write_is_refused(tmp_path, monkeypatch):
    d = tmp_path / "locks"
    d.mkdir(mode=0o777)
    os.chmod(d, 0o777)
    monkeypatch.setenv("REFMRAC_DOMAIN_LOCKS", str(d))
    with pytest.raises(domains.RunError, match="not a private folder"):
        domains.lock_dir()
    d2 = tmp_path / "link"
    os.symlink(tmp_path, d2)
    monkeypatch.setenv("REFMRAC_DOMAIN_LOCKS", str(d2))
    with pytest.raises(domains.RunError, match="not a private folder"):
        domains.lock_dir()


@pytest.mark.parametrize("value", ["abc", "-1", "999", "1e3"])
def test_a_malformed_ros_domain_id_is_a_one_line_error(monkeypatch, value):
    monkeypatch.setenv("ROS_DOMAIN_ID", value)
    with pytest.raises(ConfigError, match="ROS_DOMAIN_ID: must be an integer from 0 to 232"):
        domains.domain_from_env()
