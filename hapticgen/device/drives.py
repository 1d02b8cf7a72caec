r"""Drive trains of the device format: a joint's ``drive:`` (or an entry of the top-level ``drives:``).

A drive is a motor (rotor inertia ``I_m``) behind a transmission of ratio ``N``, ``theta_m = N q``:

.. math::

    T_{rotor} = \tfrac12 N^2 I_m \dot q^2, \qquad
    \tau_{friction} = N^2 b_m \dot q + |N| f_m \operatorname{sign} \dot q, \qquad
    \tau_{max} = |N| k_t i_{max},

so the reflected inertia ``N^2 I_m`` (or a declared ``reflected_inertia``) is added to the joint's diagonal of
the tree mass matrix as a parameter of its own (``Ia_<joint>``, :mod:`hapticgen.model.dynamics`), the motor's
friction to the joint's ``damping`` and ``friction`` here, and ``|N| k_t i_max`` becomes the joint's default
``tau_max`` (:mod:`hapticgen.control.options`).  The rotor is taken as turning about an axis fixed in the base
(the standard reflected-inertia model): the gyroscopic coupling of a rotor carried by a moving link is neglected.

:func:`read_drive` reads one ``drive:`` mapping (:data:`~hapticgen.device.schema.DRIVE`), :func:`merge_drives`
attaches the top-level ``drives:`` to the joints, :func:`fold_drives` and :func:`drive_problems` are the checks
:func:`~hapticgen.device.assemble.assemble` runs.
"""

from __future__ import annotations

from dataclasses import replace

import sympy as sp

from .model import Joint
from .schema import DRIVE, check_mapping, shown, suggest
from .transmission import Drive
from .values import exact, real

#: The prefix of a drive's reflected-inertia parameter, ``Ia_<joint>`` (``hapticgen.model.dynamics``).
ARMATURE_PREFIX = "Ia"


def _exact_number(spec: dict, key: str, where: str, symbols: dict, problems: list,
                  default: object = None) -> sp.Expr | None:
    """``spec[key]`` as an exact rational (no parameters), or ``default`` when absent or after a problem."""
    if key not in spec:
        return default
    before = len(problems)
    value = exact(spec[key], symbols, f"{where}.{key}", problems)
    if len(problems) > before:
        return default
    if value.free_symbols:
        problems.append(f"{where}.{key}: expected a number (parameters cannot be used here), found "
                        f"{shown(spec[key])}")
        return default
    if not value.is_Rational:      # pi/2, sqrt(2): a rational of the double, as the other numbers of the derivation
        value = sp.Rational(float(value))
    return value


def _positive(spec: dict, key: str, where: str, problems: list) -> float | None:
    """``spec[key]`` as a positive float, or None when absent or after a problem (reported)."""
    if key not in spec:
        return None
    before = len(problems)
    value = real(spec[key], f"{where}.{key}", problems)
    if len(problems) > before:
        return None
    if not value > 0:
        problems.append(f"{where}.{key}: expected a positive number, found {shown(spec[key])}")
        return None
    return value


def _nonnegative(spec: dict, key: str, where: str, problems: list) -> float:
    """``spec[key]`` as a non-negative float (0 when absent or after a problem)."""
    if key not in spec:
        return 0.0
    before = len(problems)
    value = real(spec[key], f"{where}.{key}", problems)
    if len(problems) == before and value < 0:
        problems.append(f"{where}.{key}: expected a non-negative number, found {shown(spec[key])}")
    return value if len(problems) == before else 0.0


def read_drive(spec: object, where: str, symbols: dict, problems: list) -> Drive | None:
    """One ``drive:`` mapping as a :class:`~hapticgen.device.model.Drive`, or None (absent or unreadable).

    Parameters
    ----------
    spec : object
        The value of the ``drive:`` key (a mapping with keys :data:`~hapticgen.device.schema.DRIVE`).
    where : str
        The key path for messages, naming the joint (``joint 'q1'.drive``, ``dh[0] (joint 'q1').drive``).
    symbols : dict
        The declared parameters (:class:`~hapticgen.device.values.Symbols`): named in the message of a value
        that uses one (a drive's values are numbers).
    problems : list of str
        Problems are appended here.

    Returns
    -------
    Drive or None
        ``inertia`` is ``ratio**2 * rotor_inertia`` (exact) or the declared ``reflected_inertia``.
    """
    if spec is None or not check_mapping(spec, DRIVE, where, problems):
        return None
    before = len(problems)
    ratio = _exact_number(spec, "ratio", where, symbols, problems, sp.Integer(1))
    if ratio == 0:
        problems.append(f"{where}.ratio: expected a non-zero transmission ratio (theta_m = ratio q), found "
                        f"{shown(spec['ratio'])}")
    rotor = _exact_number(spec, "rotor_inertia", where, symbols, problems)
    reflected = _exact_number(spec, "reflected_inertia", where, symbols, problems)
    for key, value in (("rotor_inertia", rotor), ("reflected_inertia", reflected)):
        if value is not None and value < 0:
            problems.append(f"{where}.{key}: expected a non-negative inertia, found {shown(spec[key])}")
    if rotor is not None and reflected is not None:
        problems.append(f"{where}: give either 'rotor_inertia' (with 'ratio': the reflected inertia is ratio^2 "
                        "rotor_inertia) or 'reflected_inertia', not both")
    damping = _nonnegative(spec, "damping", where, problems)
    friction = _nonnegative(spec, "friction", where, problems)
    kt = _positive(spec, "torque_constant", where, problems)
    imax = _positive(spec, "current_max", where, problems)
    for key, other in (("torque_constant", "current_max"), ("current_max", "torque_constant")):
        if key in spec and other not in spec:
            problems.append(f"{where}: '{key}' given without '{other}' (the torque limit is |ratio| torque_constant "
                            "current_max)")
    if len(problems) > before:
        return None
    inertia = ratio**2 * rotor if rotor is not None else reflected
    return Drive(inertia=inertia, ratio=ratio, rotor_inertia=rotor, damping=damping, friction=friction,
                 torque_constant=kt, current_max=imax)


def merge_drives(value: object, joints: list, symbols: dict, problems: list) -> list:
    """The joints with the top-level ``drives:`` (joint name -> ``drive:`` mapping) attached.

    Reported: a name that is no joint (with the closest one), and a joint that also has a ``drive:`` key.
    """
    if not isinstance(value, dict):
        return joints          # None: no drives; anything else is reported by the top-level check
    names = [j.name for j in joints]
    found = {}
    for name, spec in value.items():
        if name not in names:
            problems.append(f"drives: unknown joint {shown(name, 60)}{suggest(name, names)} (joints: "
                            f"{', '.join(names) or 'none'})")
            continue
        drive = read_drive(spec, f"drives.{name}", symbols, problems)
        if drive is not None:
            found[name] = drive
    out = []
    for j in joints:
        if j.name in found:
            if j.drive is not None:
                problems.append(f"drives.{j.name}: joint '{j.name}' already has a 'drive:' key (give its drive once)")
            else:
                j = replace(j, drive=found[j.name])
        out.append(j)
    return out


def fold_drives(joints: list, problems: list) -> list:
    """The joints with each drive's motor friction added to the joint's: ``damping += N^2 b_m``, ``friction +=
    |N| f_m``.

    Reported: a drive on a fixed joint, and a drive on a mimic joint (declare it on the joint it mimics).
    """
    out = []
    for j in joints:
        d = j.drive
        if d is not None and (j.type == "fixed" or j.mimic is not None):
            why = ("a fixed joint has no coordinate to drive" if j.type == "fixed" else
                   f"a mimic joint moves with '{j.mimic.joint}'; declare the drive there")
            problems.append(f"joint '{j.name}' drive: {why}")
            j = replace(j, drive=None)
        elif d is not None and (d.damping or d.friction):
            n = float(d.ratio)
            j = replace(j, damping=j.damping + n * n * d.damping, friction=j.friction + abs(n) * d.friction)
        out.append(j)
    return out


def drive_problems(joints: list, independent: tuple, parameter_names: list) -> list:
    """Problems of the drives in the assembled tree: a torque limit on a passive joint, and a declared parameter
    named after a drive's inertia parameter ``Ia_<joint>`` (or its regrouped ``Ia_<joint>R``)."""
    problems = []
    for j in joints:
        if j.drive is None:
            continue
        if j.drive.tau_max is not None and j.name not in independent:
            problems.append(f"joint '{j.name}' drive: torque_constant and current_max set a torque limit, but "
                            f"'{j.name}' is a passive joint (not actuated: {', '.join(independent)})")
        if j.drive.inertia is not None:
            for name in (f"{ARMATURE_PREFIX}_{j.name}", f"{ARMATURE_PREFIX}_{j.name}R"):
                if name in parameter_names:
                    problems.append(f"parameters.{name}: reserved name: the derivation's symbol '{name}' is the "
                                    f"reflected drive inertia of joint '{j.name}'; rename the parameter")
    return problems


def joint_drive(spec: dict, where: str, joint: str, symbols: dict, problems: list) -> Drive | None:
    """The ``drive:`` of a ``joints:`` entry or DH row (``where`` names the entry, ``joint`` the joint); None
    without one (an empty ``drive:`` is none)."""
    value = spec.get("drive")
    if not isinstance(value, dict):
        return None      # absent, empty, or not a mapping (reported by the schema check of the entry)
    at = f"{where}.drive" if f"'{joint}'" in where else f"{where} (joint '{joint}').drive"
    return read_drive(value, at, symbols, problems)


__all__ = ["read_drive", "merge_drives", "fold_drives", "drive_problems", "joint_drive", "ARMATURE_PREFIX", "Joint"]
