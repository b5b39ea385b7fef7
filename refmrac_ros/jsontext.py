"""Standard JSON for every file and line the package writes: ``null`` for a non-finite number.

Python's ``json`` writes ``NaN`` and ``Infinity``, which are not JSON (RFC 8259): ``jq``, JavaScript's
``JSON.parse`` and most other parsers reject the whole file. :func:`json_text` replaces every
non-finite float (also inside numpy scalars and arrays) by ``null`` and refuses to write one.
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite(obj: Any) -> Any:
    """``obj`` as plain JSON data: dicts, lists, str, int, finite float, bool, None (non-finite -> None)."""
    if isinstance(obj, dict):
        return {str(k): finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    tolist = getattr(obj, "tolist", None)          # numpy scalars and arrays
    if callable(tolist):
        return finite(tolist())
    if isinstance(obj, (bytes, bytearray)):
        return obj.decode(errors="replace")
    try:
        return finite(float(obj))
    except (TypeError, ValueError):
        return str(obj)


def json_text(obj: Any, indent: int | None = 2) -> str:
    """``obj`` as standard JSON text (:func:`finite`), ending in a newline when indented."""
    text = json.dumps(finite(obj), indent=indent, allow_nan=False)
    return text + "\n" if indent is not None else text
