"""YAML text read safely: plain data only, no aliases, bounded size, depth and integers, no duplicate keys.

Used for scenario configs and for the nodes' YAML/JSON text parameters
(``reference``, ``changes``, ``input_disturbance``), so both refuse the same
inputs. Numbers follow YAML 1.2 (``1.0e9`` and ``1e-3`` are floats).
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

import yaml

from refmrac_ros.errors import ConfigError, RefmracError
from refmrac_ros.validators import show

#: The largest YAML text read (bytes), its deepest nesting, and its longest integer (digits).
MAX_YAML_BYTES = 1_000_000
MAX_DEPTH = 32
MAX_INT_DIGITS = 30
#: The longest YAML/JSON text node parameter (``reference``, ``changes``, ``input_disturbance``); a config
#: entry that would not fit in one as JSON is refused by the config too.
MAX_TEXT_PARAM = 200_000


class YamlTextError(RefmracError, yaml.YAMLError):
    """YAML text this package refuses, with the line where it goes wrong (:func:`load_yaml` names the field)."""

    def __init__(self, reason: str, mark=None) -> None:
        super().__init__(reason)
        self.line = mark.line + 1 if mark is not None else None


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` without aliases or anchors, with depth, integer and duplicate-key checks."""

    _depth = 0

    def compose_node(self, parent, index):
        ev = self.peek_event()
        if isinstance(ev, yaml.AliasEvent):
            raise YamlTextError(f"aliases (*{ev.anchor[:20]}) are not allowed", ev.start_mark)
        if getattr(ev, "anchor", None):
            raise YamlTextError(f"anchors (&{ev.anchor[:20]}) are not allowed", ev.start_mark)
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise YamlTextError(f"nested deeper than {MAX_DEPTH} levels", ev.start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                dup = key in seen
            except TypeError:
                raise YamlTextError(f"a key must be a plain value, got {show(key)}", key_node.start_mark) from None
            if dup:
                raise YamlTextError(f"duplicate key {show(key)}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node):
        digits = sum(ch.isdigit() for ch in node.value)
        if digits > MAX_INT_DIGITS:
            raise YamlTextError(f"an integer of {digits} digits (at most {MAX_INT_DIGITS})", node.start_mark)
        return super().construct_yaml_int(node)


_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
# YAML 1.2 floats: 1e-3, 1e12 and 1.0e9 are numbers (YAML 1.1 reads some of them as strings).
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789"))


def load_yaml(text: str, what: str = "YAML"):
    """Plain data from YAML text, or a one-line :class:`ConfigError` naming ``what`` and the line."""
    if len(text) > MAX_YAML_BYTES:
        raise ConfigError(what, f"is longer than {MAX_YAML_BYTES} characters")
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except YamlTextError as exc:
        where = f" at line {exc.line}" if exc.line else ""
        raise ConfigError(what, f"is refused{where}: {exc.reason}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise ConfigError(what, f"is not valid YAML{where}") from None
    except RecursionError:
        raise ConfigError(what, f"is nested deeper than {MAX_DEPTH} levels") from None


def read_yaml_file(path) -> object:
    """:func:`load_yaml` of a regular file of at most :data:`MAX_YAML_BYTES` (no FIFO, device or huge file)."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise ConfigError(str(path), "no such file") from None
    except OSError as exc:
        raise ConfigError(str(path), f"cannot be read ({exc.strerror or exc.__class__.__name__})") from None
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(str(path), "is not a regular file")
    if st.st_size > MAX_YAML_BYTES:
        raise ConfigError(str(path), f"is larger than {MAX_YAML_BYTES} bytes")
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_YAML_BYTES + 1)
        text = data.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), f"cannot be read ({exc.__class__.__name__})") from None
    if len(data) > MAX_YAML_BYTES:
        raise ConfigError(str(path), f"is larger than {MAX_YAML_BYTES} bytes")
    return load_yaml(text, str(path))
