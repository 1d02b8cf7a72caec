"""Where a device's workspace leaves its joint limits: the ``[WARN]`` lines of ``hapticgen verify``.

The workspace (``workspace:``) is the region the reported bounds (m1, m2, eta, the task Jacobian's
conditioning) cover; the joint limits (URDF ``<limit lower upper>``, YAML ``limits:``) are where the
device can go.  A workspace reaching past the limits reports bounds over configurations the device
never takes, and a mistyped sign in a bound (a mirrored interval) goes unseen; these warnings name the
joint, the interval and the limits.  They are warnings, not failures: the properties still hold over
the declared box.

Two checks:

- a joint-space workspace: each independent joint's declared interval ``[lo, hi]`` against its limits
  ``[lower, upper]``, exactly (the workspace's coordinate is the joint's coordinate);
- every other joint with limits (the passive joints of a closed chain, the joints of a task-space
  workspace): the workspace samples' joint values, a revolute angle counting as inside when some
  ``angle + 2 pi k`` is (the inverse kinematics and the loop closure may land on any branch of ``2 pi``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from .model import Device, Joint

#: Slack [rad or m] below which a workspace bound counts as on the limit (the limits and the bounds are
#: read from decimal text, e.g. ``-45*pi/180``, and may differ in the last bits).
LIMIT_TOL = 1e-9


def _num(x: float) -> str:
    return f"{x:.6g}"


def box_limit_warnings(device: Device) -> list[str]:
    """The independent joints whose joint-space workspace interval leaves their limits.

    Returns
    -------
    list of str
        One line per joint, e.g. ``workspace q2 in [-3.9, 0.7] leaves the joint limits of q2,
        [-0.785398, 3.92699] (by 3.11 below the lower limit)``; empty for a task-space workspace, no
        workspace, or a workspace inside every declared limit.
    """
    ws = device.workspace
    if ws is None or ws.space != "joint":
        return []
    joints = {j.name: j for j in device.joints}
    out = []
    for name, lo, hi in ws.ranges:
        j = joints.get(name)
        if j is None or j.limits is None:
            continue
        lower, upper = (float(v) for v in j.limits)
        past = []
        if lo < lower - LIMIT_TOL:
            past.append(f"by {_num(lower - lo)} below the lower limit")
        if hi > upper + LIMIT_TOL:
            past.append(f"by {_num(hi - upper)} above the upper limit")
        if past:
            out.append(f"workspace {name} in [{_num(lo)}, {_num(hi)}] leaves the joint limits of {name}, "
                       f"[{_num(lower)}, {_num(upper)}] ({' and '.join(past)})")
    return out


def _inside(j: Joint, v: np.ndarray) -> np.ndarray:
    """Which of the values ``v`` of joint ``j`` lie within its limits (revolute: modulo ``2 pi``)."""
    lower, upper = (float(x) for x in j.limits)
    if j.type == "revolute":
        # the smallest angle v + 2 pi k not below the lower limit
        v = lower + np.mod(v - lower + LIMIT_TOL, 2 * math.pi) - LIMIT_TOL
    return (v >= lower - LIMIT_TOL) & (v <= upper + LIMIT_TOL)


def sample_limit_warnings(device: Device, names: Sequence[str], samples: Iterable[np.ndarray]) -> list[str]:
    """The joints with limits whose values over the workspace samples leave them.

    Covers the joints named in ``names`` that the joint-space box check (:func:`box_limit_warnings`) does
    not: every one for a task-space workspace, the passive ones otherwise.

    Parameters
    ----------
    device : Device
    names : sequence of str, length k
        The joints of the sample vectors, in order (the tree coordinates of the derivation).
    samples : iterable of numpy.ndarray, each shape (k,)
        Joint values at the workspace samples (passive joints solved).  Consumed only when some joint
        needs the check.

    Returns
    -------
    list of str
        One line per joint, e.g. ``joint q4 (passive) leaves its limits [-1, 1] at 12 of 400 workspace
        samples (values in [-1.3, 0.9])``.
    """
    joints = {j.name: j for j in device.joints}
    ws = device.workspace
    boxed = {r[0] for r in ws.ranges} if (ws is not None and ws.space == "joint") else set()
    check = [(k, joints[nm]) for k, nm in enumerate(names)
             if nm in joints and joints[nm].limits is not None and nm not in boxed]
    if not check:
        return []
    values = np.array([np.asarray(s, dtype=float) for s in samples]).reshape(-1, len(names))
    out = []
    for k, j in check:
        v = values[:, k]
        outside = int(np.count_nonzero(~_inside(j, v)))
        if outside:
            role = "independent" if j.name in device.independent else "passive"
            out.append(f"joint {j.name} ({role}) leaves its limits [{_num(j.limits[0])}, {_num(j.limits[1])}] at "
                       f"{outside} of {len(v)} workspace samples (values in [{_num(v.min())}, {_num(v.max())}])")
    return out


def limit_warnings(device: Device, names: Sequence[str] = (), samples: Iterable[np.ndarray] = ()) -> tuple:
    """Every ``[WARN]`` line about the joint limits: :func:`box_limit_warnings`, then
    :func:`sample_limit_warnings` (arguments as there; without samples only the box is checked)."""
    return tuple(box_limit_warnings(device) + sample_limit_warnings(device, names, samples))


__all__ = ["LIMIT_TOL", "box_limit_warnings", "sample_limit_warnings", "limit_warnings"]
