"""Sampling the declared workspace: grids for the bounds, the task box and a start configuration.

Used by the properties stage (bounds over the workspace), the parameterization (sampled states) and
the controller's defaults (workspace box, start pose).
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .dynamics import Dynamics
    from .numeric import JointNumeric


def workspace_samples(dyn: Dynamics, f: JointNumeric, rng: np.random.Generator, max_samples: int = 400) -> list:
    """Independent-coordinate samples covering the declared workspace.

    A grid (serpentine order, so Newton's method for the inverse kinematics
    can warm-start from the previous point and stays on one branch) for
    ``n <= 3``; random points plus the box corners otherwise.
    """
    dev = dyn.device
    n = dyn.n
    ws = dev.workspace
    if ws is None:
        lo = np.array([-np.pi] * n)
        hi = np.array([np.pi] * n)
        space = "joint"
        names = [q.name for q in dyn.q]
    else:
        space = ws.space
        rng_map = {r[0]: (r[1], r[2]) for r in ws.ranges}
        names = ["xyz"[a] for a in dev.task.axes] if space == "task" else [q.name for q in dyn.q]
        lo = np.array([rng_map[nm][0] for nm in names])
        hi = np.array([rng_map[nm][1] for nm in names])
    if n <= 3:
        k = max(2, int(round(max_samples ** (1.0 / n))))
        axes = [np.linspace(lo[i], hi[i], k) for i in range(n)]
        pts = []
        for idx in itertools.product(range(k), repeat=n):
            # serpentine: reverse every other row for continuity
            idx = list(idx)
            for d in range(1, n):
                if sum(idx[:d]) % 2:
                    idx[d] = k - 1 - idx[d]
            pts.append([axes[i][idx[i]] for i in range(n)])
        pts = np.array(pts)
    else:
        corners = np.array(list(itertools.product(*[(lo[i], hi[i]) for i in range(n)])))
        pts = np.vstack([corners[: max_samples // 4], lo + (hi - lo) * rng.random((max_samples, n))])
    if space == "joint":
        return [np.array(p) for p in pts]
    out, q = [], None
    for x in pts:
        try:
            q = f.ik(x, q0=q)
        except (ValueError, np.linalg.LinAlgError):
            try:
                q = f.ik(x)
            except (ValueError, np.linalg.LinAlgError):
                q = None
                continue
        out.append(q)
    return out


def task_box(dyn: Dynamics, f: JointNumeric, q0: np.ndarray) -> tuple[list, list, list]:
    """``(x_min, x_max, centre)`` of the declared workspace in task coordinates (FK of samples for joint boxes).

    ``f`` is the joint-space numeric model and ``q0`` the start configuration (:func:`start_configuration`).
    """
    dev = dyn.device
    ws = dev.workspace
    if ws is not None and ws.space == "task":
        r = {x[0]: (x[1], x[2]) for x in ws.ranges}
        names = ["xyz"[a] for a in dev.task.axes]
        lo, hi = [r[n][0] for n in names], [r[n][1] for n in names]
        return lo, hi, [(a + b) / 2 for a, b in zip(lo, hi)]
    qs = workspace_samples(dyn, f, np.random.default_rng(0), 300)
    xs = np.array([f.x(q) if dev.task is not None else q for q in qs])
    centre = f.x(q0) if dev.task is not None else q0
    return [float(v) for v in xs.min(axis=0)], [float(v) for v in xs.max(axis=0)], [float(v) for v in centre]


def start_configuration(dyn: Dynamics, f: JointNumeric) -> tuple[np.ndarray, list]:
    """A start configuration at the workspace centre.

    Returns
    -------
    q : numpy.ndarray, shape (n,)
        Independent coordinates (the inverse kinematics of the task box's centre, or the joint box's centre).
    passive : list of float, length n_d
        The passive joints of closed chains there (empty for serial chains).
    """
    ws = dyn.device.workspace
    if ws is not None and ws.space == "task":
        q = f.ik([(r[1] + r[2]) / 2 for r in ws.ranges])
    elif ws is not None:
        q = np.array([(r[1] + r[2]) / 2 for r in ws.ranges])
    else:
        q = np.zeros(dyn.n)
    full = f.tree(q)
    kin = dyn.kinematics
    return q, [full[kin.tree.index(p)] for p in kin.dependent]
