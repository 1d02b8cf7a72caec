"""Exact numbers, rotations and physical checks shared by the loaders."""

from __future__ import annotations

import math
import re

import numpy as np
import sympy as sp

from .expression import NONFINITE, ExpressionError, UndeclaredNames, parse_expression
from .model import Inertial, Parameter, Transform
from .rational import NotRounded, circle_point, is_rational_polynomial, rationalize, sphere_point
from .schema import int_text
from .schema import shown as _shown

_MAX_INT = 10**300
#: A plain decimal literal, read by ``float`` exactly as before.
_LITERAL = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d{1,3})?")
#: The keys (as the loaders name them in ``where``) whose values are angles: kept exact by :func:`exact`, their
#: cosine and sine made a rational point of the unit circle by :func:`exact_trig`.
_ANGLE_KEY = re.compile(r"(?:^|[.\s])(?:rpy|com_rpy|alpha|theta)(?:\[\d+\])?$")
#: The keys whose values enter the derivation's polynomial ring (lengths, points): with parameters, they must be
#: polynomials in them.  A link's mass, centre of mass and inertia are evaluated numerically, and may be any
#: expression.
_RING_KEY = re.compile(r"(?:^|[.\s])(?:xyz|a|d|point)(?:\[\d+\])?$")
_INERTIAL_KEY = re.compile(r"inertial origin xyz(?:\[\d+\])?$")


def _reject_nonfinite_text(text: str) -> bool:
    """``nan``, ``-inf``, ``.inf``, ``oo``... (any case, any sign)."""
    return text.lstrip("+-").lstrip(".").lower() in NONFINITE


class Symbols(dict):
    """The declared parameters' names mapped to their sympy symbols, with the parameters' nominal values.

    :func:`exact` given a ``Symbols`` evaluates every expression that uses a parameter at the nominal values
    and reports one that is not a finite real number there (``sqrt(a - 1)`` with ``a = 0.15``).

    Parameters
    ----------
    parameters : iterable of Parameter
        The declared parameters.
    """

    def __init__(self, parameters: tuple[Parameter, ...] | list[Parameter] = ()) -> None:
        super().__init__((p.name, p.symbol) for p in parameters)
        #: Symbol -> nominal value (a float).
        self.nominal = {p.symbol: p.nominal for p in parameters}


def _text(expr: object, limit: int = 80) -> str:
    """``str`` of an expression for a message, shortened."""
    text = str(expr)
    return text if len(text) <= limit else text[:limit] + "..."


def nominal_problem(expr: sp.Expr, nominal: dict, where: str, text: object) -> str | None:
    """Why ``expr`` is not a finite real number at the parameters' ``nominal`` values, or None.

    Evaluated as the numeric stages do (the nominal floats substituted), so that what passes here is a finite
    double there.

    Parameters
    ----------
    expr : sympy.Expr
        A value read from the device file.
    nominal : dict
        Parameter symbol -> nominal value.
    where : str
        Element description for the message.
    text : object
        The value as written in the file (shown in the message).

    Returns
    -------
    str or None
        The message, naming ``where``, the parameters' values, the text and its value there.
    """
    names = sorted((s for s in expr.free_symbols if s in nominal), key=str)
    if not names:
        return None
    at = sp.sympify(expr).subs({s: nominal[s] for s in names})
    try:
        value = complex(at)
    except (TypeError, ValueError, OverflowError, ZeroDivisionError):
        value = complex(math.nan, math.nan)
    if value.imag == 0 and math.isfinite(value.real):
        return None
    if at.has(sp.zoo) or math.isnan(value.real):
        why = "a division by zero" if at.has(sp.zoo) else "not a number"
    elif math.isfinite(value.real) and math.isfinite(value.imag):
        why = "not real"
    else:
        why = "beyond the range of a double (about 1.8e308)"
    values = ", ".join(f"{s} = {nominal[s]:g}" for s in names)
    return (f"{where}: expected a finite real number at the parameters' nominal values ({values}), found "
            f"{_shown(text, 80)}, which is {_text(at, 40)} there ({why})")


def exact(value: object, symbols: dict, where: str, problems: list, angle: bool | None = None) -> sp.Expr:
    """Convert a number or expression to an exact sympy expression with rational constants.

    Every irrational constant is replaced by a rational by the one rule of :mod:`hapticgen.device.rational`
    (relative distance at most 1e-17, docs/derivation.md#irrational-constants), except in an angle, which stays
    exact until :func:`exact_trig` turns its cosine and sine into an exact rational point of the unit circle.

    Parameters
    ----------
    value : object
        An int, float or str (anything else is reported as a problem).  A
        float becomes the exact decimal of its shortest repr (``0.1`` is
        ``1/10``); a string is read by the safe parser
        :func:`~hapticgen.device.expression.parse_expression` (never
        evaluated as Python) and may use ``pi``, the declared parameter
        names and a few functions.
    symbols : dict
        Declared parameter names to sympy symbols; a :class:`Symbols` also has their nominal values, at which
        an expression using parameters must be a finite real number (:func:`nominal_problem`).
    where : str
        Element description for error messages.
    problems : list of str
        Problems are appended here instead of raising.
    angle : bool, optional
        Whether the value is an angle (kept exact); by default, whether ``where`` names an angle key (``rpy``,
        ``com_rpy``, ``alpha``, ``theta``).

    Returns
    -------
    sympy.Expr
        The value, or ``0`` after a problem was reported.  A value of a key that enters the polynomial ring (a
        length ``xyz``, ``a``, ``d`` or a ``point``) that uses parameters must be a polynomial in them.
    """
    before = len(problems)
    expr = _read(value, symbols, where, problems)
    if len(problems) > before:
        return expr
    if angle if angle is not None else _ANGLE_KEY.search(where):
        return expr
    return _honoured(expr, value, where, problems)


def _honoured(expr: sp.Expr, value: object, where: str, problems: list) -> sp.Expr:
    """``expr`` with its irrational constants rounded (:func:`~hapticgen.device.rational.rationalize`); a ring
    key's value must then be a polynomial in the parameters.  ``0`` after a problem (appended)."""
    try:
        out = rationalize(expr)
    except NotRounded as exc:
        problems.append(f"{where}: cannot round {_shown(value)} to an exact rational: {exc}")
        return sp.Integer(0)
    if (out.free_symbols and _RING_KEY.search(where) and not _INERTIAL_KEY.search(where)
            and not is_rational_polynomial(out)):
        names = ", ".join(sorted(map(str, out.free_symbols)))
        problems.append(f"{where}: expected a polynomial in the parameters ({names}) with numeric coefficients "
                        f"(the derivation is exact in them; no division by a parameter, no root or function of "
                        f"one), found {_shown(value)}")
        return sp.Integer(0)
    return out


def _read(value: object, symbols: dict, where: str, problems: list) -> sp.Expr:
    """The exact value of :func:`exact` before its constants are rounded (``0`` after a problem)."""
    if isinstance(value, bool) or value is None:
        problems.append(f"{where}: expected a number, found {value!r}")
        return sp.Integer(0)
    if isinstance(value, int):
        if abs(value) > _MAX_INT:
            problems.append(f"{where}: expected a number of magnitude at most 1e300, found {int_text(value)}")
            return sp.Integer(0)
        return sp.Integer(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            problems.append(f"{where}: expected a finite number, found {value!r}")
            return sp.Integer(0)
        return sp.Rational(repr(value))
    if isinstance(value, str):
        if _reject_nonfinite_text(value.strip()):
            problems.append(f"{where}: expected a finite number, found {_shown(value)}")
            return sp.Integer(0)
        try:
            expr = parse_expression(value, symbols)
        except UndeclaredNames as exc:
            problems.append(
                f"{where}: {value!r} uses undeclared name(s) {', '.join(exc.names)}; "
                f"declared parameters: {', '.join(sorted(symbols)) or 'none'}"
            )
        except ExpressionError as exc:
            problems.append(f"{where}: cannot read {_shown(value)} as a number or expression: {exc}")
        else:
            why = nominal_problem(expr, symbols.nominal, where, value) if isinstance(symbols, Symbols) else None
            if why is None:
                return expr
            problems.append(why)
        return sp.Integer(0)
    problems.append(f"{where}: expected a number, found {type(value).__name__} {_shown(value)}")
    return sp.Integer(0)


def real(value: object, where: str, problems: list, default: float = 0.0) -> float:
    """A finite float from a number or a constant expression (no parameters).

    Parameters
    ----------
    value : object
        An int, a float, or a str read like :func:`exact` (``"1e-4"``,
        ``"pi/2"``) but without parameter names.
    where : str
        Element description for error messages.
    problems : list of str
        Problems are appended here instead of raising.
    default : float
        Returned after a problem was reported.

    Returns
    -------
    float
    """
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        try:
            out = float(value)
        except OverflowError:
            out = math.inf
        if math.isfinite(out):
            return out
        problems.append(f"{where}: expected a finite number, found {_shown(value)}")
        return default
    if isinstance(value, str) and _LITERAL.fullmatch(value.strip()):
        out = float(value)
        if math.isfinite(out):
            return out
        problems.append(f"{where}: expected a finite number, found {_shown(value)}")
        return default
    if isinstance(value, str) and not _reject_nonfinite_text(value.strip()):
        mine: list = []
        expr = _read(value, {}, where, mine)
        if mine and not any("undeclared name" in m for m in mine):
            problems.extend(mine)
            return default
        if not mine:
            return float(expr)
        problems.append(f"{where}: expected a number (parameters cannot be used here), found {_shown(value)}")
        return default
    found = f"{type(value).__name__} {_shown(value)}" if not isinstance(value, str) else _shown(value)
    problems.append(f"{where}: expected a finite number, found {found}")
    return default


def nonnegative(value: object, where: str, problems: list, joint: str | None = None) -> float:
    """A finite, non-negative float (:func:`real`), e.g. a joint's damping or friction; 0 after a problem.

    ``joint`` names the joint in the message when ``where`` does not (a DH row).
    """
    before = len(problems)
    out = real(value, where, problems)
    if len(problems) == before and out < 0:
        of = f" for joint '{joint}'" if joint and f"'{joint}'" not in where else ""
        problems.append(f"{where}: expected a non-negative number{of}, found {_shown(value)}")
        return 0.0
    return out


def exact_vector(values: object, n: int, symbols: dict, where: str, problems: list,
                 angle: bool | None = None) -> tuple:
    """A list of ``n`` exact expressions (see :func:`exact`; ``angle`` likewise)."""
    if not isinstance(values, (list, tuple)) or len(values) != n:
        problems.append(f"{where}: expected a list of {n} numbers, found {_found(values)}")
        return tuple(sp.Integer(0) for _ in range(n))
    return tuple(exact(v, symbols, f"{where}[{i}]", problems, angle) for i, v in enumerate(values))


def _found(value: object) -> str:
    """What was found, with its type when that is the problem."""
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}: {_shown(list(value))}"
    return f"{type(value).__name__} {_shown(value)}"


def exact_trig(angle: sp.Expr) -> tuple:
    """``(cos, sin)`` of a numeric angle, exactly on the unit circle.

    Exact where sympy knows both rationally (multiples of ``pi/2``, ``atan2(3, 4)``); otherwise the rational point
    of the unit circle of :func:`~hapticgen.device.rational.circle_point` (``cos^2 + sin^2 = 1`` exactly, within
    1e-17 of the exact values; an angle within 1e-15 of a multiple of ``pi/2`` is that multiple).
    """
    c, s = sp.cos(angle), sp.sin(angle)
    if c.is_Rational and s.is_Rational:
        return c, s
    return circle_point(angle)


def rot_axis(k: int, angle: sp.Expr) -> sp.Matrix:
    """Rotation about base axis ``k`` (0, 1, 2) by a numeric angle."""
    c, s = exact_trig(angle)
    if k == 0:
        return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])
    if k == 1:
        return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rpy_matrix(rpy: tuple, where: str, problems: list) -> sp.Matrix:
    """URDF roll-pitch-yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    for i, a in enumerate(rpy):
        if a.free_symbols:
            problems.append(f"{where}[{i}]: rotation angles must be numbers, found {a}")
            return sp.eye(3)
    return rot_axis(2, rpy[2]) * rot_axis(1, rpy[1]) * rot_axis(0, rpy[0])


def transform(xyz: tuple, R: sp.Matrix) -> Transform:
    """A transform from a translation ``xyz`` and a rotation matrix ``R``."""
    return Transform(R=tuple(R), p=tuple(xyz))


def unit_axis(axis: tuple, where: str, problems: list) -> tuple:
    """Normalize a joint axis: exact if it and its norm are rational, else the rational unit vector of
    :func:`~hapticgen.device.rational.sphere_point` (exactly of norm 1, within 1.3e-17 of the direction)."""
    if any(a.free_symbols for a in axis):
        problems.append(f"{where}: joint axis must be numeric, found {axis}")
        return (0, 0, 1)
    n2 = sum(a * a for a in axis)
    if n2 == 0:
        problems.append(f"{where}: joint axis must be non-zero, found {tuple(axis)}")
        return (0, 0, 1)
    norm = sp.sqrt(n2)
    if norm.is_Rational and all(a.is_Rational for a in axis):
        return tuple(a / norm for a in axis)
    return sphere_point(axis)


def check_inertial(inertial: Inertial, where: str, problems: list, nominal: dict) -> None:
    """Mass positive; inertia symmetric positive semi-definite satisfying
    the triangle inequality of its principal moments (at nominal values)."""
    try:
        m = float(inertial.mass.subs(nominal))
    except (TypeError, OverflowError):
        m = math.nan
    if not math.isfinite(m):
        problems.append(f"{where}: mass {_text(inertial.mass)} does not evaluate to a finite number")
        return
    if not m > 0:
        problems.append(f"{where}: mass must be positive, found {m:g}")
    try:
        moments = [float(v.subs(nominal) if isinstance(v, sp.Basic) else v) for v in inertial.inertia]
    except (TypeError, OverflowError):
        moments = [math.nan]
    if not all(math.isfinite(v) for v in moments):
        problems.append(f"{where}: inertia does not evaluate to finite numbers")
        return
    ixx, ixy, ixz, iyy, iyz, izz = moments
    J = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    ev = np.linalg.eigvalsh(J)
    scale = max(1e-12, float(np.max(np.abs(ev))))
    tol = 1e-9 * scale
    if ev[0] < -tol:
        problems.append(
            f"{where}: inertia tensor must be positive semi-definite, principal moments "
            f"{[float(f'{v:.12g}') for v in ev]}"
        )
    else:
        a, b, c = ev
        if a + b < c - tol:
            problems.append(
                f"{where}: inertia tensor violates the triangle inequality: principal moments "
                f"{a:.6g} + {b:.6g} < {c:.6g} (no rigid body has these)"
            )


def compose(a: Transform, b: Transform) -> Transform:
    """``a * b`` of two transforms."""
    Ra, Rb = a.matrix(), b.matrix()
    p = sp.Matrix(a.p) + Ra * sp.Matrix(b.p)
    return Transform(R=tuple(sp.expand(x) for x in Ra * Rb), p=tuple(sp.expand(x) for x in p))


def rot_transform(k: int, angle: sp.Expr) -> Transform:
    """A rotation by ``angle`` about base axis ``k`` (0 = x, 1 = y, 2 = z)."""
    return Transform(R=tuple(rot_axis(k, angle)), p=(0, 0, 0))


def trans_transform(p: tuple) -> Transform:
    """A pure translation by ``p``."""
    return Transform(p=tuple(p))
