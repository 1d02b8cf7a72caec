"""The mechanism as points and segments: plain numpy forward kinematics of every body, from the device alone.

Independent of the symbolic model (as :class:`hapticgen.device.numeric.TreeFK`, with mimic joints moved by
their coupling ``q = m q_master + o``): the picture shows what the device file says, and the task point
drawn here is compared with the model's task map ``x(q)`` in the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..device.model import Device, Transform


def _num(x: object, values: dict) -> float:
    """A device entry (number or sympy expression of the declared parameters) as a float."""
    return float(x.subs(values)) if hasattr(x, "subs") else float(x)


def _matrix(tr: Transform, values: dict) -> np.ndarray:
    """A :class:`~hapticgen.device.model.Transform` as a 4x4 homogeneous matrix."""
    out = np.eye(4)
    out[:3, :3] = np.array([_num(x, values) for x in tr.R]).reshape(3, 3)
    out[:3, 3] = [_num(x, values) for x in tr.p]
    return out


def joint_motion(jtype: str, axis: np.ndarray, q: float) -> np.ndarray:
    """The 4x4 motion of a joint: rotation by ``q`` about ``axis`` (Rodrigues), or translation by ``q axis``."""
    out = np.eye(4)
    if jtype == "revolute":
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        out[:3, :3] += math.sin(q) * k + (1 - math.cos(q)) * (k @ k)
    elif jtype == "prismatic":
        out[:3, 3] = axis * q
    return out


def _motion_table(jtype: str, axis: np.ndarray) -> tuple:
    """``(I, S, C)``, 4x4 each, with ``motion(q) = I + sin(q) S + (1 - cos(q)) C`` (revolute) or ``I + q S``."""
    eye, S, C = np.eye(4), np.zeros((4, 4)), np.zeros((4, 4))
    if jtype == "revolute":
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        S[:3, :3], C[:3, :3] = k, k @ k
    elif jtype == "prismatic":
        S[:3, 3] = axis
    return eye, S, C


@dataclass(frozen=True)
class JointMark:
    """A joint as drawn: where it is, its axis in the world frame, and its role.

    Attributes
    ----------
    name, type : str
    position : numpy.ndarray, shape (3,)
        The joint's location (the parent frame after the joint's ``origin``) [m].
    axis : numpy.ndarray, shape (3,)
        Its unit axis in world coordinates (positive rotation by the right-hand rule, or positive travel).
    role : {"actuated", "passive", "mimic", "fixed"}
        An independent coordinate, a passive joint of a loop, a mimic joint, or a fixed joint.
    """

    name: str
    type: str
    position: np.ndarray
    axis: np.ndarray
    role: str


@dataclass(frozen=True)
class Pose:
    """The whole device at one configuration, in world coordinates [m].

    Attributes
    ----------
    frames : dict
        Body name -> 4x4 world transform of its frame.
    joints : tuple of JointMark
    segments : tuple of (numpy.ndarray, numpy.ndarray, str)
        Line segments ``(P, Q, kind)`` of the links, ``kind`` ``"base"`` (the root body) or ``"link"``.
    task : numpy.ndarray or None, shape (3,)
        The task point.
    loops : tuple of (str, numpy.ndarray, numpy.ndarray)
        ``(name, point_a, point_b)`` of every loop closure (they coincide on the closed axes).
    """

    frames: dict
    joints: tuple
    segments: tuple
    task: np.ndarray | None
    loops: tuple

    def points(self) -> np.ndarray:
        """Every drawn point, shape (k, 3): frame origins, joints, segment ends, task and loop points."""
        pts = [T[:3, 3] for T in self.frames.values()] + [j.position for j in self.joints]
        pts += [p for s in self.segments for p in s[:2]] + [p for lp in self.loops for p in lp[1:]]
        if self.task is not None:
            pts.append(self.task)
        return np.array(pts)


class Skeleton:
    """Forward kinematics of a device's every body and the points drawn on them.

    Parameters
    ----------
    device : Device
    """

    def __init__(self, device: Device) -> None:
        self.device = device
        vals = device.parameter_values()
        self._vals = vals
        self._joints = [(j, _matrix(j.origin, vals), _matrix(j.post, vals), np.array([_num(a, vals) for a in j.axis]))
                        for j in device.joints]
        self.coords = tuple(j.name for j in device.movable_joints)
        self._mimic = {j.name: (j.mimic.joint, _num(j.mimic.multiplier, vals), _num(j.mimic.offset, vals))
                       for j in device.joints if j.mimic is not None}
        self._dependent = set(device.dependent)
        self._tables = [(j, pre, _motion_table(j.type, axis), post) for j, pre, post, axis in self._joints]

    def vec(self, point: tuple) -> np.ndarray:
        """A point of the device file (3 entries) as a float array."""
        return np.array([_num(x, self._vals) for x in point])

    def frames(self, q_tree: np.ndarray) -> tuple[dict, list]:
        """``(body -> 4x4 world frame, [(joint, 4x4 joint frame)])`` at tree coordinates ``q_tree`` (movable joints
        in tree order)."""
        qd = dict(zip(self.coords, np.asarray(q_tree, dtype=float)))
        for name, (master, m, o) in self._mimic.items():
            qd[name] = m * qd[master] + o
        out = {self.device.root: np.eye(4)}
        marks = []
        for j, pre, (eye, S, C), post in self._tables:
            Tj = out[j.parent] @ pre
            marks.append((j, Tj))
            q = qd.get(j.name, 0.0)
            motion = eye + math.sin(q) * S + (1.0 - math.cos(q)) * C if j.type == "revolute" else eye + q * S
            out[j.child] = Tj @ motion @ post
        return out, marks

    def _role(self, j) -> str:
        if j.type == "fixed":
            return "fixed"
        if j.mimic is not None:
            return "mimic"
        return "passive" if j.name in self._dependent else "actuated"

    def task_point(self, q_tree: np.ndarray) -> np.ndarray | None:
        """The task point in world coordinates, or None without a task space."""
        task = self.device.task
        if task is None:
            return None
        T = self.frames(q_tree)[0][task.body]
        return T[:3, :3] @ self.vec(task.point) + T[:3, 3]

    def pose(self, q_tree: np.ndarray) -> Pose:
        """The :class:`Pose` at tree coordinates ``q_tree``."""
        dev = self.device
        frames, marks = self.frames(q_tree)

        def world(body, point):
            T = frames[body]
            return T[:3, :3] @ self.vec(point) + T[:3, 3]

        joints, anchor, ends = [], {dev.root: frames[dev.root][:3, 3]}, {}
        for (j, Tj), (_, _, _, axis) in zip(marks, self._joints):
            joints.append(JointMark(j.name, j.type, Tj[:3, 3].copy(), Tj[:3, :3] @ axis, self._role(j)))
            anchor[j.child] = Tj[:3, 3].copy()
            ends.setdefault(j.parent, []).append(Tj[:3, 3].copy())
        loops = tuple((lp.name, world(lp.body_a, lp.point_a), world(lp.body_b, lp.point_b)) for lp in dev.loops)
        for lp in dev.loops:
            ends.setdefault(lp.body_a, []).append(world(lp.body_a, lp.point_a))
            ends.setdefault(lp.body_b, []).append(world(lp.body_b, lp.point_b))
        task = None
        if dev.task is not None:
            task = world(dev.task.body, dev.task.point)
            ends.setdefault(dev.task.body, []).append(task)
        segments = []
        for body, start in anchor.items():
            for end in ends.get(body, [frames[body][:3, 3]]):
                segments.append((start, end, "base" if body == dev.root else "link"))
        return Pose(frames, tuple(joints), tuple(segments), task, loops)


def plane_of(points: np.ndarray, axes: list, tol: float = 1e-9) -> tuple | None:
    """The world plane a planar mechanism moves in: ``(i, j, k)`` (drawn axes i, j; normal k), or None if spatial.

    Parameters
    ----------
    points : numpy.ndarray, shape (m, 3)
        Points of the mechanism over several configurations.
    axes : list of numpy.ndarray, shape (3,)
        The revolute joints' world axes (they must be along the normal) and the prismatic ones' (in the plane).

    Returns
    -------
    tuple of int or None
        The plane with no spread of the points along its normal (below ``tol`` of the picture's size), the
        revolute axes along the normal and the prismatic axes in the plane; ``None`` otherwise.
    """
    spread = np.ptp(points, axis=0)
    size = max(float(spread.max()), 1e-12)
    for k in (2, 1, 0):
        if spread[k] <= tol * size and all(abs(abs(a[k]) - 1.0) < 1e-9 or abs(a[k]) < 1e-9 for a in axes):
            i, j = (a for a in range(3) if a != k)
            return i, j, k
    return None
