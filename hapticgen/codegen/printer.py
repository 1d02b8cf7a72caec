r"""The C99 printer: sympy expressions to straight-line C statements after common-subexpression elimination.

The mathematics of a generated function is a list of outputs ``(Slot, expression)``; a
:class:`Slot` names an element of a C array (``Slot("J", 3)`` is ``J[3]``), and the inputs are a
map from sympy symbols to slots.  Array names become C text only here, at print time
(:func:`print_block`), as SymForce's ``codegen_util.print_code`` does with its ``PrintCodeResult``.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.printing.c import C99CodePrinter

from ..model.expressions import float_coefficients
from .ctext import is_c_identifier


class HgPrinter(C99CodePrinter):
    """C99 printer: symbols mapped to array elements, integer powers as products,
    constants as ``HG_R(literal)`` (exact decimal of the double, cast to hg_real).

    Parameters
    ----------
    symbol_map : dict
        sympy symbol -> :class:`Slot` or C name; symbols not in it print as their name, which must be a
        C identifier (``ValueError`` otherwise).
    """

    def __init__(self, symbol_map: dict) -> None:
        super().__init__()
        self.symbol_map = dict(symbol_map)

    def _print_Symbol(self, expr):
        name = self.symbol_map.get(expr)
        if name is None:
            # a symbol with no C slot prints as its name, which must then be a C identifier (a name from a
            # device file that is not one never reaches the C text)
            if not is_c_identifier(expr.name):
                raise ValueError(f"symbol {expr.name!r} has no C name and is not a C identifier")
            return expr.name
        return str(name)

    def _print_Pow(self, expr):
        b, e = expr.as_base_exp()
        if e.is_Integer and 1 <= int(e) <= 8:
            base = self._print(b)
            if not (b.is_Symbol or b.is_Number):
                base = f"({base})"
            return "*".join([base] * int(e))
        if e.is_Integer and -8 <= int(e) <= -1:
            return f"(HG_R(1.0)/({self._print(b ** (-e))}))"
        if e.is_Integer:
            raise ValueError(f"integer power beyond the printed range |e| <= 8 in generated code: {expr}")
        raise ValueError(f"non-polynomial power in generated code: {expr}")

    def _print_Mul(self, expr):
        # sympy's Mul printer leaves a denominator power unparenthesized (Pow binds tighter than /), but
        # _print_Pow writes it as a product: x/y**2 must print as x/(y*y), not x/y*y
        dens = [f for f in expr.args if f.is_Pow and f.exp.is_Integer and int(f.exp) <= -2]
        if not dens:
            return super()._print_Mul(expr)
        repl, added = {}, []
        for k, f in enumerate(dens):
            d = sp.Symbol(f"_hg_denominator{k}")
            self.symbol_map[d] = f"({self._print(f.base ** (-f.exp))})"
            added.append(d)
            repl[f] = 1 / d
        try:
            return super()._print_Mul(expr.xreplace(repl))
        finally:
            for d in added:
                del self.symbol_map[d]

    def _print_Rational(self, expr):
        # exact integer division is correctly rounded even for huge numerators and denominators
        # (float(p) / float(q) raises OverflowError when both exceed the double range)
        return f"HG_R({int(expr.p) / int(expr.q)!r})"

    def _print_Integer(self, expr):
        return f"HG_R({float(int(expr))!r})"

    def _print_Float(self, expr):
        return f"HG_R({float(expr)!r})"

    def _print_Half(self, expr):
        return "HG_R(0.5)"

    def _print_One(self, expr):
        return "HG_R(1.0)"

    def _print_NegativeOne(self, expr):
        return "HG_R(-1.0)"

    def _print_Zero(self, expr):
        return "HG_R(0.0)"


#: Largest size, in nodes of the outputs walked as trees, that CSE orders canonically (see :func:`print_block`).
CANONICAL_ORDER_MAX_NODES = 2_000_000


def tree_size(exprs: list) -> int:
    """Nodes of ``exprs`` counted as trees (a subexpression shared along k paths counts k times).

    Computed on the DAG (each distinct subexpression visited once), so it is cheap even where the
    number it returns is astronomically large.
    """
    memo: dict = {}
    total = 0
    for root in exprs:
        stack = [(root, False)]
        while stack:
            e, ready = stack.pop()
            if e in memo:
                continue
            if ready or not e.args:
                memo[e] = 1 + sum(memo[a] for a in e.args)
            else:
                stack.append((e, True))
                stack.extend((a, False) for a in e.args if a not in memo)
        total += memo[root]
    return total


@dataclass(frozen=True)
class PrintedBlock:
    """One printed function body.

    Attributes
    ----------
    lines : tuple of str
        C statements: ``const hg_real tK = ...;`` temporaries, then one assignment per output.
    ops : int
        Operations after CSE (sympy ``count_ops`` of the temporaries and the reduced outputs).
    outputs : tuple of (Slot, sympy.Expr)
        What was printed, before CSE (for outside tools such as the CasADi baseline).
    """

    lines: tuple
    ops: int
    outputs: tuple


def print_block(outputs: list, symbol_map: dict, prefix: str = "t",
                optimizations: str | None = "basic") -> PrintedBlock:
    """CSE over all outputs of one function, printed as C statements.

    Parameters
    ----------
    outputs : list of (Slot, sympy.Expr)
        Output element and expression (coefficients are printed as doubles, see
        :func:`~hapticgen.model.expressions.float_coefficients`).
    symbol_map : dict
        Input symbol -> :class:`Slot` (or C name).
    prefix : str
        Name prefix of the temporaries (``prefix0``, ``prefix1``, ...).
    optimizations : str or None
        Passed to ``sympy.cse`` (``None`` is much faster on deep unexpanded trees).

    Returns
    -------
    PrintedBlock
    """
    exprs = [float_coefficients(e) for _, e in outputs]
    syms = sp.numbered_symbols(prefix)
    # "canonical" sorts the arguments of every sum and product it rebuilds by keys that sympy computes by walking
    # each argument as a tree: on the DAG of a closed chain's law (a delta's: shared subexpressions along
    # astronomically many paths) that took longer than 18 minutes.  Beyond CANONICAL_ORDER_MAX_NODES the arguments
    # keep their construction order, which sympy fixes by Basic.compare, not by hashes: the output is just as
    # deterministic (tests/test_generated_sync.py, tests/test_printer.py), only ordered differently.
    order = "canonical" if tree_size(exprs) <= CANONICAL_ORDER_MAX_NODES else "none"
    repl, reduced = sp.cse(exprs, symbols=syms, optimizations=optimizations, order=order)
    smap = dict(symbol_map)
    for s, _ in repl:
        smap[s] = s.name
    pr = HgPrinter(smap)
    lines = [f"const hg_real {s.name} = {pr.doprint(v)};" for s, v in repl]
    lines += [f"{lv} = {pr.doprint(e)};" for (lv, _), e in zip(outputs, reduced)]
    ops = sum(sp.count_ops(v) for _, v in repl) + sum(sp.count_ops(e) for e in reduced)
    return PrintedBlock(tuple(lines), int(ops), tuple(outputs))
