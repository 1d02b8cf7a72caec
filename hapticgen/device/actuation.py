"""Actuation separate from coordinates: the motors of a closed chain whose derivation uses other coordinates.

A device file normally lists its actuated joints under ``actuated:``, and they are the derivation's
independent coordinates.  A closed chain may instead declare ``coordinates:`` (the independent
coordinates: for a delta, the platform position on three virtual prismatic joints, which keeps the
derivation small) beside ``actuated:`` (the motors: the hips).  The generated step then reads the
motors' angles and velocities and outputs the motors' torques, by virtual work through
``J_a = d q_a / d q`` (the motors' rows of the loop-closure map ``S``):

    q_dot = J_a^-1 q_dot_a,        tau_a = J_a^-T tau,

where ``tau`` is the law's torque on the coordinates (:mod:`hapticgen.model.motors` evaluates the map).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .schema import suggest

if TYPE_CHECKING:
    from .transmission import Transmission


def motor_problems(motors: tuple, joints: list, independent: tuple, has_loops: bool,
                   transmission: Transmission | None) -> list:
    """What is wrong with the declared motors (``actuated:`` beside ``coordinates:``).

    Parameters
    ----------
    motors : tuple of str
        The ``actuated:`` names, as read.
    joints : list of Joint
        The device's joints in tree order.
    independent : tuple of str
        The ``coordinates:`` names (already checked).
    has_loops : bool
    transmission : Transmission or None

    Returns
    -------
    list of str
        One message per problem, each naming the key and the joint.
    """
    out = []
    movable = [j.name for j in joints if j.movable]
    mimics = {j.name for j in joints if j.mimic is not None}
    if not has_loops:
        out.append("coordinates: only a closed chain (with loops:) can use coordinates other than its actuated "
                   "joints; a serial chain's coordinates are its joints")
    if transmission is not None:
        out.append("coordinates: a coupled transmission together with coordinates other than the actuated joints "
                   "is not supported")
    for q in sorted({q for q in motors if motors.count(q) > 1}):
        out.append(f"actuated: joint '{q}' is listed {motors.count(q)} times (each actuated joint once)")
    for q in dict.fromkeys(motors):
        if q in mimics:
            out.append(f"actuated: '{q}' is a mimic joint: it cannot be actuated")
        elif q not in movable:
            out.append(f"actuated: '{q}' is not a movable joint{suggest(q, movable)} "
                       f"(movable joints: {', '.join(movable)})")
    if len(set(motors)) != len(independent):
        out.append(f"actuated: {len(set(motors))} actuated joint(s) for {len(independent)} coordinate(s) "
                   f"({', '.join(independent)}); the motors must determine the coordinates")
    return out


def motors_or_none(motors: tuple, independent: tuple) -> tuple:
    """The motors to record: empty where they are the coordinates themselves (nothing to map)."""
    return () if tuple(motors) == tuple(independent) else tuple(dict.fromkeys(motors))


def names_or_none(v: object) -> tuple | None:
    """A list of names as a tuple; None if it is not one (the top-level schema check reports it)."""
    return tuple(v) if isinstance(v, list) and all(isinstance(q, str) for q in v) else None
