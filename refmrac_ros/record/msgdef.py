"""Full ``ros2msg`` definitions, with dependencies, from the installed ``.msg`` files.

rosbag2 stores each schema as the type's ``.msg`` text followed by every
type it depends on, in the form::

    <text of pkg/msg/Type>
    ================================================================================
    MSG: std_msgs/Header
    <text of std_msgs/Header>
    ...

The ``.msg`` files come from the ament index (``share/<pkg>/msg/``), which
the ROS wheels install under the virtual environment.
"""

from __future__ import annotations

import os
import re
import sys
from functools import cache
from pathlib import Path

from refmrac_ros.errors import RefmracError

SEPARATOR = "=" * 80
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
              "int64", "uint64", "string", "wstring", "time", "duration"}
_FIELD = re.compile(r"^\s*([A-Za-z_][\w/]*)(\[[^\]]*\])?(<=\d+)?\s+([A-Za-z_]\w*)")


class MsgDefError(RefmracError):
    """A message type whose definition cannot be found."""


def share_dirs() -> list[Path]:
    """``share/`` folders to search: the ament prefixes, then this interpreter's prefix."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix]
    seen, out = set(), []
    for p in prefixes:
        d = Path(p) / "share"
        if d.is_dir() and d not in seen:
            seen.add(d)
            out.append(d)
    return out


@cache
def msg_text(datatype: str) -> str:
    """The ``.msg`` text of ``pkg/msg/Type`` (or ``pkg/Type``)."""
    pkg, _, name = _split(datatype)
    for share in share_dirs():
        f = share / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            return f.read_text(encoding="utf-8")
    raise MsgDefError(f"no definition of {datatype} under {', '.join(map(str, share_dirs()))}")


def _split(datatype: str) -> tuple[str, str, str]:
    parts = datatype.split("/")
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    raise MsgDefError(f"not a message type name: {datatype!r}")


def dependencies(datatype: str) -> list[str]:
    """Types ``pkg/Type`` that ``datatype``'s fields use directly, in order of first use."""
    pkg = _split(datatype)[0]
    out: list[str] = []
    for line in msg_text(datatype).splitlines():
        line = line.split("#", 1)[0]
        m = _FIELD.match(line)
        if not m or "=" in line.split(m.group(4), 1)[1][:3]:
            continue  # not a field, or a constant
        t = m.group(1)
        if t in PRIMITIVES:
            continue
        if t == "Header":
            t = "std_msgs/Header"
        elif "/" not in t:
            t = f"{pkg}/{t}"
        if t not in out:
            out.append(t)
    return out


@cache
def full_definition(datatype: str) -> str:
    """``datatype``'s ``.msg`` text followed by all its dependencies (depth first)."""
    order: list[str] = []

    def visit(t: str) -> None:
        for d in dependencies(t):
            if d not in order:
                order.append(d)
                visit(d)

    visit(datatype)
    parts = [msg_text(datatype).rstrip("\n")]
    for d in order:
        parts.append(f"{SEPARATOR}\nMSG: {d}\n{msg_text(d).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"
