r"""The symbolic adaptive control law of the generated step (eqs. 8, 9, 11 and the gradient of eq. 19).

The law exists once, as sympy expressions: code generation prints it
(:mod:`hapticgen.codegen.device_functions`), and the Python reference controller
(:mod:`hapticgen.control.reference`) implements the same discrete law independently for the tests.
"""

from __future__ import annotations

import sympy as sp

from ..model.expressions import Slot, second_derivative_terms, slots
from .regressor import regressor_expanded, regressor_recursive


def law_outputs(dyn, par, dev_cols, form, geo):
    r"""Outputs of ``dev_law``: the adaptive law (eqs. 8, 9, 11 and the gradient of eq. 19) in one block.

    Inputs (C arrays) are the tree trig values, ``qd``, the task reference ``xdr, xddr``, ``th``
    (theta_hat), ``Kd`` and the numeric kinematic matrices of ``kin_eval``: ``J``, ``Jinv``, ``x``,
    and for closed chains ``Jt``, ``S`` (dependent rows) and ``Pinv = Phi_p^{-1}``.  Identities
    (``S = I`` for serial chains, ``J = I`` without a task map) are constants, so their terms vanish
    before CSE.  Outputs: ``tau = S^T Y_t th + J^T (Y_h th - K_d s)`` (before saturation),
    ``grad = [Y_t^T S J^{-1} s; Y_h^T s]`` (theta_dot = -Gamma grad), ``sv = s``, ``ffb = -K_d s``
    and ``fff = J^{-T} S^T Y_t th + Y_h th``.
    """
    kin = dyn.kinematics
    nt, n = len(kin.tree), dyn.n
    has_task, closed = kin.task is not None, bool(kin.dependent)
    ind = [kin.tree.index(q) for q in kin.independent]
    dep = [kin.tree.index(q) for q in kin.dependent]
    nd = len(dep)
    smap = {}

    def vec(name, size):
        out = [sp.Symbol(f"_l{name}{i}") for i in range(size)]
        smap.update({x: Slot(name, i) for i, x in enumerate(out)})
        return out

    def mat(name, rows, cols):
        out = [[sp.Symbol(f"_l{name}{i}_{j}") for j in range(cols)] for i in range(rows)]
        smap.update({out[i][j]: Slot(name, i * cols + j) for i in range(rows) for j in range(cols)})
        return out

    def eye(k):
        return [[sp.Integer(int(i == j)) for j in range(k)] for i in range(k)]

    def mv(A, v):
        return [sum((a * b for a, b in zip(row, v)), sp.Integer(0)) for row in A]

    def mtv(A, v):
        return [sum((A[i][j] * v[i] for i in range(len(v))), sp.Integer(0)) for j in range(len(A[0]))]

    qd, xdr, xddr, th, Kd, x = vec("qd", n), vec("xdr", n), vec("xddr", n), vec("th", par.p), vec("Kd", n), vec("x", n)
    J, Jinv = (mat("J", n, n), mat("Jinv", n, n)) if has_task else (eye(n), eye(n))
    if closed:
        Sdep, Pinv, Jt = mat("S", nt, n), mat("Pinv", nd, nd), mat("Jt", n, nt)
        S = [[sp.Integer(int(ind.index(t) == j)) for j in range(n)] if t in ind else Sdep[t] for t in range(nt)]
    else:
        S = eye(nt)
    xd = mv(J, qd)
    sv = [a - b for a, b in zip(xd, xdr)]
    qdr = mv(Jinv, xdr)
    qd_t, qdr_t = mv(S, qd), mv(S, qdr)
    sd = [sp.Integer(0)] * nt
    rhs = list(xddr)
    if closed:
        r = [second_derivative_terms(dyn, f, qd_t, qdr_t) for f in kin.closure]
        for i, t in enumerate(dep):
            sd[t] = -sum((Pinv[i][k] * r[k] for k in range(nd)), sp.Integer(0))
        jsd = mv(Jt, sd)
        rhs = [a - b for a, b in zip(rhs, jsd)]
    if has_task:
        jd = [second_derivative_terms(dyn, xa, qd_t, qdr_t) for xa in kin.task]
        rhs = [a - b for a, b in zip(rhs, jd)]
    qddr = mv(Jinv, rhs)
    qddr_t = [a + b for a, b in zip(mv(S, qddr), sd)]
    npd = len(dev_cols)
    if npd:
        build_y = regressor_recursive if form == "newton-euler" else regressor_expanded
        by_lvalue = dict(build_y(dyn, par, dev_cols, qd_t, qdr_t, qddr_t, geo))
        Y = [[by_lvalue[Slot("Y", i * npd + b)] for b in range(npd)] for i in range(nt)]
    dev_index = [par.base.index(i) for i in dev_cols]
    f_t = [sum((Y[i][b] * th[dev_index[b]] for b in range(npd)), sp.Integer(0)) for i in range(nt)] if npd else \
        [sp.Integer(0)] * nt
    fq = mtv(S, f_t)
    u = mv(S, mv(Jinv, sv))
    grad = [sp.Integer(0)] * par.p
    for b in range(npd):
        grad[dev_index[b]] = sum((Y[i][b] * u[i] for i in range(nt)), sp.Integer(0))
    fx = [sp.Integer(0)] * n
    for k, i_col in enumerate(par.base):
        c = par.columns[i_col]
        value = {"hand_mass": xddr, "hand_damping": xdr, "hand_stiffness": x, "lumped_mass": xddr,
                 "lumped_damping": xdr}.get(c.kind)
        if c.kind == "exogenous":
            y = sp.Integer(-1)
        elif value is not None:
            y = value[c.axis]
        else:
            continue
        fx[c.axis] += y * th[k]
        grad[k] = y * sv[c.axis]
    ffb = [-Kd[a] * sv[a] for a in range(n)]
    tau = [a + b for a, b in zip(fq, mtv(J, [fx[a] + ffb[a] for a in range(n)]))]
    fff = [a + b for a, b in zip(mtv(Jinv, fq), fx)]
    outs = slots("tau", tau) + slots("grad", grad) + slots("sv", sv) + slots("ffb", ffb) + slots("fff", fff)
    return outs, smap
