"""The check of the params struct as a table of rows, checked a few rows per sample.

:data:`~hapticgen.control.validity.RANGES` holds the valid range of every field; this module makes one
row per real scalar or element (its offset in the struct, its bounds as numbers or as the offsets of the
bounding field's element, open or closed ends) numbered with the field's code (1 + its index in struct
order), evaluated without a branch; the int fields and the unit wall normal are a few printed conditions,
the last part.  ``PREFIX_check_params`` checks everything; the step checks :data:`PART_SIZE`
consecutive rows per sample (the state's ``pcheck`` cycles through the parts), so an edited field is found
within ``ceil(rows / PART_SIZE)`` samples.  A table, not a ``switch`` over printed conditions: the switch's
jump, to a different target every sample, cost the hapkit's step 27 ns (63 -> 92 ns).  The template only
loops over the rows.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from ..control.validity import RANGES, UNIT_TOLERANCE

__all__ = ["PART_SIZE", "LO_OPEN", "HI_OPEN", "LO_FIELD", "HI_FIELD", "check_rows", "param_codes"]

#: Table rows per part, the work one step adds: one (4 rows cost the hapkit's step 20 ns, one about 8).
PART_SIZE = 1


#: Flags of a check row (the generated ``param_row.flags``).
LO_OPEN, HI_OPEN, LO_FIELD, HI_FIELD = 1, 2, 4, 8


def _bound(v, lit: Callable[[float], str]) -> str:
    if isinstance(v, str):
        return lit(0.0)
    if math.isinf(v):
        return ("" if v > 0 else "-") + "HG_R(INFINITY)"
    return lit(v)


def _always(f, code: int, lit: Callable[[float], str]) -> list:
    """C conditions of an int field or a unit vector, which the step checks every sample (few and cheap)."""
    r = RANGES[f.name]
    what = f"{f.name} in {r.text()}"
    if r.unit:
        terms = " + ".join(f"p->{f.name}[{i}] * p->{f.name}[{i}]" for i in range(f.length))
        return [{"cond": f"HG_FABS({terms} - HG_R(1.0)) <= {lit(UNIT_TOLERANCE)}", "code": code, "what": what}]
    return [{"cond": f"p->{f.name} {'>' if r.lo_open else '>='} {int(r.lo)} && "
                     f"p->{f.name} {'<' if r.hi_open else '<='} {int(r.hi)}", "code": code, "what": what}]


def _rows(f, code: int, prefix: str, lit: Callable[[float], str]) -> list:
    """The table rows of one real field (:class:`~hapticgen.control.options.Field`), one per element."""
    r = RANGES[f.name]
    what = f"{f.name} in {r.text()}"
    P = f"{prefix}_params"
    rows = []
    for i in range(f.length or 1):
        idx = f"[{i}]" if f.length else ""
        flags = (LO_OPEN if r.lo_open else 0) | (HI_OPEN if r.hi_open else 0)
        flags |= (LO_FIELD if isinstance(r.lo, str) else 0) | (HI_FIELD if isinstance(r.hi, str) else 0)
        rows.append({"off": f"offsetof({P}, {f.name}{idx})",
                     "lo_off": f"offsetof({P}, {r.lo}{idx})" if isinstance(r.lo, str) else "0",
                     "hi_off": f"offsetof({P}, {r.hi}{idx})" if isinstance(r.hi, str) else "0",
                     "flags": flags, "code": code, "lo": _bound(r.lo, lit), "hi": _bound(r.hi, lit), "what": what})
    return rows


def check_rows(fields: list, prefix: str, lit: Callable[[float], str]) -> tuple:
    """The check of every params field's range, in struct order: a table of real elements and a few conditions.

    Parameters
    ----------
    fields : list of Field
        The params struct (:func:`~hapticgen.control.options.params_fields`).
    prefix : str
        The C prefix (the struct is ``<prefix>_params``).
    lit : callable
        Prints a real literal of the generated scalar type.

    Returns
    -------
    rows : list of dict
        The real elements, rows of the generated table ``param_rows``: ``off`` (C ``offsetof``), ``lo_off`` /
        ``hi_off`` (of the bounding field's element, with the ``LO_FIELD`` / ``HI_FIELD`` flags), ``flags``,
        ``code`` (1 + the field's index), ``lo``, ``hi`` (C literals) and ``what`` (for a comment).  The step
        checks :data:`PART_SIZE` consecutive rows per sample.
    always : list of dict
        ``cond`` (C, true when valid), ``code``, ``what`` of the int fields and the unit vector: the step's
        last part of the check.
    """
    rows, always = [], []
    for k, f in enumerate(fields):
        if f.ctype == "int" or RANGES[f.name].unit:
            always += _always(f, k + 1, lit)
        else:
            rows += _rows(f, k + 1, prefix, lit)
    return rows, always


def param_codes(fields: list, prefix: str) -> list:
    """Rows ``{"name", "macro", "code", "range"}`` of the header's list of check codes (1 + index)."""
    return [{"name": f.name, "macro": f"{prefix.upper()}_PARAM_{f.name.upper()}", "code": k + 1,
             "range": RANGES[f.name].text()} for k, f in enumerate(fields)]
