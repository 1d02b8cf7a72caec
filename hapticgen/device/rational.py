r"""The one exact rounding of irrational device constants (docs/derivation.md#irrational-constants).

The derivation's ring has rational coefficients (``hapticgen/model/symbolic.py``), so every number a device
brings into it must be rational.  Device files may write irrational values (``"0.036*sin(2*pi/3)"`` is
``9*sqrt(3)/500``, ``pi/10``, ``cos(0.3)``); each is replaced here by a rational, by one rule, wherever it
appears (a joint's ``xyz``, a DH ``a`` or ``d``, a ``com``, a ``mass``, an ``inertia``, a point, an axis, a
mimic offset):

* a constant ``x`` (no parameter) becomes the rational of smallest denominator in
  ``[x - eps |x|, x + eps |x|]`` with ``eps =`` :data:`RELATIVE` (:func:`simplest_rational`; ``x`` is first
  evaluated to :data:`DIGITS` significant digits);
* a value that uses parameters keeps its form: each constant term of a sum and each constant factor of a
  product is replaced as above (``a*sqrt(3)/2`` becomes ``a*r`` with ``r`` the rational of ``sqrt(3)/2``).

Rotations are the exception that keeps them rigid: the cosine and sine of an angle are not rounded one by one
(``cos^2 + sin^2`` would miss 1 by about 1e-17, and every rotation matrix would be off orthogonal), but as the
rational point of the unit circle ``((1 - t^2)/(1 + t^2), 2 t/(1 + t^2))`` with ``t`` the rounded
``tan(phi/2)`` (:func:`circle_point`); a direction (a joint axis whose norm is irrational) likewise becomes a
rational point of the unit sphere by the inverse stereographic projection (:func:`sphere_point`).  Both are
exactly on the circle or sphere, and within ``eps`` of the exact point.  Rational values are never changed,
and neither are angles whose cosine and sine sympy knows rationally (multiples of ``pi/2``).
"""

from __future__ import annotations

from fractions import Fraction

import mpmath
import sympy as sp

#: Largest relative distance between an irrational constant and the rational that replaces it; below half a
#: unit in the last place of a double (1.1e-16), so the rational and the exact value are nearly always the same
#: double.
RELATIVE = Fraction(1, 10**17)
#: Significant digits to which a constant is evaluated before it is rounded (its evaluation error, 1e-40
#: relative, is far below :data:`RELATIVE`).
DIGITS = 40
#: An angle within this many radians of a multiple of ``pi/2`` is taken as that multiple (so the 17-digit
#: decimal of ``pi/2``, ``1.5707963267948966``, gives an exact quarter turn).
SNAP = 1e-15


class NotRounded(ValueError):
    """A constant could not be evaluated to a finite real number (the message says what was found)."""


def simplest_between(lo: Fraction, hi: Fraction) -> Fraction:
    """The rational of smallest denominator in the closed interval ``[lo, hi]`` (smallest magnitude among ties).

    Parameters
    ----------
    lo, hi : Fraction
        ``lo <= hi``.

    Returns
    -------
    Fraction
        Found by the continued fraction of the interval (Stern–Brocot descent), about 40 steps for an
        interval of relative width 1e-17.
    """
    if lo <= 0 <= hi:
        return Fraction(0)
    if hi < 0:
        return -simplest_between(-hi, -lo)
    whole = lo.numerator // lo.denominator
    if lo == whole or whole + 1 <= hi:
        return Fraction(whole if lo == whole else whole + 1)
    # lo, hi in (whole, whole + 1): invert the fractional parts (order reverses)
    return whole + 1 / simplest_between(1 / (hi - whole), 1 / (lo - whole))


def simplest_rational(x: mpmath.mpf | float | Fraction) -> Fraction:
    """``x`` rounded by the rule: the simplest rational within relative distance :data:`RELATIVE`.

    Parameters
    ----------
    x : mpmath.mpf, float or Fraction
        A finite real number (0 stays 0), taken exactly.

    Returns
    -------
    Fraction
    """
    if isinstance(x, mpmath.mpf):
        sign, man, exp, _ = x._mpf_          # exact: no rounding to the working precision
        v = (-1) ** sign * Fraction(int(man)) * Fraction(2) ** int(exp)
    else:
        v = Fraction(x)
    if v == 0:
        return Fraction(0)
    width = abs(v) * RELATIVE
    return simplest_between(v - width, v + width)


def evaluate(expr: sp.Expr) -> mpmath.mpf:
    """A constant expression evaluated to :data:`DIGITS` significant digits.

    Raises
    ------
    NotRounded
        The expression is not a finite real number.
    """
    try:
        value = sp.N(expr, DIGITS)
    except (TypeError, ValueError, ArithmeticError) as exc:
        raise NotRounded(f"cannot evaluate {expr}: {exc}") from exc
    if value.is_Rational:
        value = sp.Float(value, DIGITS)
    if not isinstance(value, sp.Float) or not value.is_finite:
        raise NotRounded(f"{expr} is not a finite real number (evaluates to {value})")
    with mpmath.workdps(DIGITS + 5):
        return +mpmath.mpf(value._mpf_)


def rational_constant(expr: sp.Expr) -> sp.Rational:
    """A constant (no free symbols) as a sympy rational: itself if rational, else rounded by the rule."""
    if expr.is_Rational:
        return expr
    r = simplest_rational(evaluate(expr))
    return sp.Rational(r.numerator, r.denominator)


def rationalize(expr: sp.Expr) -> sp.Expr:
    """``expr`` with its irrational constants replaced by rationals (the rule in the module docstring).

    Each maximal constant part is rounded once: the constant terms of a sum together, the constant factors of a
    product together; functions and powers of parameters keep their form with rounded arguments.
    """
    expr = sp.sympify(expr)
    if expr.is_Rational:
        return expr
    if not expr.free_symbols:
        return rational_constant(expr)
    if expr.is_Add or expr.is_Mul:
        const = [a for a in expr.args if not a.free_symbols]
        rest = [rationalize(a) for a in expr.args if a.free_symbols]
        op = sp.Add if expr.is_Add else sp.Mul
        head = rational_constant(op(*const)) if const else (sp.Integer(0) if expr.is_Add else sp.Integer(1))
        return op(head, *rest)
    if expr.args:
        return expr.func(*[rationalize(a) for a in expr.args])
    return expr


def is_rational_polynomial(expr: sp.Expr) -> bool:
    """True if ``expr`` is a polynomial in its free symbols with rational coefficients (what the ring takes)."""
    syms = sorted(expr.free_symbols, key=str)
    if not syms:
        return bool(expr.is_Rational)
    try:
        sp.Poly(expr, *syms, domain=sp.QQ)
    except (sp.PolynomialError, sp.polys.polyerrors.CoercionFailed, sp.polys.polyerrors.GeneratorsNeeded):
        return False
    return True


def _tangent_point(phi: mpmath.mpf) -> tuple:
    """The rational point of the unit circle for an angle ``|phi| <= pi/4`` (0 below :data:`SNAP`)."""
    if abs(phi) < SNAP:
        return Fraction(1), Fraction(0)
    t = simplest_rational(mpmath.tan(phi / 2))
    d = 1 + t * t
    return (1 - t * t) / d, 2 * t / d


def circle_point(angle: sp.Expr) -> tuple:
    r"""``(cos, sin)`` of a numeric angle as a rational point exactly on the unit circle.

    The angle is split as ``angle = k pi/2 + phi`` with ``|phi| <= pi/4``; ``t = tan(phi/2)`` (``|t| <= 0.42``)
    is rounded by :func:`simplest_rational` and ``(cos phi, sin phi) = ((1 - t^2)/(1 + t^2), 2t/(1 + t^2))``
    (so ``cos^2 + sin^2 = 1`` exactly), then turned by ``k`` exact quarter turns.  The point is within
    ``2 |dt| <= 0.83 RELATIVE`` of the exact one.

    Parameters
    ----------
    angle : sympy.Expr
        A constant (no free symbols), in radians.

    Returns
    -------
    tuple of 2 sympy.Rational
        ``(cos angle, sin angle)``.
    """
    with mpmath.workdps(DIGITS + 5):
        v = evaluate(angle)
        k = int(mpmath.nint(v / (mpmath.pi / 2)))
        c, s = _tangent_point(v - k * (mpmath.pi / 2))
    for _ in range(k % 4):
        c, s = -s, c
    return sp.Rational(c.numerator, c.denominator), sp.Rational(s.numerator, s.denominator)


def sphere_point(direction: tuple) -> tuple:
    r"""A numeric direction as a rational unit vector (exactly ``x^2 + y^2 + z^2 = 1``).

    With ``u`` the exact unit vector and ``k`` its component of largest magnitude (the first among ties), the
    other two components are projected stereographically from ``-sign(u_k) e_k``
    (``x_i = u_i / (1 + |u_k|)``, at most 0.64 in magnitude), rounded by :func:`simplest_rational`, and
    projected back: ``u_i = 2 x_i / (1 + |x|^2)``, ``u_k = sign(u_k) (1 - |x|^2) / (1 + |x|^2)``.  A zero
    component stays exactly zero; the vector is within about ``1.3 RELATIVE`` of the exact one.

    Parameters
    ----------
    direction : tuple of 3 sympy.Expr
        Constants, not all zero.

    Returns
    -------
    tuple of 3 sympy.Rational
    """
    with mpmath.workdps(DIGITS + 5):
        a = [evaluate(sp.sympify(x)) for x in direction]
        norm = mpmath.sqrt(sum(x * x for x in a))
        u = [x / norm for x in a]
        k = max(range(3), key=lambda i: (abs(u[i]), -i))
        sign = 1 if u[k] > 0 else -1
        x = {i: simplest_rational(u[i] / (1 + abs(u[k]))) for i in range(3) if i != k}
    n2 = sum(v * v for v in x.values())
    d = 1 + n2
    out = {i: 2 * v / d for i, v in x.items()}
    out[k] = sign * (1 - n2) / d
    return tuple(sp.Rational(out[i].numerator, out[i].denominator) for i in range(3))


__all__ = ["RELATIVE", "DIGITS", "SNAP", "NotRounded", "simplest_between", "simplest_rational", "evaluate",
           "rational_constant", "rationalize", "is_rational_polynomial", "circle_point", "sphere_point"]
