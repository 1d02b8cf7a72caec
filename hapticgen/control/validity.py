"""The valid range of every field of the generated ``params`` struct, checked in Python and in C.

One definition: :data:`RANGES` (and :data:`OPTIONAL_RANGES`) maps each field of
:func:`~hapticgen.control.options.params_fields` to a :class:`Range`.  The generator checks the defaults and
every ``--set`` value against it (:func:`check_value`, :func:`field_problems`); the generated
``PREFIX_check_params`` checks the same ranges in C (printed by :mod:`hapticgen.codegen.params_check`), and the
header lists them.

A range is closed or open at each end; an infinite end that is open means "finite" (``[0, +Inf)``: a
finite non-negative number), an infinite end that is closed admits that infinity (``[0, +Inf]``).  NaN
is never valid.  A bound may name another field instead of a number (``theta0`` in
``[theta_min, theta_max]``, element by element).  ``wall_normal`` must be a unit vector within
:data:`UNIT_TOLERANCE`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Range", "RANGES", "OPTIONAL_RANGES", "FIELD_RANGES", "UNIT_TOLERANCE", "NEWTON_ITER_MAX", "check_value",
           "field_problems"]

#: |wall_normal|^2 must lie within this of 1 (four-digit components of a unit vector pass).
UNIT_TOLERANCE = 1e-3
#: The largest ``newton_iter``: one step stays bounded in time whatever newton_tol is.
NEWTON_ITER_MAX = 100

INF = math.inf


@dataclass(frozen=True)
class Range:
    """The valid values of one field: between ``lo`` and ``hi``, each end open or closed.

    Attributes
    ----------
    lo, hi : float or str
        Numeric bounds, or the name of another field of the same length whose element bounds this one.
    lo_open, hi_open : bool
        Open ends exclude the bound; an open infinite end means "finite".
    unit : bool
        The field as a whole is a vector of Euclidean norm 1 (within :data:`UNIT_TOLERANCE`); its
        elements must also be finite.
    """

    lo: float | str = -INF
    hi: float | str = INF
    lo_open: bool = False
    hi_open: bool = True
    unit: bool = False

    def text(self) -> str:
        """The range as text, e.g. ``"(0, 1]"``, ``"[theta_min, theta_max]"``, ``"unit vector"``."""
        if self.unit:
            return f"finite, |v| = 1 within {UNIT_TOLERANCE:g} in |v|^2"

        def end(v) -> str:
            if isinstance(v, str):
                return v
            if math.isinf(v):
                return "+Inf" if v > 0 else "-Inf"
            return f"{v:g}"
        return ("(" if self.lo_open else "[") + end(self.lo) + ", " + end(self.hi) + (")" if self.hi_open else "]")

    def holds(self, v: float, lo: float | None = None, hi: float | None = None) -> bool:
        """True if ``v`` is in the range; ``lo``, ``hi``: the values of the fields that bound it, if any."""
        lo = self.lo if lo is None else lo
        hi = self.hi if hi is None else hi
        if math.isnan(v):
            return False
        ok_lo = v > lo if self.lo_open else v >= lo
        ok_hi = v < hi if self.hi_open else v <= hi
        return ok_lo and ok_hi


_NONNEG = Range(0.0)                     # [0, +Inf): finite, non-negative
_POS = Range(0.0, lo_open=True)          # (0, +Inf): finite, positive
_FINITE = Range(-INF, lo_open=True)      # (-Inf, +Inf): finite
_FRACTION = Range(0.0, 1.0, hi_open=False)

#: The valid range of every params field (struct order), documented in the header and checked by
#: ``PREFIX_check_params``.  Integer fields: the range of the integer.
RANGES = {
    "T": Range(0.0, 1.0, lo_open=True, hi_open=False),
    "Kd": _NONNEG, "Lambda": _NONNEG, "Gamma": _NONNEG,
    "theta_min": Range(-INF, "theta_max", lo_open=True, hi_open=False),
    "theta_max": _FINITE,
    "theta0": Range("theta_min", "theta_max", hi_open=False),
    "adapt_deadzone": _NONNEG, "adapt_sigma": _NONNEG, "adapt_e": _NONNEG, "adapt_contact": _FRACTION,
    # b_tool may be negative: an active virtual tool, what the passivity layer (po_mode) is tested against
    "mass_bound": Range(0, 1, hi_open=False),
    "mass_tol": Range(0.0, 1.0),
    "ref_bandwidth": _NONNEG, "m_tool": _POS, "hand_comp": _NONNEG, "b_tool": _FINITE,
    "A": _POS, "C": _POS, "beta": _FRACTION, "imp_velocity": Range(0, 1, hi_open=False),
    "k_wall": _NONNEG, "b_wall": _NONNEG,
    "wall_normal": Range(unit=True), "wall_offset": _FINITE,
    "tau_max": _POS, "acc_max": _POS,
    "x_min": Range(-INF, "x_max", lo_open=True),
    "x_max": _FINITE,
    "ve_mode": Range(0, 3, hi_open=False), "stop_samples": Range(1, 100000, hi_open=False),
    "M1": _POS, "M2": _POS, "k1": _NONNEG, "k2": _NONNEG, "b1": _NONNEG, "b2": _NONNEG,
    "det_min": _POS, "newton_tol": _POS, "newton_iter": Range(1, NEWTON_ITER_MAX, hi_open=False),
    "po_mode": Range(0, 2, hi_open=False),
    "po_energy_max": Range(0.0, INF, hi_open=False),
    "po_beta_max": _NONNEG,
}


#: The ranges of the fields that exist only where they are generated (the composite adaptation:
#: :func:`~hapticgen.control.options.composite_on`), outside :data:`RANGES`, whose order is the codes' of every
#: other controller.
OPTIONAL_RANGES = {"adapt_composite": _NONNEG, "composite_bandwidth": _POS}
#: Every field's range: :data:`RANGES` and :data:`OPTIONAL_RANGES`.
FIELD_RANGES = {**RANGES, **OPTIONAL_RANGES}


def check_value(name: str, values: list) -> str | None:
    """A problem with the values of field ``name`` against its numeric bounds (field bounds not checked), or None.

    Parameters
    ----------
    name : str
        A key of :data:`FIELD_RANGES`.
    values : list of float
        The field's value(s).
    """
    r = FIELD_RANGES[name]
    if r.unit:
        if not all(math.isfinite(v) for v in values):
            return f"{name}: expected finite values, found {values}"
        norm2 = sum(v * v for v in values)
        if abs(norm2 - 1.0) > UNIT_TOLERANCE:
            return f"{name}: expected a unit vector, found |v| = {math.sqrt(norm2):.6g}"
        return None
    lo = -INF if isinstance(r.lo, str) else None
    hi = INF if isinstance(r.hi, str) else None
    bad = [v for v in values if not Range(r.lo if lo is None else lo, r.hi if hi is None else hi,
                                          r.lo_open or lo is not None, r.hi_open or hi is not None).holds(v)]
    if bad:
        return f"{name}: expected values in {r.text()}, found {bad[0]!r}"
    return None


def field_problems(fields: list) -> list:
    """Every field of ``fields`` (:class:`~hapticgen.control.options.Field`, with defaults) outside its range.

    Returns
    -------
    list of str
        One message per invalid field, naming it, the range and the value found; empty if all hold.
    """
    values = {f.name: (list(f.default) if f.length else [f.default]) for f in fields}
    out = []
    for f in fields:
        r = FIELD_RANGES[f.name]
        msg = check_value(f.name, values[f.name])
        if msg is None and not r.unit:
            for i, v in enumerate(values[f.name]):
                lo = values[r.lo][i] if isinstance(r.lo, str) else None
                hi = values[r.hi][i] if isinstance(r.hi, str) else None
                if not r.holds(v, lo, hi):
                    here = Range(r.lo if lo is None else lo, r.hi if hi is None else hi, r.lo_open, r.hi_open)
                    msg = f"{f.name}[{i}]: expected a value in {r.text()} = {here.text()}, found {v!r}"
                    break
        if msg:
            out.append(msg)
    return out
