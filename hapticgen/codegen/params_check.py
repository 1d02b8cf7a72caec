"""The check of the params struct as a table of rows, one row every few samples.

:data:`~hapticgen.control.validity.RANGES` holds the valid range of every field; this module makes one
row per real scalar or element (its offset in the struct, its bounds as numbers or as the offsets of the
bounding field's element, open or closed ends) numbered with the field's code (1 + its index in struct
order), evaluated without a branch: every row compares the element with a constant and with an element
of the struct at each end (an end bounded by a number compares with the element itself, closed, which
holds for every non-NaN value; an end bounded by a field has the constant -Inf or +Inf, closed), so that
no row's kind selects a path (a select on the row's kind compiled to branches whose pattern changes every
sample: about 10 ns of the hapkit's 66 ns step); the int fields and the unit wall normal are a few printed conditions,
the last part.  ``PREFIX_check_params`` checks everything; the step checks one part (a row, or those
conditions) every :data:`STRIDE` samples, folded into its final finite check (a failed row makes the step
fault, and a faulted step runs the whole check, which names the field: code 5), so an edited field is found
within ``STRIDE * (rows + 1)`` samples.  A table, not a ``switch`` over printed conditions: the switch's
jump, to a different target every sample, cost the hapkit's step 27 ns (63 -> 92 ns); a row checked every
sample before the kinematics, with its own return path, about 10 ns; folded into the finite check, about
4 ns every sample and 1 to 3 ns every eighth (:data:`STRIDE`).  The template only loops over the rows.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from ..control.validity import FIELD_RANGES, UNIT_TOLERANCE

__all__ = ["STRIDE", "LO_CLOSED", "HI_CLOSED", "FLO_CLOSED", "FHI_CLOSED", "check_rows", "param_codes"]

#: Samples per part of the step's check (a power of two).  Measured against the step without the check
#: (min of 31 alternating runs, pinned; the machine's noise is about 3 %): every fourth sample, hapkit +5.7 %,
#: planar2r +7.3 %, pantograph +4.4 %; every eighth, +4.6 %, +4.6 %, +1.0 %.
STRIDE = 8


#: Flags of a check row (the generated ``param_row.flags``): which of its four comparisons include equality
#: (the constant lower and upper bounds, the field elements at ``lo_off`` and ``hi_off``).
LO_CLOSED, HI_CLOSED, FLO_CLOSED, FHI_CLOSED = 1, 2, 4, 8


def _bound(v, lit: Callable[[float], str], side: int) -> str:
    """The constant bound of one end: the number, or -Inf / +Inf (closed) where a field bounds it."""
    if isinstance(v, str) or math.isinf(v):
        v = side * math.inf if isinstance(v, str) else v
        return ("" if v > 0 else "-") + "HG_R(INFINITY)"
    return lit(v)


def _always(f, code: int, lit: Callable[[float], str]) -> list:
    """C conditions of an int field or a unit vector, which the step checks every sample (few and cheap)."""
    r = FIELD_RANGES[f.name]
    what = f"{f.name} in {r.text()}"
    if r.unit:
        terms = " + ".join(f"p->{f.name}[{i}] * p->{f.name}[{i}]" for i in range(f.length))
        return [{"cond": f"HG_FABS({terms} - HG_R(1.0)) <= {lit(UNIT_TOLERANCE)}", "code": code, "what": what}]
    return [{"cond": f"p->{f.name} {'>' if r.lo_open else '>='} {int(r.lo)} && "
                     f"p->{f.name} {'<' if r.hi_open else '<='} {int(r.hi)}", "code": code, "what": what}]


def _rows(f, code: int, prefix: str, lit: Callable[[float], str]) -> list:
    """The table rows of one real field (:class:`~hapticgen.control.options.Field`), one per element."""
    r = FIELD_RANGES[f.name]
    what = f"{f.name} in {r.text()}"
    P = f"{prefix}_params"
    rows = []
    lo_field, hi_field = isinstance(r.lo, str), isinstance(r.hi, str)
    for i in range(f.length or 1):
        idx = f"[{i}]" if f.length else ""
        own = f"offsetof({P}, {f.name}{idx})"
        flags = (0 if r.lo_open and not lo_field else LO_CLOSED) | (0 if r.hi_open and not hi_field else HI_CLOSED)
        flags |= (0 if r.lo_open and lo_field else FLO_CLOSED) | (0 if r.hi_open and hi_field else FHI_CLOSED)
        rows.append({"off": own,
                     "lo_off": f"offsetof({P}, {r.lo}{idx})" if lo_field else own,
                     "hi_off": f"offsetof({P}, {r.hi}{idx})" if hi_field else own,
                     "flags": flags, "code": code, "lo": _bound(r.lo, lit, -1), "hi": _bound(r.hi, lit, +1),
                     "what": what})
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
        ``hi_off`` (of the bounding field's element, or the element's own), ``flags`` (``*_CLOSED``),
        ``code`` (1 + the field's index), ``lo``, ``hi`` (C literals) and ``what`` (for a comment).  The step
        checks one row every :data:`STRIDE` samples.
    always : list of dict
        ``cond`` (C, true when valid), ``code``, ``what`` of the int fields and the unit vector: the step's
        last part of the check.
    """
    rows, always = [], []
    for k, f in enumerate(fields):
        if f.ctype == "int" or FIELD_RANGES[f.name].unit:
            always += _always(f, k + 1, lit)
        else:
            rows += _rows(f, k + 1, prefix, lit)
    return rows, always


def param_codes(fields: list, prefix: str) -> list:
    """Rows ``{"name", "macro", "code", "range"}`` of the header's list of check codes (1 + index)."""
    return [{"name": f.name, "macro": f"{prefix.upper()}_PARAM_{f.name.upper()}", "code": k + 1,
             "range": FIELD_RANGES[f.name].text()} for k, f in enumerate(fields)]
