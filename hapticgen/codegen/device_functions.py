r"""Code generation stage: device functions printed as C99 with CSE, and the template context.

Generated per device (all on *tree* coordinates, with ``s[i] = sin q_i`` and
``c[i] = cos q_i`` computed once per sample):

* ``kinmat``: task coordinates ``x``, the tree task Jacobian ``J_t = dx/dq_t``, ``S`` and
  ``J = J_t S`` at the solved configuration (:func:`kinmat_outputs`);
* ``task_dot``: ``(d/dt J_t) v = sum_{k,l} d^2x/dq_k dq_l qd_k v_l``;
* ``closure``, ``closure_dot`` (closed chains): loop residual ``Phi``, ``Phi_q``
  and ``(d/dt Phi_q) v``;
* ``dyad`` (closed chains whose loops are planar dyads): the passive joints' positions ``O`` and
  the offset maps ``G = A^T / r^2`` of :class:`~hapticgen.model.kinematics.Dyad`, from the active sines and cosines;
  with it ``closure_q`` (``Phi_q`` alone) replaces ``closure``: the closed form leaves no residual;
* ``regressor``: the tree regressor ``Y_t(q, qd_t, qd_r_t, qdd_r_t)`` of the base
  device columns, in whichever of two exact forms has fewer operations after
  CSE: the expanded polynomials (``M_k qdd_r + C_k qd_r + G_k``, Christoffel sum
  reduced in the ring; tried up to :data:`EXPANDED_MAX_TREE` tree coordinates)
  or the recursive Newton–Euler form of :mod:`hapticgen.model.newton_euler`;
* ``plant``: ``M_t`` and ``b_t = C_t qd_t + F_t qd_t + G_t`` for physical parameters
  ``theta`` given at run time (the simulated plant may differ from the controller's
  nominal model); ``b_t`` by the recursive Newton–Euler equations, ``M_t`` column by column
  from the same recursion (``qd = 0``, ``qdd = e_j``, no gravity) or from the expanded
  coefficients, whichever has fewer operations (the expanded form only up to
  :data:`EXPANDED_MAX_TREE` tree coordinates);
* ``law``: the step's adaptive law as one straight-line block (:func:`~hapticgen.control.laws.law_outputs`):
  reference velocities and accelerations, the regressor in the chosen form, the
  torque, the adaptation gradient and the logged signals, with the numeric
  kinematic matrices of the run-time kinematics (``J``, ``J^-1``, and for closed
  chains ``S`` and ``Phi_p^-1``) as inputs; identities are constants, so for a
  serial chain ``S = I`` and for a joint-space device ``J = I`` cost nothing.

The run-time part of the template solves the loop closure, in closed form where every loop is a
planar dyad (:func:`~hapticgen.model.kinematics.planar_dyads`: the circle intersection of ``dyad`` below, on the
assembly branch) and otherwise by Newton's method from a warm start,
evaluates ``S = [I; -Phi_p^{-1} Phi_a]`` and ``J = J_t S`` numerically, and
calls ``law``; the exported regressor and forward dynamics use the per-function
blocks above (``Y_q = S^T Y_t`` with ``qd_t = S qd`` and
``qdd_r_t = S qdd_r + Sdot qd_r``).  This keeps the closed-chain code small (the
reduced numerators over ``det(Phi_p)^4`` are ~10k operations for the pantograph).

The printed blocks go into the template context (:mod:`hapticgen.codegen.context`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from ..control.laws import law_outputs
from ..control.regressor import regressor_expanded, regressor_recursive
from ..model.armature import viscous_matrices
from ..model.expressions import Slot, by_array, geometry_values, ring_expr, second_derivative_terms, slots
from ..model.kinematics import planar_dyads
from ..model.legs import platform_translation, spatial_legs
from ..model.newton_euler import tree_torques
from .leg_functions import leg_outputs
from .printer import PrintedBlock, print_block

if TYPE_CHECKING:
    from ..identification.regressor import Parameterization
    from ..model.dynamics import Dynamics

#: Largest tree for which the expanded-polynomial regressor is also printed and compared with the
#: recursive form (beyond it the expanded form is always several times larger and slow to CSE).
EXPANDED_MAX_TREE = 4


@dataclass(frozen=True)
class DeviceFunctions:
    """The printed device functions of one device and parameterization.

    Attributes
    ----------
    blocks : dict
        Function name (``kinmat``, ``task_dot``, ``closure``/``closure_q``, ``closure_dot``, ``dyad``,
        ``regressor``, ``law``, ``plant``) -> :class:`~hapticgen.codegen.printer.PrintedBlock`.
    outputs : dict
        Name -> list of (Slot, sympy expression): what was printed, plus ``task`` and ``closure``
        (``x``, ``J_t``; ``Phi``, ``Phi_q``) for outside tools such as the CasADi baseline.
    symbols : dict
        sympy symbol -> :class:`~hapticgen.model.expressions.Slot` of every input.
    dev_cols : list of int
        Indices into ``par.columns`` of the regressor's columns (base rigid-body and friction columns).
    regressor_form, plant_form : str
        ``"newton-euler"``, ``"expanded"`` (or ``"none"`` without device columns): the form printed.
    dyads : tuple
        The closed-form loops printed as ``dyad`` (empty if none).
    legs : tuple
        The closed-form legs printed as ``leg_*`` (:mod:`hapticgen.codegen.leg_functions`; empty if none).
    platform : Platform or None
        The platform translation of the motors' closed-form forward kinematics (``leg_centre``), if printed.
    """

    blocks: dict
    outputs: dict
    symbols: dict
    dev_cols: list
    regressor_form: str
    plant_form: str
    dyads: tuple
    legs: tuple = ()
    platform: object = None

    @property
    def funcs(self) -> dict:
        """Function name -> C lines."""
        return {k: list(b.lines) for k, b in self.blocks.items()}

    @property
    def ops(self) -> dict:
        """Function name -> operations after CSE."""
        return {k: b.ops for k, b in self.blocks.items()}


class _Printer:
    """Collects printed blocks over one symbol map that grows with the inputs of each block."""

    def __init__(self, smap: dict):
        self.smap, self.blocks, self.outputs = smap, {}, {}

    def block(self, name: str, outs: list, prefix: str, optimizations="basic") -> None:
        self.outputs[name] = outs
        self.blocks[name] = print_block(outs, self.smap, prefix, optimizations)

    def smallest(self, name: str, candidates: list, prefix: str, optimizations=None) -> str:
        """Print each ``(form, outputs, optimizations)`` candidate, keep the one with fewest operations."""
        printed = [(form, outs, print_block(outs, self.smap, prefix, opt)) for form, outs, opt in candidates]
        form, self.outputs[name], self.blocks[name] = min(printed, key=lambda c: (c[2].ops, c[0]))
        return form


def tree_symbol_map(dyn: Dynamics) -> dict:
    """Ring generator symbols -> C array elements (``s[i]``, ``c[i]``, ``qt[i]``) of the tree coordinates."""
    ring = dyn.ring
    idx = {q: i for i, q in enumerate(dyn.kinematics.tree)}
    m = {}
    for q in ring.revolute:
        m[ring.sin[q]] = Slot("s", idx[q])
        m[ring.cos[q]] = Slot("c", idx[q])
    for q in ring.prismatic:
        m[q] = Slot("qt", idx[q])
    return m


def _velocity_inputs(smap: dict, nt: int) -> tuple:
    """Symbols of ``qd``, ``v``, ``qdr``, ``qddr`` (length ``nt`` each), registered in ``smap``."""
    out = []
    for name in ("qd", "v", "qdr", "qddr"):
        syms = [sp.Symbol(f"_{name}{i}") for i in range(nt)]
        smap.update({s: Slot(name, i) for i, s in enumerate(syms)})
        out.append(syms)
    return tuple(out)


def device_functions(dyn: Dynamics, par: Parameterization, closed_form: bool = True) -> DeviceFunctions:
    """Print the device functions of the module docstring for one device and parameterization.

    Parameters
    ----------
    dyn : Dynamics
    par : Parameterization
    closed_form : bool
        Solve planar-dyad loops (``dyad``, not where the motors are other joints) and delta legs (``leg_*``) in
        closed form; ``False`` prints the Newton path's ``closure``.

    Returns
    -------
    DeviceFunctions
    """
    nt = len(dyn.kinematics.tree)
    geo = geometry_values(dyn)
    pr = _Printer(tree_symbol_map(dyn))
    qd, v, qdr, qddr = _velocity_inputs(pr.smap, nt)
    task_outs, closure_outs, dyads, legs, platform = _kinematic_blocks(pr, dyn, qd, v, geo, closed_form)
    outs, kin_smap = kinmat_outputs(dyn, task_outs, closure_outs)
    pr.smap.update(kin_smap)
    pr.block("kinmat", outs, "km")
    # tree regressor of the base device columns: two exact forms, the one with fewer operations is printed
    dev_cols = [i for i in par.base if par.columns[i].kind in ("rigid", "viscous")]
    if dev_cols:
        candidates = [("newton-euler", regressor_recursive(dyn, par, dev_cols, qd, qdr, qddr, geo), None)]
        if nt <= EXPANDED_MAX_TREE:
            candidates.append(("expanded", regressor_expanded(dyn, par, dev_cols, qd, qdr, qddr, geo), "basic"))
        form = pr.smallest("regressor", candidates, "y")
    else:
        form, pr.outputs["regressor"], pr.blocks["regressor"] = "none", [], PrintedBlock((), 0, ())
    # the step's control law as one straight-line block (kinematic matrices from kin_eval as inputs)
    outs, law_smap = law_outputs(dyn, par, dev_cols, form, geo)
    pr.smap.update(law_smap)
    pr.block("law", outs, "lw", None)   # "basic" is slower to run and prints more operations here
    plant_form = pr.smallest("plant", [(f, o, None) for f, o in _plant_candidates(dyn, pr.smap, qd, geo)], "p")
    return DeviceFunctions(blocks=pr.blocks, outputs=pr.outputs, symbols=pr.smap, dev_cols=dev_cols,
                           regressor_form=form, plant_form=plant_form, dyads=dyads, legs=legs, platform=platform)


def _kinematic_blocks(pr: _Printer, dyn, qd, v, geo, closed_form: bool) -> tuple:
    """Print ``task_dot``, ``closure_dot`` and ``dyad`` or ``leg_*`` + ``closure_q``, or ``closure``.

    Returns the (unprinted) task outputs ``x``, ``Jt``, the closure outputs ``phi``, ``phi_q``, the
    closed-form dyads, legs and platform map.  ``x`` and ``J_t`` are printed inside ``kinmat``.
    """
    ring, kin = dyn.ring, dyn.kinematics
    task_outs = []
    if kin.task is not None:
        x = list(kin.task)
        task_outs = slots("x", [ring_expr(ring, xa, geo) for xa in x])
        task_outs += slots("Jt", [ring_expr(ring, ring.reduce(ring.diff(xa, q)), geo) for xa in x for q in kin.tree])
        pr.outputs["task"] = task_outs
        pr.block("task_dot", slots("out", [second_derivative_terms(dyn, xa, qd, v) for xa in x]), "td")
    closure_outs, dyads, legs, platform = [], (), (), None
    if kin.dependent:
        closure_outs = slots("phi", [ring_expr(ring, f, geo) for f in kin.closure])
        closure_outs += slots("phi_q", [ring_expr(ring, ring.reduce(ring.diff(f, q)), geo)
                                        for f in kin.closure for q in kin.tree])
        pr.block("closure_dot", slots("out", [second_derivative_terms(dyn, f, qd, v) for f in kin.closure]), "cd")
        dyads = planar_dyads(kin) if closed_form and not dyn.device.motors else ()
        legs = spatial_legs(kin) if closed_form and not dyads else ()
        platform = platform_translation(kin, legs) if legs and dyn.device.motors else None
        if dyn.device.motors and platform is None:
            legs = ()   # the motors' forward kinematics needs Newton's method, and so the rest
        if dyads:
            pr.block("dyad", _dyad_outputs(ring, dyads, geo), "dy")
        for name, outs in (leg_outputs(ring, legs, platform, geo) if legs else {}).items():
            pr.block(name, outs, "lg")
        if dyads or legs:   # closed form: Phi_q alone, no residual (the printed closure stays for the baselines)
            pr.block("closure_q", [o for o in closure_outs if o[0].array == "phi_q"], "cl")
            pr.outputs["closure"] = closure_outs
        else:
            pr.block("closure", closure_outs, "cl")
    return task_outs, closure_outs, dyads, legs, platform


def _plant_candidates(dyn, smap: dict, qd, geo) -> list:
    """The plant ``M_t`` and ``b_t = C_t qd + F_t qd + G_t`` for physical parameters ``theta[k]`` (``dyn.theta``).

    The simulated plant may differ from the controller's nominal model.  ``b_t`` by the recursive
    Newton-Euler equations; ``M_t`` column ``j`` by the same recursion with ``qd = 0``, ``qdd = e_j`` and no
    gravity (upper triangle, mirrored), and up to :data:`EXPANDED_MAX_TREE` coordinates also from the
    expanded coefficients.  Returns ``[(form, outputs), ...]``; the smaller is printed.
    """
    ring, kin = dyn.ring, dyn.kinematics
    nt = len(kin.tree)
    pth = [sp.Symbol(f"_pth{k}") for k in range(len(dyn.theta))]
    smap.update({x: Slot("theta", k) for k, x in enumerate(pth)})
    rigid = {sym: pth[k] for k, sym in enumerate(dyn.theta) if sym in dyn.tree_M.terms}
    b = tree_torques(dyn, rigid, qd, qd, [sp.Integer(0)] * nt, geo)
    F_of = {sym: A for sym, (A, _) in viscous_matrices(dyn.device).items()}   # fv_<joint>, bm_<motor>
    for k, sym in enumerate(dyn.theta):
        for (i, j), g in sorted(F_of.get(sym, {}).items()):
            b[i] = b[i] + pth[k] * g * qd[j]
    b_outs = slots("b", b)
    zeros = [sp.Integer(0)] * nt
    mcols = [tree_torques(dyn, rigid, zeros, zeros, [sp.Integer(int(i == j)) for i in range(nt)], geo, gravity=False)
             for j in range(nt)]
    recursive = slots("M", [mcols[max(i, j)][min(i, j)] for i in range(nt) for j in range(nt)])
    candidates = [("newton-euler", recursive + b_outs)]
    if nt <= EXPANDED_MAX_TREE:
        terms = dyn.tree_M.terms
        expanded = slots("M", [sum((ring_expr(ring, terms[sym][i][j], geo) * t
                                    for sym, t in rigid.items() if terms[sym][i][j] != 0), sp.Integer(0))
                               for i in range(nt) for j in range(nt)])
        candidates.append(("expanded", expanded + b_outs))
    return candidates


def _dyad_outputs(ring, dyads, geo) -> list:
    """Printed outputs ``g[12 l + k]`` of the closed-form loop solutions (:class:`~hapticgen.model.kinematics.Dyad`).

    Per loop ``l``: ``O_a`` (k = 0, 1), ``O_b`` (2, 3), ``G_a = A_a^T / r_a^2`` (4..7, row-major) and
    ``G_b`` (8..11), functions of the independent coordinates' sines and cosines.
    """
    outs = []
    for li, d in enumerate(dyads):
        vals = [ring_expr(ring, o, geo) for side in d.origin for o in side]
        for A, r2 in zip(d.offset, d.radius2):
            inv = 1 / ring_expr(ring, r2, geo)
            vals += [ring_expr(ring, A[i], geo) * inv for i in (0, 2, 1, 3)]   # A^T, row-major
        outs += [(Slot("g", 12 * li + k), sp.expand(v)) for k, v in enumerate(vals)]
    return outs


def dyad_context(dyn: Dynamics, dyads: tuple, printed: list, q_tree: np.ndarray, lit: Callable[[float], str]) -> list:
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
    geo = geometry_values(dyn)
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
        r2 = [float(ring_expr(ring, r, geo)) for r in d.radius2]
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


def kinmat_outputs(dyn: Dynamics, task_outs: list, closure_outs: list) -> tuple:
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
        e = by_array(task_outs)
        x = [e["x"][a] for a in range(n)]
        Jt = [[e["Jt"][a * nt + t] for t in range(nt)] for a in range(n)]
    else:
        qt = [sp.Symbol(f"_kqt{t}") for t in range(nt)]
        smap.update({s: Slot("qt", t) for t, s in enumerate(qt)})
        x = [qt[t] for t in ind]
        Jt = [[sp.Integer(int(t == ind[a])) for t in range(nt)] for a in range(n)]
    S = [[sp.Integer(int(ind.index(t) == j)) if t in ind else None for j in range(n)] for t in range(nt)]
    if nd:
        printed = by_array(closure_outs)["phi_q"]
        phi_q = [[sp.Integer(0) if printed[i * nt + t] == 0 else sp.Symbol(f"_kpq{i}_{t}")
                  for t in range(nt)] for i in range(nd)]
        smap.update({phi_q[i][t]: Slot("phi_q", i * nt + t) for i in range(nd) for t in range(nt)
                     if phi_q[i][t] != 0})
        Pinv = [[sp.Symbol(f"_kPi{i}_{j}") for j in range(nd)] for i in range(nd)]
        smap.update({Pinv[i][j]: Slot("Pinv", i * nd + j) for i in range(nd) for j in range(nd)})
        for i, t in enumerate(dep):
            S[t] = [-sum((Pinv[i][m] * phi_q[m][ind[j]] for m in range(nd)), sp.Integer(0)) for j in range(n)]
    J = [[sum((Jt[a][t] * S[t][j] for t in range(nt)), sp.Integer(0)) for j in range(n)] for a in range(n)]
    outs = slots("x", x) + slots("Jt", [Jt[a][t] for a in range(n) for t in range(nt)])
    outs += slots("S", [S[t][j] for t in range(nt) for j in range(n)])
    outs += slots("J", [J[a][j] for a in range(n) for j in range(n)])
    return outs, smap
