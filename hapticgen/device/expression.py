"""A safe parser for the numbers and expressions of device files.

Device files are shared and downloaded, so nothing in them is evaluated as
Python: the text is split into tokens and parsed by recursive descent, and
the sympy expression is built from the parse, operator by operator.  Only
this grammar is accepted (precedence and associativity are Python's, with
``^`` a synonym of ``**`` as in sympy)::

    expr   := term (("+" | "-") term)*
    term   := unary (("*" | "/") unary)*
    unary  := ("+" | "-") unary | power
    power  := atom (("**" | "^") unary)?
    atom   := NUMBER | NAME | FUNCTION "(" expr ("," expr)* ")" | "(" expr ")"

``NUMBER`` is a decimal literal (``3``, ``0.25``, ``.5``, ``1e-6``, ``2.5E+3``),
taken exactly (``0.1`` is 1/10, as ``sympy.Rational`` reads it); ``NAME`` is
``pi`` or a declared parameter; ``FUNCTION`` is one of :data:`FUNCTIONS`.
The limits below keep every accepted text cheap to build and to evaluate, and
every number it computes (a literal, a product, a quotient, a power, a function's
result) within :data:`MAX_POWER_BITS` bits, so that it can always be printed in a
message (Python refuses ``str`` of an integer of more than 4300 digits).
"""

from __future__ import annotations

import re

import sympy as sp

#: Longest accepted text, in characters.
MAX_LENGTH = 200
#: Most operators, numbers, names and calls in one expression.
MAX_NODES = 100
#: Deepest nesting of parentheses, signs and powers.
MAX_DEPTH = 20
#: Largest absolute decimal exponent of a literal (``1e300``); a float's range is about 1e308.
MAX_LITERAL_EXPONENT = 300
#: Largest absolute value of the exponent of ``**`` / ``^``, which must be a rational number.
MAX_EXPONENT = 100
#: Largest power of a number, in bits of its numerator or denominator (``2**2048``, about 3e616); no other
#: number the expression computes (a product of literals, a quotient...) may be larger either.
MAX_POWER_BITS = 2048
#: Longest rendering of a found value in a message, in characters.
_SHOWN = 80

#: The functions a device value may call, with their number of arguments: roots and trigonometry for
#: geometry (points on a circle, lengths from coordinates, angles from dimensions); nothing else.
FUNCTIONS = {
    "sqrt": (sp.sqrt, 1), "sin": (sp.sin, 1), "cos": (sp.cos, 1), "tan": (sp.tan, 1),
    "atan2": (sp.atan2, 2), "abs": (sp.Abs, 1),
}
#: Spellings of infinity and not-a-number, reported as such.
NONFINITE = {"nan", "inf", "infinity", "oo", "zoo"}

_TOKEN = re.compile(
    r"\s*(?:(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>\*\*|[-+*/^(),]))"
)


class ExpressionError(ValueError):
    """The text is not an accepted expression; the message says why."""


class UndeclaredNames(ExpressionError):
    """The expression is well formed but uses names that are not declared.

    Parameters
    ----------
    names : list of str
        The undeclared names, sorted.
    """

    def __init__(self, names: list[str]) -> None:
        self.names = names
        super().__init__(f"undeclared name(s) {', '.join(names)}")


def _shown(expr: sp.Expr) -> str:
    """``expr`` as text for a message, shortened."""
    text = str(expr)
    return text if len(text) <= _SHOWN else text[:_SHOWN] + "..."


def _tokens(text: str) -> list:
    out, pos = [], 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            rest = text[pos:].lstrip()
            if not rest:
                break
            raise ExpressionError(f"unexpected character {rest[0]!r} at position {len(text) - len(rest) + 1}")
        kind = m.lastgroup
        out.append((kind, m.group(kind), m.start(kind) + 1))
        pos = m.end()
    return out


class _Parser:
    """Recursive descent over the token list, building the sympy expression as it goes."""

    def __init__(self, text: str, symbols: dict) -> None:
        self.toks = _tokens(text)
        self.i = 0
        self.nodes = 0
        self.depth = 0
        self.symbols = symbols
        self.undeclared: set = set()

    def peek(self) -> str | None:
        return self.toks[self.i][1] if self.i < len(self.toks) else None

    def take(self, expected: str | None = None) -> tuple:
        if self.i >= len(self.toks):
            raise ExpressionError(f"expected {repr(expected) if expected else 'a number, name or ('}, "
                                  "found the end of the text")
        tok = self.toks[self.i]
        if expected is not None and tok[1] != expected:
            raise ExpressionError(f"expected {expected!r} at position {tok[2]}, found {tok[1]!r}")
        self.i += 1
        return tok

    def count(self) -> None:
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise ExpressionError(f"more than {MAX_NODES} operators, numbers and names")

    def nest(self, parse):
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise ExpressionError(f"nested more than {MAX_DEPTH} deep")
        try:
            return parse()
        finally:
            self.depth -= 1

    def sized(self, value: sp.Expr, pos: int) -> sp.Expr:
        """``value``, unless it holds a number of more than :data:`MAX_POWER_BITS` bits."""
        for r in value.atoms(sp.Rational):
            if max(abs(r.p).bit_length(), r.q.bit_length()) > MAX_POWER_BITS:
                raise ExpressionError(f"the value at position {pos} holds a number of more than {MAX_POWER_BITS} "
                                      "bits (beyond 1e616)")
        return value

    def expr(self) -> sp.Expr:
        out = self.term()
        while self.peek() in ("+", "-"):
            _, op, pos = self.take()
            self.count()
            rhs = self.term()
            out = self.sized(out + rhs if op == "+" else out - rhs, pos)
        return out

    def term(self) -> sp.Expr:
        out = self.unary()
        while self.peek() in ("*", "/"):
            _, op, pos = self.take()
            self.count()
            rhs = self.unary()
            if op == "/" and rhs == 0:
                raise ExpressionError(f"division by zero at position {pos}")
            out = self.sized(out * rhs if op == "*" else out / rhs, pos)
        return out

    def unary(self) -> sp.Expr:
        if self.peek() in ("+", "-"):
            op = self.take()[1]
            self.count()
            arg = self.nest(self.unary)
            return arg if op == "+" else -arg
        return self.power()

    def power(self) -> sp.Expr:
        base = self.atom()
        if self.peek() not in ("**", "^"):
            return base
        pos = self.take()[2]
        self.count()
        exp = self.nest(self.unary)
        if not exp.is_Rational:
            raise ExpressionError(f"the exponent at position {pos} must be a rational number, found {_shown(exp)}")
        if abs(exp) > MAX_EXPONENT:
            raise ExpressionError(f"the exponent at position {pos} is {exp}; at most {MAX_EXPONENT} in magnitude")
        if base == 0 and exp < 0:
            raise ExpressionError(f"division by zero (0 to a negative power) at position {pos}")
        numbers = base.atoms(sp.Rational)
        if numbers:
            bits = max(max(abs(r.p).bit_length(), r.q.bit_length()) for r in numbers) * abs(exp)
            if bits > MAX_POWER_BITS:
                raise ExpressionError(f"the power at position {pos} has more than {MAX_POWER_BITS} bits")
        return self.sized(base**exp, pos)

    def atom(self) -> sp.Expr:
        kind, text, pos = self.take()
        self.count()
        if kind == "num":
            mantissa, _, exponent = text.lower().partition("e")
            if exponent and abs(int(exponent)) > MAX_LITERAL_EXPONENT:
                raise ExpressionError(f"the number {text!r} is beyond the accepted finite range (a decimal "
                                      f"exponent of at most {MAX_LITERAL_EXPONENT} in magnitude)")
            return sp.Rational(text)
        if text == "(":
            out = self.nest(self.expr)
            self.take(")")
            return out
        if kind != "name":
            raise ExpressionError(f"expected a number, name or '(' at position {pos}, found {text!r}")
        if text.lower() in NONFINITE:
            raise ExpressionError(f"{text!r} is not a finite number")
        if self.peek() == "(":
            return self.call(text, pos)
        if text == "pi":
            return sp.pi
        if text in self.symbols:
            return self.symbols[text]
        if text in FUNCTIONS:
            raise ExpressionError(f"the function {text!r} at position {pos} needs its arguments in parentheses")
        self.undeclared.add(text)
        return sp.Symbol(text, real=True)

    def call(self, name: str, pos: int) -> sp.Expr:
        if name not in FUNCTIONS:
            raise ExpressionError(
                f"{name!r} at position {pos} is not an allowed function (allowed: {', '.join(FUNCTIONS)})"
            )
        func, nargs = FUNCTIONS[name]
        self.take("(")
        args = [self.nest(self.expr)]
        while self.peek() == ",":
            self.take(",")
            args.append(self.nest(self.expr))
        self.take(")")
        if len(args) != nargs:
            raise ExpressionError(f"{name} takes {nargs} argument(s), found {len(args)}")
        return self.sized(func(*args), pos)


def parse_expression(text: str, symbols: dict) -> sp.Expr:
    """Parse ``text`` into an exact sympy expression without evaluating any Python.

    Parameters
    ----------
    text : str
        The expression (grammar and limits in the module docstring).
    symbols : dict
        Declared parameter names mapped to their sympy symbols.

    Returns
    -------
    sympy.Expr
        The expression; decimal literals are exact rationals.

    Raises
    ------
    UndeclaredNames
        The expression uses names that are neither ``pi`` nor in ``symbols``.
    ExpressionError
        Anything else that is not accepted: unknown characters or functions, bad syntax, a text, nesting,
        exponent or power beyond the limits, division by zero, a value that is not a finite real number.
    """
    text = text.strip()
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"longer than {MAX_LENGTH} characters")
    if not text:
        raise ExpressionError("empty text")
    parser = _Parser(text, symbols)
    expr = parser.expr()
    if parser.i < len(parser.toks):
        _, tok, pos = parser.toks[parser.i]
        raise ExpressionError(f"unexpected {tok!r} at position {pos}")
    if parser.undeclared:
        raise UndeclaredNames(sorted(parser.undeclared))
    if expr.has(sp.zoo, sp.oo, sp.nan, sp.I):
        raise ExpressionError(f"not a finite real number ({_shown(expr)})")
    if not expr.free_symbols:
        try:
            value = complex(expr) if not expr.is_Rational else complex(float(expr))
        except OverflowError:
            value = complex(float("inf"))
        except TypeError:
            value = complex(float("nan"))
        if abs(value.real) == float("inf") and value.imag == 0:
            raise ExpressionError(f"beyond the range of a double (about 1.8e308): {_shown(expr)}")
        if value.imag != 0 or not abs(value.real) < float("inf"):
            raise ExpressionError(f"not a finite real number ({_shown(expr)})")
    return expr


__all__ = ["parse_expression", "ExpressionError", "UndeclaredNames", "FUNCTIONS", "MAX_LENGTH", "MAX_NODES",
           "MAX_DEPTH", "MAX_LITERAL_EXPONENT", "MAX_EXPONENT", "MAX_POWER_BITS"]
