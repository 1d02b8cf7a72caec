r"""Printable expressions of the regressor and the kinematics (input to code generation).

Everything is built from the exact ring polynomials, in the generator
symbols ``s_q = sin q``, ``c_q = cos q`` (computed once per sample in the
generated code), the velocities and the geometric parameters, and collected
by velocity monomials before common-subexpression elimination:

    Y_q[i, k] = sum_j M_k[i][j] qdd_r_j + sum_{j,l} Gamma^k_{ijl} qd_l qd_r_j + sum_j F_k[i][j] qd_r_j + G_k[i]

with ``Gamma^k_{ijl} = 1/2 (dM_l[i][j] + dM_j[i][l] - dM_i[j][l])`` reduced in
the ring (so the Christoffel sum cancels exactly before printing).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import sympy as sp

from .symbolic import TrigRing, christoffel

if TYPE_CHECKING:
    from sympy.polys.rings import PolyElement

    from ..identification.regressor import Parameterization
    from .dynamics import Dynamics


class Slot(NamedTuple):
    """One element of a C array: ``array[index]`` (the array's name is C text only when printed)."""

    array: str
    index: int

    def __str__(self) -> str:
        return f"{self.array}[{self.index}]"


def slots(array: str, values: Sequence[sp.Expr]) -> list:
    """``[(Slot(array, i), values[i]), ...]``: the outputs of a flat (row-major) array."""
    return [(Slot(array, i), v) for i, v in enumerate(values)]


def by_array(outputs: list) -> dict:
    """``{array: {index: expression}}`` of a list of outputs ``(Slot, expression)``."""
    out: dict = {}
    for slot, e in outputs:
        out.setdefault(slot.array, {})[slot.index] = e
    return out


@dataclass(frozen=True)
class Symbols:
    """Input symbols of generated functions (all shape (n,) tuples)."""

    qd: tuple
    qd_r: tuple
    qdd_r: tuple


def symbols_for(dyn: Dynamics) -> Symbols:
    """Fresh velocity symbols ``qd``, ``qd_r``, ``qdd_r`` of a device."""
    n = dyn.n
    return Symbols(
        qd=tuple(sp.Symbol(f"qd{i}", real=True) for i in range(n)),
        qd_r=tuple(sp.Symbol(f"qdr{i}", real=True) for i in range(n)),
        qdd_r=tuple(sp.Symbol(f"qddr{i}", real=True) for i in range(n)),
    )


#: 1/det(Phi_p) of closed chains, computed once per sample (not part of the counted columns)
INV_DELTA = sp.Symbol("inv_delta", real=True)


def regressor_columns(par: Parameterization, same_velocity: bool = False) -> tuple[list, list]:
    """Sympy entries of the joint-space device columns of the base regressor.

    Parameters
    ----------
    par : Parameterization
    same_velocity : bool
        Print ``Y(q, qd, qd, qdd)`` (qd_r = qd), the inverse-dynamics regressor.

    Returns
    -------
    cols : list of int
        Indices (into ``par.base``) of device columns.
    exprs : list of list of sympy.Expr
        ``exprs[c][i]`` = entry i of device column c.
    """
    dyn = par.dyn
    ring = dyn.ring
    n = dyn.n
    S = symbols_for(dyn)
    qd = S.qd
    qdr = S.qd if same_velocity else S.qd_r
    invd = INV_DELTA
    out_idx, out = [], []
    for b, i_col in enumerate(par.base):
        c = par.columns[i_col]
        if c.kind not in ("rigid", "viscous"):
            continue
        s = c.symbol
        entries = []
        M = dyn.M.terms.get(s)
        D = [dyn.dM[k].terms.get(s) for k in range(n)]
        G = dyn.G.terms.get(s)
        F = dyn.F.terms.get(s)
        for i in range(n):
            e = sp.Integer(0)
            if M is not None:
                for j in range(n):
                    if M[i][j] != 0:
                        e += ring.to_sympy(M[i][j], trig=False) * invd ** dyn.M.power * S.qdd_r[j]
                # Christoffel terms, one polynomial per velocity monomial qd_l * qdr_j
                terms = {}
                for j in range(n):
                    for l_ in range(n):
                        g = christoffel(ring, D, i, j, l_)
                        if g == 0:
                            continue
                        key = (l_, j) if not same_velocity else tuple(sorted((l_, j)))
                        terms[key] = terms.get(key, ring.zero) + g
                for (l_, j), g in sorted(terms.items()):
                    g = ring.reduce(g)
                    if g != 0:
                        e += ring.to_sympy(g, trig=False) * invd ** dyn.dM[0].power * qd[l_] * qdr[j]
            if G is not None and G[i] != 0:
                e += ring.to_sympy(G[i], trig=False) * invd ** dyn.G.power
            if F is not None:
                for j in range(n):
                    if F[i][j] != 0:
                        e += ring.to_sympy(F[i][j], trig=False) * invd ** dyn.F.power * qdr[j]
            entries.append(e)
        out_idx.append(b)
        out.append(entries)
    return out_idx, out


def substitute_geometry(exprs: list, dyn: Dynamics) -> list:
    """Replace geometric parameters by their nominal values (exact decimals)."""
    vals = geometry_values(dyn)
    return [[e.xreplace(vals) for e in col] for col in exprs] if vals else exprs


def float_coefficients(expr: sp.Expr) -> sp.Expr:
    """Exact coefficients -> correctly rounded doubles before CSE.

    Exact rationals with huge numerators and denominators (generic URDF rotations) would
    otherwise be factored by CSE into huge integers times tiny rationals, which overflow in
    double.  Small integers (exponents among them) stay exact.

    The expression is walked as the DAG it is: each distinct node once (``Basic.atoms`` and
    ``xreplace`` walk it as a tree, every shared subexpression once per path to it, which took
    minutes on a delta's control law), rebuilt as ``xreplace`` would rebuild it.
    """
    done: dict = {}   # id(node) -> its image (the nodes stay alive in expr while this runs)
    stack = [(expr, False)]
    while stack:
        e, expanded = stack.pop()
        k = id(e)
        if k in done:
            continue
        if not e.args:
            done[k] = _float_rational(e) if e.is_Rational else e
        elif not expanded:
            stack.append((e, True))
            stack.extend((a, False) for a in e.args if id(a) not in done)
        else:
            new = tuple(done[id(a)] for a in e.args)
            done[k] = e if all(n is a for n, a in zip(new, e.args)) else e.func(*new)
    return done[id(expr)]


def _float_rational(r: sp.Rational) -> sp.Expr:
    """A rational as a correctly rounded double, unless it is an integer a double holds exactly."""
    if not r.is_Integer or abs(int(r)) > 2**53:
        return sp.Float(int(r.p) / int(r.q), 17)
    return r


def cse_operation_count(exprs: list, optimizations: str | None = "basic") -> tuple:
    """Operations after sympy's CSE (``count_ops`` of temporaries and outputs).

    ``exprs`` is a list of lists (columns) of expressions; ``optimizations`` is passed to
    ``sympy.cse`` (``None`` for the deep unexpanded trees of the recursive form).

    Returns
    -------
    ops : int
    temporaries : int
    """
    # as printed: constants are doubles (sympy would count an exact p/q as a division)
    flat = [float_coefficients(e) for col in exprs for e in col]
    repl, reduced = sp.cse(flat, optimizations=optimizations, order="none")
    ops = sum(sp.count_ops(v) for _, v in repl) + sum(sp.count_ops(e) for e in reduced)
    return int(ops), len(repl)


def geometry_values(dyn: Dynamics) -> dict:
    """Geometric parameter symbol -> its nominal value as an exact rational (the decimal the device file gives)."""
    return {p.symbol: sp.Rational(repr(p.nominal)) for p in dyn.device.parameters}


def ring_expr(ring: TrigRing, p: PolyElement, geo: dict) -> sp.Expr:
    """Ring element ``p`` as a sympy expression in the generator symbols, geometry replaced by ``geo``."""
    e = ring.to_sympy(p, trig=False)
    return e.xreplace(geo) if geo else e


def second_derivative_terms(dyn: Dynamics, f: PolyElement, qd_syms: Sequence[sp.Expr],
                            v_syms: Sequence[sp.Expr]) -> sp.Expr:
    r"""``sum_{k,l} d^2 f / dq_k dq_l qd_k v_l`` of a ring element ``f`` (tree coordinates), as a sympy expression.

    This is ``(d/dt (df/dq)) v`` along ``qd``: the velocity-product term of the task map's and the
    loop closure's second derivative.
    """
    ring = dyn.ring
    tree = dyn.kinematics.tree
    geo = geometry_values(dyn)
    out = sp.Integer(0)
    for k, qk in enumerate(tree):
        dk = ring.diff(f, qk)
        if dk == 0:
            continue
        for l_, ql in enumerate(tree):
            h = ring.reduce(ring.diff(dk, ql))
            if h != 0:
                out += ring_expr(ring, h, geo) * qd_syms[k] * v_syms[l_]
    return out
