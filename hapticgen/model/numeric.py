"""Numeric views of a :class:`~hapticgen.model.dynamics.Dynamics`: fast evaluation at the nominal (or given) parameters.

:class:`PolyEvaluator` evaluates many ring polynomials at once (monomial table, one matrix product);
:class:`JointNumeric` gives ``M``, ``C``, ``G``, ``F``, the task map and the loop closure's passive
coordinates as numpy callables for tests, bounds and simulation; :class:`TaskNumeric` the task-space
dynamics ``M_x = J^{-T} M J^{-1}`` etc.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING

import numpy as np

from ..device.numeric import TreeFK

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .dynamics import Dynamics, Quantity


def row_classes(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Equal rows of a non-negative integer matrix ``X`` (T, m): ``(first, inverse)`` with ``X[first]`` the
    distinct rows (in a fixed order) and ``X[first][inverse] == X``.

    Rows are packed into one integer key per row (column ``j`` in ``bit_length(max X[:, j])`` bits) when the
    widths fit in 62 bits, else compared as raw bytes; either way one 1-D sort instead of ``np.unique``'s
    row-wise lexicographic one.
    """
    if not X.size:
        return np.zeros(0, dtype=np.int64), np.zeros(X.shape[0], dtype=np.int64)
    widths = [max(1, int(m).bit_length()) for m in X.max(axis=0)]
    if sum(widths) <= 62 and X.min() >= 0:
        shifts = np.concatenate(([0], np.cumsum(widths[:-1]))).astype(np.int64)
        key = (X.astype(np.int64) << shifts).sum(axis=1)
    else:
        Xc = np.ascontiguousarray(X, dtype=np.int64)
        key = Xc.view(np.dtype((np.void, Xc.dtype.itemsize * Xc.shape[1]))).ravel()
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    return first.astype(np.int64), inverse.reshape(-1).astype(np.int64)


class _TermTable:
    """Every term of a :class:`Quantity` as arrays, built once and shared by all weightings.

    Rows ``t`` hold the monomial exponents ``E[t]`` (over the ring generators), the float
    coefficient ``coef[t]``, the flat entry ``entry[t]`` and the position ``param[t]`` of the
    term's parameter in ``symbols``.  ``merged`` maps each row to its (entry, monomial) class, so
    that ``sum_k w_k X_k`` is one ``bincount``.
    """

    def __init__(self, quantity: Quantity, ngens: int) -> None:
        E, coef, entry, param = [], [], [], []
        self.symbols = list(quantity.terms)
        self.shape = ()
        for k, X in enumerate(quantity.terms.values()):
            flat, self.shape = flatten(X)
            for e, p in enumerate(flat):
                for mono, c in p.terms():
                    E.append(mono)
                    coef.append(int(c.numerator) / int(c.denominator))
                    entry.append(e)
                    param.append(k)
        self.size = int(np.prod(self.shape)) if self.shape else 1
        self.E = np.array(E, dtype=np.int64).reshape(-1, ngens)
        self.coef = np.array(coef, dtype=float)
        self.entry = np.array(entry, dtype=np.int64)
        self.param = np.array(param, dtype=np.int64)
        keys = np.column_stack([self.entry, self.E])
        first, self.merged = row_classes(keys)
        self.keys_entry, self.keys_E = keys[first, 0], keys[first, 1:]

    def weighted(self, weights: dict, ngens: int) -> PolyEvaluator:
        """Evaluator of ``sum_k w_k X_k`` (the term without a parameter, if any, has weight 1)."""
        w = np.array([1.0 if s is None else float(weights.get(s, 0.0)) for s in self.symbols])
        c = np.bincount(self.merged, weights=self.coef * w[self.param] if self.coef.size else None,
                        minlength=len(self.keys_entry))
        keep = c != 0
        return PolyEvaluator.from_arrays(self.keys_E[keep], c[keep], self.keys_entry[keep], self.size,
                                         self.shape, ngens)


_TABLES: dict = {}


def term_table(quantity: Quantity, ngens: int) -> _TermTable:
    """The (cached) :class:`_TermTable` of ``quantity``; dropped with the quantity."""
    key = id(quantity)
    hit = _TABLES.get(key)
    if hit is not None and hit[0]() is quantity:
        return hit[1]
    table = _TermTable(quantity, ngens)
    _TABLES[key] = (weakref.ref(quantity, lambda _ref, key=key: _TABLES.pop(key, None)), table)
    return table


def weighted_evaluator(dyn: Dynamics, quantity: Quantity, weights: dict) -> PolyEvaluator:
    """Evaluator of ``sum_k w_k X_k`` over a Quantity's terms (shape of the quantity)."""
    ngens = len(dyn.ring.symbols)
    return term_table(quantity, ngens).weighted(weights, ngens)


def stacked_evaluator(dyn: Dynamics, quantities: list, symbols: list, shape: tuple) -> PolyEvaluator:
    """Evaluator of the terms ``X_k`` of ``symbols`` (rows) for each quantity (next axis), unweighted.

    The output has ``shape = (len(symbols), len(quantities)) + entry shape`` flattened in that order
    (``len(quantities)`` may be omitted from ``shape`` when it is 1).
    """
    ngens = len(dyn.ring.symbols)
    E, c, idx = [np.zeros((0, ngens), dtype=np.int64)], [np.zeros(0)], [np.zeros(0, dtype=np.int64)]
    nq = len(quantities)
    for qi, quantity in enumerate(quantities):
        t = term_table(quantity, ngens)
        pos = {s: i for i, s in enumerate(t.symbols)}
        for si, s in enumerate(symbols):
            if s in pos:
                rows = t.param == pos[s]
                E.append(t.E[rows])
                c.append(t.coef[rows])
                idx.append(t.entry[rows] + (si * nq + qi) * t.size)
    return PolyEvaluator.from_arrays(np.concatenate(E), np.concatenate(c), np.concatenate(idx),
                                     int(np.prod(shape)), shape, ngens)


class PolyEvaluator:
    """Evaluate many ring polynomials at once with numpy (no code generation).

    ``value_e = sum_t c_t prod_g x_g ** E_tg`` for every entry e; all
    monomials are stacked so one call does one vectorized product and one
    ``bincount``.
    """

    def __init__(self, polys: list, ngens: int, shape: tuple) -> None:
        E, c, idx = [], [], []
        for e, p in enumerate(polys):
            for mono, coef in p.terms():
                E.append(mono)
                c.append(int(coef.numerator) / int(coef.denominator))
                idx.append(e)
        self._setup(np.array(E, dtype=np.int64).reshape(-1, ngens), np.array(c, dtype=float),
                    np.array(idx, dtype=np.int64), len(polys), shape)

    @classmethod
    def from_arrays(cls, E: np.ndarray, c: np.ndarray, idx: np.ndarray, size: int, shape: tuple,
                    ngens: int) -> PolyEvaluator:
        """An evaluator from exponent rows ``E`` (T, ngens), coefficients ``c`` and flat entries ``idx``."""
        self = cls.__new__(cls)
        self._setup(np.asarray(E, dtype=np.int64).reshape(-1, ngens), np.asarray(c, dtype=float),
                    np.asarray(idx, dtype=np.int64), size, shape)
        return self

    def _setup(self, E, c, idx, size, shape):
        self.c, self.idx, self.size, self.shape = c, idx, size, shape
        # each distinct monomial is evaluated once (the delta's dM/dq: 70,551 terms, 8,343 monomials)
        first, self._mono = row_classes(E)
        monos = E[first]
        self._cols = [g for g in range(E.shape[1]) if monos.size and monos[:, g].any()]
        self._colarr = np.array(self._cols, dtype=np.int64)
        self._kmax = int(monos.max()) if monos.size else 0
        # flat indices into the power table of every used generator: row j of the table is x_g ** k
        self._Ecols = [np.ascontiguousarray(monos[:, g]) + j * (self._kmax + 1) for j, g in enumerate(self._cols)]
        self._nmono = len(first)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if not self.c.size:
            return np.zeros(self.shape)
        # one table of x_g ** k for all used generators (cheaper than a float power per term)
        table = np.empty((len(self._cols), self._kmax + 1))
        table[:, 0] = 1.0
        table[:, 1:] = np.asarray(x, dtype=float)[self._colarr, None]
        table = np.cumprod(table, axis=1).ravel()
        values = np.ones(self._nmono)
        for e in self._Ecols:
            values *= table[e]
        terms = self.c * values[self._mono]
        return np.bincount(self.idx, weights=terms, minlength=self.size).reshape(self.shape)



def flatten(X: list) -> tuple[list, tuple]:
    """A matrix (list of rows) or vector of ring elements -> ``(flat list, shape)``."""
    if isinstance(X[0], list):
        return [x for row in X for x in row], (len(X), len(X[0]))
    return list(X), (len(X),)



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
        res = prev = np.inf
        for _ in range(30):
            g = self._gens_tree(full)
            r = self._closure(g)
            res = float(np.max(np.abs(r)))
            # converged, diverged, or at the rounding floor (quadratic convergence stalled)
            if res < 2e-16 or not np.isfinite(res) or (res < 1e-13 and res > 0.25 * prev):
                break
            prev = res
            try:
                full[self._dep_index] -= np.linalg.solve(self._closure_jac(g), r)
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

