"""Numeric views of a :class:`~hapticgen.model.dynamics.Dynamics`: fast evaluation at the nominal (or given) parameters.

:class:`JointNumeric` gives ``M``, ``C``, ``G``, ``F``, the task map and the loop closure's passive
coordinates as numpy callables for tests, bounds and simulation; :class:`TaskNumeric` the task-space
dynamics ``M_x = J^{-T} M J^{-1}`` etc.  The ring polynomials are evaluated by
:class:`~hapticgen.model.evaluators.PolyEvaluator` (:mod:`.evaluators`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..device.numeric import TreeFK
from .evaluators import PolyEvaluator, weighted_evaluator

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .dynamics import Dynamics


class JointNumeric:
    """Numeric dynamics at the nominal parameters, in independent coordinates.

    All methods take ``q`` (shape (n,), independent coordinates in the
    device's order) and return numpy arrays.  For closed chains the passive
    joints are solved from the loop closure by Newton's method.
    """

    def __init__(self, dyn: Dynamics, theta: dict | None = None, values: dict | None = None) -> None:
        self.dyn = dyn
        self.n = dyn.n
        kin = dyn.kinematics
        ring = dyn.ring
        weights = dict(dyn.theta_nominal if theta is None else theta)
        # values of the geometric parameters (default: nominal)
        self._values = dict(dyn.device.parameter_values() if values is None else values)
        self._fk = TreeFK(dyn.device) if kin.dependent else None
        self._tree_index = {q: i for i, q in enumerate(kin.tree)}
        ng = len(ring.symbols)

        def ev(quantity):
            return weighted_evaluator(dyn, quantity, weights), quantity.power

        self._M = ev(dyn.M)
        self._G = ev(dyn.G)
        self._F = ev(dyn.F)
        self._dM = [ev(q) for q in dyn.dM]
        if dyn.J is not None:
            self._J = ev(dyn.J)
            self._x = ev(dyn.x)
            self._dJ = [ev(q) for q in dyn.dJ]
        self._delta = PolyEvaluator([dyn.delta], ng, ())
        nc = len(kin.closure)
        self._closure = PolyEvaluator(list(kin.closure), ng, (nc,))
        self._closure_jac = PolyEvaluator(
            [ring.diff(f, p) for f in kin.closure for p in kin.dependent], ng, (nc, len(kin.dependent))
        )
        self._dep_index = [self._tree_index[p] for p in kin.dependent]
        self._ind_index = [self._tree_index[p] for p in kin.independent]
        assembly = dict(dyn.device.assembly)
        self._assembly = np.array([assembly.get(p.name, 0.0) for p in kin.tree])
        self._last = None
        self._memo = (None, None)
        self._dM_memo = (None, None)
        self._dJ_memo = (None, None)
        self._branch = None
        if kin.dependent:
            full, res = self._newton(self._assembly[self._ind_index], self._assembly.copy())
            self._branch = np.sign(self._delta(self._gens_tree(full)))

    def _eval(self, pair, g):
        f, power = pair
        out = f(g)
        return out / self._delta(g) ** power if power else out

    # -- coordinates ---------------------------------------------------------
    def tree(self, q: ArrayLike) -> np.ndarray:
        """Tree coordinates (passive joints solved for closed chains)."""
        q = np.asarray(q, dtype=float).reshape(self.n)
        if self._fk is None:
            return q.copy()
        for start in ((self._last, self._assembly) if self._last is not None else (self._assembly,)):
            full, res = self._newton(q, start.copy())
            # accept only the assembly mode of the declared configuration (sign of det Phi_p)
            if res < 1e-11 and np.sign(self._delta(self._gens_tree(full))) == self._branch:
                self._last = full
                return full
        raise ValueError(f"loop closure cannot be solved at q = {q.tolist()} (residual {res:.3g})")

    def _newton(self, q, full):
        """Newton's method on the passive joints with the exact closure Jacobian."""
        full[self._ind_index] = q
        return self.close_loops(full, self._dep_index, self._closure_jac)

    def close_loops(self, full: np.ndarray, unknown: list, jac: PolyEvaluator) -> tuple[np.ndarray, float]:
        """Newton's method on the loop closure over the tree coordinates ``unknown`` (indices into ``full``,
        changed in place), ``jac`` the closure's Jacobian in those columns; returns ``(full, max |Phi|)``
        (``inf`` if the Newton matrix is singular).  Also the motors' solver (:mod:`hapticgen.model.motors`)."""
        res = prev = np.inf
        for _ in range(30):
            g = self._gens_tree(full)
            r = self._closure(g)
            res = float(np.max(np.abs(r))) if r.size else 0.0
            # converged, diverged, or at the rounding floor (quadratic convergence stalled)
            if res < 2e-16 or not np.isfinite(res) or (res < 1e-13 and res > 0.25 * prev):
                break
            prev = res
            try:
                full[unknown] -= np.linalg.solve(jac(g), r)
            except np.linalg.LinAlgError:
                return full, np.inf
        return full, res

    def gens(self, q: ArrayLike) -> np.ndarray:
        """Values of the ring generators (sin, cos, prismatic q, parameters)."""
        q = np.asarray(q, dtype=float)
        last_q, last_g = self._memo
        if last_q is not None and np.array_equal(last_q, q):
            return last_g
        g = self._gens_tree(self.tree(q))
        self._memo = (q.copy(), g)
        return g

    def _gens_tree(self, qt) -> np.ndarray:
        kin = self.dyn.kinematics
        ring = self.dyn.ring
        vals = []
        for qs in ring.revolute:
            v = qt[self._tree_index[qs]]
            vals += [np.sin(v), np.cos(v)]
        vals += [qt[self._tree_index[qs]] for qs in ring.prismatic]
        vals += [self._values[p] for p in ring.parameters]
        if not vals:
            vals = [0.0]
        del kin
        return np.array(vals, dtype=float)

    # -- quantities ------------------------------------------------------------
    def M(self, q: ArrayLike) -> np.ndarray:
        """Inertia matrix, shape (n, n)."""
        return self._eval(self._M, self.gens(q))

    def dM(self, q: ArrayLike) -> np.ndarray:
        """``dM/dq_k`` stacked, shape (n, n, n) with index k first."""
        g = self.gens(q)
        if self._dM_memo[0] is g:
            return self._dM_memo[1]
        out = np.array([self._eval(f, g) for f in self._dM]).reshape(self.n, self.n, self.n)
        self._dM_memo = (g, out)
        return out

    def dJ(self, q: ArrayLike) -> np.ndarray:
        """``dJ/dq_k`` stacked, shape (n, n, n) with index k first."""
        g = self.gens(q)
        if self._dJ_memo[0] is g:
            return self._dJ_memo[1]
        out = np.array([self._eval(f, g) for f in self._dJ]).reshape(self.n, self.n, self.n)
        self._dJ_memo = (g, out)
        return out

    def Jdot(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """``dJ/dt = sum_k dJ/dq_k qd_k`` (exact)."""
        return np.einsum("kij,k->ij", self.dJ(q), np.asarray(qd, dtype=float))

    def C(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """Christoffel Coriolis/centrifugal matrix, shape (n, n)."""
        D = self.dM(q)
        qd = np.asarray(qd, dtype=float).reshape(self.n)
        return 0.5 * (np.einsum("kij,k->ij", D, qd) + np.einsum("jik,k->ij", D, qd) - np.einsum("ijk,k->ij", D, qd))

    def G(self, q: ArrayLike) -> np.ndarray:
        """Gravity vector, shape (n,)."""
        return self._eval(self._G, self.gens(q))

    def F(self, q: ArrayLike) -> np.ndarray:
        """Viscous friction matrix, shape (n, n) (diagonal for serial chains)."""
        return self._eval(self._F, self.gens(q))

    def J(self, q: ArrayLike) -> np.ndarray:
        """Task Jacobian ``dx/dq``, shape (n, n)."""
        return self._eval(self._J, self.gens(q))

    def x(self, q: ArrayLike) -> np.ndarray:
        """Task coordinates, shape (n,)."""
        return self._eval(self._x, self.gens(q))

    def delta(self, q: ArrayLike) -> float:
        """Determinant of the loop-closure Jacobian w.r.t. the passive joints (1 for serial chains)."""
        return float(self._delta(self.gens(q)))

    def tau(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
        """Inverse dynamics ``M qdd + C qd + F qd + G``."""
        qd = np.asarray(qd, dtype=float)
        return self.M(q) @ qdd + self.C(q, qd) @ qd + self.F(q) @ qd + self.G(q)

    def ik(self, x: ArrayLike, q0: ArrayLike | None = None, tol: float = 1e-12) -> np.ndarray:
        """Independent coordinates that put the task point at ``x`` (Newton)."""
        x = np.asarray(x, dtype=float)
        q = np.array([dict(self.dyn.device.assembly).get(qs.name, 0.0) for qs in self.dyn.q]) if q0 is None \
            else np.asarray(q0, dtype=float).copy()
        for _ in range(60):
            r = self.x(q) - x
            if np.max(np.abs(r)) < tol:
                break
            q = q - np.linalg.solve(self.J(q), r)
        if not np.max(np.abs(self.x(q) - x)) < 1e-9:
            raise ValueError(f"inverse kinematics did not converge for x = {x.tolist()}")
        return q



class TaskNumeric:
    """Numeric task-space dynamics (``M_x``, ``C_x``, ``G_x``, ``F_x``) at ``q``."""

    def __init__(self, joint: JointNumeric) -> None:
        self.joint = joint
        self.n = joint.n

    def Jdot(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """``dJ/dt`` at ``(q, qd)``."""
        return self.joint.Jdot(q, qd)

    def M(self, q: ArrayLike) -> np.ndarray:
        """``M_x = J^-T M J^-1`` at ``q``."""
        Ji = np.linalg.inv(self.joint.J(q))
        return Ji.T @ self.joint.M(q) @ Ji

    def C(self, q: ArrayLike, xd: ArrayLike) -> np.ndarray:
        """``C_x(q, xd)``; linear in the task velocity ``xd``."""
        J = self.joint.J(q)
        Ji = np.linalg.inv(J)
        qd = Ji @ np.asarray(xd, dtype=float)
        M = self.joint.M(q)
        return Ji.T @ (self.joint.C(q, qd) - M @ Ji @ self.Jdot(q, qd)) @ Ji

    def G(self, q: ArrayLike) -> np.ndarray:
        """``G_x = J^-T G`` at ``q``."""
        return np.linalg.solve(self.joint.J(q).T, self.joint.G(q))

    def F(self, q: ArrayLike) -> np.ndarray:
        """``F_x = J^-T F J^-1`` at ``q``."""
        Ji = np.linalg.inv(self.joint.J(q))
        return Ji.T @ self.joint.F(q) @ Ji

