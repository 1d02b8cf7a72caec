r"""The reflected rotor inertia of the drive trains (armature), one dynamic parameter per driven joint.

A joint ``j`` (tree coordinate ``t``) whose drive declares an inertia (``rotor_inertia`` with ``ratio``, or
``reflected_inertia``; :class:`~hapticgen.device.model.Drive`) gets the parameter ``Ia_j`` with the kinetic
energy

.. math::

    T_j = \tfrac12 I_{a,j} \dot q_t^2, \qquad I_{a,j} = N_j^2 I_{m,j},

i.e. the tree mass matrix ``M_tree`` gains ``Ia_j E_tt`` (``E_tt`` the unit matrix of entry ``(t, t)``), and
nothing else: it is constant, so it adds no Coriolis or gravity term.  It enters the pipeline as any
barycentric parameter does (the loop-closure congruence ``S^T M_tree S``, the regressor's column
``Y = qdd_r[t] e_t`` in the tree, the base-parameter regrouping with a link inertia about the same axis, the
bounds and the simulated plant).  The rotor is taken as turning about an axis fixed in the base: the
gyroscopic coupling of a rotor carried by a moving link is neglected (the standard reflected-inertia model,
as Pinocchio's ``armature``).

A coupled transmission (:class:`~hapticgen.device.transmission.Transmission`, ``theta_m = G q`` on some actuated
joints) adds one parameter ``Im_<motor>`` per motor with a declared rotor inertia, with the kinetic energy

.. math::

    T = \tfrac12 \dot q^T G^T \operatorname{diag}(I_m) G \dot q
      = \sum_k \tfrac12 I_{m,k} (g_k \dot q)^2,

``g_k`` row ``k`` of ``G``: the tree mass matrix gains the constant symmetric ``Im_k A_k``, ``A_k = g_k^T g_k``
(placed on the tree coordinates of the transmission's joints, off-diagonal entries included), and the
regressor's column is ``A_k qdd_r``.  A drive's ``Ia_j`` is the special case ``A = E_tt``; both are given by
:func:`inertia_matrices`.  A motor's viscous friction ``b_m,k`` (``transmission.damping``) is likewise the
parameter ``bm_<motor>`` with the tree friction-matrix coefficient ``A_k`` (the joint torque
``G^T diag(b_m) G qd``), beside the joints' ``fv_<joint>`` (``A = E_tt``): :func:`viscous_matrices`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import sympy as sp

from ..device.coupled import MOTOR_DAMPING_PREFIX, ROTOR_PREFIX
from ..device.drives import ARMATURE_PREFIX

if TYPE_CHECKING:
    from ..device.model import Device
    from .kinematics import Kinematics

__all__ = ["ARMATURE_PREFIX", "ROTOR_PREFIX", "MOTOR_DAMPING_PREFIX", "armature_symbol", "rotor_symbol",
           "motor_damping_symbol", "armature_joints", "inertia_matrices", "motor_matrices", "viscous_matrices",
           "apply_inertia", "add_armature"]


def armature_symbol(joint: str) -> sp.Symbol:
    """The reflected-inertia parameter ``Ia_<joint>`` of a joint's drive."""
    return sp.Symbol(f"{ARMATURE_PREFIX}_{joint}", real=True)


def armature_joints(device: Device) -> dict:
    """``Ia_<joint>`` symbol -> ``(tree coordinate index, exact reflected inertia)`` of every driven joint that
    declares an inertia, in tree order."""
    return {armature_symbol(j.name): (t, j.drive.inertia) for t, j in enumerate(device.movable_joints)
            if j.drive is not None and j.drive.inertia is not None}


def rotor_symbol(motor: str) -> sp.Symbol:
    """The rotor-inertia parameter ``Im_<motor>`` of a transmission's motor."""
    return sp.Symbol(f"{ROTOR_PREFIX}_{motor}", real=True)


def inertia_matrices(device: Device) -> dict:
    """Every constant drive-train inertia parameter -> ``(A, nominal)``: the sparse constant symmetric matrix
    ``A`` of its tree mass-matrix coefficient (``{(a, b): exact rational}`` over tree coordinates, no zeros) and
    its exact nominal value.

    The drives' ``Ia_<joint>`` first (``A = E_tt``, tree order), then the transmission's ``Im_<motor>`` (``A =
    g_k^T g_k``, motor order) when it declares ``rotor_inertia``.
    """
    out = {sym: ({(t, t): sp.Integer(1)}, inertia) for sym, (t, inertia) in armature_joints(device).items()}
    tr = device.transmission
    if tr is not None and tr.rotor_inertia is not None:
        for motor, A, inertia in zip(tr.motors, motor_matrices(device), tr.rotor_inertia):
            out[rotor_symbol(motor)] = (A, inertia)
    return out


def motor_matrices(device: Device) -> list:
    """Per motor ``k`` of the transmission: ``g_k^T g_k`` over tree coordinates (``{(a, b): exact}``, no zeros)."""
    tr = device.transmission
    if tr is None:
        return []
    tree = [j.name for j in device.movable_joints]
    cols = [tree.index(q) for q in tr.joints]
    return [{(cols[a], cols[b]): row[a] * row[b] for a in range(len(cols)) for b in range(len(cols))
             if row[a] * row[b] != 0} for row in tr.matrix]


def motor_damping_symbol(motor: str) -> sp.Symbol:
    """The motor-side viscous-friction parameter ``bm_<motor>`` of a transmission's motor."""
    return sp.Symbol(f"{MOTOR_DAMPING_PREFIX}_{motor}", real=True)


def viscous_matrices(device: Device) -> dict:
    """Every viscous-friction parameter -> ``(A, nominal)``: its constant tree friction-matrix coefficient (as
    :func:`inertia_matrices`) and nominal value [N m s/rad].

    Each movable joint's ``fv_<joint>`` first (``A = E_tt``, tree order; nominal the joint's ``damping``, a
    drive's ``N^2 b_m`` included), then the transmission's ``bm_<motor>`` (``A = g_k^T g_k``: the joint torque
    ``G^T diag(b_m) G qd``) when it declares ``damping``.
    """
    out = {sp.Symbol(f"fv_{j.name}", real=True): ({(t, t): sp.Integer(1)}, float(j.damping))
           for t, j in enumerate(device.movable_joints)}
    tr = device.transmission
    if tr is not None and tr.damping is not None:
        for motor, A, b in zip(tr.motors, motor_matrices(device), tr.damping):
            out[motor_damping_symbol(motor)] = (A, float(b))
    return out


def apply_inertia(A: dict, acc: list, zero: object) -> list:
    """``A acc`` for a sparse constant matrix ``A`` (:func:`inertia_matrices`), shape (n_tree,)."""
    out = [zero] * len(acc)
    for (a, b), g in A.items():
        out[a] = out[a] + g * acc[b]
    return out


def add_armature(device: Device, kin: Kinematics, theta: list, nominal: dict, Mtree: dict, Gtree: dict) -> None:
    """Append the drive-train inertia parameters (:func:`inertia_matrices`) to the tree terms of
    :func:`~hapticgen.model.dynamics.derive_dynamics`.

    Parameters
    ----------
    device : Device
    kin : Kinematics
    theta : list of sympy.Symbol
        The parameters (appended to).
    nominal : dict
        Symbol -> nominal float (``float(N**2 I_m)``).
    Mtree, Gtree : dict
        Symbol -> tree mass matrix (``n_tree x n_tree``, ring elements) and gravity vector (zeros).
    """
    ring = kin.ring
    ntree = len(kin.tree)
    for sym, (A, inertia) in inertia_matrices(device).items():
        theta.append(sym)
        nominal[sym] = float(inertia)
        Mtree[sym] = [[ring.const(A[a, b]) if (a, b) in A else ring.zero for b in range(ntree)]
                      for a in range(ntree)]
        Gtree[sym] = [ring.zero] * ntree
