"""The loop closure's independent blocks, and the coordinates a closed chain is derived in where its file does
not say.

``Phi_p = d Phi / d q_passive`` links closure equation ``i`` and passive joint ``j`` where ``d Phi_i / d q_j``
is not identically zero; the connected components of that graph (:func:`passive_components`) are blocks of a
block-diagonal ``Phi_p``.  The more blocks, the smaller the derivation: ``det Phi_p`` (the denominator of every
reduced quantity) is the product of the blocks' determinants, and each total derivative touches one block.  A
delta derived in its hips has one 9 x 9 block (the platform position is passive in every leg's equations);
derived in its platform position it has three 3 x 3 blocks, one per leg.

:func:`choose_coordinates` applies this where a closed chain declares only ``actuated:`` (issue 18): if the
movable joints on the path from the root to the task link are as many as the actuated joints, none of them
actuated, and the closure in them has more blocks, the device is derived in them and the actuated joints
become its motors, exactly as if the file declared ``coordinates:`` (docs/device-format.md, motors other than
the coordinates); :func:`coordinates_note` says so.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from .kinematics import derive_kinematics

if TYPE_CHECKING:
    from ..device.model import Device
    from .kinematics import Kinematics

__all__ = ["passive_components", "choose_coordinates", "coordinates_note"]


def passive_components(kin: Kinematics) -> list:
    """The connected components ``[(closure rows, passive indices), ...]`` of ``Phi_p``'s incidence, sorted.

    Passive indices are positions in ``kin.dependent``; a serial chain has none (``[]``).
    """
    ring = kin.ring
    nc, nd = len(kin.closure), len(kin.dependent)
    parent = list(range(nc + nd))   # union-find over equations 0..nc-1 and passive joints nc..nc+nd-1

    def root(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i, f in enumerate(kin.closure):
        for j, q in enumerate(kin.dependent):
            if ring.diff(f, q) != 0:
                parent[root(i)] = root(nc + j)
    groups: dict = {}
    for a in range(nc + nd):
        groups.setdefault(root(a), []).append(a)
    return sorted(([a for a in g if a < nc], [a - nc for a in g if a >= nc]) for g in groups.values())


def _task_path(device: Device) -> list:
    """The movable joints from the root to the task link, root first (mimic joints excluded)."""
    parent_joint = {j.child: j for j in device.joints}
    path, body = [], device.task.body
    while body in parent_joint:
        j = parent_joint[body]
        if j.movable:
            path.append(j)
        body = j.parent
    return path[::-1]


def choose_coordinates(device: Device) -> Device:
    """``device``, or the same device derived in the joints on the path to its task link (module docstring).

    Only for a closed chain that declares neither ``coordinates:`` (even equal to ``actuated:``: the way to keep
    the actuated joints as the coordinates) nor a ``transmission:``, with a task and a
    task-space workspace (a joint-space one names the old coordinates), when the path's joints are as many as
    the actuated ones, none actuated or driven, all with an ``assembly:`` value (the loop solver's start), and
    split ``Phi_p`` into more blocks.
    """
    if (device.motors or device.coordinates_declared or not device.is_closed_chain or device.transmission is not None
            or device.task is None or device.workspace is None or device.workspace.space != "task"):
        return device
    path, assembly = _task_path(device), dict(device.assembly)
    if len(path) != device.n or any(j.name in device.independent or j.drive is not None or j.name not in assembly
                                    for j in path):   # the loop solver starts from their assembly values
        return device
    candidate = replace(device, independent=tuple(j.name for j in path), motors=device.independent)
    try:
        better = len(passive_components(derive_kinematics(candidate))) > len(passive_components(
            derive_kinematics(device)))
    except (ValueError, ArithmeticError):   # the derivation in the file's coordinates reports its own problems
        return device
    return candidate if better else device


def coordinates_note(declared: Device, used: Device) -> str:
    """One line for the command line where :func:`choose_coordinates` changed the coordinates, else ``""``."""
    if used.independent == declared.independent:
        return ""
    blocks = [len(passive_components(derive_kinematics(d))) for d in (used, declared)]
    return (f"coordinates: derived in {', '.join(used.independent)}, the joints to the task link (the loop "
            f"closure splits into {blocks[0]} independent blocks, in the actuated joints {blocks[1]}); the motors, "
            f"the step's inputs and outputs, are {', '.join(used.motors)} (declare coordinates: to choose)")
