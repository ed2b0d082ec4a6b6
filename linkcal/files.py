"""Files written so that a reader never sees half of one.

Every file linkcal writes for later runs to read (batch results, chapter
records, the scorecard's tables) is written under a temporary name in the same
folder, flushed to disk and moved into place with :func:`os.replace`, which is
atomic on POSIX: after a crash the file is either the old one or the new one.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

__all__ = ["write_text_atomic", "write_json_atomic", "json_scalar"]


def json_scalar(value):
    """``value`` as a JSON scalar: numpy scalars unwrapped, NaN and infinities as None.

    Raises TypeError for anything but a number, a string, a bool or None.
    """
    if hasattr(value, "item") and getattr(value, "shape", None) == ():
        value = value.item()  # numpy scalar or 0-d array
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    raise TypeError(f"not a number, a string, a bool or None: {type(value).__name__} {value!r}")


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically, creating its folder if needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(temporary, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)
    return path


def write_json_atomic(path, data) -> Path:
    """``data`` as indented JSON (no NaN: JSON has none), written atomically."""
    return write_text_atomic(path, json.dumps(data, indent=1, allow_nan=False) + "\n")
