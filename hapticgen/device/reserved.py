"""The symbol names the derivation creates for a device, which its declared parameters must not use.

The derivation names its symbols after the device's joints, links and task axes: the joint coordinate
``q2`` and its velocity ``q2_d``, the trigonometric ring's ``s_q2`` and ``c_q2`` (sin and cos of a
revolute joint), the link's barycentric parameters ``m_link2``, ``MX_link2``, ..., the friction
``fv_q2``... and compares symbols by name.  A declared parameter of the same name *is* that symbol
(``parameters: {s_q2: 0.25}`` used as a length puts sin q2 into x(q), and substituting the parameter's
nominal value replaces the coordinate too), so :func:`symbol_names` lists every name the derivation
creates, with what it stands for, and :func:`reserved_name_problems` reports the parameters that use one
(and names the derivation would create twice, e.g. a joint named ``s_q2`` beside a revolute ``q2``).

The device stage comes before the model, so the naming rules are declared here; ``tests/test_hostile_names.py``
checks them against the names a derivation and its parameterizations really create (the ring's
``sin``/``cos`` maps, ``Dynamics.theta`` and ``qd``, the parameterization's columns), so they cannot drift.
"""

from __future__ import annotations

import re

#: The barycentric parameters of a link, named ``<name>_<link>`` (``hapticgen.model.dynamics.INERTIAL_NAMES``).
INERTIAL_NAMES = ("m", "MX", "MY", "MZ", "XX", "XY", "XZ", "YY", "YZ", "ZZ")
_INERTIAL_DOC = ("the mass", "the first moment MX", "the first moment MY", "the first moment MZ",
                 "the inertia XX", "the inertia XY", "the inertia XZ", "the inertia YY", "the inertia YZ",
                 "the inertia ZZ")
#: The trigonometric ring's generators of a revolute joint ``<prefix>_<joint>`` (``hapticgen.model.symbolic``).
RING = {"s": "the sine", "c": "the cosine"}
#: Symbols of a movable joint ``<joint><suffix>``: its velocity (the dynamics) and the regressor's reference
#: velocity and acceleration (``hapticgen.identification.regressor``).
JOINT_SUFFIXES = {"_d": "the velocity", "_dr": "the reference velocity", "_ddr": "the reference acceleration"}
#: Joint friction columns ``<prefix>_<joint>`` (``hapticgen.identification.columns``).
JOINT_COLUMNS = {"fv": "the viscous friction", "fc": "the Coulomb friction"}
#: Per task axis (a joint's name for a joint-space device) ``<prefix>_<axis>``: the hand model's and the lumped
#: model's columns (``hapticgen.identification.columns``).
AXIS_COLUMNS = {"MH": "the hand mass", "BH": "the hand damping", "KH": "the hand stiffness",
                "fh": "the exogenous hand force", "M": "the lumped mass", "B": "the lumped damping"}
#: A regrouped base parameter is its column's name with this suffix (``hapticgen.identification.bounds``).
REGROUPED = "R"
#: Names of the generated functions' inputs whatever the device (``hapticgen.model.expressions``): the
#: velocities ``qd0``, ``qdr0``, ``qddr0``... and ``1/det Phi_p``; every internal helper symbol (the
#: printer's, the control law's, the codegen's) starts with ``_``.
GENERIC = ((re.compile(r"(qd|qdr|qddr)\d+"), "a velocity input of the generated functions"),
           (re.compile(r"inv_delta"), "1/det(Phi_p) of the generated closed-chain functions"),
           (re.compile(r"_.*"), "an internal one (every name starting with '_' is)"))


def symbol_names(bodies: list, joints: list, axes: list) -> dict:
    """Every symbol name the derivation creates for a device, with what it stands for.

    Parameters
    ----------
    bodies : list of Body
    joints : list of Joint
    axes : list of str
        The task axes' names (``x``, ``y``, ``z``), or the independent joints' names of a joint-space device.

    Returns
    -------
    dict
        Name -> list of descriptions (more than one: the derivation would create the name twice).
    """
    out: dict = {}

    def add(name: str, what: str) -> None:
        out.setdefault(name, []).append(what)

    def column(name: str, what: str) -> None:
        add(name, what)
        add(name + REGROUPED, f"the regrouped base parameter of {what}")

    for j in joints:
        if not j.movable:
            continue
        add(j.name, f"the coordinate of joint '{j.name}'")
        for suffix, what in JOINT_SUFFIXES.items():
            add(j.name + suffix, f"{what} of joint '{j.name}'")
        if j.type == "revolute":
            for ring_prefix, what in RING.items():
                add(f"{ring_prefix}_{j.name}", f"{what} of joint '{j.name}' in the trigonometric ring")
        for col, what in JOINT_COLUMNS.items():
            column(f"{col}_{j.name}", f"{what} of joint '{j.name}'")
    for b in bodies:
        for nm, what in zip(INERTIAL_NAMES, _INERTIAL_DOC):
            column(f"{nm}_{b.name}", f"{what} of link '{b.name}'")
    for a in axes:
        for col, what in AXIS_COLUMNS.items():
            column(f"{col}_{a}", f"{what} along '{a}'")
    return out


def generic_meaning(name: str) -> str | None:
    """What a device-independent internal name (:data:`GENERIC`) stands for, or ``None``."""
    return next((what for pattern, what in GENERIC if pattern.fullmatch(name)), None)


def reserved_name_problems(parameter_names: list, bodies: list, joints: list, axes: list) -> list:
    """The declared parameters whose names the derivation uses, and the names it would create twice.

    Parameters
    ----------
    parameter_names : list of str
        The ``parameters:`` names.
    bodies, joints, axes
        As for :func:`symbol_names`.

    Returns
    -------
    list of str
        One problem per parameter (``parameters.s_q2: ...``) or name created twice.
    """
    names = symbol_names(bodies, joints, axes)
    problems = []
    for p in parameter_names:
        what = names[p][0] if p in names else generic_meaning(p)
        if what is not None:
            problems.append(f"parameters.{p}: reserved name: the derivation's symbol '{p}' is {what}; rename the "
                            f"parameter")
    for name, whats in names.items():
        if len(whats) > 1:
            problems.append(f"the derivation would name two symbols '{name}': {' and '.join(whats)}; rename the "
                            f"joint or link")
    return problems


__all__ = ["symbol_names", "reserved_name_problems", "generic_meaning", "INERTIAL_NAMES", "RING",
           "JOINT_SUFFIXES", "JOINT_COLUMNS", "AXIS_COLUMNS", "REGROUPED", "GENERIC"]
