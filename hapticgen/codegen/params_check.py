"""The check of the params struct printed as C conditions, in parts of a few conditions each.

:data:`~hapticgen.control.validity.RANGES` holds the valid range of every field; this module prints
one C condition per scalar or element (``p->T > 0.0 && p->T <= 1.0``), numbered with the field's
code (1 + its index in struct order), and splits them into parts of :data:`PART_SIZE` conditions.
``PREFIX_check_params`` runs every part; the step runs one part per sample (the state's ``pcheck``
cycles through them), so an edited field is found within ``len(parts)`` samples at the cost of a
few comparisons per step.  The template only loops over the parts.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from ..control.validity import RANGES, UNIT_TOLERANCE

__all__ = ["PART_SIZE", "check_parts", "param_codes"]

#: Conditions per part: the work one step adds (about one comparison pair each).
PART_SIZE = 4


def _bound(v, ref_index: str, lit: Callable[[float], str], is_int: bool) -> str:
    if isinstance(v, str):
        return f"p->{v}{ref_index}"
    if math.isinf(v):
        return ("" if v > 0 else "-") + "HG_R(INFINITY)"
    return str(int(v)) if is_int else lit(v)


def _conditions(f, code: int, lit: Callable[[float], str]) -> list:
    """The rows ``{"cond", "code", "what"}`` of one field (:class:`~hapticgen.control.options.Field`)."""
    r = RANGES[f.name]
    what = f"{f.name} in {r.text()}"
    if r.unit:
        terms = " + ".join(f"p->{f.name}[{i}] * p->{f.name}[{i}]" for i in range(f.length))
        return [{"cond": f"HG_FABS({terms} - HG_R(1.0)) <= {lit(UNIT_TOLERANCE)}", "code": code, "what": what}]
    is_int = f.ctype == "int"
    rows = []
    for i in range(f.length or 1):
        idx = f"[{i}]" if f.length else ""
        ref = f"p->{f.name}{idx}"
        parts = [f"{ref} {'>' if r.lo_open else '>='} {_bound(r.lo, idx, lit, is_int)}",
                 f"{ref} {'<' if r.hi_open else '<='} {_bound(r.hi, idx, lit, is_int)}"]
        if is_int:   # an int cannot be NaN or infinite: drop the infinite ends
            parts = [p for p in parts if "INFINITY" not in p]
        rows.append({"cond": " && ".join(parts), "code": code, "what": what})
    return rows


def check_parts(fields: list, lit: Callable[[float], str], part_size: int = PART_SIZE) -> list:
    """The conditions of every params field, in struct order, split into parts of ``part_size``.

    Parameters
    ----------
    fields : list of Field
        The params struct (:func:`~hapticgen.control.options.params_fields`).
    lit : callable
        Prints a real literal of the generated scalar type.
    part_size : int

    Returns
    -------
    list of list of dict
        Parts; each row has ``cond`` (C condition, true when valid), ``code`` (1 + the field's index) and
        ``what`` (the field and its range, for a comment).
    """
    rows = [row for k, f in enumerate(fields) for row in _conditions(f, k + 1, lit)]
    return [rows[i:i + part_size] for i in range(0, len(rows), part_size)]


def param_codes(fields: list, prefix: str) -> list:
    """Rows ``{"name", "macro", "code", "range"}`` of the header's list of check codes (1 + index)."""
    return [{"name": f.name, "macro": f"{prefix.upper()}_PARAM_{f.name.upper()}", "code": k + 1,
             "range": RANGES[f.name].text()} for k, f in enumerate(fields)]
