"""Sampling the declared workspace: grids for the bounds, the task box and a start configuration.

Used by the properties stage (bounds over the workspace), the parameterization (sampled states) and
the controller's defaults (workspace box, start pose).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SingularWorkspaceError

if TYPE_CHECKING:
    from .dynamics import Dynamics
    from .numeric import JointNumeric


#: A matrix counts as singular when its condition number exceeds this (smallest singular value below
#: 1e-8 of the largest): solving with it then loses more than half of double precision's digits, and the
#: task-space bounds built from its inverse are meaningless.  The same limit fails the Jacobian line of
#: ``hapticgen verify``.
SINGULAR_COND = 1e8

#: What a singular configuration can be singular in (the matrices the stages invert).
SINGULAR_WHAT = {"M": "M (joint-space mass matrix)", "J": "J (task Jacobian)", "Phi_p": "Phi_p (loop closure, "
                 "Jacobian w.r.t. the passive joints)"}


@dataclass(frozen=True)
class Singularity:
    """A configuration of the workspace where a matrix the stages invert is singular.

    Attributes
    ----------
    q : tuple of float
        Independent coordinates (the device's order).
    names : tuple of str
        Their names.
    what : {"M", "J", "Phi_p"}
        The singular matrix (:data:`SINGULAR_WHAT`).
    detail : str
        The measure found (condition number, determinant, or the sign change that located it).
    index : int or None
        Index of the sample, or None for a configuration located between two samples.
    """

    q: tuple
    names: tuple
    what: str
    detail: str
    index: int | None = None

    def where(self) -> str:
        """``(q1 = 0.1, q2 = 0)``."""
        return "(" + ", ".join(f"{nm} = {v if abs(v) > 1e-9 else 0.0:.4g}" for nm, v in zip(self.names, self.q)) + ")"

    def __str__(self) -> str:
        return f"{SINGULAR_WHAT[self.what]} singular at {self.where()}: {self.detail}"


def _measures(dyn: Dynamics, f: JointNumeric, q: np.ndarray) -> tuple:
    """``(det J or None, delta or None, problems)`` at ``q``; problems: list of (what, detail)."""
    out = []
    try:
        ev = np.abs(np.linalg.eigvalsh(f.M(q)))
        if not np.all(np.isfinite(ev)) or ev.min() * SINGULAR_COND <= ev.max():
            out.append(("M", f"|eig M| in [{ev.min():.3g}, {ev.max():.3g}]"))
        detj = delta = None
        if dyn.kinematics.dependent:
            delta = f.delta(q)
        if dyn.J is not None:
            J = f.J(q)
            detj = float(np.linalg.det(J))
            c = np.linalg.cond(J) if np.all(np.isfinite(J)) else np.inf
            if not c <= SINGULAR_COND:
                out.append(("J", f"cond J = {c:.3g}, det J = {detj:.3g}"))
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        return None, None, [("Phi_p" if dyn.kinematics.dependent else "M", f"evaluation failed ({exc})")]
    return detj, delta, out


def _bisect(fun, qa: np.ndarray, qb: np.ndarray, steps: int = 40) -> np.ndarray | None:
    """A zero of ``fun`` on the segment from ``qa`` to ``qb`` (opposite signs at the ends), or None."""
    fa = fun(qa)
    for _ in range(steps):
        qm = (qa + qb) / 2
        try:
            fm = fun(qm)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            return qm
        if np.sign(fm) == np.sign(fa):
            qa, fa = qm, fm
        else:
            qb = qm
    return (qa + qb) / 2


def find_singularities(dyn: Dynamics, f: JointNumeric, qs: list, limit: int = 1000) -> list:
    """Every :class:`Singularity` among the samples ``qs`` and between consecutive ones.

    A sample is singular when ``M`` or ``J`` has a condition number above :data:`SINGULAR_COND`, when
    ``|det Phi_p|`` is below ``1 / SINGULAR_COND`` of its largest value over the samples, or when the
    dynamics cannot be evaluated there (the loop closure does not solve).  Between consecutive samples
    (grid neighbours: :func:`workspace_samples` orders its grid as a serpentine), a sign change of
    ``det J`` or ``det Phi_p`` crosses a singular surface; the crossing is located by bisection on the
    segment and reported as a configuration too.  At most ``limit`` are returned.
    """
    names = tuple(q.name for q in dyn.q)
    found, meas = [], []
    for i, q in enumerate(qs):
        detj, delta, probs = _measures(dyn, f, q)
        meas.append((detj, delta))
        found += [Singularity(tuple(float(v) for v in q), names, w, d, i) for w, d in probs]
    deltas = [abs(m[1]) for m in meas if m[1] is not None]
    dmax = max(deltas, default=0.0)
    for i, (_, delta) in enumerate(meas):
        if delta is not None and abs(delta) * SINGULAR_COND <= dmax:
            found.append(Singularity(tuple(float(v) for v in qs[i]), names, "Phi_p", f"det Phi_p = {delta:.3g}", i))
    flagged = {s.index for s in found}
    for i in range(len(qs) - 1):
        if i in flagged or i + 1 in flagged or len(found) >= limit:
            continue
        for k, what, fun in ((1, "Phi_p", f.delta), (0, "J", lambda q: np.linalg.det(f.J(q)))):
            a, b = meas[i][k], meas[i + 1][k]
            if a is not None and b is not None and a * b < 0:
                qz = _bisect(fun, np.asarray(qs[i], float), np.asarray(qs[i + 1], float))
                found.append(Singularity(tuple(float(v) for v in qz), names, what,
                                         f"det {what} changes sign between neighbouring samples; 0 here"))
                break
    return found[:limit]


def workspace_samples(dyn: Dynamics, f: JointNumeric, rng: np.random.Generator, max_samples: int = 400,
                      check: bool = True) -> list:
    """Independent-coordinate samples covering the declared workspace.

    A grid (serpentine order, so Newton's method for the inverse kinematics
    can warm-start from the previous point and stays on one branch) for
    ``n <= 3``; random points plus the box corners otherwise.

    With ``check`` (the default), a workspace holding singular configurations (:func:`find_singularities`:
    ``M``, ``J`` or ``Phi_p``) raises :class:`~hapticgen.errors.SingularWorkspaceError`, which names them:
    every stage that samples the workspace inverts these matrices there.  ``hapticgen verify`` samples with
    ``check=False`` and reports the singular configurations as a failed property.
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
        out = [np.array(p) for p in pts]
    else:
        out = _inverse_kinematics(f, pts)
    if check:
        found = find_singularities(dyn, f, out)
        if found:
            raise SingularWorkspaceError(dev.source, workspace_text(dyn), [str(s) for s in found])
    return out


def workspace_text(dyn: Dynamics) -> str:
    """The workspace as text: the declared box, the box of the joint limits (none declared, every independent
    joint has limits), or the default joint box ``[-pi, pi]``."""
    ws = dyn.device.workspace
    if ws is None:
        return "none declared (joint box [-pi, pi])"
    box = ws.space + " " + ", ".join(f"{nm} in [{lo:g}, {hi:g}]" for nm, lo, hi in ws.ranges)
    return f"none declared: {box} (from the joint limits)" if ws.origin == "joint limits" else box


def _inverse_kinematics(f: JointNumeric, pts: np.ndarray) -> list:
    """Joint samples of the task-space points ``pts`` (warm-started; unreachable points are skipped)."""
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


def determinant_scales(dyn: Dynamics, f: JointNumeric, samples: int = 100) -> tuple[float, float]:
    """``(|det J|, |det Phi_p|)`` typical of the declared workspace: their medians over its samples.

    The generated step's singularity test is relative to these (``|det J| <= det_min * scale``), so that one
    dimensionless ``det_min`` fits a device in metres and radians whatever its size: a delta's ``|det Phi_p|``
    is about 1e-11, a pantograph's about 1e-2.  1 where the device has no task Jacobian or no loop.
    """
    qs = workspace_samples(dyn, f, np.random.default_rng(0), samples, check=False)
    dj = [abs(float(np.linalg.det(f.J(q)))) for q in qs] if dyn.J is not None else []
    dp = [abs(float(f.delta(q))) for q in qs] if dyn.kinematics.dependent else []

    def med(v):
        v = [x for x in v if np.isfinite(x) and x > 0]
        return float(f"{np.median(v):.6g}") if v else 1.0
    return med(dj), med(dp)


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
        centre = [(r[1] + r[2]) / 2 for r in ws.ranges]
        try:
            q = f.ik(centre)
        except np.linalg.LinAlgError as exc:
            raise SingularWorkspaceError(dyn.device.source, workspace_text(dyn), [
                f"J (task Jacobian) singular on the way to the workspace centre {centre} ({exc})"]) from exc
    elif ws is not None:
        q = np.array([(r[1] + r[2]) / 2 for r in ws.ranges])
    else:
        q = np.zeros(dyn.n)
    full = f.tree(q)
    kin = dyn.kinematics
    return q, [full[kin.tree.index(p)] for p in kin.dependent]
