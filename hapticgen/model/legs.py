r"""Closed-form loops of spatial parallel devices: legs of the delta type (hip, two-axis knee, rod).

A delta (Falcon, omega.3) closes each leg on its platform by a point loop: the hip is a revolute joint on the
base, the knee a pair of revolute joints whose axes meet at the knee point ``K``, and the rod carries the loop
point at a constant distance ``L`` from ``K``.  With the platform position ``x`` as the coordinates, every
passive joint of such a leg has a closed form (no Newton iteration, no sine or cosine):

* hip: the knee lies on a circle about the hip axis, ``K = O + E (c_h, s_h)`` with ``E^T E = a^2 I``, and the
  loop point ``P(x)`` on the sphere ``|P - K| = L`` about it: with ``d = P - O``,

      2 (E^T d) . (c_h, s_h) = |d|^2 + a^2 - L^2,

  an equation ``A c + B s = C`` (:func:`solve_cs`);
* the knee's second joint ``k_c``: the component of the rod ``w = P - K`` along the first knee axis ``n_b`` does
  not change when ``k_b`` turns, ``n_b . w = alpha + beta c_c + gamma s_c`` (functions of the hip), the same
  kind of equation;
* the knee's first joint ``k_b``: ``w = w_0 + G (c_b, s_b)`` with ``G^T G = rho^2 I`` (a rotation about
  ``n_b``), so ``(c_b, s_b) = G^T (w - w_0) / rho^2``.

Where the motors are the hips and the platform is a translation (``P_l = B x + c_l``, the same ``B`` for every
leg, three legs and three coordinates), the forward kinematics is closed-form too: the platform point ``y = B x``
is the intersection of the three spheres ``|y - (K_l - c_l)| = L_l`` (trilateration), on the assembly branch.

:func:`spatial_legs` checks every condition exactly in the ring, as :func:`~hapticgen.model.kinematics.planar_dyads`
does for planar loops; nothing is assumed from names.
"""

from __future__ import annotations

from dataclasses import dataclass

from .kinematics import Kinematics, _matvec, coordinate_symbols


@dataclass(frozen=True)
class Leg:
    r"""One leg's loop in closed form (the module docstring gives the equations).

    Every vector is in the base frame, as ring elements.

    Attributes
    ----------
    loop : str
        Loop name.
    hip, knee_b, knee_c : sympy.Symbol
        The leg's three passive coordinates: the hip, the knee's first and second joint.
    point : tuple of 3
        ``P``, the loop point on the platform side: a function of the coordinates only.
    origin, arm : tuple of 3, tuple of 6
        ``O`` and ``E`` (3 x 2, row-major) of the knee circle ``K = O + E (c_h, s_h)``; constants.
    arm2, rod2 : ring element
        ``a^2`` (``E^T E = a^2 I``) and ``L^2 = |P - K|^2``; constants.
    knee : tuple of 3
        ``K``, a function of the hip.
    along : tuple of 4
        ``n_b`` (3, a function of the hip) and ``alpha``; with ``beta``, ``gamma`` in :attr:`along_cs`.
    along_cs : tuple of 2
        ``beta``, ``gamma``: ``n_b . w = alpha + beta c_c + gamma s_c`` (functions of the hip).
    rod0, rod : tuple of 3, tuple of 6
        ``w_0`` and ``G`` (3 x 2, row-major) of ``w = w_0 + G (c_b, s_b)`` (functions of the hip and ``k_c``).
    """

    loop: str
    hip: object
    knee_b: object
    knee_c: object
    point: tuple
    origin: tuple
    arm: tuple
    arm2: object
    rod2: object
    knee: tuple
    along: tuple
    along_cs: tuple
    rod0: tuple
    rod: tuple


@dataclass(frozen=True)
class Platform:
    """The translation of the platform, ``P_l = B x + c_l`` for every leg ``l`` (constants; ring elements).

    Attributes
    ----------
    B : tuple of 3 tuples of 3
    offsets : tuple of tuples of 3
        ``c_l`` per leg, in the order of the legs.
    """

    B: tuple
    offsets: tuple


def _linear_cs(ring, p, q) -> tuple | None:
    """``(p0, p_c, p_s)`` with ``p = p0 + p_c cos q + p_s sin q`` exactly, or None."""
    s, c = ring.s(q), ring.c(q)
    p0 = ring.reduce(p.subs([(c, 0), (s, 0)]))
    pc = ring.reduce(p.subs([(c, 1), (s, 0)]) - p0)
    ps = ring.reduce(p.subs([(c, 0), (s, 1)]) - p0)
    return (p0, pc, ps) if ring.reduce(p0 + pc * c + ps * s) == p else None


def _gens_of(ring, qset) -> list:
    """The ring generators of the coordinates ``qset`` (``s``, ``c`` of a revolute joint, ``q`` of a prismatic one)."""
    return [g for q in qset for g in ((ring.s(q), ring.c(q)) if q in ring.sin else (ring.gen(q),))]


def _only(kin: Kinematics, p, keep) -> bool:
    """``p`` depends on the generators of the coordinates in ``keep`` (and on constants) only."""
    keep_gens = _gens_of(kin.ring, keep)
    return p == 0 or all(p.degree(g) <= 0 for g in _gens_of(kin.ring, kin.tree) if g not in keep_gens)


def _world_point(kin: Kinematics, body: str, point) -> list:
    ring = kin.ring
    pt = [ring.const(x) for x in point]
    return [ring.reduce(kin.p[body][a] + x) for a, x in enumerate(_matvec(kin.R[body], pt))]


def _joint_frame(kin: Kinematics, j) -> tuple:
    """World position of the joint's origin (on its axis) and its world axis."""
    ring, red = kin.ring, kin.ring.reduce
    R0 = [[ring.const(j.origin.R[3 * i + k]) for k in range(3)] for i in range(3)]
    Rp, pp = kin.R[j.parent], kin.p[j.parent]
    pos = [red(pp[a] + x) for a, x in enumerate(_matvec(Rp, [ring.const(x) for x in j.origin.p]))]
    axis = [red(x) for x in _matvec(Rp, _matvec(R0, [ring.const(a) for a in j.axis]))]
    return pos, axis


def _chain(kin: Kinematics, body: str) -> tuple | None:
    """The three passive revolute joints (k_c, k_b, hip) that carry ``body`` through fixed joints, or None."""
    dev = kin.device
    joints, qs, dependent = {j.child: j for j in dev.joints}, coordinate_symbols(dev), set(kin.dependent)
    chain = []
    for _ in range(3):
        while body in joints and not joints[body].movable:
            body = joints[body].parent
        j = joints.get(body)
        if j is None or j.type != "revolute" or j.mimic is not None or qs[j.name] not in dependent:
            return None
        chain.append(j)
        body = j.parent
    return tuple(chain)


def _rotation_about(ring, w: list, q) -> tuple | None:
    """``(w_0, G)`` with ``w = w_0 + G (c_q, s_q)`` and ``G^T G = rho^2 I`` (a rotation about an axis), or None."""
    red = ring.reduce
    rot = [_linear_cs(ring, x, q) for x in w]
    if any(cs is None for cs in rot):
        return None
    G = [x for cs in rot for x in cs[1:]]
    rho2 = red(sum(G[2 * i] ** 2 for i in range(3)))
    if rho2 == 0 or red(sum(G[2 * i + 1] ** 2 for i in range(3))) != rho2 \
            or red(sum(G[2 * i] * G[2 * i + 1] for i in range(3))) != 0:
        return None
    return tuple(cs[0] for cs in rot), tuple(G)


def _leg(kin: Kinematics, name: str, body: str, point, platform_body: str, platform_point) -> Leg | None:
    """The :class:`Leg` of one loop with its rod point ``(body, point)``, or None (the conditions of
    :func:`spatial_legs`, each checked exactly)."""
    ring, red = kin.ring, kin.ring.reduce
    P = _world_point(kin, platform_body, platform_point)
    chain = _chain(kin, body)
    if chain is None or not all(_only(kin, x, kin.independent) for x in P):
        return None
    qs = coordinate_symbols(kin.device)
    h, kb, kc = (qs[j.name] for j in reversed(chain))
    K, _ = _joint_frame(kin, chain[0])
    _, nb = _joint_frame(kin, chain[1])
    circle = [_linear_cs(ring, x, h) for x in K]
    if not all(_only(kin, x, (h,)) for x in K + nb) or any(cs is None for cs in circle):
        return None
    E = tuple(x for cs in circle for x in cs[1:])
    a2 = red(sum(E[2 * i] ** 2 for i in range(3)))
    if a2 == 0 or not _only(kin, a2, ()) or red(sum(E[2 * i + 1] ** 2 for i in range(3))) != a2 \
            or red(sum(E[2 * i] * E[2 * i + 1] for i in range(3))) != 0:
        return None
    Pa = _world_point(kin, body, point)
    w = [red(Pa[a] - K[a]) for a in range(3)]
    L2 = red(sum(x ** 2 for x in w))
    if L2 == 0 or not _only(kin, L2, ()):
        return None
    along = _linear_cs(ring, red(sum(nb[a] * w[a] for a in range(3))), kc)
    if along is None or not all(_only(kin, x, (h,)) for x in along) or (along[1] == 0 and along[2] == 0):
        return None
    rot = _rotation_about(ring, w, kb)
    if rot is None or not all(_only(kin, x, (h, kc)) for part in rot for x in part):
        return None
    return Leg(loop=name, hip=h, knee_b=kb, knee_c=kc, point=tuple(P), origin=tuple(cs[0] for cs in circle), arm=E,
               arm2=a2, rod2=L2, knee=tuple(K), along=tuple(nb) + (along[0],), along_cs=(along[1], along[2]),
               rod0=rot[0], rod=rot[1])


def spatial_legs(kin: Kinematics) -> tuple:
    """Closed-form legs, one :class:`Leg` per loop, or ``()`` if any loop is not such a leg.

    A loop qualifies when it closes on all three base axes; one of its points (the platform's) is a function of
    the coordinates only; the other is carried (through fixed joints) by a passive revolute joint ``k_c`` whose
    parent is carried by a passive revolute ``k_b``, whose parent is carried by a passive revolute hip; the point
    of ``k_c``'s axis at its origin (the knee) depends on the hip only and runs on a circle, the loop point stays
    at a constant distance from it, and ``k_b``'s axis depends on the hip only; and the legs' passive joints are
    together all the device's passive joints.

    Parameters
    ----------
    kin : Kinematics

    Returns
    -------
    tuple of Leg
        Empty for serial chains, for planar loops and for loops that need Newton's method.
    """
    dev, ring = kin.device, kin.ring
    if not kin.dependent or not dev.loops or any(q not in ring.prismatic for q in kin.independent):
        return ()
    out, used = [], set()
    for lp in dev.loops:
        if tuple(lp.axes) != (0, 1, 2):
            return ()
        found = _leg(kin, lp.name, lp.body_a, lp.point_a, lp.body_b, lp.point_b) \
            or _leg(kin, lp.name, lp.body_b, lp.point_b, lp.body_a, lp.point_a)
        if found is None or {found.hip, found.knee_b, found.knee_c} & used:
            return ()
        used |= {found.hip, found.knee_b, found.knee_c}
        out.append(found)
    return tuple(out) if used == set(kin.dependent) else ()


def platform_translation(kin: Kinematics, legs: tuple) -> Platform | None:
    """The platform map ``P_l = B x + c_l`` (:class:`Platform`) when the forward kinematics is a trilateration.

    That needs three legs, three coordinates, the motors to be the legs' hips, and every leg's platform point to
    be the same constant, invertible linear map ``B`` of the coordinates plus a constant offset.  Returns None
    otherwise (the motors' loop closure then stays with Newton's method).
    """
    dev, ring = kin.device, kin.ring
    x = kin.independent
    qs = coordinate_symbols(dev)
    if len(legs) != 3 or len(x) != 3 or sorted(str(qs[m]) for m in dev.motors) != sorted(str(lg.hip) for lg in legs):
        return None
    red = ring.reduce
    zero = [(ring.gen(q), 0) for q in x]
    Bs, offsets = [], []
    for lg in legs:
        B = tuple(tuple(red(ring.diff(p, q)) for q in x) for p in lg.point)
        c = tuple(red(p.subs(zero)) for p in lg.point)
        if any(b.degree(g) > 0 for row in B for b in row if b != 0 for g in (ring.gen(q) for q in x)):
            return None
        if any(red(c[a] + sum(B[a][j] * ring.gen(q) for j, q in enumerate(x))) != lg.point[a] for a in range(3)):
            return None
        Bs.append(B)
        offsets.append(c)
    if any(B != Bs[0] for B in Bs):
        return None
    B = Bs[0]
    det = red(B[0][0] * (B[1][1] * B[2][2] - B[1][2] * B[2][1]) - B[0][1] * (B[1][0] * B[2][2] - B[1][2] * B[2][0])
              + B[0][2] * (B[1][0] * B[2][1] - B[1][1] * B[2][0]))
    if det == 0:
        return None
    return Platform(B=B, offsets=tuple(offsets))
