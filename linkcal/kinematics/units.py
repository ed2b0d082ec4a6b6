"""Units at the edges: SI inside, millimetres and degrees for people.

Model files may write quantities with a unit (``"-82.69 deg"``, ``"20 mm"``);
bare numbers take the file's declared default unit for the parameter's kind.
"""

from __future__ import annotations

import math
import re

import numpy as np

__all__ = ["NUMBER_PATTERN", "PLAUSIBLE", "LENGTH", "ANGLE", "TO_SI", "DISPLAY_UNIT", "parse_quantity", "to_display"]

LENGTH = "length"
ANGLE = "angle"

#: factor that turns a value in the unit into SI (metres or radians)
TO_SI = {
    LENGTH: {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "um": 1e-6},
    ANGLE: {"rad": 1.0, "deg": math.pi / 180.0, "mrad": 1e-3},
}

#: units used for tables, plots and command-line output
DISPLAY_UNIT = {LENGTH: "mm", ANGLE: "deg"}

#: the one number grammar of everything linkcal reads (tables, chain files, the command line): an optional
#: sign, ASCII digits (``\d`` would take Arabic-Indic or full-width ones), optional decimals and exponent;
#: no digit separators, nan, inf or hexadecimal. No overlapping repetitions (``\d+\.?\d*`` backtracks
#: quadratically on a long field that does not match).
NUMBER_PATTERN = r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"

#: largest plausible size of a value in SI (100 m, two turns): anything larger is a unit mistake or a typo,
#: refused alike in chain files, pose tables and on the command line
PLAUSIBLE = {LENGTH: 100.0, ANGLE: 4 * math.pi}

_QUANTITY = re.compile(rf"^\s*({NUMBER_PATTERN})\s*([a-z]*)\s*$")


def unit_kind(unit: str) -> str | None:
    """The kind (``"length"`` or ``"angle"``) of a unit symbol, or None."""
    for kind, table in TO_SI.items():
        if unit in table:
            return kind
    return None


def parse_quantity(value, default_units: dict[str, str], kind: str | None = None):
    """Parse a number or ``"<number> <unit>"``; return ``(si_value, kind_or_None)``.

    A bare number is converted with ``default_units[kind]`` when ``kind`` is
    known; otherwise it is returned unchanged with kind ``None`` (the caller
    converts it once the kind is known from where the value is used).
    Raises ``ValueError`` with a one-line reason.
    """
    if isinstance(value, bool):
        raise ValueError(f"expected a number, got {value!r}")
    if isinstance(value, (int, float)):
        number, unit = float(value), ""
    elif isinstance(value, str):
        match = _QUANTITY.match(value)
        if not match:
            raise ValueError(f"expected a number or '<number> <unit>', got {value!r}")
        number, unit = float(match.group(1)), match.group(2)
    else:
        raise ValueError(f"expected a number, got {value!r}")
    if not math.isfinite(number):
        raise ValueError(f"value must be finite, got {value!r}")
    if unit:
        unit_of = unit_kind(unit)
        if unit_of is None:
            known = ", ".join(u for table in TO_SI.values() for u in table)
            raise ValueError(f"unknown unit {unit!r} (known: {known})")
        if kind is not None and unit_of != kind:
            raise ValueError(f"{value!r} is an {unit_of} but a {kind} is expected here")
        return number * TO_SI[unit_of][unit], unit_of
    if kind is None:
        return number, None
    return number * TO_SI[kind][default_units[kind]], kind


def to_display(values, kinds) -> np.ndarray:
    """SI values to display units (mm for lengths, degrees for angles)."""
    values = np.asarray(values, dtype=float)
    factor = np.array([1.0 / TO_SI[k][DISPLAY_UNIT[k]] for k in kinds])
    return values * factor

