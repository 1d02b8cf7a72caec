"""The C printer (hapticgen.codegen.printer), string by string: symbols as array slots, powers as
products, constants as correctly rounded ``HG_R(double)`` literals, and print_block's CSE output
(in the style of sympy's test_codegen.test_simple_c_code and SymForce's printer tests)."""

import pytest
import sympy as sp

from hapticgen.codegen.printer import HgPrinter, PrintedBlock, print_block
from hapticgen.model.expressions import Slot

x, y = sp.symbols("x y", real=True)
a, b = sp.symbols("a b", real=True)


@pytest.fixture
def pr():
    return HgPrinter({x: Slot("s", 0), y: Slot("s", 1)})


def c_value(text, s):
    """Evaluate printed C arithmetic (``+ - * /``, parentheses, ``HG_R(...)`` literals and ``s[i]``) as
    C would: these operators have the same precedence and left associativity in Python."""
    return eval(text.replace("HG_R", ""), {"__builtins__": {}}, {"s": s})


# ------------------------------------------------------------------------------------------------
# symbols


def test_slot_prints_as_an_array_element():
    assert str(Slot("s", 0)) == "s[0]"
    assert str(Slot("theta_hat", 12)) == "theta_hat[12]"
    assert Slot("s", 0) == ("s", 0) and Slot("s", 0).array == "s" and Slot("s", 0).index == 0


def test_symbols_print_as_their_slot_or_their_name(pr):
    assert pr.doprint(x) == "s[0]"
    assert pr.doprint(y) == "s[1]"
    assert pr.doprint(a) == "a"                               # not in the map: its own name
    assert HgPrinter({a: "p->Kd"}).doprint(a) == "p->Kd"      # a C name instead of a slot
    assert pr.doprint(x + y) == "s[0] + s[1]"
    assert pr.doprint(x - y) == "s[0] - s[1]"
    assert pr.doprint(-x) == "-s[0]"
    assert pr.doprint(x * y) == "s[0]*s[1]"


# ------------------------------------------------------------------------------------------------
# powers


def test_integer_powers_print_as_products(pr):
    assert pr.doprint(x**2) == "s[0]*s[0]"
    assert pr.doprint(x**3) == "s[0]*s[0]*s[0]"
    assert pr.doprint(x**8) == "*".join(["s[0]"] * 8)        # the largest power printed as a product
    assert pr.doprint(x**2 * y) == "s[0]*s[0]*s[1]"
    assert pr.doprint(-x**2) == "-s[0]*s[0]"


def test_a_power_of_a_non_symbol_base_is_parenthesized(pr):
    assert pr.doprint((x + y) ** 2) == "(s[0] + s[1])*(s[0] + s[1])"
    assert pr.doprint((x + 1) ** 3) == "(s[0] + HG_R(1.0))*(s[0] + HG_R(1.0))*(s[0] + HG_R(1.0))"
    # a number base is not
    assert pr.doprint(sp.Pow(2, 3, evaluate=False)) == "HG_R(2.0)*HG_R(2.0)*HG_R(2.0)"


def test_negative_powers_print_as_one_over_the_product(pr):
    assert pr.doprint(x**-1) == "(HG_R(1.0)/(s[0]))"
    assert pr.doprint(x**-2) == "(HG_R(1.0)/(s[0]*s[0]))"
    assert pr.doprint((x + y) ** -2) == "(HG_R(1.0)/((s[0] + s[1])*(s[0] + s[1])))"
    # inside a product sympy's Mul printer writes the quotient itself
    assert pr.doprint(2 / x) == "HG_R(2.0)/s[0]"
    assert pr.doprint(x / (x + y)) == "s[0]/(s[0] + s[1])"


@pytest.mark.parametrize("expr", [x / y**2, x / (x + y) ** 2, 3 / y**3], ids=["x/y**2", "x/(x+y)**2", "3/y**3"])
def test_a_power_in_a_denominator_keeps_its_product_together(pr, expr):
    s = [1.7, 0.3]
    want = float(expr.subs({x: s[0], y: s[1]}))
    assert c_value(pr.doprint(expr), s) == pytest.approx(want, rel=1e-14)


def test_print_block_keeps_a_squared_denominator_together():
    (line,) = print_block([(Slot("y", 0), a / b**2)], {a: Slot("s", 0), b: Slot("s", 1)}).lines
    lhs, rhs = line.rstrip(";").split(" = ")
    assert lhs == "y[0]" and c_value(rhs, [1.7, 0.3]) == pytest.approx(1.7 / 0.3**2, rel=1e-14)


@pytest.mark.parametrize("expr", [x ** sp.Rational(1, 2), sp.sqrt(x + y), x ** sp.Rational(-3, 2), x**y],
                         ids=["x**(1/2)", "sqrt(x+y)", "x**(-3/2)", "x**y"])
def test_a_non_polynomial_power_is_a_value_error(pr, expr):
    with pytest.raises(ValueError, match="non-polynomial power"):
        pr.doprint(expr)


@pytest.mark.parametrize("expr", [x**9, x**-9], ids=["x**9", "x**-9"])
def test_an_integer_power_beyond_eight_says_so(pr, expr):
    with pytest.raises(ValueError, match="beyond the printed range"):
        pr.doprint(expr)


# ------------------------------------------------------------------------------------------------
# constants


def test_integers_and_the_special_numbers_print_as_hg_r_doubles(pr):
    assert pr.doprint(sp.Integer(3)) == "HG_R(3.0)"
    assert pr.doprint(sp.Integer(-4)) == "HG_R(-4.0)"
    assert pr.doprint(sp.S.Zero) == "HG_R(0.0)"
    assert pr.doprint(sp.S.One) == "HG_R(1.0)"
    assert pr.doprint(sp.S.NegativeOne) == "HG_R(-1.0)"
    assert pr.doprint(sp.S.Half) == "HG_R(0.5)"
    assert pr.doprint(sp.Integer(2**53 + 1)) == "HG_R(9007199254740992.0)"   # rounded half to even
    assert pr.doprint(2 * x) == "HG_R(2.0)*s[0]"
    assert pr.doprint(-2 * x) == "-HG_R(2.0)*s[0]"
    assert pr.doprint(x + 1) == "s[0] + HG_R(1.0)"


def test_floats_print_as_the_shortest_repr_of_the_double(pr):
    assert pr.doprint(sp.Float("0.1")) == "HG_R(0.1)"
    assert pr.doprint(sp.Float(1e-300)) == "HG_R(1e-300)"
    assert pr.doprint(sp.Float(-2.5) * x) == "-HG_R(2.5)*s[0]"


def test_rationals_print_as_the_correctly_rounded_double(pr):
    assert pr.doprint(sp.Rational(1, 3)) == "HG_R(0.3333333333333333)"
    assert pr.doprint(sp.Rational(-2, 3)) == "HG_R(-0.6666666666666666)"
    assert pr.doprint(sp.Rational(1, 10)) == "HG_R(0.1)"
    # float(p) / float(q) would round twice: (2**54 + 3) / 3 = 6004799503160662.33..., while
    # float(2**54 + 3) / 3 = 18014398509481988 / 3 = 6004799503160662.67 rounds to ...663
    assert pr.doprint(sp.Rational(2**54 + 3, 3)) == "HG_R(6004799503160662.0)"
    # a rational coefficient keeps sympy's parentheses (valid C)
    assert pr.doprint(x / 3) == "(HG_R(0.3333333333333333))*s[0]"


def test_rationals_beyond_the_double_range_print_without_overflow(pr):
    """Numerator and denominator both above the double range (float() of either raises OverflowError):
    the quotient is still the correctly rounded double."""
    r = sp.Rational(10**400 + 1, 3 * 10**400)
    assert r.p > 10**400 and r.q > 10**400                    # not reduced away
    assert pr.doprint(r) == "HG_R(0.3333333333333333)"
    assert pr.doprint(sp.Rational(-(10**500) - 7, 10**500)) == "HG_R(-1.0)"
    assert pr.doprint(sp.Rational(1, 10**400)) == "HG_R(0.0)"   # underflows to zero, no error


# ------------------------------------------------------------------------------------------------
# print_block

Q = {a: Slot("q", 0), b: Slot("q", 1)}


def test_print_block_temporaries_then_assignments():
    outputs = [(Slot("y", 0), a * b + 1), (Slot("y", 1), 2 * a * b), (Slot("y", 2), a * b / 3)]
    block = print_block(outputs, Q)
    assert isinstance(block, PrintedBlock)
    assert block.lines == (
        "const hg_real t0 = q[0]*q[1];",
        "y[0] = t0 + HG_R(1.0);",
        "y[1] = HG_R(2.0)*t0;",
        "y[2] = HG_R(0.3333333333333333)*t0;",    # exact 1/3 became a double before CSE
    )
    assert block.ops == 4                        # one product for t0, one operation per output
    assert block.outputs == tuple(outputs)       # the exact expressions, before CSE
    assert block.outputs[2][1] == a * b / 3


def test_print_block_prefix_and_a_common_power():
    outputs = [(Slot("y", 0), (a + b) ** 2 * a), (Slot("y", 1), (a + b) ** 2 * b)]
    block = print_block(outputs, Q, prefix="u")
    assert block.lines == (
        "const hg_real u0 = (q[0] + q[1])*(q[0] + q[1]);",
        "y[0] = q[0]*u0;",
        "y[1] = q[1]*u0;",
    )
    assert block.ops == 4                        # count_ops counts the square as ADD + POW
    assert block.outputs == tuple(outputs)


def test_print_block_without_common_subexpressions_and_with_other_arrays():
    outputs = [(Slot("J", 0), a + b), (Slot("x", 3), -a)]
    block = print_block(outputs, Q)
    assert block.lines == ("J[0] = q[0] + q[1];", "x[3] = -q[0];")
    assert block.ops == 2
    assert block.outputs == tuple(outputs)
    assert print_block([], Q) == PrintedBlock((), 0, ())


def test_print_block_rounds_huge_rationals_and_integers():
    outputs = [(Slot("y", 0), sp.Rational(10**400 + 1, 3 * 10**400) * a), (Slot("y", 1), 2**60 * b + 5)]
    block = print_block(outputs, Q)
    assert block.lines == ("y[0] = HG_R(0.3333333333333333)*q[0];",
                           "y[1] = HG_R(1.152921504606847e+18)*q[1] + HG_R(5.0);")
    assert block.outputs == tuple(outputs)


# ------------------------------------------------------------------------------------------------
# expressions that are DAGs: shared subexpressions along exponentially many paths


def _dag(depth):
    """An expression of ``depth`` nested levels, each using the level below twice: a DAG of O(depth) distinct
    nodes that is a tree of about 2**depth nodes (a closed chain's control law has this shape)."""
    e = a
    for i in range(depth):
        e = (e + sp.Rational(1, i + 3)) * (e - b) + sp.Rational(i + 1, 7)
    return e


def test_tree_size_counts_every_path_like_a_tree_walk():
    from hapticgen.codegen.printer import tree_size

    for e in (a, a + b, (a + 1) * (a + 1), _dag(3), _dag(6)):
        assert tree_size([e]) == sum(1 for _ in sp.preorder_traversal(e))   # sympy's own tree walk
    assert tree_size([_dag(6), a * b]) == tree_size([_dag(6)]) + 3
    assert tree_size([_dag(200)]) > 2**200        # the DAG way: instant, where the tree walk would never end


def test_float_coefficients_is_xreplace_of_every_rational_walked_once():
    """The DAG walk gives exactly what sympy's atoms + xreplace give (the tree walk it replaced)."""
    from hapticgen.model.expressions import float_coefficients

    for e in (_dag(5), sp.Rational(10**400 + 1, 3 * 10**400) * a + 2**60 * b + 5 + sp.sqrt(a) / 3, a * b + 2, a):
        rep = {r: sp.Float(int(r.p) / int(r.q), 17) for r in e.atoms(sp.Rational)
               if not r.is_Integer or abs(int(r)) > 2**53}
        assert float_coefficients(e) == e.xreplace(rep)
    float_coefficients(_dag(300))                  # returns at once (the tree walk would not)


@pytest.mark.parametrize("depth", [4, 7])
def test_print_block_beyond_the_canonical_size_is_correct(depth, monkeypatch):
    """Above CANONICAL_ORDER_MAX_NODES the CSE keeps construction order: the printed C still evaluates to the
    expression (checked in Python with C's operator rules, as above)."""
    import hapticgen.codegen.printer as printer

    monkeypatch.setattr(printer, "CANONICAL_ORDER_MAX_NODES", 10)
    e = _dag(depth)
    block = print_block([(Slot("y", 0), e), (Slot("y", 1), e * a - 1)], Q)
    env = {}
    vals = [0.37, -1.3]
    for line in block.lines:
        lhs, rhs = line.rstrip(";").split(" = ", 1)
        v = eval(rhs.replace("HG_R", ""), {"__builtins__": {}}, {"q": vals, **env})
        env[lhs.replace("const hg_real ", "")] = v
    want = float(e.subs({a: sp.Float(0.37), b: sp.Float(-1.3)}))
    y = [env["y[0]"], env["y[1]"]] if "y[0]" in env else None
    assert y is not None
    assert y[0] == pytest.approx(want, rel=1e-12) and y[1] == pytest.approx(want * 0.37 - 1, rel=1e-12)


_SEED_SCRIPT = """
import sympy as sp
import hapticgen.codegen.printer as printer
from hapticgen.model.expressions import Slot
a, b = sp.symbols("a b", real=True)
e = a
for i in range(8):
    e = (e + sp.Rational(1, i + 3)) * (e - b) + sp.Rational(i + 1, 7)
printer.CANONICAL_ORDER_MAX_NODES = 10   # sympy's "basic" CSE optimizations walk trees too: a small DAG
block = printer.print_block([(Slot("y", 0), e), (Slot("y", 1), e * b)], {a: Slot("q", 0), b: Slot("q", 1)})
print("\\n".join(block.lines))
"""


def test_print_block_beyond_the_canonical_size_is_deterministic_under_any_hash_seed():
    """The order CSE keeps there comes from sympy's Basic.compare, not from hashes: the same lines under two
    hash seeds (the generated/ sync test checks the same for every built-in, which stays canonical)."""
    import os
    import subprocess
    import sys

    out = []
    for seed in ("1", "4242"):
        res = subprocess.run([sys.executable, "-c", _SEED_SCRIPT], capture_output=True, text=True,
                             env={**os.environ, "PYTHONHASHSEED": seed})
        assert res.returncode == 0, res.stderr
        out.append(res.stdout)
    assert out[0] == out[1] and out[0].count("\n") > 8
