r"""The symbolic adaptive control law of the generated step (eqs. 8, 9, 11 and the gradient of eq. 19).

The law exists once, as sympy expressions: code generation prints it
(:mod:`hapticgen.codegen.device_functions`), and the Python reference controller
(:mod:`hapticgen.control.reference`) implements the same discrete law independently for the tests.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import sympy as sp

from ..model.expressions import Slot, second_derivative_terms, slots
from ..model.kinematics import task_is_coordinates
from .regressor import regressor_expanded, regressor_recursive

if TYPE_CHECKING:
    from ..identification.regressor import Parameterization
    from ..model.dynamics import Dynamics


def _eye(k: int) -> list:
    return [[sp.Integer(int(i == j)) for j in range(k)] for i in range(k)]


def _mv(A, v) -> list:
    """``A v`` of nested lists."""
    return [sum((a * b for a, b in zip(row, v)), sp.Integer(0)) for row in A]


def _mtv(A, v) -> list:
    """``A^T v`` of nested lists."""
    return [sum((A[i][j] * v[i] for i in range(len(v))), sp.Integer(0)) for j in range(len(A[0]))]


class _Inputs:
    """Input symbols of the law block, each registered as a :class:`Slot` of a C array."""

    def __init__(self):
        self.smap: dict = {}

    def vec(self, name: str, size: int) -> list:
        out = [sp.Symbol(f"_l{name}{i}") for i in range(size)]
        self.smap.update({x: Slot(name, i) for i, x in enumerate(out)})
        return out

    def mat(self, name: str, rows: int, cols: int) -> list:
        out = [[sp.Symbol(f"_l{name}{i}_{j}") for j in range(cols)] for i in range(rows)]
        self.smap.update({out[i][j]: Slot(name, i * cols + j) for i in range(rows) for j in range(cols)})
        return out


def _tree_reference(dyn, inp: _Inputs, qd, xdr, xddr, J, Jinv) -> tuple:
    r"""Tree velocities and reference of the law: ``(S, qd_t, qdr_t, qddr_t)``.

    ``qd_r = J^{-1} xd_r``, ``qdd_r = J^{-1} (xdd_r - dJ_t/dt S qd_r - J_t Sdot qd_r)`` and on the tree
    ``qd_t = S qd``, ``qdr_t = S qd_r``, ``qddr_t = S qdd_r + Sdot qd_r`` with, for closed chains,
    ``Sdot qd_r = -Phi_p^{-1} (dPhi_q/dt) qdr_t`` on the dependent rows.
    """
    kin = dyn.kinematics
    nt, n = len(kin.tree), dyn.n
    ind = [kin.tree.index(q) for q in kin.independent]
    dep = [kin.tree.index(q) for q in kin.dependent]
    nd = len(dep)
    if dep:
        Sdep, Pinv, Jt = inp.mat("S", nt, n), inp.mat("Pinv", nd, nd), inp.mat("Jt", n, nt)
        if task_is_coordinates(kin):   # J_t selects the coordinates: constants
            Jt = [[sp.Integer(int(t == ind[a])) for t in range(nt)] for a in range(n)]
        S = [[sp.Integer(int(ind.index(t) == j)) for j in range(n)] if t in ind else Sdep[t] for t in range(nt)]
    else:
        S = _eye(nt)
    qdr = _mv(Jinv, xdr)
    qd_t, qdr_t = _mv(S, qd), _mv(S, qdr)
    sd = [sp.Integer(0)] * nt
    rhs = list(xddr)
    if dep:
        r = [second_derivative_terms(dyn, f, qd_t, qdr_t) for f in kin.closure]
        for i, t in enumerate(dep):
            sd[t] = -sum((Pinv[i][k] * r[k] for k in range(nd)), sp.Integer(0))
        jsd = _mv(Jt, sd)
        rhs = [a - b for a, b in zip(rhs, jsd)]
    if kin.task is not None:
        jd = [second_derivative_terms(dyn, xa, qd_t, qdr_t) for xa in kin.task]
        rhs = [a - b for a, b in zip(rhs, jd)]
    qddr = _mv(Jinv, rhs)
    qddr_t = [a + b for a, b in zip(_mv(S, qddr), sd)]
    return S, qd_t, qdr_t, qddr_t


def _hand_terms(par, xddr, xdr, x, th, sv, grad: list) -> list:
    """The task-space force ``Y_h th`` of the hand (and lumped) columns; their gradient entries into ``grad``."""
    fx = [sp.Integer(0)] * len(sv)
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
    return fx


def law_outputs(dyn: Dynamics, par: Parameterization, dev_cols: list, form: str, geo: dict) -> tuple:
    r"""Outputs of ``dev_law``: the adaptive law (eqs. 8, 9, 11 and the gradient of eq. 19) in one block.

    Inputs (C arrays) are the tree trig values, ``qd``, the task reference ``xdr, xddr``, ``th``
    (theta_hat), ``Kd`` and the numeric kinematic matrices of ``kin_eval``: ``J``, ``Jinv``, ``x``,
    and for closed chains ``Jt``, ``S`` (dependent rows) and ``Pinv = Phi_p^{-1}``.  Identities
    (``S = I`` for serial chains, ``J = I`` without a task map) are constants, so their terms vanish
    before CSE.  Outputs: ``tau = S^T Y_t th + J^T (Y_h th - K_d s)`` (before saturation),
    ``grad = [Y_t^T S J^{-1} s; Y_h^T s]`` (theta_dot = -Gamma grad), ``sv = s``, ``ffb = -K_d s``
    and ``fff = J^{-T} S^T Y_t th + Y_h th``.

    Parameters
    ----------
    dyn : Dynamics
    par : Parameterization
    dev_cols : list of int
        Indices into ``par.columns`` of the regressor's device columns.
    form : {"newton-euler", "expanded", "none"}
        The tree regressor's form (:mod:`hapticgen.control.regressor`).
    geo : dict
        Geometric parameter -> nominal value.

    Returns
    -------
    outs : list of (Slot, sympy.Expr)
    smap : dict
        Input symbol -> Slot.
    """
    kin = dyn.kinematics
    nt, n = len(kin.tree), dyn.n
    inp = _Inputs()
    qd, xdr, xddr = inp.vec("qd", n), inp.vec("xdr", n), inp.vec("xddr", n)
    th, Kd, x = inp.vec("th", par.p), inp.vec("Kd", n), inp.vec("x", n)
    identity = kin.task is None or task_is_coordinates(kin)   # J = I exactly: constants, not inputs
    J, Jinv = (_eye(n), _eye(n)) if identity else (inp.mat("J", n, n), inp.mat("Jinv", n, n))
    S, qd_t, qdr_t, qddr_t = _tree_reference(dyn, inp, qd, xdr, xddr, J, Jinv)
    sv = [a - b for a, b in zip(_mv(J, qd), xdr)]
    npd = len(dev_cols)
    dev_index = [par.base.index(i) for i in dev_cols]
    grad = [sp.Integer(0)] * par.p
    f_t = [sp.Integer(0)] * nt
    if npd:
        build_y = regressor_recursive if form == "newton-euler" else regressor_expanded
        by_lvalue = dict(build_y(dyn, par, dev_cols, qd_t, qdr_t, qddr_t, geo))
        Y = [[by_lvalue[Slot("Y", i * npd + b)] for b in range(npd)] for i in range(nt)]
        f_t = [sum((Y[i][b] * th[dev_index[b]] for b in range(npd)), sp.Integer(0)) for i in range(nt)]
        u = _mv(S, _mv(Jinv, sv))
        for b in range(npd):
            grad[dev_index[b]] = sum((Y[i][b] * u[i] for i in range(nt)), sp.Integer(0))
    fq = _mtv(S, f_t)
    fx = _hand_terms(par, xddr, xdr, x, th, sv, grad)
    ffb = [-Kd[a] * sv[a] for a in range(n)]
    tau = [a + b for a, b in zip(fq, _mtv(J, [fx[a] + ffb[a] for a in range(n)]))]
    fff = [a + b for a, b in zip(_mtv(Jinv, fq), fx)]
    outs = slots("tau", tau) + slots("grad", grad) + slots("sv", sv) + slots("ffb", ffb) + slots("fff", fff)
    return outs, inp.smap
