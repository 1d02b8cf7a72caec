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
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import sympy as sp

from ..device.drives import ARMATURE_PREFIX

if TYPE_CHECKING:
    from ..device.model import Device
    from .kinematics import Kinematics

__all__ = ["ARMATURE_PREFIX", "armature_symbol", "armature_joints", "add_armature"]


def armature_symbol(joint: str) -> sp.Symbol:
    """The reflected-inertia parameter ``Ia_<joint>`` of a joint's drive."""
    return sp.Symbol(f"{ARMATURE_PREFIX}_{joint}", real=True)


def armature_joints(device: Device) -> dict:
    """``Ia_<joint>`` symbol -> ``(tree coordinate index, exact reflected inertia)`` of every driven joint that
    declares an inertia, in tree order."""
    return {armature_symbol(j.name): (t, j.drive.inertia) for t, j in enumerate(device.movable_joints)
            if j.drive is not None and j.drive.inertia is not None}


def add_armature(device: Device, kin: Kinematics, theta: list, nominal: dict, Mtree: dict, Gtree: dict) -> None:
    """Append the armature parameters to the tree terms of :func:`~hapticgen.model.dynamics.derive_dynamics`.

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
    for sym, (t, inertia) in armature_joints(device).items():
        theta.append(sym)
        nominal[sym] = float(inertia)
        Mtree[sym] = [[ring.one if (a == t and b == t) else ring.zero for b in range(ntree)] for a in range(ntree)]
        Gtree[sym] = [ring.zero] * ntree
