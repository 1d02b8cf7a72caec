r"""Recursive Newton–Euler form of the Slotine–Li tree regressor, for compact generated code.

The parameterization stage gives every regressor column as an expanded
polynomial (exact, and the form in which Property III is *proved*).  Expanded
polynomials are a poor form to *evaluate*: for a 6-DOF spatial chain the
base regressor has ~10^4 operations after CSE.  This module builds the same
columns as unexpanded expression trees by a recursion over the device tree,
in link frames, which CSE then turns into a short straight-line program
(the structure of SymPyBotics' and Khalil's symbolic regressors, extended to
``qd`` and ``qd_r`` as separate inputs).

Spatial vectors are in the link frame of each body, motion ``v = [omega; v_o]``
(``v_o`` the velocity of the frame origin), force ``f = [n_o; f]``.  For body
``i`` with parent ``p``, joint subspace ``S_i`` (constant in the link frame)
and the parent-to-child transform ``X_i``:

.. math::

    v_i &= X_i v_p + S_i \dot q_i, \qquad
    v_{r,i} = X_i v_{r,p} + S_i \dot q_{r,i}, \\
    a_{r,i} &= X_i a_{r,p} + v_{r,i} \times S_i \dot q_i + S_i \ddot q_{r,i},
    \qquad a_{r,0} = -g, \\
    f_i &= I_i a_{r,i} + \tfrac12 \left( v_i \times^* I_i v_{r,i} + I_i (v_i \times v_{r,i})
          + v_{r,i} \times^* I_i v_i \right),

and ``tau_j = S_j^T sum_{i in subtree(j)} X_{j<-i}^* f_i``, evaluated as
``Y[j, k] = (X_{i<-j} S_j)^T A_i e_k`` for parameter ``k`` of body ``i``: the ancestors' axes are
carried forward into each body's frame once, instead of carrying every column's wrench backward
(fewer operations after CSE: 1,118 against 1,483 for the PUMA 560 with ``qd_r = qd``).  ``a_r`` is
``J_i qdd_r + Jdot_i(q, qd) qd_r`` (plus gravity), and the bracket is the
body-level Christoffel-consistent factorization of the gyroscopic term
(Echeandia and Wensing, 2021): the result is ``M qdd_r + C qd_r + G`` with
``C`` the Christoffel matrix, i.e. the same function as the expanded columns
(checked numerically against them in the tests, and through the generated C
against the symbolic reference).  With ``qd_r = qd`` it reduces to the
ordinary Newton–Euler equations.

The force of body ``i`` is linear in its barycentric parameters
``(m, MX, MY, MZ, XX, XY, XZ, YY, YZ, ZZ)`` (inertia about the link-frame
origin), so each column is obtained by setting one parameter to 1 and the
others to 0 before the backward pass.  A drive's reflected inertia ``Ia_j`` (:mod:`.armature`, the rotor on
a base-fixed axis) adds ``Ia_j qdd_r[j]`` on its own coordinate only, a transmission motor's ``Im_k`` the
constant ``Im_k g_k^T g_k qdd_r`` on the transmission's joints.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from .armature import apply_inertia, inertia_matrices
from .dynamics import INERTIAL_NAMES, Dynamics
from .kinematics import coordinate_symbols, mimic_trig


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _add(a, b):
    return [x + y for x, y in zip(a, b)]


def _scale(k, a):
    return [k * x for x in a]


def _mv(R, v):
    return [R[i][0] * v[0] + R[i][1] * v[1] + R[i][2] * v[2] for i in range(3)]


def _mtv(R, v):
    return [R[0][i] * v[0] + R[1][i] * v[1] + R[2][i] * v[2] for i in range(3)]


def _mm(A, B):
    return [[sum(A[i][k] * B[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def _motion_cross(v, u):
    """Spatial motion cross product ``v x u`` (6-vectors as [omega; v_o])."""
    return _cross(v[:3], u[:3]) + _add(_cross(v[:3], u[3:]), _cross(v[3:], u[:3]))


def _force_cross(v, f):
    """Spatial force cross product ``v x* f``."""
    return _add(_cross(v[:3], f[:3]), _cross(v[3:], f[3:])) + _cross(v[:3], f[3:])


def _transform_motion(E, r, m):
    """Parent-frame motion vector ``m`` in the child frame (rotation ``E`` child <- parent, child
    origin at ``r`` in parent coordinates)."""
    w, vo = m[:3], m[3:]
    return _mv(E, w) + _mv(E, _add(vo, _cross(w, r)))


def _inertia_times(phi, u):
    """``I u`` for barycentric parameters ``phi = (m, MX, MY, MZ, XX, XY, XZ, YY, YZ, ZZ)``."""
    m, hx, hy, hz, xx, xy, xz, yy, yz, zz = phi
    h = [hx, hy, hz]
    w, v = u[:3], u[3:]
    Io = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
    return _add(_mv(Io, w), _cross(h, v)) + _add(_scale(m, v), _scale(-1, _cross(h, w)))


def _num(x, geometry):
    e = sp.sympify(x)
    return e.xreplace(geometry) if geometry else e


def _forward_pass(dyn, qd, qdr, qddr, geometry, gravity: bool = True):
    """v, v_r, a_r (with gravity unless ``gravity=False``) and the ancestors' joint axes of every body,
    in link frames."""
    dev = dyn.device
    ring = dyn.ring
    kin = dyn.kinematics
    tree = list(kin.tree)
    col_of = {q.name: i for i, q in enumerate(tree)}
    zero = sp.Integer(0)
    g = [_num(x, geometry) for x in dev.gravity] if gravity else [zero] * 3

    def const_R(tr):
        return [[_num(tr.R[3 * i + k], geometry) for k in range(3)] for i in range(3)]

    # forward pass: v, v_r, a_r per body (link frame)
    v = {dev.root: [zero] * 6}
    vr = {dev.root: [zero] * 6}
    ar = {dev.root: [zero] * 3 + [-x for x in g]}
    axes = {dev.root: []}   # body -> [(tree column, joint axis of an ancestor in this body's frame)]
    for j in dev.joints:
        R0, R1 = const_R(j.origin), const_R(j.post)
        p0 = [_num(x, geometry) for x in j.origin.p]
        p1 = [_num(x, geometry) for x in j.post.p]
        u = [_num(x, geometry) for x in j.axis]
        if j.type == "revolute":
            q = sp.Symbol(j.name, real=True)
            if j.mimic is None:
                s, c = ring.sin[q], ring.cos[q]
            else:   # a mimic joint: sin and cos of m q_master + o in the master's ring symbols
                s, c = (ring.to_sympy(x, trig=False) for x in mimic_trig(ring, j, coordinate_symbols(dev)))
            K = [[zero, -u[2], u[1]], [u[2], zero, -u[0]], [-u[1], u[0], zero]]
            Rm = [[(1 if a == b else 0) * c + (1 - c) * u[a] * u[b] + s * K[a][b] for b in range(3)]
                  for a in range(3)]
            Rm = [[sp.expand(x) for x in row] for row in Rm]
            pm = [zero] * 3
        else:
            Rm = [[sp.Integer(1 if a == b else 0) for b in range(3)] for a in range(3)]
            d = sp.Symbol(j.name, real=True) if j.mimic is None else \
                j.mimic.multiplier * sp.Symbol(j.mimic.joint, real=True) + j.mimic.offset
            pm = [u[a] * d for a in range(3)] if j.type == "prismatic" else [zero] * 3
        Rrel = _mm(_mm(R0, Rm), R1)
        Rrel = [[sp.expand(x) for x in row] for row in Rrel]
        r = [sp.expand(x) for x in _add(p0, _mv(R0, _add(pm, _mv(Rm, p1))))]
        E = [[Rrel[b][a] for b in range(3)] for a in range(3)]   # child <- parent rotation
        vp, vrp, arp = (_transform_motion(E, r, m_) for m_ in (v[j.parent], vr[j.parent], ar[j.parent]))
        # the ancestors' joint axes carried into this body's frame, then this joint's own axis
        axes[j.child] = [(k, _transform_motion(E, r, a_)) for k, a_ in axes[j.parent]]
        if j.movable or (j.mimic is not None and j.mimic.multiplier != 0):
            # a mimic joint moves with m qd_master: m times its axis on the master's column
            k, w = (col_of[j.name], 1) if j.movable else (col_of[j.mimic.joint], j.mimic.multiplier)
            if j.type == "revolute":
                Sk = [sp.expand(w * x) for x in _mtv(R1, u) + _mtv(R1, _cross(u, p1))]
            else:
                Sk = [zero] * 3 + [sp.expand(w * x) for x in _mtv(R1, u)]
            axes[j.child].append((k, Sk))
            v[j.child] = _add(vp, _scale(qd[k], Sk))
            vr[j.child] = _add(vrp, _scale(qdr[k], Sk))
            ar[j.child] = _add(_add(arp, _motion_cross(vr[j.child], _scale(qd[k], Sk))), _scale(qddr[k], Sk))
        else:
            v[j.child], vr[j.child], ar[j.child] = vp, vrp, arp

    return v, vr, ar, axes


def _body_force(phi, v, vr, ar):
    """Christoffel-consistent body wrench ``I a_r + 1/2 (v x* I v_r + I (v x v_r) + v_r x* I v)``."""
    half = sp.Rational(1, 2)
    return _add(_inertia_times(phi, _add(ar, _scale(half, _motion_cross(v, vr)))),
                _scale(half, _add(_force_cross(v, _inertia_times(phi, vr)), _force_cross(vr, _inertia_times(phi, v)))))


def tree_regressor(dyn: Dynamics, columns: Sequence[sp.Symbol], qd: Sequence[sp.Expr], qdr: Sequence[sp.Expr],
                   qddr: Sequence[sp.Expr], geometry: dict | None = None) -> list:
    r"""Columns of the tree regressor ``Y_t(q, qd, qd_r, qdd_r)`` as unexpanded sympy expressions.

    Parameters
    ----------
    dyn : Dynamics
    columns : sequence of sympy.Symbol
        Barycentric parameter symbols (``m_<body>``, ``MX_<body>``, ...) or drive inertias (``Ia_<joint>``,
        column ``qdd_r[t] e_t``: :mod:`.armature`) whose columns are wanted (viscous friction columns are
        just ``qd_r``).
    qd, qdr, qddr : sequence of sympy.Expr, each of length n_tree
        Tree velocities, reference velocities and reference accelerations.
    geometry : dict, optional
        Geometric parameter symbol -> value substituted into the constants.

    Returns
    -------
    list of list of sympy.Expr, shape (n_tree, len(columns))
        In the ring's sine/cosine symbols (``ring.sin[q]``, ``ring.cos[q]``)
        and prismatic coordinates.
    """
    dev = dyn.device
    tree = list(dyn.kinematics.tree)
    zero = sp.Integer(0)
    v, vr, ar, axes = _forward_pass(dyn, qd, qdr, qddr, geometry)
    params = {}
    for b in dev.bodies:
        for nm in INERTIAL_NAMES:
            params[sp.Symbol(f"{nm}_{b.name}", real=True)] = (b.name, INERTIAL_NAMES.index(nm))
    armature = inertia_matrices(dev)
    out = [[zero] * len(columns) for _ in range(len(tree))]
    for cidx, sym in enumerate(columns):
        if sym in armature:      # a drive-train inertia (Ia_j, Im_k): the constant A qdd_r
            for t, e in enumerate(apply_inertia(armature[sym][0], list(qddr), zero)):
                out[t][cidx] = e
            continue
        if sym not in params:
            raise ValueError(f"tree_regressor: {sym} is not a rigid-body (barycentric) or drive inertia parameter")
        body, pidx = params[sym]
        phi = [sp.Integer(1) if i == pidx else zero for i in range(10)]
        f = _body_force(phi, v[body], vr[body], ar[body])
        for k, axis in axes[body]:
            out[k][cidx] += sum((axis[a] * f[a] for a in range(6) if axis[a] != 0), zero)
    return out


def tree_torques(dyn: Dynamics, theta: dict, qd: Sequence[sp.Expr], qdr: Sequence[sp.Expr], qddr: Sequence[sp.Expr],
                 geometry: dict | None = None, gravity: bool = True) -> list:
    r"""``Y_t(q, qd, qd_r, qdd_r) theta`` for symbolic (or numeric) barycentric parameters, shape (n_tree,).

    ``theta`` maps parameter symbols (``m_<body>``, ..., a drive's ``Ia_<joint>``) to values or symbols; missing
    ones are 0.
    With ``qd_r = qd`` this is the recursive Newton–Euler inverse dynamics ``M qdd + C qd + G``;
    ``gravity=False`` drops ``G``, so that ``qd = 0, qdd = e_j`` gives the column ``M e_j``.
    """
    dev = dyn.device
    tree = list(dyn.kinematics.tree)
    zero = sp.Integer(0)
    v, vr, ar, axes = _forward_pass(dyn, qd, qdr, qddr, geometry, gravity)
    tau = [zero] * len(tree)
    for b in dev.bodies:
        if b.name not in axes or not axes[b.name]:
            continue
        phi = [sp.sympify(theta.get(sp.Symbol(f"{nm}_{b.name}", real=True), 0)) for nm in INERTIAL_NAMES]
        if all(x == 0 for x in phi):
            continue
        f = _body_force(phi, v[b.name], vr[b.name], ar[b.name])
        for k, axis in axes[b.name]:
            tau[k] += sum((axis[a] * f[a] for a in range(6) if axis[a] != 0), zero)
    for sym, (A, _) in inertia_matrices(dev).items():
        if sp.sympify(theta.get(sym, 0)) != 0:
            for t, e in enumerate(apply_inertia(A, list(qddr), zero)):
                if e != 0:
                    tau[t] += theta[sym] * e
    return tau
