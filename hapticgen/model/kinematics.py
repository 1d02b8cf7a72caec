"""Kinematics stage: poses and body Jacobians of the device tree, exactly.

For every body the world pose ``(R, p)`` and the body-frame Jacobians
``J_w`` (angular) and ``J_v`` (velocity of the body-frame origin) are
computed recursively in link frames, so that each step only multiplies by
one joint's local rotation and the polynomials stay small:

    omega_B = R_rel^T omega_P + R_rel^T a  q_j          (revolute)
    v_B     = R_rel^T (v_P + omega_P x p_rel) + R_rel^T (a x r) q_j

with ``R_rel, p_rel`` the pose of B in its parent, ``a`` the joint axis and
``r`` the vector from the axis to B's origin.

A mimic joint (URDF ``<mimic>``, :class:`~hapticgen.device.model.Mimic`) has no coordinate of its own:
its motion is that of ``q = m q_master + o`` written in the master's ring generators (for a revolute
joint, ``sin(m q + o)`` and ``cos(m q + o)`` by the angle-addition formulas, ``m`` an integer; for a
prismatic joint ``m q + o``), and its Jacobian column is added, times ``m``, to the master's.  Every
quantity derived from the kinematics (M, C, G, the task map, the regressor) is then that of the coupled
system.

:func:`planar_dyads` recognizes loops that have a closed-form solution (planar loops closed by
two passive revolute joints, such as the pantograph's): the generated code then solves them by a
circle intersection instead of Newton's method.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..device.model import Device, Joint
from ..device.values import exact_trig
from .symbolic import TrigRing


def coordinate_symbols(device: Device) -> dict:
    """Joint name -> coordinate symbol, for every movable joint (not the mimic joints: they have none)."""
    return {j.name: sp.Symbol(j.name, real=True) for j in device.movable_joints}


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _matvec(R, v):
    return [R[i][0] * v[0] + R[i][1] * v[1] + R[i][2] * v[2] for i in range(3)]


def _matTvec(R, v):
    return [R[0][i] * v[0] + R[1][i] * v[1] + R[2][i] * v[2] for i in range(3)]


def _matmul3(A, B):
    return [[A[i][0] * B[0][j] + A[i][1] * B[1][j] + A[i][2] * B[2][j] for j in range(3)] for i in range(3)]


@dataclass(frozen=True)
class Kinematics:
    """Exact kinematics of a device tree.

    Attributes
    ----------
    device : Device
    ring : TrigRing
    tree : tuple of sympy.Symbol
        Tree coordinates (all movable joints) in tree order.
    independent, dependent : tuple of sympy.Symbol
        Generalized and passive coordinates (``dependent`` empty for serial chains).
    R, p : dict
        Body name -> world rotation (3x3 ring elements) and position (3).
    Jw, Jv : dict
        Body name -> 3 x n_tree body-frame Jacobians.
    closure : tuple
        Loop-closure residuals Phi(q) (ring elements), zero for a closed loop.
    task : tuple or None
        Task coordinates x(q) (ring elements).
    """

    device: Device
    ring: TrigRing
    tree: tuple
    independent: tuple
    dependent: tuple
    R: dict
    p: dict
    Jw: dict
    Jv: dict
    closure: tuple
    task: tuple | None


def _const_transform(ring, tr) -> tuple:
    """A constant transform as ring constants: ``(R, p)``."""
    R = [[ring.const(tr.R[3 * i + k]) for k in range(3)] for i in range(3)]
    return R, [ring.const(x) for x in tr.p]


def mimic_trig(ring: TrigRing, j: Joint, qs: dict) -> tuple:
    """``(sin, cos)`` of the revolute mimic joint ``j``'s angle ``m q + o`` as ring elements.

    Parameters
    ----------
    ring : TrigRing
    j : Joint
        A revolute joint with a resolved :class:`~hapticgen.device.model.Mimic` (``m`` an integer).
    qs : dict
        Joint name -> coordinate symbol (:func:`coordinate_symbols`).

    Returns
    -------
    tuple of 2 ring elements
        Polynomials in the master's ``sin q`` and ``cos q`` (angle addition; the offset's sine and cosine exact
        where sympy knows them rationally, see :func:`~hapticgen.device.values.exact_trig`).
    """
    q, m = qs[j.mimic.joint], int(j.mimic.multiplier)
    s1, c1 = ring.s(q), ring.c(q)
    s, c = ring.zero, ring.one                  # sin and cos of k q, k = 0 .. |m|
    for _ in range(abs(m)):
        s, c = ring.reduce(s * c1 + c * s1), ring.reduce(c * c1 - s * s1)
    if m < 0:
        s = -s
    co, so = (ring.const(v) for v in exact_trig(j.mimic.offset))
    return ring.reduce(s * co + c * so), ring.reduce(c * co - s * so)


def _column(j, qs: dict, col: dict) -> tuple:
    """``(k, w)``: the joint's velocity is ``w qd_k`` (a movable joint: its own column, w = 1; a mimic joint:
    its master's, w = m); ``(None, 0)`` for a fixed joint."""
    if j.mimic is not None:
        return col[qs[j.mimic.joint]], j.mimic.multiplier
    return (col[qs[j.name]], 1) if j.movable else (None, 0)


def _joint_motion(ring, j, qs: dict) -> tuple:
    """The joint's own motion ``(R_m, p_m)``: Rodrigues' rotation about its axis, a slide along it, or none."""
    one, zero = ring.one, ring.zero
    u = [ring.const(a) for a in j.axis]
    eye = [[one if a == b else zero for b in range(3)] for a in range(3)]
    if j.type == "revolute":
        s, c = mimic_trig(ring, j, qs) if j.mimic is not None else (ring.s(qs[j.name]), ring.c(qs[j.name]))
        K = [[zero, -u[2], u[1]], [u[2], zero, -u[0]], [-u[1], u[0], zero]]
        Rm = [[(one if a == b else zero) * c + (one - c) * u[a] * u[b] + s * K[a][b] for b in range(3)]
              for a in range(3)]
        return Rm, [zero, zero, zero]
    if j.type == "prismatic":
        if j.mimic is not None:
            d = ring.gen(qs[j.mimic.joint]) * ring.const(j.mimic.multiplier) + ring.const(j.mimic.offset)
        else:
            d = ring.gen(qs[j.name])
        return eye, [u[a] * d for a in range(3)]
    return eye, [zero, zero, zero]


def _add_child(ring, j, qs: dict, col: dict, R: dict, p: dict, Jw: dict, Jv: dict) -> None:
    """Pose ``R, p`` and body Jacobians ``Jw, Jv`` (in the child's frame) of joint ``j``'s child, in place.

    The parent's Jacobian columns are carried into the child frame (``v + w x r``), and a movable
    joint adds its own column: the axis (revolute: ``w = a``, ``v = a x r``; prismatic: ``v = a``);
    a mimic joint adds ``m`` times that to its master's column.
    """
    red, zero = ring.reduce, ring.zero
    n = len(col)
    R0, p0 = _const_transform(ring, j.origin)
    R1, p1 = _const_transform(ring, j.post)
    u = [ring.const(a) for a in j.axis]
    Rm, pm = _joint_motion(ring, j, qs)
    R0Rm = _matmul3(R0, Rm)
    Rrel = [[red(x) for x in row] for row in _matmul3(R0Rm, R1)]
    r_axis = [red(x) for x in _matvec(R0, [pm[a] + y for a, y in enumerate(_matvec(Rm, p1))])]
    prel = [p0[a] + r_axis[a] for a in range(3)]
    Rp, pp = R[j.parent], p[j.parent]
    R[j.child] = [[red(x) for x in row] for row in _matmul3(Rp, Rrel)]
    p[j.child] = [red(pp[a] + x) for a, x in enumerate(_matvec(Rp, prel))]
    wP, vP = Jw[j.parent], Jv[j.parent]
    w_new = [[zero] * n for _ in range(3)]
    v_new = [[zero] * n for _ in range(3)]
    for k in range(n):
        wk = [wP[a][k] for a in range(3)]
        if all(x == 0 for x in wk) and all(vP[a][k] == 0 for a in range(3)):
            continue
        vk = [vP[a][k] for a in range(3)]
        vk = [vk[a] + x for a, x in enumerate(_cross(wk, prel))]
        wl, vl = _matTvec(Rrel, wk), _matTvec(Rrel, vk)
        for a in range(3):
            w_new[a][k] = red(wl[a])
            v_new[a][k] = red(vl[a])
    k, weight = _column(j, qs, col)
    if k is not None and weight != 0:
        a_par = _matvec(R0, [x * ring.const(weight) for x in u])
        if j.type == "revolute":
            wl = _matTvec(Rrel, a_par)
            vl = _matTvec(Rrel, _cross(a_par, r_axis))
        else:
            wl = [zero, zero, zero]
            vl = _matTvec(Rrel, a_par)
        for a in range(3):
            w_new[a][k] = red(w_new[a][k] + wl[a])
            v_new[a][k] = red(v_new[a][k] + vl[a])
    Jw[j.child], Jv[j.child] = w_new, v_new


def derive_kinematics(device: Device) -> Kinematics:
    """Build the exact kinematics of ``device``."""
    qs = coordinate_symbols(device)
    movable = device.movable_joints
    tree = tuple(qs[j.name] for j in movable)
    revolute = [qs[j.name] for j in movable if j.type == "revolute"]
    prismatic = [qs[j.name] for j in movable if j.type == "prismatic"]
    params = [p.symbol for p in device.parameters]
    ring = TrigRing(revolute, prismatic, params)
    red = ring.reduce
    n = len(tree)
    col = {q: i for i, q in enumerate(tree)}
    one, zero = ring.one, ring.zero

    R = {device.root: [[one, zero, zero], [zero, one, zero], [zero, zero, one]]}
    p = {device.root: [zero, zero, zero]}
    Jw = {device.root: [[zero] * n for _ in range(3)]}
    Jv = {device.root: [[zero] * n for _ in range(3)]}
    for j in device.joints:
        _add_child(ring, j, qs, col, R, p, Jw, Jv)

    def world_point(body, point):
        pt = [ring.const(x) for x in point]
        return [red(p[body][a] + x) for a, x in enumerate(_matvec(R[body], pt))]

    closure = []
    for lp in device.loops:
        pa, pb = world_point(lp.body_a, lp.point_a), world_point(lp.body_b, lp.point_b)
        closure += [red(pa[a] - pb[a]) for a in lp.axes]
    task = None
    if device.task is not None:
        x = world_point(device.task.body, device.task.point)
        task = tuple(x[a] for a in device.task.axes)
    return Kinematics(
        device=device,
        ring=ring,
        tree=tree,
        independent=tuple(qs[nm] for nm in device.independent),
        dependent=tuple(qs[nm] for nm in device.dependent),
        R=R,
        p=p,
        Jw=Jw,
        Jv=Jv,
        closure=tuple(closure),
        task=task,
    )


def task_is_coordinates(kin: Kinematics) -> bool:
    """True where the task coordinates are the independent coordinates themselves (``x_a = q_a`` exactly, every
    ``q_a`` prismatic, as a delta derived in its platform position): then ``J = I`` and ``Jdot = 0`` exactly."""
    if kin.task is None or len(kin.task) != len(kin.independent):
        return False
    return all(q in kin.ring.prismatic and x == kin.ring.gen(q) for x, q in zip(kin.task, kin.independent))


@dataclass(frozen=True)
class Dyad:
    """Closed-form solution of one planar loop closed by two passive revolute joints (an RRR dyad).

    The loop points ``P_a``, ``P_b`` of a planar loop (two base axes ``plane``) are carried by the
    children of two passive revolute joints ``j_a``, ``j_b`` whose axes are normal to the plane and
    whose positions ``O_a``, ``O_b`` depend on the independent coordinates only.  Each loop point then
    lies on a circle about its joint, ``|P - O| = r``, and the closure ``P_a = P_b`` is the
    intersection of two circles: with ``d = O_b - O_a``,

        P = O_a + alpha d + sigma h perp(d),   alpha = 1/2 + (r_a^2 - r_b^2) / (2 |d|^2),
        h = sqrt(r_a^2 / |d|^2 - alpha^2),     perp(d) = (-d_1, d_0),

    with the branch ``sigma = +-1`` of the assembly configuration.  The in-plane offset is linear in
    the passive joint's sine and cosine, ``P - O = A (c_p, s_p)`` with ``A^T A = r^2 I``, so
    ``(c_p, s_p) = A^T (P - O) / r^2``: no trigonometric call and no iteration.

    Attributes
    ----------
    loop : str
        Loop name.
    plane : tuple of 2 int
        Base axes of the loop (0 = x, 1 = y, 2 = z).
    passive : tuple of 2 sympy.Symbol
        The passive coordinates of sides a and b.
    origin : tuple of 2 tuples of 2 ring elements
        ``O_a``, ``O_b`` in the plane, functions of the independent coordinates.
    offset : tuple of 2 tuples of 4 ring elements
        ``A`` row-major for each side (``P - O = A (c_p, s_p)``; ``(c_p, s_p) = A^T (P - O) / r^2``).
    radius2 : tuple of 2 ring elements
        ``r_a^2``, ``r_b^2`` (constants or geometric parameters only).
    """

    loop: str
    plane: tuple
    passive: tuple
    origin: tuple
    offset: tuple
    radius2: tuple


def planar_dyads(kin: Kinematics) -> tuple:
    """Closed-form loop solutions, one :class:`Dyad` per loop, or ``()`` if any loop is not a dyad.

    A loop qualifies when it closes on two base axes, each of its points is carried (through fixed
    joints) by the child of a passive revolute joint with its axis normal to that plane, the joints'
    positions and parent orientations depend on independent coordinates only, and every passive
    coordinate of the device is one of these joints (so that the loops together determine all of
    them).  Every condition is checked exactly in the ring; nothing is assumed from names.

    Parameters
    ----------
    kin : Kinematics

    Returns
    -------
    tuple of Dyad
        Empty for serial chains and for closed chains that need Newton's method.
    """
    dev, ring = kin.device, kin.ring
    if not kin.dependent or not dev.loops:
        return ()
    joints = {j.child: j for j in dev.joints}
    qs = coordinate_symbols(dev)
    dependent = set(kin.dependent)
    dep_gens = [ring.s(q) for q in dependent if q in ring.sin] + [ring.c(q) for q in dependent if q in ring.cos]
    dep_gens += [ring.gen(q) for q in dependent if q in ring.prismatic]
    coord_gens = [ring.s(q) for q in ring.revolute] + [ring.c(q) for q in ring.revolute]
    coord_gens += [ring.gen(q) for q in ring.prismatic]
    red = ring.reduce

    def free_of(p, gens):
        return p == 0 or all(p.degree(g) <= 0 for g in gens)

    def side(body, point, plane):
        pt = [ring.const(x) for x in point]
        P = [red(kin.p[body][a] + x) for a, x in enumerate(_matvec(kin.R[body], pt))]
        while body in joints and not joints[body].movable:
            body = joints[body].parent
        j = joints.get(body)
        if j is None or j.type != "revolute" or qs[j.name] not in dependent:
            return None
        q = qs[j.name]
        R0 = [[ring.const(j.origin.R[3 * i + k]) for k in range(3)] for i in range(3)]
        p0 = [ring.const(x) for x in j.origin.p]
        Rp, pp = kin.R[j.parent], kin.p[j.parent]
        axis = [red(x) for x in _matvec(Rp, _matvec(R0, [ring.const(a) for a in j.axis]))]
        if any(not free_of(a, coord_gens) for a in axis) or any(axis[a] != 0 for a in plane):
            return None   # the joint axis must be a constant normal of the loop plane
        origin = [red(pp[a] + x) for a, x in enumerate(_matvec(Rp, p0))]
        w = [red(P[a] - origin[a]) for a in plane]
        s, c = ring.s(q), ring.c(q)
        A = [[red(wa.subs([(c, 1), (s, 0)])), red(wa.subs([(c, 0), (s, 1)]))] for wa in w]
        if any(red(A[a][0] * c + A[a][1] * s) != w[a] for a in range(2)):
            return None   # not linear in (c_p, s_p)
        o_in = [origin[a] for a in plane]
        if any(not free_of(x, dep_gens) for x in o_in + [e for row in A for e in row]):
            return None
        r2 = red(A[0][0] ** 2 + A[1][0] ** 2)
        if r2 == 0 or not free_of(r2, coord_gens):
            return None
        if red(A[0][1] ** 2 + A[1][1] ** 2) != r2 or red(A[0][0] * A[0][1] + A[1][0] * A[1][1]) != 0:
            return None   # A^T A = r^2 I, so that (c_p, s_p) = A^T w / r^2
        return q, tuple(o_in), (A[0][0], A[0][1], A[1][0], A[1][1]), r2

    out, used = [], set()
    for lp in dev.loops:
        if len(lp.axes) != 2:
            return ()
        plane = tuple(lp.axes)
        a = side(lp.body_a, lp.point_a, plane)
        b = side(lp.body_b, lp.point_b, plane)
        if a is None or b is None or a[0] == b[0] or {a[0], b[0]} & used:
            return ()
        used |= {a[0], b[0]}
        out.append(Dyad(loop=lp.name, plane=plane, passive=(a[0], b[0]), origin=(a[1], b[1]),
                        offset=(a[2], b[2]), radius2=(a[3], b[3])))
    if used != dependent:
        return ()
    return tuple(out)
