"""Kinematics stage: poses and body Jacobians of the device tree, exactly.

For every body the world pose ``(R, p)`` and the body-frame Jacobians
``J_w`` (angular) and ``J_v`` (velocity of the body-frame origin) are
computed recursively in link frames, so that each step only multiplies by
one joint's local rotation and the polynomials stay small:

    omega_B = R_rel^T omega_P + R_rel^T a  q_j          (revolute)
    v_B     = R_rel^T (v_P + omega_P x p_rel) + R_rel^T (a x r) q_j

with ``R_rel, p_rel`` the pose of B in its parent, ``a`` the joint axis and
``r`` the vector from the axis to B's origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .device.model import Device
from .symbolic import TrigRing


def coordinate_symbols(device: Device) -> dict:
    """Joint name -> coordinate symbol, for every movable joint."""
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

    def cmat(tr):
        R = [[ring.const(tr.R[3 * i + k]) for k in range(3)] for i in range(3)]
        return R, [ring.const(x) for x in tr.p]

    R = {device.root: [[one, zero, zero], [zero, one, zero], [zero, zero, one]]}
    p = {device.root: [zero, zero, zero]}
    Jw = {device.root: [[zero] * n for _ in range(3)]}
    Jv = {device.root: [[zero] * n for _ in range(3)]}
    for j in device.joints:
        R0, p0 = cmat(j.origin)
        R1, p1 = cmat(j.post)
        u = [ring.const(a) for a in j.axis]
        if j.type == "revolute":
            q = qs[j.name]
            s, c = ring.s(q), ring.c(q)
            K = [[zero, -u[2], u[1]], [u[2], zero, -u[0]], [-u[1], u[0], zero]]
            Rm = [[(one if a == b else zero) * c + (one - c) * u[a] * u[b] + s * K[a][b] for b in range(3)]
                  for a in range(3)]
            pm = [zero, zero, zero]
        elif j.type == "prismatic":
            Rm = [[one if a == b else zero for b in range(3)] for a in range(3)]
            d = ring.gen(qs[j.name])
            pm = [u[a] * d for a in range(3)]
        else:
            Rm = [[one if a == b else zero for b in range(3)] for a in range(3)]
            pm = [zero, zero, zero]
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
        if j.movable:
            k = col[qs[j.name]]
            a_par = _matvec(R0, u)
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
