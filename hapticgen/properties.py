r"""Properties stage: prove and bound what the adaptive controller relies on.

Property I (symmetry, positive definiteness, bounds m1, m2), Property II
(skew-symmetry of ``dM/dt - 2C``), Property IV (``||C(q, qd)|| <= eta ||qd||``)
and the task Jacobian's conditioning over the declared workspace
(SPEC section 2).  Property III belongs to the parameterization stage.

Proofs are exact: entries are reduced to the normal form of :mod:`hapticgen.model.symbolic`, where zero means
identically zero.  Bounds are sampled estimates over the workspace (dense grid for n <= 3, random points plus
corners otherwise); they are lower bounds of the true extrema over the continuum and the report says so.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from .device.workspace_limits import limit_warnings
from .model.symbolic import TrigRing, christoffel_C
from .model.workspace import SINGULAR_COND, find_singularities, workspace_samples, workspace_text
from .timing import StageTimer

if TYPE_CHECKING:
    from .model.dynamics import Dynamics

#: Condition number of the task Jacobian above which a sample counts as near-singular.
COND_LIMIT = 1e4


@dataclass(frozen=True)
class SkewProof:
    """Result of a symbolic skew-symmetry check of ``N = dM/dt - 2C``.

    Attributes
    ----------
    holds : bool
        Every entry of ``N + N^T`` reduced to exactly zero.
    method : str
        How it was proved.
    failing : tuple of (i, j)
        Entries of ``N + N^T`` that did not reduce to zero.
    """

    holds: bool
    method: str
    failing: tuple = ()


def prove_skew_structural(dyn: Dynamics) -> SkewProof:
    """Exact check of the Christoffel C of ``dyn`` (joint space, any chain).

    For each velocity component ``qd_k`` and parameter ``theta``, the
    coefficient of ``N + N^T`` is ``2 dM_k[i][j] - 2 (Gamma_ijk + Gamma_jik)``
    with the same Christoffel symbols that build C; each is reduced to the
    normal form modulo ``s^2 + c^2 - 1`` (numerators over a common power of
    delta for closed chains) and must be zero.
    """
    n = dyn.n
    ring = dyn.ring
    failing = set()
    for sym in dyn.M.terms:
        D = [dyn.dM[k].terms[sym] for k in range(n)]
        for k in range(n):
            for i in range(n):
                for j in range(i, n):
                    g_ijk = D[k][i][j] + D[j][i][k] - D[i][j][k]  # 2 Gamma_ijk
                    g_jik = D[k][j][i] + D[i][j][k] - D[j][i][k]  # 2 Gamma_jik
                    val = ring.reduce(2 * D[k][i][j] - g_ijk - g_jik)
                    if val != 0:
                        failing.add((i, j))
    sym_fail = set()
    for X in dyn.M.terms.values():
        for i in range(n):
            for j in range(i + 1, n):
                if ring.reduce(X[i][j] - X[j][i]) != 0:
                    sym_fail.add((i, j))
    how = (
        "exact: C from Christoffel symbols of dM/dq_k; every entry of N + N^T, per parameter and velocity "
        "component, reduced to 0 in Q[s, c]/(s^2 + c^2 - 1)"
    )
    if dyn.kinematics.dependent:
        how += (f" (numerators over delta^{dyn.dM[0].power}; passive joints as symbols, total derivatives via "
                "S = -Phi_p^-1 Phi_a)")
    failing |= sym_fail
    return SkewProof(holds=not failing, method=how, failing=tuple(sorted(failing)))


def prove_symmetric(dyn: Dynamics) -> bool:
    """Exact check that ``M - M^T`` reduces to zero."""
    ring = dyn.ring
    n = dyn.n
    return all(
        ring.reduce(X[i][j] - X[j][i]) == 0 for X in dyn.M.terms.values() for i in range(n) for j in range(i + 1, n)
    )


def prove_skew(M: sp.Matrix, C: sp.Matrix, q: Sequence[sp.Symbol], qd: Sequence[sp.Symbol]) -> SkewProof:
    """Exact skew-symmetry check of ``dM/dt - 2C`` for sympy matrices of a serial chain.

    Parameters
    ----------
    M : sympy.Matrix, shape (n, n)
        Polynomial in ``sin(q_i)``, ``cos(q_i)`` and other symbols.
    C : sympy.Matrix, shape (n, n)
        Any candidate Coriolis matrix, polynomial in the same and ``qd``.
    q, qd : sequence of sympy.Symbol, shape (n,)
        Coordinates (all treated as revolute) and velocities.

    Returns
    -------
    SkewProof
    """
    q, qd = list(q), list(qd)
    free = (set().union(*(e.free_symbols for e in list(M) + list(C))) | set(qd)) - set(q)
    extra = sorted(free, key=lambda s: s.name)
    ring = TrigRing(revolute=q, parameters=extra)
    n = len(q)
    Mr = [[ring.from_sympy(M[i, j]) for j in range(n)] for i in range(n)]
    Cr = [[ring.from_sympy(C[i, j]) for j in range(n)] for i in range(n)]
    qdr = [ring.gen(s) for s in qd]
    Md = [[sum((ring.diff(Mr[i][j], q[k]) * qdr[k] for k in range(n)), ring.zero) for j in range(n)]
          for i in range(n)]
    failing = []
    for i in range(n):
        for j in range(i, n):
            v = ring.reduce(2 * Md[i][j] - 2 * Cr[i][j] - 2 * Cr[j][i])
            if v != 0:
                failing.append((i, j))
    return SkewProof(not failing, "exact: N + N^T reduced to 0 in Q[s, c, qd]/(s^2 + c^2 - 1)", tuple(failing))


def skew_numeric(M: Callable[[np.ndarray], np.ndarray], C: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 q0: np.ndarray, v: np.ndarray, rng: np.random.Generator, h: float = 1e-5, trials: int = 4) -> float:
    r"""Largest relative ``|z^T (dM/dt - 2C) z|`` along the path ``q = q0 + t v``.

    ``dM/dt`` by central finite differences; relative to ``s ||z||^2`` with
    ``s = max(||dM/dt||, 2 ||C(q0, v)||, ||M(q0)|| ||v||)`` (Frobenius norms).

    Why this scale: the finite difference carries an error of about ``eps ||M|| / h`` (rounding) plus
    ``h^2 ||d^3 M / dt^3||`` (truncation), which does not vanish where ``dM/dt`` and ``C`` do (a 2R arm
    stretched out, ``sin q2 = 1e-16``): dividing by ``||dM/dt||`` alone turned that rounding into a relative
    error of order 1.  ``||M|| ||v||`` has the units of ``dM/dt`` and ``C`` for revolute joints, is never 0
    (``M`` is positive definite, ``v != 0``), and bounds the rounding term by ``eps / (h ||v||) ~ 1e-11``,
    far below :data:`SKEW_TOL`.  The check keeps its power: an error ``dC`` in ``C`` gives
    ``2 |z^T dC z|``, so a model error above ``SKEW_TOL / 2`` of ``max(||dM/dt||, 2 ||C||, ||M|| ||v||)``
    still fails (a 1 % error in C gives 1e-4 to 5e-3 at random points of planar2r, phantom3 and puma560).

    Parameters
    ----------
    M : callable q -> (n, n)
    C : callable (q, qd) -> (n, n)
    """
    Md = (M(q0 + h * v) - M(q0 - h * v)) / (2 * h)
    Cv = C(q0, v)
    N = Md - 2 * Cv
    scale = max(np.linalg.norm(Md), 2 * np.linalg.norm(Cv), np.linalg.norm(M(q0)) * np.linalg.norm(v), 1e-300)
    worst = 0.0
    for _ in range(trials):
        z = rng.normal(size=len(q0))
        worst = max(worst, abs(z @ N @ z) / (scale * (z @ z)))
    return worst


#: The numeric skew check fails above this (see :func:`skew_numeric` for the scale).
SKEW_TOL = 1e-5


@dataclass(frozen=True)
class Bounds:
    """Sampled bounds over the workspace."""

    m1: float
    m2: float
    eta: float
    samples: int


@dataclass(frozen=True)
class PropertyReport:
    """Everything ``hapticgen verify`` prints.

    Attributes
    ----------
    symmetric, skew : bool
    skew_method : str
    skew_numeric : float
        Largest relative ``|z^T N z|`` found numerically along random paths.
    joint, task, task_with_hand : Bounds or None
    cond_max, det_min : float or None
        Task Jacobian conditioning over the samples.
    singular : tuple
        Near-singular sample configurations (cond > COND_LIMIT or sign change of det J).
    closure_det_min : float or None
        Smallest |det Phi_p| (closed chains).
    timings : dict
    singularities : tuple of Singularity
        Configurations of the workspace where M, J or Phi_p is singular (each a ``[FAIL]`` line).
    warnings : tuple of str
        Where the workspace leaves the joint limits (each a ``[WARN]`` line; they fail nothing).
    """

    device: str
    n: int
    symmetric: bool
    skew: bool
    skew_method: str
    skew_numeric: float
    joint: Bounds
    task: Bounds | None
    task_with_hand: Bounds | None
    cond_max: float | None
    det_min: float | None
    det_sign_change: bool
    singular: tuple
    closure_det_min: float | None
    workspace: str
    timings: dict = field(default_factory=dict)
    singularities: tuple = ()
    warnings: tuple = ()

    @property
    def checks(self) -> dict:
        """Status of every ``[PASS]``/``[FAIL]`` line of :meth:`format` (the result line is their conjunction)."""
        out = {"symmetric": self.symmetric, "pd": self.joint.m1 > 0,
               "skew": self.skew and self.skew_numeric < SKEW_TOL, "singular": not self.singularities}
        if self.task is not None:
            out["pd_task"] = self.task.m1 > 0
        if self.cond_max is not None:
            out["jacobian"] = not self.det_sign_change and self.cond_max <= SINGULAR_COND
        return out

    @property
    def ok(self) -> bool:
        """True when every property holds over the workspace (every line of the report passes)."""
        return all(self.checks.values())

    def format(self, sections: tuple = (), sections_ok: bool = True) -> str:
        """Human-readable report.

        Parameters
        ----------
        sections : tuple of str
            Further checked lines (e.g. Property III of the parameterization stage), printed before
            the timings.
        sections_ok : bool
            Whether those hold; the result line covers them.
        """
        st = {k: "PASS" if v else "FAIL" for k, v in self.checks.items()}
        L = [f"device {self.device}: n = {self.n}, workspace {self.workspace}"]
        L += [f"  [WARN] {w}" for w in self.warnings]
        L.append(f"  [{st['symmetric']}] M symmetric: exact (M - M^T reduced to 0)")
        L.append(f"  [{st['pd']}] M positive definite (joint space): m1 = {self.joint.m1:.6g}, "
                 f"m2 = {self.joint.m2:.6g} [sampled, {self.joint.samples} configurations]")
        if self.task is not None:
            L.append(f"  [{st['pd_task']}] M_x positive definite (task space): m1 = {self.task.m1:.6g}, "
                     f"m2 = {self.task.m2:.6g}")
        if self.task_with_hand is not None:
            L.append(f"         with the nominal hand M_x + M_H: m1 = {self.task_with_hand.m1:.6g}, "
                     f"m2 = {self.task_with_hand.m2:.6g}")
        L.append(f"  [{st['skew']}] dM/dt - 2C skew-symmetric: {self.skew_method}")
        L.append(f"         numerically along random paths (dM/dt by finite differences): max |z^T N z| / "
                 f"(s |z|^2) = {self.skew_numeric:.1e} (tolerance {SKEW_TOL:g}; "
                 "s = max(|dM/dt|, 2 |C|, |M| |qd|))")
        if self.task is not None:
            L.append("         task space: dM_x/dt - 2C_x = J^-T (dM/dt - 2C) J^-1 + W - W^T with "
                     "W = J^-T M J^-1 dJ/dt J^-1, hence skew (congruence)")
        L.append(f"  [PASS] ||C(q, qd)|| <= eta ||qd||: eta = {self.joint.eta:.6g} (joint space, sampled)")
        if self.task is not None:
            L.append(f"         task space: eta_x = {self.task.eta:.6g}")
        if self.cond_max is not None:
            L.append(f"  [{st['jacobian']}] task Jacobian: max cond = {self.cond_max:.4g}, min |det J| = "
                     f"{self.det_min:.4g}"
                     + ("; det J changes sign inside the workspace (singular surface)" if self.det_sign_change else ""))
            for cfg in self.singular[:5]:
                L.append(f"         near-singular at {cfg}")
        if self.closure_det_min is not None:
            L.append(f"         loop closure: min |det Phi_p| = {self.closure_det_min:.4g}")
        for s in self.singularities[:5]:
            L.append(f"  [FAIL] {s}")
        if len(self.singularities) > 5:
            L.append(f"         ... and {len(self.singularities) - 5} more singular configurations; declare a "
                     "workspace that avoids them")
        L.extend(sections)
        L.append("  times: " + ", ".join(f"{k} {v:.2f} s" for k, v in self.timings.items()))
        L.append("result: " + ("all properties hold" if self.ok and sections_ok else "PROPERTY FAILURE"))
        return "\n".join(L)


def _eta_at(Cfun, q, n, rng, dirs: int = 8) -> float:
    best = 0.0
    cand = [np.eye(n)[k] for k in range(n)] + [v / np.linalg.norm(v) for v in rng.normal(size=(dirs, n))]
    for v in cand:
        best = max(best, np.linalg.norm(Cfun(q, v), 2))
    return best


def task_mass_bounds(dyn: Dynamics, qs: Sequence[np.ndarray]) -> tuple[float, float]:
    r"""``(m1, m2)``: the smallest and largest eigenvalue of the task-space mass matrix ``M_x(q)`` over ``qs``.

    The bounds of Property I in task space, :math:`m_1 I \preceq M_x(q) \preceq m_2 I` on the samples
    (the device alone, no hand) [kg]; the control stage sets its loop gains from them.
    """
    tn = dyn.task.numeric()
    ev = np.array([np.linalg.eigvalsh(tn.M(q))[[0, -1]] for q in qs])
    return float(ev[:, 0].min()), float(ev[:, 1].max())


def verify(dyn: Dynamics, samples: int = 400, seed: int = 0,
           progress: Callable[[str, float], None] | None = None) -> PropertyReport:
    """Prove and bound Properties I, II and IV of a derived device.

    Parameters
    ----------
    dyn : Dynamics
    samples : int
        Approximate number of workspace configurations.
    seed : int
        Seed of the random samples (the report is reproducible).
    progress : callable, optional
        ``progress(stage, seconds)``.
    """
    rng = np.random.default_rng(seed)
    timer = StageTimer(progress)
    tick, timings = timer.tick, timer.timings

    symmetric = prove_symmetric(dyn)
    proof = prove_skew_structural(dyn)
    tick("proofs")
    f = dyn.joint.numeric()
    qs = workspace_samples(dyn, f, rng, samples, check=False)
    if not qs:
        raise ValueError(f"{dyn.device.source}: no workspace configuration could be reached")
    found = find_singularities(dyn, f, qs)
    # bounds over the samples where the matrices they use can be evaluated (joint) and inverted (task)
    bad_joint = {s.index for s in found if s.what == "Phi_p"}
    bad_task = {s.index for s in found}
    qj = [q for i, q in enumerate(qs) if i not in bad_joint]
    tick("workspace samples")
    n = dyn.n
    skew_num, ev, eta = 0.0, np.full((1, 2), np.nan), np.nan
    if qj:
        for q in qj[:: max(1, len(qj) // 25)]:
            skew_num = max(skew_num, skew_numeric(f.M, f.C, q, rng.normal(size=n), rng))
        ev = np.array([np.linalg.eigvalsh(f.M(q))[[0, -1]] for q in qj])
        eta = max(_eta_at(f.C, q, n, rng) for q in qj[:: max(1, len(qj) // 100)])
    joint = Bounds(float(ev[:, 0].min()), float(ev[:, 1].max()), float(eta), len(qj))
    tick("joint bounds")
    task = task_h = cond_max = det_min = closure_min = None
    sign_change, singular = False, []
    qt = [q for i, q in enumerate(qs) if i not in bad_task]
    if dyn.J is not None:
        task, task_h, cond_max, det_min, sign_change, singular = _task_bounds(dyn, f, qs, qt, rng)
        tick("task bounds")
    if dyn.kinematics.dependent and qj:
        closure_min = float(min(abs(f.delta(q)) for q in qj))
    return PropertyReport(
        device=dyn.device.name, n=n, symmetric=symmetric, skew=proof.holds, skew_method=proof.method,
        skew_numeric=float(skew_num), joint=joint, task=task, task_with_hand=task_h, cond_max=cond_max,
        det_min=det_min, det_sign_change=sign_change, singular=tuple(singular), closure_det_min=closure_min,
        workspace=workspace_text(dyn), timings=timings, singularities=tuple(found),
        warnings=limit_warnings(dyn.device, [str(s) for s in dyn.kinematics.tree], map(f.tree, qj)))


def _task_bounds(dyn: Dynamics, f, qs: list, qt: list, rng: np.random.Generator) -> tuple:
    """Task-space bounds over ``qt`` (the samples where J is invertible); J's conditioning over ``qs``."""
    n = dyn.n
    dets, conds, singular = [], [], []
    for q in qs:
        try:
            J = f.J(q)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            continue
        dets.append(np.linalg.det(J))
        conds.append(np.linalg.cond(J) if np.all(np.isfinite(J)) else np.inf)
        if not conds[-1] <= COND_LIMIT:
            singular.append(tuple(round(float(v), 4) for v in q))
    dets = np.array(dets)
    task = task_h = None
    if qt:
        tn = dyn.task.numeric()
        MH = np.diag(dyn.device.hand.mass) if dyn.device.hand is not None else None
        Mx = [tn.M(q) for q in qt]
        evs = np.array([np.linalg.eigvalsh(m)[[0, -1]] for m in Mx])
        etax = max(_eta_at(tn.C, q, n, rng) for q in qt[:: max(1, len(qt) // 100)])
        task = Bounds(float(evs[:, 0].min()), float(evs[:, 1].max()), float(etax), len(qt))
        if MH is not None:
            evh = np.array([np.linalg.eigvalsh(m + MH)[[0, -1]] for m in Mx])
            task_h = Bounds(float(evh[:, 0].min()), float(evh[:, 1].max()), float(etax), len(qt))
    cond_max = float(max(conds)) if conds else float("inf")
    det_min = float(np.min(np.abs(dets))) if dets.size else 0.0
    return task, task_h, cond_max, det_min, bool(np.any(dets > 0) and np.any(dets < 0)), singular


__all__ = ["verify", "prove_skew", "prove_skew_structural", "prove_symmetric", "skew_numeric",
           "PropertyReport", "SkewProof", "Bounds", "christoffel_C"]
