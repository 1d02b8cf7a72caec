"""Where the mechanism can go: its independent joints over their full range, and the assembly branch of its loops.

The full range of a joint is its declared limits, else ``[-pi, pi]`` for a revolute joint and the workspace's
range for a prismatic one.  A closed chain is gridded over two independent joints (the others at the start
configuration): at each grid point the loops are solved on the branch of the declared assembly
configuration (:class:`LoopSolver`, from the device alone: the sign of ``det Phi_p`` found there); where they
do not close on it, the point is not reached.  No disk I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .maps import Setup, joint_ranges, serpentine
from .skeleton import Skeleton


@dataclass(frozen=True)
class Reach:
    """The reachable configurations and the image of the declared workspace.

    Attributes
    ----------
    q, tree : numpy.ndarray, shape (m, n) and (m, n_tree)
        Independent and tree coordinates of the reached samples of the full range.
    names : tuple of str
        The two gridded joints of a closed chain (empty for a serial chain).
    axes : tuple of numpy.ndarray
        Their grid values (closed chains), shape (k,) each.
    delta : numpy.ndarray or None, shape (k, k)
        ``det Phi_p / det Phi_p(assembly)`` on the grid (NaN where the loops do not close on the assembly branch;
        positive where they do, and 0 on the branch's singular boundary); None for a serial chain.
    sample_delta : numpy.ndarray or None, shape (m,)
        The same ratio at each reached sample ``q`` (closed chains).
    workspace_q, workspace_tree : numpy.ndarray, shape (w, n) and (w, n_tree)
        Samples of the declared workspace (:func:`~hapticgen.model.workspace.workspace_samples`).
    """

    q: np.ndarray
    tree: np.ndarray
    names: tuple
    axes: tuple
    delta: np.ndarray | None
    sample_delta: np.ndarray | None
    workspace_q: np.ndarray
    workspace_tree: np.ndarray


def full_range(s: Setup) -> tuple:
    """``(lo, hi)`` of every independent joint's full range, shape (n,) each."""
    joints = {j.name: j for j in s.dyn.device.joints}
    wlo, whi = joint_ranges(s)
    lo, hi = [], []
    for i, nm in enumerate(s.names):
        j = joints[nm]
        if j.limits is not None:
            a, b = (float(v) for v in j.limits)
        elif j.type == "revolute":
            a, b = -np.pi, np.pi
        else:
            a, b = float(wlo[i]), float(whi[i])
        lo.append(a)
        hi.append(b)
    return np.array(lo), np.array(hi)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors (``numpy.cross`` costs ten times as much on one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class LoopSolver:
    """The passive joints of a closed chain from the device alone: Newton's method on the loop closure of
    :class:`~hapticgen.show.skeleton.Skeleton`, kept on the assembly branch.

    The branch is the sign of ``det Phi_p`` (the closure's Jacobian with respect to the passive joints) at the
    declared assembly configuration; a solution of the other sign is rejected.  Independent of the symbolic
    model's own solver (:meth:`hapticgen.model.numeric.JointNumeric.tree`).
    """

    def __init__(self, device: object, tree0: np.ndarray) -> None:
        self.sk = sk = Skeleton(device)
        self.ind = [sk.coords.index(nm) for nm in device.independent]
        self.dep = [sk.coords.index(nm) for nm in device.dependent]
        joints = {j.child: j for j in device.joints}
        self.types = {j.name: j.type for j in device.joints}
        # the joints a coordinate moves, with their rate: itself, and its mimic joints (q = m q_master + o)
        self.moved = {nm: [(nm, 1.0)] for nm in sk.coords}
        for j in device.joints:
            if j.mimic is not None:
                self.moved[j.mimic.joint].append((j.name, sk._mimic[j.name][1]))
        self.path = {}
        for body in [b.name for b in device.bodies]:
            names, b = set(), body
            while b in joints:
                names.add(joints[b].name)
                b = joints[b].parent
            self.path[body] = names
        self.loops = [(lp.body_a, sk.vec(lp.point_a), lp.body_b, sk.vec(lp.point_b), list(lp.axes))
                      for lp in device.loops]
        self.last = np.asarray(tree0, dtype=float).copy()
        self.tree0 = self.last.copy()
        self.det0 = self.det(self.tree0)

    def residual(self, qt: np.ndarray) -> tuple:
        """``(Phi(q), Phi_p(q))``: the loop-closure residual (point a minus point b on the closed axes, every
        loop) [m] and its Jacobian with respect to the passive joints (``w x (p - o)`` of a revolute joint on the
        path to the point, ``w`` of a prismatic one, and ``m`` times those of its mimic joints)."""
        frames, marks = self.sk.frames(qt)
        res, jac = [], []
        where = {j.name: (Tj[:3, 3], Tj[:3, :3] @ axis) for (j, Tj), (_, _, _, axis) in zip(marks, self.sk._joints)}
        for ba, pa, bb, pb, axes in self.loops:
            Pa = frames[ba][:3, :3] @ pa + frames[ba][:3, 3]
            Pb = frames[bb][:3, :3] @ pb + frames[bb][:3, 3]
            res.extend((Pa - Pb)[axes])
            rows = np.zeros((3, len(self.dep)))
            for c, k in enumerate(self.dep):
                for name, m in self.moved[self.sk.coords[k]]:
                    o, w = where[name]
                    for P, body, sign in ((Pa, ba, m), (Pb, bb, -m)):
                        if name in self.path[body]:
                            rows[:, c] += sign * (_cross(w, P - o) if self.types[name] == "revolute" else w)
            jac.extend(rows[axes])
        return np.array(res), np.array(jac)

    def det(self, qt: np.ndarray) -> float:
        """``det Phi_p`` at tree coordinates ``qt``."""
        return float(np.linalg.det(self.residual(qt)[1]))

    def solve(self, q: np.ndarray, tol: float = 1e-12) -> tuple | None:
        """``(tree coordinates, det Phi_p)`` at the independent coordinates ``q`` on the assembly branch (warm
        start from the last solution, then from the assembly configuration), or None."""
        for start in (self.last, self.tree0):
            qt = start.copy()
            qt[self.ind] = q
            for _ in range(25):
                r, Jp = self.residual(qt)
                if not np.all(np.isfinite(r)) or np.max(np.abs(r)) < tol:
                    break
                try:
                    qt[self.dep] -= np.linalg.solve(Jp, r)
                except np.linalg.LinAlgError:
                    break
            if np.all(np.isfinite(r)) and np.max(np.abs(r)) < tol:
                d = float(np.linalg.det(Jp))
                if d * self.det0 > 0:
                    self.last = qt
                    return qt, d
        return None


def reach(s: Setup, points: int = 2400) -> Reach:
    """The :class:`Reach` of a device: about ``points`` samples of the full range (a grid for up to three
    joints and for the two gridded joints of a closed chain, fixed random samples otherwise)."""
    n, closed = s.dyn.n, bool(s.dyn.kinematics.dependent)
    lo, hi = full_range(s)
    names, axes, delta, ds = (), (), None, None
    if closed:
        names = s.names[:2] if n >= 2 else s.names
        k = int(round(points ** (1.0 / len(names))))
        axes = tuple(np.linspace(lo[i], hi[i], k) for i in range(len(names)))
        delta = np.full((k,) * len(names), np.nan)
        solver = LoopSolver(s.dyn.device, s.f.tree(s.q_assembly))
        qs, trees, ds = [], [], []
        for ij in serpentine(delta.shape):
            q = s.q0.copy()
            q[: len(names)] = [a[t] for a, t in zip(axes, ij)]
            got = solver.solve(q)
            if got is not None:
                delta[ij] = got[1] / solver.det0
                ds.append(delta[ij])
                qs.append(q)
                trees.append(got[0])
    elif n <= 3:
        k = max(2, int(round(points ** (1.0 / n))))
        grids = np.meshgrid(*[np.linspace(lo[i], hi[i], k) for i in range(n)], indexing="ij")
        qs = list(np.column_stack([g.ravel() for g in grids]))
        trees = qs
    else:
        rng = np.random.default_rng(0)
        qs = list(lo + (hi - lo) * rng.random((points, n)))
        trees = qs
    wq, wt = [], []
    solver = LoopSolver(s.dyn.device, s.f.tree(s.q0)) if closed else None
    for q in s.samples:
        got = (q, q) if solver is None else solver.solve(q)
        if got is not None:
            wq.append(q)
            wt.append(got[0])
    return Reach(np.array(qs).reshape(-1, n), np.array(trees).reshape(len(qs), -1), names, axes, delta,
                 None if ds is None else np.array(ds), np.array(wq).reshape(-1, n), np.array(wt).reshape(len(wq), -1))
