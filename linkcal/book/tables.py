"""Tables for people: the link table of a chain and numbered book tables.

Values are shown in display units (mm, degrees); the chain itself stays SI.
"""

from __future__ import annotations

import math

import pandas as pd

from linkcal.kinematics.chain import LINK_KEYS, POSE6_KEYS, Chain, Term
from linkcal.kinematics.units import ANGLE, LENGTH

__all__ = ["NOISE_FLOOR", "term_label", "link_table", "transform_table", "model_summary", "book_table",
           "portable", "with_error"]

#: A value whose magnitude is below this is zero to solver and rounding precision in every quantity
#: the book prints (mm, degrees, link units, criteria, per cent): it prints as 0, because its digits
#: are whatever this CPU's floating-point path left (:mod:`linkcal.book.portability`).
NOISE_FLOOR = 1e-9

_GREEK = {"theta": "θ", "alpha": "α", "beta": "β", "delta": "δ", "gamma": "γ", "psi": "ψ"}
_KIND = {"theta": ANGLE, "d": LENGTH, "a": LENGTH, "alpha": ANGLE, "beta": ANGLE,
         "x": LENGTH, "y": LENGTH, "z": LENGTH, "rz": ANGLE, "ry": ANGLE, "rx": ANGLE}


def _symbol(name: str) -> str:
    """``alpha6`` -> ``α6``, ``delta1`` -> ``δ1``, other names unchanged."""
    for word, letter in _GREEK.items():
        if name.startswith(word) and name[len(word):].isdigit():
            return letter + name[len(word):]
    return name


def _constant(value: float, kind: str) -> str:
    if value == 0:
        return "0"
    if kind == ANGLE:
        ratio = value / (math.pi / 2)
        if abs(ratio - round(ratio)) < 1e-12:
            k = int(round(ratio))
            return {1: "π/2", -1: "−π/2", 2: "π", -2: "−π"}.get(k, f"{k}π/2")
        return f"{math.degrees(value):.4g}°"
    return f"{value * 1e3:.4g} mm"


def term_label(term: Term, kind: str, chain: Chain | None = None) -> str:
    """A readable label of a term: ``θ1 + δ1``, ``d1``, ``π/2``, ``θ3 (four-bar)``."""
    if term.kind == "constant":
        text = _constant(term.value, kind)
    elif term.kind == "parameter":
        text = _symbol(term.name)
    elif term.kind == "joint":
        text = "θ" + term.name.lstrip("Jq") if kind == ANGLE else "d" + term.name.lstrip("Jq")
    else:
        closure = chain.closure(term.name) if chain is not None else None
        if closure is None:
            text = term.name
        else:
            joint = closure.dependent_joint
            text = ("θ" + joint.lstrip("Jq") if joint.lstrip("Jq").isdigit() else joint) + f" ({closure.type})"
    if term.offset is not None and not (term.offset.kind == "constant" and term.offset.value == 0):
        text += " + " + term_label(term.offset, kind, chain)
    return text


def link_table(chain: Chain) -> pd.DataFrame:
    """The chain's rows as thesis Table 3.1 shows them (symbols, not values)."""
    rows = []
    for row in chain.links:
        entry = {"from frame": row.source}
        for key in LINK_KEYS:
            entry[_GREEK.get(key, key)] = term_label(getattr(row, key), _KIND[key], chain)
        entry["to frame"] = row.target
        rows.append(entry)
    return pd.DataFrame(rows)


def transform_table(chain: Chain) -> pd.DataFrame:
    """The world-to-base and tool transforms, one row each."""
    out = []
    for label, terms in (("world → base", chain.world_to_base), ("tool", chain.tool)):
        out.append({"transform": label} | {k: term_label(terms[k], _KIND[k], chain) for k in POSE6_KEYS})
    return pd.DataFrame(out)


def model_summary(chains) -> pd.DataFrame:
    """One row per chain: four-bar type, misalignment, parameter counts (thesis Table 3.2)."""
    rows = []
    for chain in chains:
        closure_types = {c.type for c in chain.closures}
        names = set(chain.parameters.names)
        rows.append({
            "model": chain.name,
            "four-bar": "parallelogram" if closure_types == {"parallelogram"} else "planar four-bar",
            "misalignment of J1 with J4": "included" if {"alpha0", "alpha5"} <= names else "not included",
            "parameters": len(chain.parameters),
            "held constant": int(chain.parameters.held.sum()),
            "calibrated": int(chain.parameters.free.sum()),
        })
    return pd.DataFrame(rows)


def portable(value, floor: float = NOISE_FLOOR):
    """``value`` with a magnitude below ``floor`` made exactly 0 (anything that is not a finite
    float passes unchanged): what the book prints of a result that is zero up to noise."""
    if isinstance(value, float) and math.isfinite(value) and abs(value) < floor:
        return 0.0
    return value


def with_error(value: float, error: float, digits: int = 4) -> str:
    """``value ± error`` at ``digits`` significant digits of the value and two of the error, each
    0 when it is zero up to noise (:func:`portable`)."""
    value, error = portable(float(value)), portable(float(error))
    return f"{value:.{digits}g} ± {error:.2g}"


def book_table(frame: pd.DataFrame, caption: str, label: str, floatfmt: str = ".4g",
               zero_below: float = NOISE_FLOOR):
    """A numbered, cross-referencable MyST table (rendered by myst-nb from the output).

    Reference it in the text with ``{numref}`label```. Float cells whose magnitude is below
    ``zero_below`` (default :data:`NOISE_FLOOR`) print as 0, so that a result that is zero up to
    noise reads the same on every CPU; pass 0 for a table whose small values are results.
    """
    from IPython.display import Markdown

    if "`" in caption or "\n" in caption:
        # the caption is the info string of a backtick fence, which ends at a newline and may
        # hold no backtick (CommonMark): the table would silently lose its number and label
        raise ValueError(f"table {label}: a caption must be one line without backticks, got {caption!r}")
    body = frame.map(lambda value: portable(value, zero_below)).to_markdown(index=False, floatfmt=floatfmt)
    return Markdown(f"```{{table}} {caption}\n:name: {label}\n\n{body}\n```\n")
