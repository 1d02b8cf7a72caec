r"""Code generation of the closed-form legs (:mod:`hapticgen.model.legs`): printed blocks and template constants.

Printed per device whose loops are legs of the delta type (functions of the tree ``qt``, ``s``, ``c``; leg
``l`` writes three reals each):

* ``leg_hip`` (from the coordinates): ``A, B, C`` of ``A c_h + B s_h = C``, ``A, B = 2 E^T (P - O)``,
  ``C = |P - O|^2 + a^2 - L^2``;
* ``leg_kc`` (and the hip's ``s``, ``c``): ``beta, gamma, n_b . (P - K) - alpha``;
* ``leg_kb`` (and ``k_c``'s): ``G^T (P - K - w_0)`` and ``rho^2 = |G e_1|^2``;
* ``leg_centre`` (the motors' forward kinematics, from the hips only): the sphere centres ``K_l - c_l``.

The run-time part (``hapticgen/codegen/runtime/hg_legs.h``) solves each equation on the assembly branch whose
signs :func:`leg_context` reads off the start configuration.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from ..model.expressions import Slot, geometry_values, ring_expr

if TYPE_CHECKING:
    from ..model.dynamics import Dynamics
    from ..model.legs import Platform
    from ..model.symbolic import TrigRing


def leg_outputs(ring: TrigRing, legs: tuple, platform: Platform | None, geo: dict) -> dict:
    """Block name -> printed outputs ``[(Slot("h", 3 l + k), expr), ...]`` (the module docstring)."""
    red = ring.reduce

    def dot(u, v):
        return red(sum(a * b for a, b in zip(u, v)))

    hip, kc, kb, centre = [], [], [], []
    for lg in legs:
        d = [red(p - o) for p, o in zip(lg.point, lg.origin)]
        E0, E1 = lg.arm[0::2], lg.arm[1::2]
        hip += [2 * dot(E0, d), 2 * dot(E1, d), red(dot(d, d) + lg.arm2 - lg.rod2)]
        w = [red(p - k) for p, k in zip(lg.point, lg.knee)]
        kc += [lg.along_cs[0], lg.along_cs[1], red(dot(lg.along[:3], w) - lg.along[3])]
        r = [red(a - b) for a, b in zip(w, lg.rod0)]
        G0, G1 = lg.rod[0::2], lg.rod[1::2]
        kb += [dot(G0, r), dot(G1, r), dot(G0, G0)]
    if platform is not None:
        for lg, c in zip(legs, platform.offsets):
            centre += [red(k - o) for k, o in zip(lg.knee, c)]

    def outs(vals, name):
        return [(Slot(name, i), sp.expand(ring_expr(ring, v, geo))) for i, v in enumerate(vals)]

    blocks = {"leg_hip": outs(hip, "h"), "leg_kc": outs(kc, "h"), "leg_kb": outs(kb, "h")}
    if platform is not None:
        blocks["leg_centre"] = outs(centre, "z")
    return blocks


def centres_normal(z: np.ndarray) -> np.ndarray:
    """The unit normal ``e_z`` of the plane of three sphere centres ``z`` (3 x 3), oriented as ``leg_forward`` in
    ``hg_legs.h`` orients it (``e_x`` towards ``z_1``, ``e_y`` in the plane towards ``z_2``): the sign of
    ``e_z . (y - z_0)`` is the branch of the trilateration."""
    ex = (z[1] - z[0]) / np.linalg.norm(z[1] - z[0])
    ey = z[2] - z[0] - (ex @ (z[2] - z[0])) * ex
    return np.cross(ex, ey / np.linalg.norm(ey))


def leg_context(dyn: Dynamics, legs: tuple, platform: Platform | None, printed: dict, q_tree: np.ndarray,
                lit: Callable[[float], str]) -> dict:
    """Template constants of the closed-form legs: tree indices, assembly branches, the forward map.

    ``printed`` holds :func:`leg_outputs`' blocks (other entries are ignored); ``q_tree`` a configuration on the
    wanted branch (closure satisfied).  The branch of ``A c + B s = C`` is ``sigma = sign(A s - B c)`` there
    (``sigma sqrt(D)`` of ``solve_cs``), and the forward map's is the side of the sphere centres' plane the
    platform point lies on.

    Raises
    ------
    ValueError
        If the start configuration is singular for a leg (``A s - B c = 0``: the two solutions meet), where the
        branch is undefined.
    """
    kin, ring = dyn.kinematics, dyn.ring
    vals = dict(geometry_values(dyn))
    for q, v in zip(kin.tree, q_tree):
        if q in ring.sin:
            vals[ring.sin[q]], vals[ring.cos[q]] = np.sin(v), np.cos(v)
        else:
            vals[q] = v
    ev = {name: np.array([float(e.xreplace(vals)) for _, e in outs]) for name, outs in printed.items()
          if name.startswith("leg_")}
    idx = {q: i for i, q in enumerate(kin.tree)}

    def branch(vec, l_, q, what):
        A, B, _ = vec[3 * l_:3 * l_ + 3]
        th = q_tree[idx[q]]
        g = A * np.sin(th) - B * np.cos(th)
        if abs(g) <= 1e-9 * np.hypot(A, B):
            raise ValueError(f"loop {legs[l_].loop!r}: the start configuration is singular for its {what} "
                             f"{q.name} (its two closed-form solutions meet), so the assembly branch is undefined")
        return lit(1.0 if g > 0 else -1.0)

    out = {"n": len(legs),
           "hip": [idx[lg.hip] for lg in legs], "kb": [idx[lg.knee_b] for lg in legs],
           "kc": [idx[lg.knee_c] for lg in legs],
           "sigma_h": [branch(ev["leg_hip"], l_, lg.hip, "hip") for l_, lg in enumerate(legs)],
           "sigma_c": [branch(ev["leg_kc"], l_, lg.knee_c, "knee joint") for l_, lg in enumerate(legs)],
           "forward": None}
    if platform is not None:
        geo = geometry_values(dyn)
        B = np.array([[float(ring_expr(ring, b, geo)) for b in row] for row in platform.B])
        r2 = np.array([float(ring_expr(ring, lg.rod2, geo)) for lg in legs])
        z = ev["leg_centre"].reshape(3, 3)
        y = B @ np.array([q_tree[idx[q]] for q in kin.independent])
        side = centres_normal(z) @ (y - z[0])
        if abs(side) <= 1e-9 * np.sqrt(r2[0]):
            raise ValueError("the start configuration puts the platform in the plane of the legs' sphere centres, "
                             "where the forward kinematics' branch is undefined")
        exact_inv = sp.Matrix([[ring_expr(ring, b, geo) for b in row] for row in platform.B]).inv()
        out["forward"] = {"rod2": [lit(v) for v in r2], "sigma": lit(1.0 if side > 0 else -1.0),
                          "binv": [lit(float(v)) for v in exact_inv]}
    return out
