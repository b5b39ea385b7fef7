"""ROS domain ids held per run through lock files, and the children's environment."""

from __future__ import annotations

import fcntl
import os
import random
from pathlib import Path

from refmrac_ros.errors import ConfigError, RefmracError

DOMAIN_LOCK_DIR = Path(os.environ.get("REFMRAC_DOMAIN_LOCKS", "/tmp/refmrac-domains"))
#: Domain ids whose DDS ports stay clear of Linux's ephemeral port range.
DOMAIN_RANGE = range(1, 102)
DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "SYSTEM_DEFAULT", "OFF")


class RunError(RefmracError):
    """The run failed (a node died, stalled or discovery timed out)."""


class DomainLease:
    """A ROS domain id held for this run through a lock file (released on close)."""

    def __init__(self, domain_id: int, fd: int | None) -> None:
        self.domain_id = domain_id
        self._fd = fd

    def close(self) -> None:
        """Release the domain id (unlock its file)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def lease_domain(requested: int | None = None) -> DomainLease:
    """The requested domain id, or a free one from 1-101 that no other run holds."""
    if requested is not None:
        if not 0 <= requested <= 232:
            raise ConfigError("--domain-id", f"must be 0-232, got {requested}")
        return DomainLease(requested, None)
    DOMAIN_LOCK_DIR.mkdir(parents=True, exist_ok=True)
    ids = list(DOMAIN_RANGE)
    random.shuffle(ids)
    for d in ids:
        fd = os.open(DOMAIN_LOCK_DIR / f"{d}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return DomainLease(d, fd)
    raise RunError("no free ROS domain id in 1-101 (every one is held by another run)")


#: Fast DDS profile that shortens discovery (see the file); a caller's own profile file wins.
FASTDDS_PROFILE = Path(__file__).with_name("fastdds_profile.xml")
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")

#: Environment variables that child_env sets or removes: the orchestrator's own node uses them too.
RUN_ENV_VARS = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "RMW_IMPLEMENTATION",
                *PROFILE_VARS)


def child_env(domain_id: int, discovery_range: str = "LOCALHOST") -> dict:
    """Environment of the children: their own domain, discovery on this machine unless told otherwise."""
    env = dict(os.environ)
    if not any(env.get(k) for k in PROFILE_VARS):
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(FASTDDS_PROFILE)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated, and it would override the range
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    return env
