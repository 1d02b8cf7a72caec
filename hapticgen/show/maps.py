r"""Maps over the declared workspace: the bounds of Property I and IV, the Jacobian's conditioning and gravity.

At every point of a grid over two coordinates (task axes, or independent joints; the others held at the start
configuration) inside the declared workspace:

- ``m1``, ``m2``: the smallest and largest eigenvalue of :math:`M_x = J^{-T} M J^{-1}` (task space) or of
  :math:`M` (a device without a task space) [kg, or kg m² for revolute joints];
- ``cond``: the condition number :math:`\|J\|_2 \|J^{-1}\|_2` of the task Jacobian;
- ``eta``: the pointwise constant of Property IV, :math:`\eta(q) = \max_{\|v\| = 1} \|C(q, v)\|_2` (``C`` is
  linear in the velocity, so :math:`\|C(q, \dot x)\| \le \eta(q) \|\dot x\|` holds with equality for some
  direction), of :math:`C_x` in task space; ``hapticgen verify`` reports the largest value over its samples;
- ``gravity``: :math:`\|G_x\|_2 = \|J^{-T} G\|_2` [N] (or :math:`\|G\|_2`).

A 1-DOF device gives curves over its one coordinate.  No disk I/O.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SingularWorkspaceError
from ..model.workspace import start_configuration, task_box, workspace_samples

if TYPE_CHECKING:
    from ..model.dynamics import Dynamics

#: The mapped quantities, in the order of the figure's panels.
QUANTITIES = ("m1", "m2", "cond", "eta", "gravity")

#: Samples of the declared workspace drawn and used for the joint ranges of a task box.
SAMPLES = 150

_ERRORS = (ValueError, ArithmeticError, np.linalg.LinAlgError)


@dataclass(frozen=True)
class Setup:
    """The numeric model of a device and its reference configurations.

    Attributes
    ----------
    dyn : Dynamics
    f : JointNumeric
        ``dyn.joint.numeric()``.
    tn : TaskNumeric or None
        ``dyn.task.numeric()``, or None without a task space.
    q0 : numpy.ndarray, shape (n,)
        The start configuration (the workspace centre, :func:`~hapticgen.model.workspace.start_configuration`),
        or the assembly configuration where the centre cannot be reached.
    q_assembly : numpy.ndarray, shape (n,)
        The independent coordinates of the declared assembly configuration.
    names : tuple of str
        The independent coordinates' names.
    samples : list of numpy.ndarray
        Samples of the declared workspace (:func:`~hapticgen.model.workspace.workspace_samples`, :data:`SAMPLES`,
        unchecked).
    """

    dyn: Dynamics
    f: object
    tn: object
    q0: np.ndarray
    q_assembly: np.ndarray
    names: tuple
    samples: list


def setup(dyn: Dynamics) -> Setup:
    """The :class:`Setup` of a derived device."""
    f = dyn.joint.numeric()
    assembly = dict(dyn.device.assembly)
    names = tuple(q.name for q in dyn.q)
    qa = np.array([assembly.get(nm, 0.0) for nm in names], dtype=float)
    try:
        q0, _ = start_configuration(dyn, f)
    except (*_ERRORS, SingularWorkspaceError):
        q0 = qa   # the workspace centre cannot be reached (a mistyped bound?): the picture shows where it is
    samples = workspace_samples(dyn, f, np.random.default_rng(0), SAMPLES, check=False)
    return Setup(dyn, f, dyn.task.numeric() if dyn.J is not None else None, np.asarray(q0, float), qa, names,
                 samples)


@dataclass(frozen=True)
class Maps:
    """The quantities of :data:`QUANTITIES` on a grid.

    Attributes
    ----------
    over : {"task", "joint"}
        What the grid's coordinates are.
    names : tuple of str
        The 1 or 2 gridded coordinates (``"x"``, ``"y"``, ``"z"`` or joint names).
    axes : tuple of numpy.ndarray
        Their grid values, shape (k,) each; the grid has shape ``tuple(len(a) for a in axes)``.
    fixed : dict
        The other coordinates of the same kind -> their value (from the start configuration).
    space : {"task", "joint"}
        Where the quantities are taken: ``M_x``, ``C_x``, ``G_x`` with a task space, else ``M``, ``C``, ``G``.
    q : numpy.ndarray, shape (*grid, n)
        The independent coordinates at each grid point (NaN where :attr:`inside` is False).
    inside : numpy.ndarray of bool, shape grid
        The point is reached (inverse kinematics, loop closure) and lies in the declared workspace.
    values : dict
        Quantity -> array of the grid's shape (NaN outside).
    """

    over: str
    names: tuple
    axes: tuple
    fixed: dict
    space: str
    q: np.ndarray
    inside: np.ndarray
    values: dict


def directions(n: int) -> np.ndarray:
    """Unit velocity directions that start the search for :func:`eta_at`, shape (m, n): the axes and a fixed
    spread over the half sphere (``||C(q, -v)|| = ||C(q, v)||``)."""
    if n == 1:
        return np.ones((1, 1))
    if n == 2:
        a = np.linspace(0.0, np.pi, 48, endpoint=False)
        return np.column_stack([np.cos(a), np.sin(a)])
    rng = np.random.default_rng(0)
    v = np.vstack([np.eye(n), rng.normal(size=(24 * n, n))])
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def eta_at(C: object, q: np.ndarray, n: int, iterations: int = 60) -> float:
    r"""The pointwise Property IV constant :math:`\eta(q) = \max_{\|v\|=1} \|C(q, v)\|_2`.

    ``C(q, v) = sum_k v_k C_k`` with ``C_k = C(q, e_k)``; the maximum over ``v`` of the spectral norm is the
    spectral norm of the 3-tensor ``C_k[i, j]``, found by alternating maximization (for the best of
    :func:`directions`: the singular vectors ``u, w`` of ``C(q, v)``, then ``v`` along ``(u^T C_k w)_k``),
    which never decreases the value.

    Parameters
    ----------
    C : callable
        ``C(q, v) -> (n, n)``, linear in ``v``.
    q : numpy.ndarray, shape (n,)
    n : int
        The velocity's dimension.

    Returns
    -------
    float
    """
    Ck = np.array([C(q, e) for e in np.eye(n)])
    if n == 1:
        return float(abs(Ck[0, 0, 0]))
    V = directions(n)
    norms = np.linalg.norm(np.einsum("mk,kij->mij", V, Ck), 2, axis=(1, 2))
    v, best = V[int(np.argmax(norms))], float(norms.max())
    for _ in range(iterations):
        U, S, Wt = np.linalg.svd(np.einsum("k,kij->ij", v, Ck))
        t = np.einsum("i,kij,j->k", U[:, 0], Ck, Wt[0])
        nt = float(np.linalg.norm(t))
        if nt == 0.0:
            break
        v_new = t / nt
        if nt <= best * (1 + 1e-12):
            best = max(best, nt)
            break
        best = nt
        v = v_new
    return best


def quantities(s: Setup, q: np.ndarray) -> dict:
    r"""The :data:`QUANTITIES` at ``q`` (``cond`` is NaN without a task space).

    In task space every matrix of the joint-space model is evaluated once: :math:`M_x = J^{-T} M J^{-1}`,
    :math:`C_x(q, \dot x) = J^{-T} (C(q, \dot q) - M J^{-1} \dot J(q, \dot q)) J^{-1}` with
    :math:`\dot q = J^{-1} \dot x`, :math:`G_x = J^{-T} G` (as :class:`~hapticgen.model.numeric.TaskNumeric`).
    """
    f, n = s.f, s.dyn.n
    M, G = f.M(q), f.G(q)
    if s.tn is None:
        ev = np.linalg.eigvalsh(M)
        return {"m1": float(ev[0]), "m2": float(ev[-1]), "cond": np.nan, "eta": eta_at(f.C, q, n),
                "gravity": float(np.linalg.norm(G))}
    J = f.J(q)
    Ji = np.linalg.inv(J)

    def Cx(q, xd):
        qd = Ji @ np.asarray(xd, dtype=float)
        return Ji.T @ (f.C(q, qd) - M @ Ji @ f.Jdot(q, qd)) @ Ji

    ev = np.linalg.eigvalsh(Ji.T @ M @ Ji)
    return {"m1": float(ev[0]), "m2": float(ev[-1]), "cond": float(np.linalg.cond(J)), "eta": eta_at(Cx, q, n),
            "gravity": float(np.linalg.norm(np.linalg.solve(J.T, G)))}


def in_workspace(s: Setup, q: np.ndarray, tol: float = 1e-9) -> bool:
    """Whether ``q`` lies in the declared workspace (task box: its task point; joint box: ``q`` itself)."""
    ws = s.dyn.device.workspace
    if ws is None:
        return True
    if ws.space == "task":
        names, v = ["xyz"[a] for a in s.dyn.device.task.axes], s.f.x(q)
    else:
        names, v = s.names, q
    r = {nm: (lo, hi) for nm, lo, hi in ws.ranges}
    return all(r[nm][0] - tol * (1 + abs(r[nm][0])) <= x <= r[nm][1] + tol * (1 + abs(r[nm][1]))
               for nm, x in zip(names, v))


def task_names(dyn: Dynamics) -> tuple:
    """The task axes' names (``"x"``, ``"y"``, ``"z"``), empty without a task space."""
    return tuple("xyz"[a] for a in dyn.device.task.axes) if dyn.device.task is not None else ()


def default_axes(s: Setup) -> tuple:
    """The map's coordinates when none are chosen: the task axes (the first two), or the first two independent
    joints on which ``M`` or ``G`` depend (``q1`` of an arm with a vertical first axis does not enter them)."""
    tnames = task_names(s.dyn)
    if tnames:
        return tnames[:2]
    lo, hi = joint_ranges(s)
    ref = (s.f.M(s.q0).copy(), s.f.G(s.q0).copy())
    moving = []
    for i, nm in enumerate(s.names):
        for v in (lo[i], hi[i]):
            q = s.q0.copy()
            q[i] = v
            try:
                M, G = s.f.M(q), s.f.G(q)
            except _ERRORS:
                continue
            if not (np.allclose(M, ref[0], rtol=1e-9, atol=1e-12) and np.allclose(G, ref[1], rtol=1e-9, atol=1e-12)):
                moving.append(nm)
                break
    return tuple((moving + [nm for nm in s.names if nm not in moving])[:2])


def check_axes(s: Setup, axes: tuple) -> tuple:
    """``axes`` if they name one or two coordinates of one kind (task axes or independent joints) of the device
    (two where it has two or more); a ValueError naming the valid choices otherwise."""
    tnames = task_names(s.dyn)
    want = min(2, s.dyn.n)
    choices = (f"task axes {', '.join(tnames)} or " if tnames else "") + f"joints {', '.join(s.names)}"
    kinds = {"task" if a in tnames else "joint" if a in s.names else None for a in axes}
    if None in kinds or len(kinds) != 1 or len(axes) != want or len(set(axes)) != len(axes):
        raise ValueError(f"{s.dyn.device.source}: --axes must name {want} distinct coordinate(s) of one kind, "
                         f"{choices}; found {', '.join(axes)}")
    return tuple(axes)


def joint_ranges(s: Setup) -> tuple:
    """``(lo, hi)`` of the independent joints over the declared workspace, shape (n,) each (the joint box, or the
    range of the task box's samples; ``[-pi, pi]`` without a workspace)."""
    ws = s.dyn.device.workspace
    if ws is not None and ws.space == "joint":
        r = {nm: (lo, hi) for nm, lo, hi in ws.ranges}
        return np.array([r[nm][0] for nm in s.names]), np.array([r[nm][1] for nm in s.names])
    if ws is None:
        return np.full(s.dyn.n, -np.pi), np.full(s.dyn.n, np.pi)
    qs = np.array(s.samples)
    return qs.min(axis=0), qs.max(axis=0)


def serpentine(shape: tuple) -> list:
    """The indices of a 1-D or 2-D grid, every other row reversed (neighbours follow each other: warm starts)."""
    if len(shape) == 1:
        return [(i,) for i in range(shape[0])]
    return [(i, j if i % 2 == 0 else shape[1] - 1 - j) for i in range(shape[0]) for j in range(shape[1])]


def _task_point(s: Setup, x: np.ndarray, starts: list, iterations: int = 12) -> np.ndarray | None:
    """The independent coordinates in the declared workspace whose task point is ``x``, or None: Newton's method
    on ``x(q) - x`` with the model's ``J``, from each of ``starts`` in turn (the previous grid point's solution,
    the nearest workspace sample), at most ``iterations`` steps each."""
    for start in starts:
        q = np.array(start, dtype=float)
        try:
            for _ in range(iterations):
                r = s.f.x(q) - x
                if np.max(np.abs(r)) < 1e-12:
                    break
                q = q - np.linalg.solve(s.f.J(q), r)
            if np.max(np.abs(s.f.x(q) - x)) < 1e-10 and in_workspace(s, q):
                return q
        except _ERRORS:
            continue
    return None


def compute_maps(s: Setup, axes: tuple | None = None, grid: int = 25) -> Maps:
    """The :class:`Maps` over ``axes`` (default :func:`default_axes`): ``grid`` points per axis (4 times as many
    for a 1-DOF device's curve).

    Task axes are gridded over the declared task box (or the bounding box of the joint workspace's image), the
    other task axes held at the start configuration's task point; joints over :func:`joint_ranges`, the other
    joints at the start configuration.
    """
    axes = check_axes(s, tuple(axes)) if axes else default_axes(s)
    tnames = task_names(s.dyn)
    over = "task" if axes[0] in tnames else "joint"
    if over == "task":
        lo, hi, _ = task_box(s.dyn, s.f, s.q0)
        ref, allnames = s.f.x(s.q0), tnames
    else:
        lo, hi = joint_ranges(s)
        ref, allnames = s.q0, s.names
    idx = [allnames.index(a) for a in axes]
    k = grid * 4 if len(axes) == 1 else grid
    grids = tuple(np.linspace(lo[i], hi[i], k) for i in idx)
    shape = tuple(len(g) for g in grids)
    qmap = np.full(shape + (s.dyn.n,), np.nan)
    values = {nm: np.full(shape, np.nan) for nm in QUANTITIES}
    prev = None
    near = _nearest(s) if over == "task" else None
    for ij in serpentine(shape):
        point = np.array(ref, dtype=float)
        point[idx] = [g[t] for g, t in zip(grids, ij)]
        if over == "task":
            q = _task_point(s, point, ([] if prev is None else [prev]) + [near(point)])
        else:
            q = _joint_point(s, point)
        if q is None:
            continue
        try:
            vals = quantities(s, q)
        except _ERRORS:
            continue
        prev = q
        qmap[ij] = q
        for nm, v in vals.items():
            values[nm][ij] = v
    fixed = {nm: float(ref[i]) for i, nm in enumerate(allnames) if nm not in axes}
    space = "task" if s.tn is not None else "joint"
    return Maps(over, tuple(axes), grids, fixed, space, qmap, ~np.isnan(qmap[..., 0]), values)


def _nearest(s: Setup):
    """``x -> q``: the workspace sample (or the start configuration) whose task point is nearest to ``x``."""
    qs = [s.q0] + list(s.samples)
    xs = np.array([s.f.x(q) for q in qs])
    return lambda x: qs[int(np.argmin(np.sum((xs - x) ** 2, axis=1)))]


def _joint_point(s: Setup, q: np.ndarray) -> np.ndarray | None:
    """``q`` if the loops close there (on the assembly branch) and it lies in the declared workspace, else None."""
    try:
        s.f.tree(q)
        return q if in_workspace(s, q) else None
    except _ERRORS:
        return None
