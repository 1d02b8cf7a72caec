"""Where a scenario's wall is and where its run starts: the wall's frame, the contact configuration, the approach.

The wall is a half-space of the task coordinates, contact where ``wall_normal . x > wall_offset`` (the
controller's params); by default its normal is the first task axis (+x) on a device with any number of
task axes.  These helpers place it through a given contact configuration, start the run before it, and give
the frame the force profiles of :mod:`hapticgen.sim.experiments` are turned into; :func:`set_params` sets the
fields of a params struct (the wall's among them).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import ctypes

    from numpy.typing import ArrayLike


#: Distance [m] between the start and the wall along its normal.
APPROACH = 0.02


def approach_start(c: ctypes.CDLL, q_contact: ArrayLike, distance: float = APPROACH) -> tuple:
    """``(q_start, x_contact)``: the configuration ``distance`` before ``x(q_contact)`` along the wall normal.

    Newton's method on the compiled kinematics from ``q_contact`` (minimum-norm steps when there are more
    joints than task axes); ValueError if ``q_contact`` is outside the assembly or the start is not reached.
    """
    q = np.array([float(v) for v in q_contact])
    rc, x_contact, _ = c.kinematics(q)
    if rc:
        raise ValueError(f"q_contact = {q.tolist()}: outside the device's assembly (kinematics returned {rc})")
    target = x_contact - distance * np.asarray(c.get(c.params, "wall_normal"), dtype=float)
    for _ in range(50):
        rc, x, J = c.kinematics(q)
        if rc:
            break
        r = x - target
        if np.max(np.abs(r)) < 1e-12:
            return q, x_contact
        q = q - np.linalg.lstsq(J, r, rcond=None)[0]
    raise ValueError(f"no configuration {distance} m before q_contact = {list(q_contact)} along the wall normal")


def set_params(params: ctypes.Structure, values: dict) -> None:
    """Set fields of a params struct in place; lists, tuples and arrays are accepted for array fields."""
    for k, v in values.items():
        if not hasattr(params, k):
            raise ValueError(f"unknown controller parameter {k!r}")
        current = getattr(params, k)
        if isinstance(v, (list, tuple, np.ndarray)) and hasattr(current, "_length_"):   # an array field
            v = type(current)(*v)
        setattr(params, k, v)


def normal_frame(normal: ArrayLike) -> np.ndarray:
    """An orthogonal ``(nx, nx)`` matrix whose first column is the unit wall normal: the frame in which the force
    profiles are given (first axis into the wall, the others along it).

    The default normal ``+e_1`` gives the identity and ``-e_1`` (a wall met from the other side,
    :func:`contact_setup`) minus the identity (the whole profile mirrored); any other normal the Householder
    reflection that maps ``e_1`` onto it.

    Parameters
    ----------
    normal : array_like, shape (nx,)
        The wall normal (normalized here).

    Returns
    -------
    numpy.ndarray, shape (nx, nx)
    """
    n = np.asarray(normal, dtype=float).ravel()
    n = n / np.linalg.norm(n)
    e1 = np.eye(len(n))[0]
    if np.allclose(n, e1, rtol=0.0, atol=1e-12):
        return np.eye(len(n))
    if np.allclose(n, -e1, rtol=0.0, atol=1e-12):
        return -np.eye(len(n))
    v = e1 - n
    return np.eye(len(n)) - 2.0 * np.outer(v, v) / float(v @ v)


def contact_setup(c: ctypes.CDLL, start: ArrayLike, q_contact: ArrayLike, params: dict) -> tuple:
    """``(q0, params)`` for meeting the wall at ``q_contact``: the wall through its task point, facing the
    workspace centre ``start`` (the default normal flipped where the point lies on the other side, unless
    ``params`` sets ``wall_normal``), and the start :data:`APPROACH` before it (:func:`approach_start`).
    ``params`` are set on ``c.params``."""
    params = dict(params)
    set_params(c.params, params)
    if "wall_normal" not in params:
        centre, contact = c.kinematics(start)[1], c.kinematics(q_contact)[1]
        nrm = np.asarray(c.get(c.params, "wall_normal"), dtype=float)
        params["wall_normal"] = list(-nrm if np.dot(nrm, contact - centre) < 0 else nrm)
        set_params(c.params, params)
    q0, x_contact = approach_start(c, q_contact)
    params.setdefault("wall_offset", float(np.dot(c.get(c.params, "wall_normal"), x_contact)))
    return q0, params
