"""The tree regressor ``Y_t(q, qd_t, qd_r_t, qdd_r_t)`` of the base device columns, in two exact forms.

Both give the same polynomials; code generation prints whichever has fewer operations after CSE.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import sympy as sp

from ..model.armature import viscous_matrices
from ..model.expressions import Slot, ring_expr
from ..model.newton_euler import tree_regressor
from ..model.symbolic import christoffel

if TYPE_CHECKING:
    from ..identification.regressor import Parameterization
    from ..model.dynamics import Dynamics


def viscous_row(A: dict, i: int, qdr: Sequence[sp.Expr]) -> sp.Expr:
    """Row ``i`` of a viscous column's tree torque ``A qd_r`` (``A`` sparse: ``E_tt`` for ``fv_``, ``g_k^T g_k``
    for a motor's ``bm_``, :func:`~hapticgen.model.armature.viscous_matrices`)."""
    return sp.Add(*[g * qdr[b] for (a, b), g in sorted(A.items()) if a == i])


def regressor_expanded(dyn: Dynamics, par: Parameterization, dev_cols: list, qd: Sequence[sp.Expr],
                       qdr: Sequence[sp.Expr], qddr: Sequence[sp.Expr], geo: dict) -> list:
    """Outputs ``Y[i * npd + b]`` of the tree regressor from the expanded polynomials.

    Column ``b`` is base device column ``dev_cols[b]``: ``M_k qdd_r + C_k qd_r + G_k`` with the
    Christoffel sum reduced exactly in the ring, or ``A qd_r`` for a viscous friction column (``qd_r`` on its
    joint; a motor's ``g_k^T g_k qd_r``).
    ``qd``, ``qdr``, ``qddr`` are sympy inputs of length ``n_t`` (tree coordinates).
    """
    ring = dyn.ring
    kin = dyn.kinematics
    nt = len(kin.tree)
    outs = []
    dM = {}
    F_of = {sym: A for sym, (A, _) in viscous_matrices(dyn.device).items()}
    for b, i_col in enumerate(dev_cols):
        c = par.columns[i_col]
        s = c.symbol
        Mt = dyn.tree_M.terms.get(s)
        Gt = dyn.tree_G.terms.get(s)
        if s not in dM and Mt is not None:
            dM[s] = [[[ring.reduce(ring.diff(Mt[i][j], q)) for j in range(nt)] for i in range(nt)] for q in kin.tree]
        for i in range(nt):
            e = sp.Integer(0)
            if c.kind == "viscous":
                e = viscous_row(F_of[s], i, qdr)
            else:
                D = dM[s]
                for j in range(nt):
                    if Mt[i][j] != 0:
                        e += ring_expr(ring, Mt[i][j], geo) * qddr[j]
                for j in range(nt):
                    for l_ in range(nt):
                        g = christoffel(ring, D, i, j, l_)
                        if g != 0:
                            e += ring_expr(ring, g, geo) * qd[l_] * qdr[j]
                if Gt is not None and Gt[i] != 0:
                    e += ring_expr(ring, Gt[i], geo)
            outs.append((Slot("Y", i * len(dev_cols) + b), e))
    return outs


def regressor_recursive(dyn: Dynamics, par: Parameterization, dev_cols: list, qd: Sequence[sp.Expr],
                        qdr: Sequence[sp.Expr], qddr: Sequence[sp.Expr], geo: dict) -> list:
    """The same outputs from the recursive Newton–Euler form (:mod:`hapticgen.model.newton_euler`)."""
    nt = len(dyn.kinematics.tree)
    rigid = [i for i in dev_cols if par.columns[i].kind == "rigid"]
    F_of = {sym: A for sym, (A, _) in viscous_matrices(dyn.device).items()}
    Y = tree_regressor(dyn, [par.columns[i].symbol for i in rigid], qd, qdr, qddr, geo)
    outs = []
    for b, i_col in enumerate(dev_cols):
        c = par.columns[i_col]
        for i in range(nt):
            if c.kind == "viscous":
                e = viscous_row(F_of[c.symbol], i, qdr)
            else:
                e = Y[i][rigid.index(i_col)]
            outs.append((Slot("Y", i * len(dev_cols) + b), e))
    return outs
