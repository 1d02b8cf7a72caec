r"""Dynamics stage: M, C, G and friction, exact and linear in the parameters.

The rigid-body parameters of every body are the *barycentric* set
``theta_b = (m, MX, MY, MZ, XX, XY, XZ, YY, YZ, ZZ)``: mass, first moments
``m c`` and the inertia tensor about the body-frame origin, all in the
body frame.  The kinetic energy of body b,

.. math::

    T_b = \tfrac12 m v^T v + (mc)\cdot(v\times\omega) + \tfrac12 \omega^T I_o \omega,

is linear in them, so every quantity is stored as ``sum_k theta_k X_k(q)``
with one exact polynomial matrix ``X_k`` per parameter.  A drive's reflected inertia adds ``Ia_j E_jj``
(:mod:`.armature`), joint viscous friction one parameter ``fv_j`` per tree joint.

Closed chains are reduced by implicit differentiation: passive coordinates
q_p stay symbols, the loop closure ``Phi(q) = 0`` gives
``qd_p = -Phi_p^{-1} Phi_a qd_a`` and hence ``qd_tree = S qd_a`` with
``S = S_num / delta``, ``delta = det Phi_p``.  Reduced quantities are
stored as numerators over a power of ``delta`` (``M_ind = S^T M_tree S``,
``G_ind = S^T G_tree``), and derivatives with respect to ``q_a`` are total
derivatives along the constraint manifold.

C is built from the Christoffel symbols of the first kind,

.. math::

    C_{ij} = \sum_k \tfrac12 (\partial_k M_{ij} + \partial_j M_{ik} - \partial_i M_{jk}) \dot q_k,

from the n matrices ``dM_k = dM/dq_k`` computed once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import sympy as sp

from ..device.model import Device, Inertial
from ..errors import DerivationError
from ..progress import DerivationLimits
from ..timing import StageTimer
from .armature import add_armature, viscous_matrices
from .kinematics import Kinematics, derive_kinematics
from .spaces import JointSpace, TaskSpaceDynamics
from .symbolic import TrigRing, count_terms, det_adj, mat_is_zero, mat_mul, mat_T

INERTIAL_NAMES = ("m", "MX", "MY", "MZ", "XX", "XY", "XZ", "YY", "YZ", "ZZ")

#: Bump when the derivation changes: it is part of the cache key.
DERIVATION_VERSION = "4"


def barycentric_nominal(inertial: Inertial, values: dict) -> np.ndarray:
    """Nominal barycentric parameters ``(m, m c, I_o)`` of one body.

    ``I_o = R_c I_c R_c^T + m (c^T c 1 - c c^T)`` (parallel-axis theorem).
    """
    f = (lambda x: float(sp.sympify(x).subs(values)))  # noqa: E731
    m = f(inertial.mass)
    c = np.array([f(x) for x in inertial.com.p])
    Rc = np.array([f(x) for x in inertial.com.R]).reshape(3, 3)
    ixx, ixy, ixz, iyy, iyz, izz = (f(x) for x in inertial.inertia)
    Ic = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    Io = Rc @ Ic @ Rc.T + m * (c @ c * np.eye(3) - np.outer(c, c))
    mc = m * c
    return np.array([m, *mc, Io[0, 0], Io[0, 1], Io[0, 2], Io[1, 1], Io[1, 2], Io[2, 2]])


@dataclass(frozen=True)
class Quantity:
    """Polynomial numerators of a parameter-linear quantity over ``delta**power``.

    Attributes
    ----------
    terms : dict
        Parameter symbol -> nested list (vector or matrix) of ring elements.
    power : int
        Denominator power of ``delta`` (0 for serial chains).
    """

    terms: dict
    power: int = 0


class _Reducer:
    """Total derivatives along the loop-closure manifold (identity for serial chains)."""

    def __init__(self, kin: Kinematics):
        self.kin = kin
        ring = kin.ring
        self.ring = ring
        self.closed = bool(kin.dependent)
        ind, dep = kin.independent, kin.dependent
        if not self.closed:
            self.delta = ring.one
            self.S = None
            return
        red = ring.reduce
        Phi_a = [[red(ring.diff(f, q)) for q in ind] for f in kin.closure]
        Phi_p = [[red(ring.diff(f, q)) for q in dep] for f in kin.closure]
        d, adj = det_adj(ring, Phi_p)
        self.delta = red(d)
        if self.delta == 0:
            raise DerivationError("loop closure Jacobian w.r.t. the passive joints is identically singular")
        dep_rows = [[red(-x) for x in row] for row in mat_mul(adj, Phi_a)]
        rows = {}
        for i, q in enumerate(ind):
            rows[q] = [self.delta if k == i else ring.zero for k in range(len(ind))]
        for i, q in enumerate(dep):
            rows[q] = dep_rows[i]
        self.S = [rows[q] for q in kin.tree]  # n_tree x n, numerator of S
        self._Ndelta = [self._N(self.delta, k) for k in range(len(ind))]

    def _N(self, f, k):
        """delta * (total derivative of polynomial f along q_a[k])."""
        ring, kin = self.ring, self.kin
        acc = self.delta * ring.diff(f, kin.independent[k])
        for t, q in enumerate(kin.tree):
            if q in kin.dependent:
                acc = acc + ring.diff(f, q) * self.S[t][k]
        return ring.reduce(acc)

    def D(self, f, power: int, k: int):
        """Total derivative of ``f / delta**power`` along ``q_a[k]``.

        Returns the numerator over ``delta**new_power``: serial chains keep
        the power, closed chains raise it by 2.
        """
        ring = self.ring
        if not self.closed:
            return ring.reduce(ring.diff(f, self.kin.independent[k])), power
        num = self._N(f, k) * self.delta - power * f * self._Ndelta[k]
        return ring.reduce(num), power + 2

    def D_matrix(self, X, power: int, k: int):
        """Total derivative of every entry of ``X / delta**power`` along ``q_a[k]``: (matrix, new power); of a
        symmetric ``X`` (every M term: normal forms are unique) the upper triangle, mirrored."""
        n = len(X)
        sym = all(len(row) == n for row in X) and all(X[i][j] == X[j][i] for i in range(n) for j in range(i))
        out, new = [[None] * len(row) for row in X], power
        for i, row in enumerate(X):
            for j in range(i if sym else 0, len(row)):
                out[i][j], new = self.D(row[j], power, k)
                if sym:
                    out[j][i] = out[i][j]
        return out, new

    def congruence(self, A):
        """``S_num^T A S_num`` (tree matrix to independent coordinates)."""
        if not self.closed:
            return A
        return [[self.ring.reduce(x) for x in row] for row in mat_mul(mat_T(self.S), mat_mul(A, self.S))]

    def project(self, v):
        """``S_num^T v`` (tree force vector to independent coordinates)."""
        if not self.closed:
            return v
        n = len(self.kin.independent)
        return [self.ring.reduce(sum((self.S[t][k] * v[t] for t in range(len(v))), self.ring.zero))
                for k in range(n)]


def _body_mass_terms(ring: TrigRing, Jw, Jv):
    """Coefficient matrices of the 10 barycentric parameters in M_b."""
    n = len(Jw[0])
    red = ring.reduce
    out = {}

    def outer(a, b):
        return [[red(a[i] * b[j]) for j in range(n)] for i in range(n)]

    def dot_rows(A, B):
        return [[red(sum((A[r][i] * B[r][j] for r in range(3)), ring.zero)) for j in range(n)] for i in range(n)]

    out["m"] = dot_rows(Jv, Jv)
    for e, name in enumerate(("MX", "MY", "MZ")):
        # A_e = Jw^T (e x Jv),  M_e = A_e + A_e^T
        ex = [[ring.zero] * n for _ in range(3)]
        a1, a2 = (e + 1) % 3, (e + 2) % 3
        for k in range(n):
            ex[a1][k] = -Jv[a2][k]
            ex[a2][k] = Jv[a1][k]
        A = dot_rows(Jw, ex)
        out[name] = [[red(A[i][j] + A[j][i]) for j in range(n)] for i in range(n)]
    for name, (a, b) in zip(("XX", "XY", "XZ", "YY", "YZ", "ZZ"),
                            ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
        P = outer(Jw[a], Jw[b])
        if a != b:
            P = [[red(P[i][j] + P[j][i]) for j in range(n)] for i in range(n)]
        out[name] = P
    return out


@dataclass(frozen=True)
class Dynamics:
    r"""Exact dynamics of a device in its independent (joint) coordinates.

    ``M(q) qdd + C(q, qd) qd + F qd + G(q) = tau`` with every term linear in
    the parameters ``theta``.

    Attributes
    ----------
    device : Device
    kinematics : Kinematics
    q, qd : tuple of sympy.Symbol, shape (n,)
        Independent coordinates and their velocities.
    theta : tuple of sympy.Symbol
        Rigid-body (barycentric), reflected drive inertia (``Ia_j``) and viscous friction parameters.
    theta_nominal : dict
        Symbol -> nominal float value.
    delta : ring element
        Common denominator base (1 for serial chains).
    M, G, F : Quantity
        Inertia matrix (n x n), gravity vector (n), friction matrix (n x n).
    dM : tuple of Quantity
        ``dM[k] = dM/dq_k`` (total derivative), n x n each.
    J, x : Quantity or None
        Task Jacobian (n x n) and task coordinates (n), if declared.
    dJ : tuple of Quantity
        ``dJ[k] = dJ/dq_k`` (total derivative); empty without a task space.
    tree_M, tree_G : Quantity
        Inertia matrix and gravity of the kinematic tree in tree coordinates
        (the loop cut; identical to ``M``, ``G`` for serial chains).  Code
        generation projects them with a numeric ``S`` instead of printing the
        large reduced numerators.
    timings : dict
        Seconds per stage.
    """

    device: Device
    kinematics: Kinematics
    q: tuple
    qd: tuple
    theta: tuple
    theta_nominal: dict
    delta: object
    M: Quantity
    dM: tuple
    G: Quantity
    F: Quantity
    J: Quantity | None
    dJ: tuple
    x: Quantity | None
    tree_M: Quantity
    tree_G: Quantity
    timings: dict = field(default_factory=dict, compare=False)

    @property
    def ring(self) -> TrigRing:
        """The exact ring of the kinematics."""
        return self.kinematics.ring

    @property
    def n(self) -> int:
        """Degrees of freedom (independent coordinates)."""
        return len(self.q)

    @cached_property
    def joint(self) -> JointSpace:
        """Joint-space sympy matrices and numeric callables (:class:`~hapticgen.model.spaces.JointSpace`)."""
        return JointSpace(self)

    @cached_property
    def task(self) -> TaskSpaceDynamics | None:
        """Task-space dynamics (:class:`~hapticgen.model.spaces.TaskSpaceDynamics`), or None."""
        if self.J is None:
            return None
        return TaskSpaceDynamics(self)


def _tree_terms(device: Device, kin: Kinematics) -> tuple:
    """Per inertial parameter of every body, then per drive inertia (:mod:`.armature`): its tree M and G.

    Returns ``(theta, nominal, M_tree, G_tree)``; a parameter that enters neither is left out.
    """
    ring = kin.ring
    red = ring.reduce
    ntree = len(kin.tree)
    values = device.parameter_values()
    g = [ring.const(x) for x in device.gravity]
    theta, nominal = [], {}
    Mtree, Gtree = {}, {}
    for body in device.bodies:
        if body.inertial is None or body.name == device.root:
            continue
        syms = [sp.Symbol(f"{nm}_{body.name}", real=True) for nm in INERTIAL_NAMES]
        vals = barycentric_nominal(body.inertial, values)
        mass_terms = _body_mass_terms(ring, kin.Jw[body.name], kin.Jv[body.name])
        # potential U = -g . (m p + R mc): gradient per parameter
        pot = {"m": sum((-g[a] * kin.p[body.name][a] for a in range(3)), ring.zero)}
        for e, name in enumerate(("MX", "MY", "MZ")):
            pot[name] = sum((-g[a] * kin.R[body.name][a][e] for a in range(3)), ring.zero)
        for sym, val, name in zip(syms, vals, INERTIAL_NAMES):
            Mk = mass_terms[name]
            Gk = [red(ring.diff(pot[name], q)) for q in kin.tree] if name in pot else [ring.zero] * ntree
            if mat_is_zero(Mk) and all(x == 0 for x in Gk):
                continue  # this parameter does not enter the dynamics at all
            theta.append(sym)
            nominal[sym] = float(val)
            Mtree[sym], Gtree[sym] = Mk, Gk
    add_armature(device, kin, theta, nominal, Mtree, Gtree)
    return theta, nominal, Mtree, Gtree


def _task_jacobian(kin: Kinematics, reducer: _Reducer) -> tuple:
    """The task map ``x``, its Jacobian ``J = dx/dq`` (independent coordinates) and ``dJ/dq_k``, or Nones."""
    n = len(kin.independent)
    J = x = None
    dJ = []
    if kin.task is not None:
        x = Quantity({None: list(kin.task)}, 0)
        # J[i][k] = D_k x_i: the derivatives of the task row vector, one column per coordinate
        cols = [reducer.D_matrix([list(kin.task)], 0, k) for k in range(n)]
        pJ = cols[0][1] if cols else 0
        Jrows = [[cols[k][0][0][i] for k in range(n)] for i in range(len(kin.task))]
        J = Quantity({None: Jrows}, pJ)
        for k in range(n):
            rows, pdJ = reducer.D_matrix(Jrows, pJ, k)
            dJ.append(Quantity({None: rows}, pdJ))
    return x, J, dJ


def derive_dynamics(device: Device, progress: Callable[[str, float], None] | None = None,
                    limits: DerivationLimits | None = None) -> Dynamics:
    """Derive the exact dynamics of a loaded device (no cache: see :func:`hapticgen.pipeline.derive`).

    Parameters
    ----------
    device : Device
    progress : callable, optional
        ``progress(stage: str, seconds: float)`` called after each stage.
    limits : DerivationLimits, optional
        The mass matrix's terms are checked against them once the tree's inertia is derived (before ``dM/dq``):
        :class:`~hapticgen.errors.DerivationLimitError` above (default: no check).

    Returns
    -------
    Dynamics
    """
    timer = StageTimer(progress)
    tick, timings = timer.tick, timer.timings

    kin = derive_kinematics(device)
    tick("kinematics")
    ring = kin.ring
    ntree = len(kin.tree)
    theta, nominal, Mtree, Gtree = _tree_terms(device, kin)
    tick("tree inertia and gravity")
    if limits is not None:
        limits.check_terms(device, count_terms(list(Mtree.values())))

    reducer = _Reducer(kin)
    tick("loop closure")
    Mind = {k: reducer.congruence(v) for k, v in Mtree.items()}
    Gind = {k: reducer.project(v) for k, v in Gtree.items()}
    pM = 2 if reducer.closed else 0
    pG = 1 if reducer.closed else 0
    Ftree = {}
    for sym, (A, damping) in viscous_matrices(device).items():   # fv_<joint>, then a transmission's bm_<motor>
        E = [[ring.const(A[a, b]) if (a, b) in A else ring.zero for b in range(ntree)] for a in range(ntree)]
        theta.append(sym)
        nominal[sym] = damping
        Ftree[sym] = reducer.congruence(E)
    tick("reduced M")
    n = len(kin.independent)
    dM = []
    for k in range(n):
        terms, power = {}, pM
        for sym, Mk in Mind.items():
            terms[sym], power = reducer.D_matrix(Mk, pM, k)
        dM.append(Quantity(terms, power))
    tick("dM/dq")

    x, J, dJ = _task_jacobian(kin, reducer)
    tick("task Jacobian")

    return Dynamics(
        device=device,
        kinematics=kin,
        q=kin.independent,
        qd=tuple(sp.Symbol(f"{q.name}_d", real=True) for q in kin.independent),
        theta=tuple(theta),
        theta_nominal=nominal,
        delta=reducer.delta,
        M=Quantity(Mind, pM),
        dM=tuple(dM),
        G=Quantity(Gind, pG),
        F=Quantity(Ftree, pM),
        J=J,
        dJ=tuple(dJ),
        x=x,
        tree_M=Quantity(Mtree, 0),
        tree_G=Quantity(Gtree, 0),
        timings=timings,
    )
