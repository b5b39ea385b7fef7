"""What a run will need, checked before it starts: samples, memory of the offline simulator, disk of the log.

A run that cannot fit the machine is refused with one line saying how much
it needs, instead of filling the disk or the memory hours later.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from refmrac_ros.errors import ConfigError

#: Upper bound on a log's bytes per sample (four sample messages, /clock, the
#: controller diagnostics, MCAP records and indexes; measured about 600 B uncompressed).
LOG_BYTES_PER_SAMPLE = 1500
#: The offline simulator's bytes per stored point (one float64 per channel).
SIM_BYTES_PER_VALUE = 8


def available_memory() -> int:
    """Bytes of memory available now (``MemAvailable``), or a large number where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 1 << 62


def _mib(n: float) -> str:
    return f"{n / 2**20:,.0f} MiB"


def check_log_fits(steps: int, out: Path, followers: int = 1) -> int:
    """The estimated log size (bytes) of a run of ``followers``; a ConfigError when the disk under ``out``
    has less free space.
    """
    need = steps * LOG_BYTES_PER_SAMPLE * followers
    probe = Path(out)
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    free = shutil.disk_usage(probe).free
    if need > free:
        raise ConfigError("duration", f"the log of {steps:,} samples needs up to {_mib(need)}, but {probe} has "
                                      f"{_mib(free)} free; shorten the run, lower the rate or use --no-record")
    return need


def check_sim_fits(steps: int, channels: int, between: int) -> int:
    """The estimated memory (bytes) of an offline simulation; a ConfigError above half the available memory."""
    need = steps * (channels + (between + 1) * 2) * SIM_BYTES_PER_VALUE
    avail = available_memory()
    if need > avail // 2:
        raise ConfigError("duration", f"{steps:,} samples of {channels} channels need about {_mib(need)} of memory, "
                                      f"more than half the {_mib(avail)} available; shorten the run or lower the rate")
    return need

