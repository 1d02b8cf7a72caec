"""Identification stage 1: the physical parameters (regressor columns) of a model, with nominal values and bounds.

Rigid-body parameters per body in :data:`COLUMN_ORDER` (barycentric: mass, first moments, inertia about
the link frame), the drives' reflected inertias ``Ia_<joint>`` and a transmission's rotor inertias ``Im_<motor>``
(kind ``rigid``: an inertia like the links'),
joint viscous and Coulomb friction, the hand's ``M_H``, ``F_dH``, ``K_H`` and the
exogenous force ``f_h*`` per task axis, or the lumped model's per-axis ``M``, ``B``, ``f_h*``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from ..model.armature import inertia_matrices, viscous_matrices
from ..model.workspace import workspace_samples

if TYPE_CHECKING:
    from ..model.dynamics import Dynamics

#: Order in which a body's parameters are offered as base columns.
COLUMN_ORDER = ("ZZ", "YZ", "XZ", "YY", "XY", "XX", "MZ", "MY", "MX", "m")


#: Default bounds of the hand model and the exogenous force (per task axis).  The hand-mass bound
#: is the largest hand mass the admittance loop is designed for (see ``hand_mass_max`` of
#: :func:`parameterize`): the hand's inertial force reaches the VE through the force sensor, and the
#: loop gain ``M_hat M_H / ((M + M_H) m_tool)`` must stay below 1, so a mass estimate allowed to
#: grow without bound destabilizes contact (SPEC section 6).
HAND_BOUNDS = {"MH": (0.0, 0.2), "BH": (0.0, 20.0), "KH": (0.0, 1000.0), "fh": (-40.0, 40.0)}


#: Default Gamma of the lumped model (paper, Table 1): M, B, f_h*.
LUMPED_GAMMA = (200.0, 1400.0, 4000.0)


#: Parameter models: the device's base parameters with friction and the hand ("full"), per-axis mass,
#: damping and exogenous force ("lumped", the paper's Fig. 7), and the device alone ("device").
MODELS = ("full", "lumped", "device")

#: Kinds of the hand model's columns (the exogenous force f_h* belongs to the hand model).
HAND_KINDS = ("hand_mass", "hand_damping", "hand_stiffness", "exogenous")


@dataclass(frozen=True)
class Column:
    """One physical parameter (regressor column) of the full model.

    Attributes
    ----------
    symbol : sympy.Symbol
    kind : str
        ``rigid``, ``viscous``, ``coulomb``, ``hand_mass``, ``hand_damping``,
        ``hand_stiffness``, ``exogenous`` or ``lumped_mass``/``lumped_damping``.
    nominal, lower, upper : float
    axis : int
        Task axis (hand and lumped columns), joint index (friction), -1 otherwise.
    """

    symbol: sp.Symbol
    kind: str
    nominal: float
    lower: float
    upper: float
    axis: int = -1



def physical_columns(dyn: Dynamics, space: str, model: str, hand: bool, friction: bool, coulomb: bool,
                     uncertainty: float, hand_mass_max: float) -> list:
    """The physical columns of a model, in column order (see :func:`~hapticgen.identification.parameterize`).

    Returns
    -------
    list of Column
    """
    dev = dyn.device
    axis_names = ["xyz"[a] for a in dev.task.axes] if dev.task is not None else [q.name for q in dyn.q]
    if model == "lumped":
        return lumped_columns(dyn, space, axis_names, hand_mass_max)
    cols = rigid_columns(dyn, uncertainty) + armature_columns(dyn, uncertainty)
    if friction:
        cols += viscous_columns(dyn)
    if coulomb:
        cols += coulomb_columns(dyn)
    if hand:
        cols += hand_columns(dyn, axis_names, hand_mass_max)
    return cols


def lumped_columns(dyn: Dynamics, space: str, axis_names: list, hand_mass_max: float) -> list:
    """Per axis ``a``: ``M_a``, ``B_a``, ``fh_a`` with bounds from the model's own workspace range of ``M_aa``.

    ``M_a`` is bounded by ``[0.8 m1_a, m2_a + hand_mass_max]`` (SPEC section 6); ``B_a`` by ``[0, 2 B + 10]``.
    """
    dev, n = dyn.device, dyn.n
    f = dyn.joint.numeric()
    tn = dyn.task.numeric() if (dyn.J is not None and space == "task") else None
    qs = workspace_samples(dyn, f, np.random.default_rng(0), 200)
    diag = np.array([np.diag(tn.M(q) if tn is not None else f.M(q)) for q in qs])
    fdiag = np.array([np.diag(tn.F(q) if tn is not None else f.F(q)) for q in qs])
    hand_m = np.array(dev.hand.mass) if (dev.hand is not None) else np.zeros(n)
    hand_b = np.array(dev.hand.damping) if (dev.hand is not None) else np.zeros(n)
    cols = []
    for a in range(n):
        lo, hi, mid = diag[:, a].min(), diag[:, a].max(), np.median(diag[:, a])
        name = axis_names[a]
        cols.append(Column(sp.Symbol(f"M_{name}", real=True), "lumped_mass", float(mid + hand_m[a]),
                           float(0.8 * lo), float(hi + hand_mass_max), a))
        b = float(np.median(fdiag[:, a]) + hand_b[a])
        cols.append(Column(sp.Symbol(f"B_{name}", real=True), "lumped_damping", b, 0.0, float(2 * b + 10.0), a))
        cols.append(Column(sp.Symbol(f"fh_{name}", real=True), "exogenous", 0.0, *HAND_BOUNDS["fh"], a))
    return cols


def rigid_columns(dyn: Dynamics, uncertainty: float) -> list:
    """Rigid-body parameters per body in :data:`COLUMN_ORDER`, bounds ``nominal +- uncertainty * scale``.

    The scale of a parameter is the larger of its own magnitude and the largest of its group in the
    body (mass; first moments; inertia), so that a parameter that is nominally zero still has a range.
    """
    by_body: dict = {}
    armature, viscous = inertia_matrices(dyn.device), viscous_matrices(dyn.device)
    for s in dyn.theta:
        if s in viscous or s in armature:
            continue
        kind, body = s.name.split("_", 1)
        by_body.setdefault(body, {})[kind] = s
    groups = {"m": ("m",), "first": ("MX", "MY", "MZ"), "inertia": ("XX", "XY", "XZ", "YY", "YZ", "ZZ")}
    cols = []
    for body in [b.name for b in dyn.device.bodies]:
        params = by_body.get(body, {})
        ref = {}
        for g, names in groups.items():
            vals = [abs(dyn.theta_nominal[params[nm]]) for nm in names if nm in params]
            ref[g] = max(vals) if vals else 0.0
        for kind in COLUMN_ORDER:
            if kind not in params:
                continue
            s = params[kind]
            nom = dyn.theta_nominal[s]
            g = next(k for k, v in groups.items() if kind in v)
            half = max(uncertainty * abs(nom), uncertainty * ref[g], 1e-9)
            lo, hi = nom - half, nom + half
            if kind == "m":
                lo = max(lo, 0.0)
            cols.append(Column(s, "rigid", nom, lo, hi))
    return cols


def armature_columns(dyn: Dynamics, uncertainty: float) -> list:
    """The drives' reflected inertias ``Ia_<joint>`` and a transmission's rotor inertias ``Im_<motor>``
    (:mod:`hapticgen.model.armature`), after the bodies' columns.

    Kind ``rigid`` (an inertia: it enters ``M`` only, and is adapted, bounded and regrouped as the links' are;
    the first joint's regroups with the first link's inertia about the same axis).  Bounds ``nominal +-
    uncertainty * nominal``, not below 0 (``[0, 1e-9]`` if nominally 0).
    """
    cols = []
    for s in inertia_matrices(dyn.device):
        if s in dyn.theta_nominal:
            nom = dyn.theta_nominal[s]
            half = max(uncertainty * abs(nom), 1e-9)
            cols.append(Column(s, "rigid", nom, max(nom - half, 0.0), nom + half))
    return cols


def viscous_columns(dyn: Dynamics) -> list:
    """Joint viscous friction ``fv_<joint>`` (axis: its tree index) and a transmission's motor-side ``bm_<motor>``
    (axis -1: its tree matrix is ``g_k^T g_k``, :func:`~hapticgen.model.armature.viscous_matrices`), bounded by
    ``[0.5, 2] x nominal`` (``[0, 0.01]`` if nominally 0)."""
    cols = []
    for s, (A, _) in viscous_matrices(dyn.device).items():
        if s in dyn.theta_nominal:
            nom = dyn.theta_nominal[s]
            axis = next(iter(A))[0] if s.name.startswith("fv_") else -1
            cols.append(Column(s, "viscous", nom, 0.5 * nom if nom > 0 else 0.0, 2 * nom if nom > 0 else 0.01, axis))
    return cols


def coulomb_columns(dyn: Dynamics) -> list:
    """Joint Coulomb friction ``fc_<joint>`` (regressor entry ``sign(qd_j)``; serial chains only)."""
    if dyn.kinematics.dependent:
        raise ValueError("Coulomb friction columns are supported for serial chains only")
    return [Column(sp.Symbol(f"fc_{j.name}", real=True), "coulomb", float(j.friction), 0.0,
                   max(2 * float(j.friction), 0.01), k) for k, j in enumerate(dyn.device.movable_joints)]


def hand_columns(dyn: Dynamics, axis_names: list, hand_mass_max: float) -> list:
    """The hand's ``MH``, ``BH``, ``KH`` per axis, then ``fh`` per axis (bounds :data:`HAND_BOUNDS`)."""
    h = dyn.device.hand
    cols = []
    for a in range(dyn.n):
        name = axis_names[a]
        for key, kind, nom in (("MH", "hand_mass", h.mass[a] if h else 0.0),
                               ("BH", "hand_damping", h.damping[a] if h else 0.0),
                               ("KH", "hand_stiffness", h.stiffness[a] if h else 0.0)):
            lo_b, hi_b = HAND_BOUNDS[key]
            if key == "MH":
                hi_b = hand_mass_max
            cols.append(Column(sp.Symbol(f"{key}_{name}", real=True), kind, float(nom), lo_b, hi_b, a))
    for a in range(dyn.n):
        cols.append(Column(sp.Symbol(f"fh_{axis_names[a]}", real=True), "exogenous", 0.0, *HAND_BOUNDS["fh"], a))
    return cols
