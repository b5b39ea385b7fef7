"""ROS domain ids held per run through lock files, and the children's environment."""

from __future__ import annotations

import fcntl
import os
import random
import stat
from pathlib import Path

from refmrac_ros.errors import ConfigError, RefmracError


def lock_dir() -> Path:
    """The per-user folder of domain lock files: ``$REFMRAC_DOMAIN_LOCKS``, ``$XDG_RUNTIME_DIR/refmrac-domains``
    or ``~/.cache/refmrac/domains``; created 0700, and refused unless it is a real folder only its owner can use.
    """
    env = os.environ.get("REFMRAC_DOMAIN_LOCKS")
    xdg = os.environ.get("XDG_RUNTIME_DIR")
    if env:
        d = Path(env)
    elif xdg and os.path.isdir(xdg):
        d = Path(xdg) / "refmrac-domains"
    else:
        d = Path.home() / ".cache" / "refmrac" / "domains"
    try:
        d.parent.mkdir(parents=True, exist_ok=True)
        d.mkdir(mode=0o700, exist_ok=True)
        st = os.lstat(d)
    except OSError as exc:
        raise RunError(f"cannot create the domain lock folder {d} ({exc.strerror or exc})") from None
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o077:
        raise RunError(f"the domain lock folder {d} is not a private folder of this user "
                       f"(mode {stat.S_IMODE(st.st_mode):o}); remove it or set REFMRAC_DOMAIN_LOCKS")
    return d


#: Domain ids whose DDS ports stay clear of Linux's ephemeral port range.
DOMAIN_RANGE = range(1, 102)
#: Domain ids whose lease the caller holds on this process's behalf (e.g. a test that also runs a probe).
HELD_VAR = "REFMRAC_DOMAIN_HELD"
DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "SYSTEM_DEFAULT", "OFF")


class RunError(RefmracError):
    """The run failed (a node died, stalled or discovery timed out)."""


class RefusedToStart(RunError):
    """A split run's side cannot run with the other side (another scenario, a role on both): said as ``refuse``,
    never as the run's ``abort``.
    """


class DomainLease:
    """A ROS domain id held for this run through a lock file (released on close)."""

    def __init__(self, domain_id: int, fd: int | None) -> None:
        self.domain_id = domain_id
        self._fd = fd
        self.note = ""          # why this is not the id that was asked for, if it is not

    def env(self) -> dict[str, str]:
        """Environment that lets a process this run starts use the id (``--domain-id``) under this lease."""
        held = [h for h in os.environ.get(HELD_VAR, "").split(",") if h]
        return {HELD_VAR: ",".join([*held, str(self.domain_id)])}

    def close(self) -> None:
        """Release the domain id (unlock its file)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def _try_lock(folder: Path, d: int) -> int | None:
    fd = os.open(folder / f"{d}.lock", os.O_CREAT | os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def domain_from_env() -> int | None:
    """``$ROS_DOMAIN_ID`` as an int, None when unset or empty; a ConfigError when it is not a domain id."""
    raw = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not raw:
        return None
    if not raw.isdigit() or not 0 <= int(raw) <= 232:
        raise ConfigError("ROS_DOMAIN_ID", f"must be an integer from 0 to 232, got {raw[:20]!r}")
    return int(raw)


def lease_domain(requested: int | None = None, forced: bool = True) -> DomainLease:
    """A domain id held for this run: ``requested``, or a free one from 1-101 that no other run holds.

    Every id is leased through its lock file, a requested one too. A
    ``forced`` request (``--domain-id``) that another run holds is an error; an
    unforced one (``$ROS_DOMAIN_ID``) falls back to a free id, and the lease
    says so in ``note``.
    """
    note = ""
    folder = lock_dir()
    if requested is not None:
        if isinstance(requested, bool) or not 0 <= requested <= 232:
            raise ConfigError("--domain-id", f"must be 0-232, got {requested}")
        if str(requested) in os.environ.get(HELD_VAR, "").split(","):
            return DomainLease(requested, None)      # the caller holds this id's lease for us
        fd = _try_lock(folder, requested)
        if fd is not None:
            return DomainLease(requested, fd)
        if forced:
            raise ConfigError("--domain-id", f"domain {requested} is held by another refmrac run; "
                                             "choose another or leave it out")
        note = f"ROS_DOMAIN_ID={requested} is held by another refmrac run"
    ids = list(DOMAIN_RANGE)
    random.shuffle(ids)
    for d in ids:
        fd = _try_lock(folder, d)
        if fd is not None:
            lease = DomainLease(d, fd)
            lease.note = f"{note}; this run uses domain {d}" if note else ""
            return lease
    raise RunError("no free ROS domain id in 1-101 (every one is held by another run)")


#: Fast DDS profile that shortens discovery (see the file); a caller's own profile file wins.
FASTDDS_PROFILE = Path(__file__).with_name("fastdds_profile.xml")
#: The same for a run that crosses hosts, with reliable writers tuned for a lossy link.
FASTDDS_LINK_PROFILE = Path(__file__).with_name("fastdds_link_profile.xml")
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")

#: Environment variables that child_env sets or removes: the orchestrator's own node uses them too.
RUN_ENV_VARS = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "RMW_IMPLEMENTATION",
                "ROS_STATIC_PEERS",
                *PROFILE_VARS)


def child_env(domain_id: int, discovery_range: str = "LOCALHOST", peers: str = "") -> dict:
    """Environment of the children: their own domain, discovery on this machine unless told otherwise.

    ``peers`` (``--peers``): ``ROS_STATIC_PEERS``, hosts to discover by unicast besides the range.
    """
    env = dict(os.environ)
    if peers:
        env["ROS_STATIC_PEERS"] = peers
    ours = {str(FASTDDS_PROFILE), str(FASTDDS_LINK_PROFILE)}
    if all(env.get(k, "") in ("", *ours) for k in PROFILE_VARS):     # a caller's own profile file wins
        # Beyond this machine, reliable writers repair a lost packet within a few periods (see the file).
        link = discovery_range != "LOCALHOST" or bool(peers)
        env.pop("FASTDDS_DEFAULT_PROFILES_FILE", None)
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(FASTDDS_LINK_PROFILE if link else FASTDDS_PROFILE)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated, and it would override the range
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    return env
