"""Plain numpy forward kinematics of a device tree.

Independent of the symbolic pipeline: used to check that loops close at
load time, to solve the passive joints of closed chains numerically and as
an oracle in tests.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import DeviceError

if TYPE_CHECKING:
    from .model import Device


def _T(tr, values: dict) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = np.array([float(x.subs(values)) if hasattr(x, "subs") else float(x) for x in tr.R]).reshape(3, 3)
    out[:3, 3] = [float(x.subs(values)) if hasattr(x, "subs") else float(x) for x in tr.p]
    return out


def _motion(jtype: str, axis: np.ndarray, q: float) -> np.ndarray:
    out = np.eye(4)
    if jtype == "revolute":
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        out[:3, :3] = np.eye(3) + np.sin(q) * k + (1 - np.cos(q)) * k @ k
    elif jtype == "prismatic":
        out[:3, 3] = axis * q
    return out


class TreeFK:
    """World poses of every body for given tree coordinates.

    Parameters
    ----------
    device : Device
    values : dict, optional
        Values of symbolic parameters (defaults to nominal).
    """

    def __init__(self, device: Device, values: dict | None = None) -> None:
        self.device = device
        vals = device.parameter_values() if values is None else values
        self._joints = [
            (j, _T(j.origin, vals), _T(j.post, vals), np.array([float(a) for a in j.axis])) for j in device.joints
        ]
        self.coords = [j.name for j in device.movable_joints]
        self._vals = vals
        self._loops = [
            (lp.body_a, self._vec(lp.point_a), lp.body_b, self._vec(lp.point_b), list(lp.axes)) for lp in device.loops
        ]

    def _vec(self, point) -> np.ndarray:
        return np.array([float(x.subs(self._vals)) if hasattr(x, "subs") else float(x) for x in point])

    def poses(self, q: np.ndarray) -> dict:
        """Body name -> 4x4 world transform; ``q`` in tree (movable joint) order."""
        qd = dict(zip(self.coords, q))
        out = {self.device.root: np.eye(4)}
        for j, pre, post, axis in self._joints:
            out[j.child] = out[j.parent] @ pre @ _motion(j.type, axis, qd.get(j.name, 0.0)) @ post
        return out

    def point(self, poses: dict, body: str, point: np.ndarray | tuple) -> np.ndarray:
        """A point given in ``body``'s frame, in world coordinates, from the poses of :meth:`poses`."""
        p = point if isinstance(point, np.ndarray) else self._vec(point)
        T = poses[body]
        return T[:3, :3] @ p + T[:3, 3]

    def closure(self, q: np.ndarray) -> np.ndarray:
        """Loop-closure residual Phi(q) (stacked over loops and their axes)."""
        poses = self.poses(q)
        res = []
        for ba, pa, bb, pb, axes in self._loops:
            d = self.point(poses, ba, pa) - self.point(poses, bb, pb)
            res.extend(d[axes])
        return np.array(res)

    def solve_passive(self, q_ind: np.ndarray, guess: np.ndarray | None = None,
                      tol: float = 1e-12) -> tuple[np.ndarray, float]:
        """Full tree coordinates with the passive joints solved by Newton's method.

        Returns
        -------
        q : ndarray, shape (n_tree,)
        residual : float
        """
        dev = self.device
        ind = [self.coords.index(n) for n in dev.independent]
        dep = [self.coords.index(n) for n in dev.dependent]
        assembly = dict(dev.assembly)
        q = np.array([assembly.get(n, 0.0) for n in self.coords], dtype=float) if guess is None else guess.copy()
        q[ind] = q_ind
        for _ in range(50):
            r = self.closure(q)
            if np.max(np.abs(r), initial=0.0) < tol:
                break
            J = np.empty((len(r), len(dep)))
            h = 1e-7
            for c, k in enumerate(dep):
                dq = np.zeros_like(q)
                dq[k] = h
                J[:, c] = (self.closure(q + dq) - self.closure(q - dq)) / (2 * h)
            step = np.linalg.lstsq(J, -r, rcond=None)[0]
            q[dep] += step
        return q, float(np.max(np.abs(self.closure(q)), initial=0.0))


def check_loops_close(device: Device) -> None:
    """Raise DeviceError if the loops cannot be closed at the assembly guess."""
    if not device.loops:
        return
    fk = TreeFK(device)
    assembly = dict(device.assembly)
    q_ind = np.array([assembly.get(n, 0.0) for n in device.independent])
    q, res = fk.solve_passive(q_ind)
    if not np.isfinite(res) or res > 1e-9:
        raise DeviceError(
            device.source,
            [
                f"loop '{lp.name}' does not close at the assembly configuration "
                f"({', '.join(f'{k}={v:g}' for k, v in device.assembly) or 'all joints 0'}): residual "
                f"{res:.3g} m after Newton's method; check the link lengths, the loop points and 'assembly:'"
                for lp in device.loops
            ],
        )
