r"""Code generation stage: device functions printed as C99 with CSE, and the template context.

Generated per device (all on *tree* coordinates, with ``s[i] = sin q_i`` and
``c[i] = cos q_i`` computed once per sample):

* ``kinmat``: task coordinates ``x``, the tree task Jacobian ``J_t = dx/dq_t``, ``S`` and
  ``J = J_t S`` at the solved configuration (:func:`_kinmat_outputs`);
* ``task_dot``: ``(d/dt J_t) v = sum_{k,l} d^2x/dq_k dq_l qd_k v_l``;
* ``closure``, ``closure_dot`` (closed chains): loop residual ``Phi``, ``Phi_q``
  and ``(d/dt Phi_q) v``;
* ``dyad`` (closed chains whose loops are planar dyads): the passive joints' positions ``O`` and
  the offset maps ``G = A^T / r^2`` of :class:`~.kinematics.Dyad`, from the active sines and cosines;
  with it ``closure_q`` (``Phi_q`` alone) replaces ``closure``: the closed form leaves no residual;
* ``regressor``: the tree regressor ``Y_t(q, qd_t, qd_r_t, qdd_r_t)`` of the base
  device columns, in whichever of two exact forms has fewer operations after
  CSE: the expanded polynomials (``M_k qdd_r + C_k qd_r + G_k``, Christoffel sum
  reduced in the ring; tried up to :data:`EXPANDED_MAX_TREE` tree coordinates)
  or the recursive Newton–Euler form of :mod:`hapticgen.newton_euler`;
* ``plant``: ``M_t`` and ``b_t = C_t qd_t + F_t qd_t + G_t`` for physical parameters
  ``theta`` given at run time (the simulated plant may differ from the controller's
  nominal model); ``b_t`` by the recursive Newton–Euler equations, ``M_t`` column by column
  from the same recursion (``qd = 0``, ``qdd = e_j``, no gravity) or from the expanded
  coefficients, whichever has fewer operations (the expanded form only up to
  :data:`EXPANDED_MAX_TREE` tree coordinates);
* ``law``: the step's adaptive law as one straight-line block (:func:`_law_outputs`):
  reference velocities and accelerations, the regressor in the chosen form, the
  torque, the adaptation gradient and the logged signals, with the numeric
  kinematic matrices of the run-time kinematics (``J``, ``J^-1``, and for closed
  chains ``S`` and ``Phi_p^-1``) as inputs; identities are constants, so for a
  serial chain ``S = I`` and for a joint-space device ``J = I`` cost nothing.

The run-time part of the template solves the loop closure, in closed form where every loop is a
planar dyad (:func:`~.kinematics.planar_dyads`: the circle intersection of ``dyad`` below, on the
assembly branch) and otherwise by Newton's method from a warm start,
evaluates ``S = [I; -Phi_p^{-1} Phi_a]`` and ``J = J_t S`` numerically, and
calls ``law``; the exported regressor and forward dynamics use the per-function
blocks above (``Y_q = S^T Y_t`` with ``qd_t = S qd`` and
``qdd_r_t = S qdd_r + Sdot qd_r``).  This keeps the closed-chain code small (the
reduced numerators over ``det(Phi_p)^4`` are ~10k operations for the pantograph).

The template context is a plain dict of strings, numbers and lists: the
templates only substitute and loop.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import sympy as sp
from sympy.printing.c import C99CodePrinter

from .expressions import float_coefficients
from .kinematics import planar_dyads
from .newton_euler import tree_regressor, tree_torques
from .symbolic import christoffel

CONTROLLERS = ("admittance", "impedance", "coupler")

#: Largest tree for which the expanded-polynomial regressor is also printed and compared with the
#: recursive form (beyond it the expanded form is always several times larger and slow to CSE).
EXPANDED_MAX_TREE = 4
MODELS = ("full", "lumped", "device")
SCALARS = ("double", "float")


class HgPrinter(C99CodePrinter):
    """C99 printer: symbols mapped to array elements, integer powers as products,
    constants as ``HG_R(literal)`` (exact decimal of the double, cast to hg_real)."""

    def __init__(self, symbol_map: dict):
        super().__init__()
        self.symbol_map = symbol_map

    def _print_Symbol(self, expr):
        return self.symbol_map.get(expr, expr.name)

    def _print_Pow(self, expr):
        b, e = expr.as_base_exp()
        if e.is_Integer and 1 <= int(e) <= 8:
            base = self._print(b)
            if not (b.is_Symbol or b.is_Number):
                base = f"({base})"
            return "*".join([base] * int(e))
        if e.is_Integer and -8 <= int(e) <= -1:
            return f"(HG_R(1.0)/({self._print(b ** (-e))}))"
        raise ValueError(f"non-polynomial power in generated code: {expr}")

    def _print_Rational(self, expr):
        # exact integer division is correctly rounded even for huge numerators and denominators
        # (float(Rational) overflows to inf when both exceed the double range)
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


def c_block(outputs: list, symbol_map: dict, prefix: str = "t", optimizations="basic") -> tuple:
    """CSE over all outputs of one function, printed as C statements.

    Parameters
    ----------
    outputs : list of (str, sympy.Expr)
        C lvalue and expression.
    symbol_map : dict
        Input symbol -> C expression.
    prefix : str
        Name prefix of the temporaries.
    optimizations : str or None
        Passed to ``sympy.cse`` (``None`` is much faster on deep unexpanded trees).

    Returns
    -------
    lines : list of str
    ops : int
        Operations after CSE (sympy ``count_ops``).
    """
    exprs = [float_coefficients(e) for _, e in outputs]
    syms = sp.numbered_symbols(prefix)
    repl, reduced = sp.cse(exprs, symbols=syms, optimizations=optimizations, order="canonical")
    smap = dict(symbol_map)
    for s, _ in repl:
        smap[s] = s.name
    pr = HgPrinter(smap)
    lines = [f"const hg_real {s.name} = {pr.doprint(v)};" for s, v in repl]
    lines += [f"{lv} = {pr.doprint(e)};" for (lv, _), e in zip(outputs, reduced)]
    ops = sum(sp.count_ops(v) for _, v in repl) + sum(sp.count_ops(e) for e in reduced)
    return lines, int(ops)


@dataclass(frozen=True)
class Field:
    """One struct field: C name, C type (``real`` or ``int``), length (0 = scalar), unit, doc, default."""

    name: str
    ctype: str
    length: int
    unit: str
    doc: str
    default: object


def _tree_symbol_map(dyn) -> dict:
    """Ring generator symbols -> C array elements (s[i], c[i], qt[i]); geometry -> nominal value."""
    ring = dyn.ring
    kin = dyn.kinematics
    idx = {q: i for i, q in enumerate(kin.tree)}
    m = {}
    for q in ring.revolute:
        m[ring.sin[q]] = f"s[{idx[q]}]"
        m[ring.cos[q]] = f"c[{idx[q]}]"
    for q in ring.prismatic:
        m[q] = f"qt[{idx[q]}]"
    return m


def _geometry(dyn) -> dict:
    return {p.symbol: sp.Rational(repr(p.nominal)) for p in dyn.device.parameters}


def _expr(ring, p, geo):
    e = ring.to_sympy(p, trig=False)
    return e.xreplace(geo) if geo else e


def _second_derivative_terms(dyn, f, qd_syms, v_syms):
    """sum_{k,l} d^2 f / dq_k dq_l qd_k v_l as a sympy expression (tree coordinates)."""
    ring = dyn.ring
    tree = dyn.kinematics.tree
    geo = _geometry(dyn)
    out = sp.Integer(0)
    for k, qk in enumerate(tree):
        dk = ring.diff(f, qk)
        if dk == 0:
            continue
        for l_, ql in enumerate(tree):
            h = ring.reduce(ring.diff(dk, ql))
            if h != 0:
                out += _expr(ring, h, geo) * qd_syms[k] * v_syms[l_]
    return out


def _dyad_outputs(ring, dyads, geo) -> list:
    """Printed outputs ``g[12 l + k]`` of the closed-form loop solutions (:class:`~.kinematics.Dyad`).

    Per loop ``l``: ``O_a`` (k = 0, 1), ``O_b`` (2, 3), ``G_a = A_a^T / r_a^2`` (4..7, row-major) and
    ``G_b`` (8..11), functions of the independent coordinates' sines and cosines.
    """
    outs = []
    for li, d in enumerate(dyads):
        vals = [_expr(ring, o, geo) for side in d.origin for o in side]
        for A, r2 in zip(d.offset, d.radius2):
            inv = 1 / _expr(ring, r2, geo)
            vals += [_expr(ring, A[i], geo) * inv for i in (0, 2, 1, 3)]   # A^T, row-major
        outs += [(f"g[{12 * li + k}]", sp.expand(v)) for k, v in enumerate(vals)]
    return outs


def dyad_context(dyn, dyads: tuple, printed: list, q_tree, lit) -> list:
    """Template constants of the closed-form loop solutions: ``r^2`` per side and the assembly branch.

    ``dyads`` and ``printed`` are what :func:`device_functions` found and printed (its ``dyads`` and
    ``outputs["dyad"]``).  ``q_tree`` is a configuration on the wanted branch (tree coordinates, closure
    satisfied); the branch sign is ``sigma = sign((O_b - O_a) x (P - O_a))`` there.

    Raises
    ------
    ValueError
        If the configuration is singular (``P`` on the line through ``O_a`` and ``O_b``), where the
        branch is undefined.
    """
    kin, ring = dyn.kinematics, dyn.ring
    geo = _geometry(dyn)
    vals = dict(geo)
    for q, v in zip(kin.tree, q_tree):
        if q in ring.sin:
            vals[ring.sin[q]], vals[ring.cos[q]] = np.sin(v), np.cos(v)
        else:
            vals[q] = v
    ev = [float(e.xreplace(vals)) for _, e in printed]
    idx = {q: i for i, q in enumerate(kin.tree)}
    out = []
    for li, d in enumerate(dyads):
        g = ev[12 * li:12 * li + 12]
        r2 = [float(_expr(ring, r, geo)) for r in d.radius2]
        qa = q_tree[idx[d.passive[0]]]
        # P - O_a = A_a (c, s) = r_a^2 G_a^T (c, s)
        w = [r2[0] * (g[4] * np.cos(qa) + g[6] * np.sin(qa)), r2[0] * (g[5] * np.cos(qa) + g[7] * np.sin(qa))]
        dx, dy = g[2] - g[0], g[3] - g[1]
        cross = dx * w[1] - dy * w[0]
        if abs(cross) <= 1e-9 * (dx * dx + dy * dy + w[0] ** 2 + w[1] ** 2):
            raise ValueError(f"loop {d.loop!r}: the start configuration is singular (the loop point lies on the "
                             "line through its two passive joints), so the assembly branch is undefined")
        out.append({"ra2": lit(r2[0]), "rb2": lit(r2[1]), "sigma": lit(1.0 if cross > 0 else -1.0),
                    "pa": idx[d.passive[0]], "pb": idx[d.passive[1]]})
    return out


def device_functions(dyn, par, closed_form: bool = True) -> dict:
    """C bodies of the device functions (see module docstring) and their operation counts.

    Returns
    -------
    dict
        ``funcs`` (name -> C lines), ``ops`` (name -> operations after CSE), ``dev_cols`` (indices
        into ``par.columns`` of the regressor's columns), ``regressor_form``, and ``outputs``
        (name -> list of (C lvalue, sympy expression), what was printed) with ``symbols``
        (sympy symbol -> C name of every input), for outside tools such as the CasADi baseline;
        ``plant_form``, and ``dyads`` (the closed-form loops printed as ``dyad``, empty if none).
    """
    ring = dyn.ring
    kin = dyn.kinematics
    nt = len(kin.tree)
    geo = _geometry(dyn)
    smap = _tree_symbol_map(dyn)
    qd = [sp.Symbol(f"_qd{i}") for i in range(nt)]
    v = [sp.Symbol(f"_v{i}") for i in range(nt)]
    qdr = [sp.Symbol(f"_qdr{i}") for i in range(nt)]
    qddr = [sp.Symbol(f"_qddr{i}") for i in range(nt)]
    for i in range(nt):
        smap[qd[i]] = f"qd[{i}]"
        smap[v[i]] = f"v[{i}]"
        smap[qdr[i]] = f"qdr[{i}]"
        smap[qddr[i]] = f"qddr[{i}]"
    funcs, ops, printed = {}, {}, {}

    def block(name, outs, prefix, optimizations="basic"):
        printed[name] = outs
        funcs[name], ops[name] = c_block(outs, smap, prefix, optimizations)

    # task kinematics (identity for joint-space devices); x and J_t are printed inside "kinmat" below
    task_outs = []
    if kin.task is not None:
        x = list(kin.task)
        task_outs = [(f"x[{a}]", _expr(ring, xa, geo)) for a, xa in enumerate(x)]
        task_outs += [(f"Jt[{a * nt + k}]", _expr(ring, ring.reduce(ring.diff(xa, q)), geo))
                      for a, xa in enumerate(x) for k, q in enumerate(kin.tree)]
        printed["task"] = task_outs
        outs = [(f"out[{a}]", _second_derivative_terms(dyn, xa, qd, v)) for a, xa in enumerate(x)]
        block("task_dot", outs, "td")
    closure_outs, dyads = [], ()
    if kin.dependent:
        closure_outs = [(f"phi[{i}]", _expr(ring, f, geo)) for i, f in enumerate(kin.closure)]
        closure_outs += [(f"phi_q[{i * nt + k}]", _expr(ring, ring.reduce(ring.diff(f, q)), geo))
                         for i, f in enumerate(kin.closure) for k, q in enumerate(kin.tree)]
        outs = [(f"out[{i}]", _second_derivative_terms(dyn, f, qd, v)) for i, f in enumerate(kin.closure)]
        block("closure_dot", outs, "cd")
        dyads = planar_dyads(kin) if closed_form else ()
        if dyads:   # closed form: Phi_q alone, no residual (the printed closure stays for the baselines)
            block("dyad", _dyad_outputs(ring, dyads, geo), "dy")
            block("closure_q", [o for o in closure_outs if o[0].startswith("phi_q")], "cl")
            printed["closure"] = closure_outs
        else:
            block("closure", closure_outs, "cl")

    # the kinematic matrices at the solved configuration as one straight-line block
    outs, kin_smap = _kinmat_outputs(dyn, task_outs, closure_outs)
    smap.update(kin_smap)
    block("kinmat", outs, "km")

    # tree regressor of the base device columns: two exact forms, the one with fewer operations is printed
    dev_cols = [i for i in par.base if par.columns[i].kind in ("rigid", "viscous")]
    if dev_cols:
        outs = _regressor_recursive(dyn, par, dev_cols, qd, qdr, qddr, geo)
        candidates = [("newton-euler", outs, c_block(outs, smap, "y", optimizations=None))]
        if nt <= EXPANDED_MAX_TREE:
            outs = _regressor_expanded(dyn, par, dev_cols, qd, qdr, qddr, geo)
            candidates.append(("expanded", outs, c_block(outs, smap, "y")))
        form, printed["regressor"], (funcs["regressor"], ops["regressor"]) = min(
            candidates, key=lambda c: (c[2][1], c[0]))
    else:
        form, funcs["regressor"], ops["regressor"], printed["regressor"] = "none", [], 0, []
    # the step's control law as one straight-line block (kinematic matrices from kin_eval as inputs)
    outs, law_smap = _law_outputs(dyn, par, dev_cols, form, geo)
    smap.update(law_smap)
    block("law", outs, "lw", None)   # "basic" is slower to run and prints more operations here

    # plant: M_t and b_t for physical parameters theta[k] (dyn.theta order), so that the simulated plant
    # can differ from the controller's nominal model; b_t by the recursive Newton-Euler equations
    pth = [sp.Symbol(f"_pth{k}") for k in range(len(dyn.theta))]
    smap.update({x: f"theta[{k}]" for k, x in enumerate(pth)})
    rigid = {sym: pth[k] for k, sym in enumerate(dyn.theta) if sym in dyn.tree_M.terms}
    b = tree_torques(dyn, rigid, qd, qd, [sp.Integer(0)] * nt, geo)
    col = {q.name: i for i, q in enumerate(kin.tree)}
    for k, sym in enumerate(dyn.theta):
        if sym.name.startswith("fv_"):
            i = col[sym.name[3:]]
            b[i] = b[i] + pth[k] * qd[i]
    b_outs = [(f"b[{i}]", e) for i, e in enumerate(b)]
    # M_t: column j by Newton-Euler with qd = 0, qdd = e_j and no gravity (upper triangle, mirrored), and
    # up to EXPANDED_MAX_TREE coordinates also from the expanded coefficients; the smaller is printed
    zeros = [sp.Integer(0)] * nt
    mcols = [tree_torques(dyn, rigid, zeros, zeros, [sp.Integer(int(i == j)) for i in range(nt)], geo, gravity=False)
             for j in range(nt)]
    recursive = [(f"M[{i * nt + j}]", mcols[max(i, j)][min(i, j)]) for i in range(nt) for j in range(nt)]
    candidates = [("newton-euler", recursive + b_outs)]
    if nt <= EXPANDED_MAX_TREE:
        expanded = [(f"M[{i * nt + j}]", sum((_expr(ring, dyn.tree_M.terms[sym][i][j], geo) * t
                                              for sym, t in rigid.items() if dyn.tree_M.terms[sym][i][j] != 0),
                                             sp.Integer(0)))
                    for i in range(nt) for j in range(nt)]
        candidates.append(("expanded", expanded + b_outs))
    printed_plant = [(name, outs, c_block(outs, smap, "p", None)) for name, outs in candidates]
    plant_form, printed["plant"], (funcs["plant"], ops["plant"]) = min(printed_plant, key=lambda c: (c[2][1], c[0]))
    return {"funcs": funcs, "ops": ops, "dev_cols": dev_cols, "regressor_form": form, "plant_form": plant_form,
            "outputs": printed, "symbols": smap, "dyads": dyads}


def _kinmat_outputs(dyn, task_outs: list, closure_outs: list) -> tuple:
    r"""Outputs of ``dev_kinmat``: ``x``, ``J_t``, ``S`` and ``J = J_t S`` in one block.

    Inputs are the tree trig values (and ``qt``), and for closed chains the numeric ``Phi_q`` of the
    solved configuration and ``Pinv = Phi_p^{-1}`` (inverted in C after the determinant check):
    ``S = [I; -Pinv Phi_a]`` with the structurally zero entries of ``Phi_q`` as constants, so that
    only the products that can be non-zero are printed.  Without a task map ``x`` is the
    independent coordinates and ``J_t`` selects them.
    """
    kin = dyn.kinematics
    nt, n = len(kin.tree), dyn.n
    ind = [kin.tree.index(q) for q in kin.independent]
    dep = [kin.tree.index(q) for q in kin.dependent]
    nd = len(dep)
    smap = {}
    if task_outs:
        e = dict(task_outs)
        x = [e[f"x[{a}]"] for a in range(n)]
        Jt = [[e[f"Jt[{a * nt + t}]"] for t in range(nt)] for a in range(n)]
    else:
        qt = [sp.Symbol(f"_kqt{t}") for t in range(nt)]
        smap.update({s: f"qt[{t}]" for t, s in enumerate(qt)})
        x = [qt[t] for t in ind]
        Jt = [[sp.Integer(int(t == ind[a])) for t in range(nt)] for a in range(n)]
    S = [[sp.Integer(int(ind.index(t) == j)) if t in ind else None for j in range(n)] for t in range(nt)]
    if nd:
        printed = dict(closure_outs)
        phi_q = [[sp.Integer(0) if printed[f"phi_q[{i * nt + t}]"] == 0 else sp.Symbol(f"_kpq{i}_{t}")
                  for t in range(nt)] for i in range(nd)]
        smap.update({phi_q[i][t]: f"phi_q[{i * nt + t}]" for i in range(nd) for t in range(nt)
                     if phi_q[i][t] != 0})
        Pinv = [[sp.Symbol(f"_kPi{i}_{j}") for j in range(nd)] for i in range(nd)]
        smap.update({Pinv[i][j]: f"Pinv[{i * nd + j}]" for i in range(nd) for j in range(nd)})
        for i, t in enumerate(dep):
            S[t] = [-sum((Pinv[i][m] * phi_q[m][ind[j]] for m in range(nd)), sp.Integer(0)) for j in range(n)]
    J = [[sum((Jt[a][t] * S[t][j] for t in range(nt)), sp.Integer(0)) for j in range(n)] for a in range(n)]
    outs = [(f"x[{a}]", x[a]) for a in range(n)]
    outs += [(f"Jt[{a * nt + t}]", Jt[a][t]) for a in range(n) for t in range(nt)]
    outs += [(f"S[{t * n + j}]", S[t][j]) for t in range(nt) for j in range(n)]
    outs += [(f"J[{a * n + j}]", J[a][j]) for a in range(n) for j in range(n)]
    return outs, smap


def _law_outputs(dyn, par, dev_cols, form, geo):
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
        smap.update({x: f"{name}[{i}]" for i, x in enumerate(out)})
        return out

    def mat(name, rows, cols):
        out = [[sp.Symbol(f"_l{name}{i}_{j}") for j in range(cols)] for i in range(rows)]
        smap.update({out[i][j]: f"{name}[{i * cols + j}]" for i in range(rows) for j in range(cols)})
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
        r = [_second_derivative_terms(dyn, f, qd_t, qdr_t) for f in kin.closure]
        for i, t in enumerate(dep):
            sd[t] = -sum((Pinv[i][k] * r[k] for k in range(nd)), sp.Integer(0))
        jsd = mv(Jt, sd)
        rhs = [a - b for a, b in zip(rhs, jsd)]
    if has_task:
        jd = [_second_derivative_terms(dyn, xa, qd_t, qdr_t) for xa in kin.task]
        rhs = [a - b for a, b in zip(rhs, jd)]
    qddr = mv(Jinv, rhs)
    qddr_t = [a + b for a, b in zip(mv(S, qddr), sd)]
    npd = len(dev_cols)
    if npd:
        build_y = _regressor_recursive if form == "newton-euler" else _regressor_expanded
        by_lvalue = dict(build_y(dyn, par, dev_cols, qd_t, qdr_t, qddr_t, geo))
        Y = [[by_lvalue[f"Y[{i * npd + b}]"] for b in range(npd)] for i in range(nt)]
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
    outs = [(f"tau[{i}]", e) for i, e in enumerate(tau)] + [(f"grad[{k}]", e) for k, e in enumerate(grad)]
    outs += [(f"sv[{a}]", e) for a, e in enumerate(sv)] + [(f"ffb[{a}]", e) for a, e in enumerate(ffb)]
    outs += [(f"fff[{a}]", e) for a, e in enumerate(fff)]
    return outs, smap


def _regressor_expanded(dyn, par, dev_cols, qd, qdr, qddr, geo) -> list:
    """Outputs ``Y[i * npd + b]`` of the tree regressor from the expanded polynomials
    (``M_k qdd_r + C_k qd_r + G_k`` with the Christoffel sum reduced exactly in the ring)."""
    ring = dyn.ring
    kin = dyn.kinematics
    nt = len(kin.tree)
    outs = []
    dM = {}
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
                if c.axis == i:
                    e = qdr[i]
            else:
                D = dM[s]
                for j in range(nt):
                    if Mt[i][j] != 0:
                        e += _expr(ring, Mt[i][j], geo) * qddr[j]
                for j in range(nt):
                    for l_ in range(nt):
                        g = christoffel(ring, D, i, j, l_)
                        if g != 0:
                            e += _expr(ring, g, geo) * qd[l_] * qdr[j]
                if Gt is not None and Gt[i] != 0:
                    e += _expr(ring, Gt[i], geo)
            outs.append((f"Y[{i * len(dev_cols) + b}]", e))
    return outs


def _regressor_recursive(dyn, par, dev_cols, qd, qdr, qddr, geo) -> list:
    """The same outputs from the recursive Newton–Euler form (:mod:`hapticgen.newton_euler`)."""
    nt = len(dyn.kinematics.tree)
    rigid = [i for i in dev_cols if par.columns[i].kind == "rigid"]
    Y = tree_regressor(dyn, [par.columns[i].symbol for i in rigid], qd, qdr, qddr, geo)
    outs = []
    for b, i_col in enumerate(dev_cols):
        c = par.columns[i_col]
        for i in range(nt):
            if c.kind == "viscous":
                e = qdr[i] if c.axis == i else sp.Integer(0)
            else:
                e = Y[i][rigid.index(i_col)]
            outs.append((f"Y[{i * len(dev_cols) + b}]", e))
    return outs


def _fmt(x: float) -> str:
    return repr(float(x))


#: Defaults of the robust adaptation options, chosen by measurement
#: (``python benchmarks/robust_adaptation.py``: 60 s push-and-slide on the pantograph's constraint
#: wall, 20 000 counts/rev, 100 Hz velocity filter, one-sample delay).  Velocity quantization noise
#: ``n`` enters both ``s`` (+n) and ``xdd_r`` (-Lambda n), so the plain gradient of a mass parameter
#: has the bias ``Gamma Lambda E[n^2] > 0`` and pushes it onto its upper bound within a second; the
#: dead zone (about twice the RMS noise of s) removes most of that bias and the leak brings back
#: what remains.
ROBUST_DEFAULTS = {"adapt_deadzone": 0.03, "adapt_sigma": 1.0}


def params_fields(dyn, par, controller: str, scalar: str = "double", task_box=None) -> list:
    """The params struct, with units, documentation and defaults (Table 1 of the paper where it applies).

    ``task_box``: (x_min, x_max, centre) from :func:`_task_box` (computed here if not given).
    """
    nx = dyn.n
    if task_box is None:
        f = dyn.joint.numeric()
        task_box = _task_box(dyn, f, _start(dyn, f)[0])
    xmin, xmax, center = task_box
    wall = {"admittance": (10000.0, 300.0), "impedance": (1000.0, 20.0), "coupler": (4000.0, 40.0)}[controller]
    normal = [1.0] + [0.0] * (nx - 1)
    margin = [0.25 * (b - a) for a, b in zip(xmin, xmax)]
    F = Field
    return [
        F("T", "real", 0, "s", "sample period", 1.0 / 2048.0),
        F("Kd", "real", nx, "N s/m", "feedback gain K_d per task axis (eq. 8)", [10.0] * nx),
        F("Lambda", "real", nx, "1/s", "reference gain Lambda per task axis (eq. 11)", [100.0] * nx),
        F("Gamma", "real", par.p, "-", "adaptation gains (diagonal of Gamma, eq. 19)", list(par.gamma)),
        F("theta_min", "real", par.p, "-", "lower projection bounds of theta_hat", list(par.theta_min)),
        F("theta_max", "real", par.p, "-", "upper projection bounds of theta_hat", list(par.theta_max)),
        F("theta0", "real", par.p, "-", "initial theta_hat (nominal base parameters)", list(par.theta_nominal)),
        F("adapt_deadzone", "real", 0, "m/s", "dead zone on |s| for the physical parameters: their gradient is "
          "scaled by max(0, 1 - dz/|s|) (0: off; default measured for the pantograph, see README)",
          ROBUST_DEFAULTS["adapt_deadzone"]),
        F("adapt_sigma", "real", 0, "1/s", "sigma-modification: theta_dot += -sigma (theta_hat - theta0) on the "
          "physical parameters, not on f_h* (0: off; default measured, see README)", ROBUST_DEFAULTS["adapt_sigma"]),
        F("adapt_e", "real", 0, "1/m", "e-modification: theta_dot += -e |s| (theta_hat - theta0), same parameters "
          "(0: off)", 0.0),
        F("m_tool", "real", 0, "kg", "virtual tool mass (admittance VE)", 0.35),
        F("b_tool", "real", 0, "N s/m", "virtual tool damping (admittance VE)", 0.0),
        F("A", "real", 0, "m/(N s)", "impedance-VE reference gain A (eq. 13)", 0.01),
        F("C", "real", 0, "rad/s", "first-order filter bandwidth C (eqs. 14-15)", 400.0),
        F("beta", "real", 0, "-", "impedance-VE velocity weight beta (eq. 13; not legible in the paper, "
                                  "chosen: damping A^-1 beta = 5 N s/m)", 0.05),
        F("imp_velocity", "int", 0, "-", "velocity fed back in eq. 13: 0 the filtered device velocity (the paper), "
          "1 the filtered reference velocity xd_r (an internal model: the rendered mass no longer depends on "
          "s or on the velocity estimate's lag; default, see README)", 1),
        F("k_wall", "real", 0, "N/m", "wall stiffness", wall[0]),
        F("b_wall", "real", 0, "N s/m", "wall damping", wall[1]),
        F("wall_normal", "real", nx, "-", "unit wall normal; contact where dot(wall_normal, x) > wall_offset",
          normal),
        F("wall_offset", "real", 0, "m", "wall position along the normal (0.02 m from the workspace centre)",
          float(np.dot(normal, center) + 0.02)),
        F("tau_max", "real", dyn.n, "N m or N", "actuator saturation per joint", [5.0] * dyn.n),
        F("acc_max", "real", 0, "m/s^2", "saturation of the VE acceleration xdd_e", 100.0),
        F("x_min", "real", nx, "m", "workspace box (out of box: fault); declared workspace + 25 %",
          [a - m for a, m in zip(xmin, margin)]),
        F("x_max", "real", nx, "m", "workspace box (out of box: fault); declared workspace + 25 %",
          [b + m for b, m in zip(xmax, margin)]),
        F("ve_mode", "int", 0, "-", "admittance VE: 0 free, 1 spring-damper wall, 2 constraint wall, "
                                    "3 double mass-spring-damper", 1),
        F("stop_samples", "int", 0, "-", "samples to stop the tool at a constraint wall / plastic impact", 10),
        F("M1", "real", 0, "kg", "double mass-spring-damper: first mass", 0.5),
        F("M2", "real", 0, "kg", "double mass-spring-damper: second mass", 0.5),
        F("k1", "real", 0, "N/m", "double mass: spring M1-M2", 1000.0),
        F("k2", "real", 0, "N/m", "double mass: spring M2-ground", 1000.0),
        F("b1", "real", 0, "N s/m", "double mass: damper M1-M2", 3.0),
        F("b2", "real", 0, "N s/m", "double mass: damper M2-ground", 3.0),
        F("det_min", "real", 0, "-", "|det J| (and |det Phi_p|) below which the step faults", 1e-6),
        F("newton_tol", "real", 0, "m", "loop-closure residual accepted by Newton's method (float: 5e-8, "
          "above the ~3e-8 rounding floor of the pantograph's closure and below the 1e-5 torque accuracy)",
          1e-14 if scalar == "double" else 5e-8),
        F("newton_iter", "int", 0, "-", "maximum Newton iterations per sample", 8),
    ]


def state_fields(dyn, par, warm_start: bool = True) -> list:
    """Fields of the state struct; ``warm_start``: closed chains keep Newton's warm start (``qp``, ``qpd``)."""
    nx, nd = dyn.n, len(dyn.kinematics.dependent)
    F = Field
    out = [
        F("theta_hat", "real", par.p, "-", "adapted parameters", None),
        F("xe", "real", nx, "m", "VE tool position", None),
        F("xde", "real", nx, "m/s", "VE tool velocity", None),
        F("xdde", "real", nx, "m/s^2", "VE tool acceleration (saturated)", None),
        F("x0", "real", nx, "m", "tool stop position at a constraint wall", None),
        F("fh_bar", "real", nx, "N", "filtered hand force (impedance VE)", None),
        F("fe_bar", "real", nx, "N", "filtered environment force (impedance VE)", None),
        F("xd_bar", "real", nx, "m/s", "filtered velocity (impedance VE)", None),
        F("x", "real", nx, "m", "last task position", None),
        F("s", "real", nx, "m/s", "last sliding variable s = xd - xd_r", None),
        F("f_ff", "real", nx, "N", "last feedforward force Y_r theta_hat (task space)", None),
        F("f_fb", "real", nx, "N", "last feedback force -K_d s", None),
        F("f_e", "real", nx, "N", "last environment force", None),
        F("m1x", "real", 0, "m", "double mass: M1 displacement along the normal", None),
        F("m1v", "real", 0, "m/s", "double mass: M1 velocity", None),
        F("m2x", "real", 0, "m", "double mass: M2 displacement", None),
        F("m2v", "real", 0, "m/s", "double mass: M2 velocity", None),
        F("vc", "real", 0, "m/s", "plastic impact: common target velocity", None),
        F("contact", "int", 0, "-", "contact phase: 0 free, 1 stopping, 2 held / coupled", None),
        F("stop_left", "int", 0, "-", "samples left in the stopping phase", None),
        F("initialized", "int", 0, "-", "1 after the first successful step", None),
        F("faults", "int", 0, "-", "number of faulted steps", None),
    ]
    if nd and warm_start:   # closed-form loops need none
        out.insert(0, F("qpd", "real", nd, "rad/s", "passive joint velocities (predictor of the warm start)", None))
        out.insert(0, F("qp", "real", nd, "rad", "passive joint angles (warm start of Newton's method)", None))
    return out


def _task_box(dyn, f, q0):
    """(x_min, x_max, centre) of the declared workspace in task coordinates (FK of samples for joint boxes).

    ``f`` is the joint-space numeric model and ``q0`` the start configuration (:func:`_start`).
    """
    from .properties import workspace_samples

    dev = dyn.device
    ws = dev.workspace
    if ws is not None and ws.space == "task":
        r = {x[0]: (x[1], x[2]) for x in ws.ranges}
        names = ["xyz"[a] for a in dev.task.axes]
        lo, hi = [r[n][0] for n in names], [r[n][1] for n in names]
        return lo, hi, [(a + b) / 2 for a, b in zip(lo, hi)]
    qs = workspace_samples(dyn, f, np.random.default_rng(0), 300)
    xs = np.array([f.x(q) if dev.task is not None else q for q in qs])
    centre = f.x(q0) if dev.task is not None else q0
    return [float(v) for v in xs.min(axis=0)], [float(v) for v in xs.max(axis=0)], [float(v) for v in centre]


def _start(dyn, f):
    """A start configuration at the workspace centre: (independent q, passive q)."""
    ws = dyn.device.workspace
    if ws is not None and ws.space == "task":
        q = f.ik([(r[1] + r[2]) / 2 for r in ws.ranges])
    elif ws is not None:
        q = np.array([(r[1] + r[2]) / 2 for r in ws.ranges])
    else:
        q = np.zeros(dyn.n)
    full = f.tree(q)
    kin = dyn.kinematics
    return q, [full[kin.tree.index(p)] for p in kin.dependent]


def context(dyn, par, controller: str = "admittance", scalar: str = "double", prefix: str | None = None,
            closed_form: bool = True) -> dict:
    """The plain template context (strings, numbers, lists) for one device and controller.

    ``closed_form=False`` solves every loop by Newton's method even where a closed form exists
    (:func:`~.kinematics.planar_dyads`), for comparison and to keep that path tested.
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, found {controller!r}")
    if scalar not in SCALARS:
        raise ValueError(f"scalar must be 'double' or 'float', found {scalar!r}")
    dev = dyn.device
    prefix = prefix or dev.name
    if not prefix.isidentifier():
        raise ValueError(f"prefix must be a C identifier, found {prefix!r}")
    kin = dyn.kinematics
    gen = device_functions(dyn, par, closed_form)
    f = dyn.joint.numeric()
    start_q, start_passive = _start(dyn, f)
    task_box = _task_box(dyn, f, start_q)
    nt = len(kin.tree)
    ind = [kin.tree.index(q) for q in kin.independent]
    dep = [kin.tree.index(q) for q in kin.dependent]
    revolute = [1 if q in dyn.ring.revolute else 0 for q in kin.tree]
    assembly = dict(dev.assembly)
    # defaults come from floating-point computations (sampled bounds, Newton solutions): print them
    # to 12 significant digits so that last-ulp differences between machines do not change the files
    def lit(v):
        text = repr(float(f"{float(v):.12g}"))
        return text + "f" if scalar == "float" else text

    def with_defaults(fields):
        out = []
        for f in fields:
            d = f.default
            if f.length:
                vals = [lit(x) if f.ctype == "real" else str(int(x)) for x in d] if d is not None else []
            else:
                vals = [lit(d) if f.ctype == "real" else str(int(d))] if d is not None else []
            out.append({"name": f.name, "ctype": "hg_real" if f.ctype == "real" else "int", "length": f.length,
                        "unit": f.unit, "doc": f.doc, "defaults": vals})
        return out

    base_kinds = [par.columns[i].kind for i in par.base]
    hand_cols = []
    for b, i in enumerate(par.base):
        c = par.columns[i]
        code = {"hand_mass": 0, "hand_damping": 1, "hand_stiffness": 2, "exogenous": 3, "lumped_mass": 0,
                "lumped_damping": 1}.get(c.kind)
        if code is not None:
            hand_cols.append({"index": b, "kind": code, "axis": c.axis})
    dev_index = [par.base.index(i) for i in gen["dev_cols"]]
    fingerprint = hashlib.sha256(repr((dev.fingerprint(), controller, par.model, scalar, prefix,
                                       [s.name for s in par.theta])).encode()).hexdigest()[:16]
    ctx = {
        "prefix": prefix,
        "PREFIX": prefix.upper(),
        "device": dev.name,
        "source": dev.source,
        "description": dev.description.strip().splitlines()[0] if dev.description else "",
        "controller": controller,
        "model": par.model,
        "space": par.space,
        "scalar": scalar,
        "nq": dyn.n,
        "nx": dyn.n,
        "np": par.p,
        "nt": nt,
        "nd": len(dep),
        "npd": len(gen["dev_cols"]),
        "ind_index": ind,
        "dep_index": dep or [0],
        "revolute": revolute,
        "revolute_independent": [revolute[t] for t in ind],
        "assembly": [lit(assembly.get(q.name, 0.0)) for q in kin.tree],
        "has_task": kin.task is not None,
        "closed": bool(dep),
        "dyads": (dyad_context(dyn, gen["dyads"], gen["outputs"]["dyad"], f.tree(start_q), lit)
                  if gen["dyads"] else []),
        "funcs": gen["funcs"],
        "ops": gen["ops"],
        "ops_total": sum(gen["ops"].values()),
        "ops_step": sum(v for k, v in gen["ops"].items() if k in ("kinmat", "closure", "closure_q", "dyad", "law")),
        "regressor_form": gen["regressor_form"],
        "plant_form": gen["plant_form"],
        "plant_theta_lines": [", ".join(s.name for s in dyn.theta[i:i + 6]) + ("," if i + 6 < len(dyn.theta) else "")
                              for i in range(0, len(dyn.theta), 6)],
        "plant_theta_nominal": [lit(dyn.theta_nominal[s]) for s in dyn.theta],
        "plant_theta_names_flat": [s.name for s in dyn.theta],
        "nth": len(dyn.theta),
        "dev_index": dev_index or [0],
        "hand_cols": hand_cols,
        "n_hand": len(hand_cols),
        "theta_names": [s.name for s in par.theta],
        "theta_kinds": base_kinds,
        "projection_runs": _projection_runs(base_kinds),
        "params": with_defaults(params_fields(dyn, par, controller, scalar, task_box)),
        "state": with_defaults(state_fields(dyn, par, warm_start=not gen["dyads"])),
        "joint_names": [q.name for q in kin.independent],
        "task_axes": ["xyz"[a] for a in dev.task.axes] if dev.task is not None else [q.name for q in kin.independent],
        "fingerprint": fingerprint,
        "version": "0.1.0",
        "start": [float(f"{float(v):.9g}") for v in start_q],
        "start_passive": [float(f"{float(v):.9g}") for v in start_passive],
    }
    return ctx


def _projection_runs(kinds: list) -> list:
    """Maximal runs of parameters that share the projection's step and leak, in parameter order.

    Physical parameters take the robust step ``T dz`` and leak ``T (sigma + e |s|)``, the exogenous
    force ``f_h*`` the plain step ``T`` and no leak (C expressions of ``adaptive_law``).
    """
    runs = []
    for j, kind in enumerate(kinds):
        robust = kind != "exogenous"
        if runs and runs[-1]["robust"] == robust:
            runs[-1]["end"] = j + 1
            continue
        runs.append({"begin": j, "end": j + 1, "robust": robust, "kind": "physical" if robust else "exogenous f_h*",
                     "step": "Tdz" if robust else "T", "leak": "Tleak" if robust else "HG_R(0.0)"})
    return runs


def template_dir() -> str:
    """The Jinja2 templates: ``templates/`` of a source checkout, else ``hapticgen/templates`` of a wheel."""
    import os

    here = os.path.dirname(os.path.abspath(__file__))
    for d in (os.path.join(os.path.dirname(here), "templates"), os.path.join(here, "templates")):
        if os.path.isfile(os.path.join(d, "source.c.j2")):
            return d
    raise FileNotFoundError(f"hapticgen templates not found next to {here} (broken installation?)")


def _env():
    import jinja2

    return jinja2.Environment(loader=jinja2.FileSystemLoader(template_dir()), undefined=jinja2.StrictUndefined,
                              keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True)


def render_example(ctx: dict) -> str:
    """``example_main.c``: the controller in a fixed-rate loop against the generated plant."""
    return _env().get_template("example_main.c.j2").render(**ctx)


def render_sim(ctx: dict) -> dict:
    """``<prefix>_sim.c``: the closed-loop simulator driver (not part of the embeddable output)."""
    return {f"{ctx['prefix']}_sim.c": _env().get_template("sim.c.j2").render(**ctx)}


def render(ctx: dict) -> dict:
    """Render the templates: file name -> text (no disk I/O)."""
    env = _env()
    p = ctx["prefix"]
    return {
        f"{p}.h": env.get_template("header.h.j2").render(**ctx),
        f"{p}.c": env.get_template("source.c.j2").render(**ctx),
        "CMakeLists.txt": env.get_template("CMakeLists.txt.j2").render(**ctx),
        "README.md": env.get_template("README.md.j2").render(**ctx),
    }


def generate(device, controller: str = "admittance", model: str = "full", scalar: str = "double",
             prefix: str | None = None, closed_form: bool = True, **par_kwargs):
    """Device (or Dynamics) -> (files dict, context dict).  Validates, derives, parameterizes, renders."""
    from .dynamics import Dynamics, derive
    from .parameterization import parameterize

    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}, found {model!r}")
    dyn = device if isinstance(device, Dynamics) else derive(device)
    par = parameterize(dyn, model=model, **par_kwargs)
    ctx = context(dyn, par, controller, scalar, prefix, closed_form)
    return render(ctx), ctx, par
