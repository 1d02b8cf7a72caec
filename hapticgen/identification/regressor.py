r"""The parameterization's data and its evaluation: :class:`Parameterization`, the numeric and symbolic ``Y_r``.

Joint space: the column of a physical parameter ``theta_k`` is
``Y_k = M_k qdd_r + C_k(q, qd) qd_r + F_k qd_r + G_k`` with ``M_k, G_k, F_k``
the coefficient matrices of the dynamics stage and ``C_k`` the Christoffel
matrix of ``M_k`` (so qd and qd_r stay separate inputs).  Task space:
``Y_x = J^{-T} Y_q(q, qd, qd_r = J^{-1} xd_r, qdd_r = J^{-1}(xdd_r - Jdot qd_r))``
plus the hand columns (per task axis ``M_H: xdd_r``, ``F_dH: xd_r``,
``K_H: x``, ``f_h*: -1``); no symbolic inverse of J is formed for the
numeric or generated regressor.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from ..model.dynamics import Dynamics
from ..model.evaluators import stacked_evaluator
from ..model.numeric import JointNumeric
from ..model.symbolic import christoffel_C

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


@dataclass(frozen=True)
class Parameterization:
    r"""A linear parameterization ``Y_r theta`` of a device (and hand).

    Attributes
    ----------
    dyn : Dynamics
    space : str
        ``"joint"`` or ``"task"``.
    model : str
        ``"full"`` (device base parameters + hand model with f_h*), ``"device"``
        (device only), or ``"lumped"`` (per task axis M, B, f_h*).
    columns : tuple of Column
        The full (physical) parameter set in column order.
    base : tuple of int
        Indices into ``columns`` of the base (independent) columns.
    beta : dict
        ``(i, j) -> sympy.Expr``: dependent column j = sum_i beta_ij * base column i
        (i, j index ``columns``); beta may depend on geometric parameters.
    theta : tuple of sympy.Symbol, shape (p,)
    theta_nominal, theta_min, theta_max : ndarray, shape (p,)
    gamma : ndarray, shape (p,)
        Suggested adaptation gains (diagonal of Gamma).
    base_expressions : dict
        Base symbol -> expression in the physical parameters.
    verification : str
        How Property III and the grouping were checked.
    mass_bounds : tuple of float, ``(m1, m2)`` or ``()``
        The device's task-space mass bounds over the declared workspace, without the hand [kg]
        (:func:`~hapticgen.identification.bounds.rendered_mass_bounds`); empty in joint space.
    """

    dyn: Dynamics
    space: str
    model: str
    columns: tuple
    base: tuple
    beta: dict
    theta: tuple
    theta_nominal: np.ndarray
    theta_min: np.ndarray
    theta_max: np.ndarray
    gamma: np.ndarray
    base_expressions: dict
    verification: str
    mass_bounds: tuple = field(default=(), compare=False)
    info: dict = field(default_factory=dict, compare=False)

    @property
    def p(self) -> int:
        """Number of (base) parameters."""
        return len(self.theta)

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return self.dyn.n

    @property
    def base_kinds(self) -> tuple:
        """The kind of each base parameter: its kept column's, or ``"exogenous"`` where it regroups f_h*.

        A base parameter whose group contains the exogenous hand force (a constant force regrouped with a
        tip weight, ``MX_paddleR = MX_paddle + fh_x / 109``) carries the hand's push: it is adapted like
        f_h* (no dead zone, no leak toward theta0, which would bias the rendered force).
        """
        out = []
        for i in self.base:
            group = {self.columns[i].kind} | {self.columns[j].kind for (a, j) in self.beta if a == i}
            out.append("exogenous" if "exogenous" in group else self.columns[i].kind)
        return tuple(out)

    def numeric(self) -> RegressorNumeric:
        """Numeric regressor at the nominal geometry."""
        return RegressorNumeric(self)

    @cached_property
    def Y(self) -> sp.Matrix:
        """Symbolic base regressor (joint space only; task space uses ``J^-T`` numerically/in C)."""
        return symbolic_regressor(self)



class _ColumnEvaluator:
    """Evaluates ``M_k, dM_k, G_k, F_k`` of every physical rigid/friction column at once."""

    def __init__(self, dyn: Dynamics, symbols: list):
        n = dyn.n
        P = len(symbols)
        self.P, self.n = P, n
        self.M = (stacked_evaluator(dyn, [dyn.M], symbols, (P, n, n)), dyn.M.power)
        self.D = (stacked_evaluator(dyn, list(dyn.dM), symbols, (P, n, n, n)), dyn.dM[0].power if n else 0)
        self.G = (stacked_evaluator(dyn, [dyn.G], symbols, (P, n)), dyn.G.power)
        self.F = (stacked_evaluator(dyn, [dyn.F], symbols, (P, n, n)), dyn.F.power)

    def Yq(self, jn: JointNumeric, g, qd, qd_r, qdd_r) -> np.ndarray:
        """(n, P) joint-space columns at generator values ``g``."""
        d = jn._delta(g)

        def ev(pair):
            f, power = pair
            out = f(g)
            return out / d**power if power else out

        M, D, G, F = ev(self.M), ev(self.D), ev(self.G), ev(self.F)
        # C_k qd_r = 1/2 sum_{l,j} (D[k,l,i,j] + D[k,j,i,l] - D[k,i,j,l]) qd_l qd_r_j
        Cqr = 0.5 * (np.einsum("klij,l,j->ki", D, qd, qd_r) + np.einsum("kjil,l,j->ki", D, qd, qd_r)
                     - np.einsum("kijl,l,j->ki", D, qd, qd_r))
        Y = np.einsum("kij,j->ki", M, qdd_r) + Cqr + np.einsum("kij,j->ki", F, qd_r) + G
        return Y.T



class RegressorNumeric:
    """Numeric ``Y_r`` of a :class:`Parameterization`.

    ``Y(q, v, v_r, a_r)`` returns the (n, p) base regressor.  In joint space
    ``v = qd, v_r = qd_r, a_r = qdd_r``; in task space ``q`` is still the
    joint configuration and ``v = xd, v_r = xd_r, a_r = xdd_r``.
    ``Y_full`` returns all physical columns.
    """

    def __init__(self, par: Parameterization, values: dict | None = None) -> None:
        self.par = par
        dyn = par.dyn
        self.jn = JointNumeric(dyn, values=values)
        cols = par.columns
        self._dev_idx = [i for i, c in enumerate(cols) if c.kind in ("rigid", "viscous")]
        self._ev = _ColumnEvaluator(dyn, [cols[i].symbol for i in self._dev_idx]) if self._dev_idx else None
        self.n = dyn.n

    def _joint_columns(self, q, qd, qd_r, qdd_r):
        g = self.jn.gens(q)
        out = np.zeros((self.n, len(self.par.columns)))
        if self._ev is not None:
            out[:, self._dev_idx] = self._ev.Yq(self.jn, g, qd, qd_r, qdd_r)
        for i, c in enumerate(self.par.columns):
            if c.kind == "coulomb":
                out[c.axis, i] = np.sign(qd[c.axis])
        return out

    def Y_full(self, q: ArrayLike, v: ArrayLike, v_r: ArrayLike, a_r: ArrayLike) -> np.ndarray:
        """All physical columns, shape (n, len(columns))."""
        q = np.asarray(q, dtype=float)
        v, v_r, a_r = (np.asarray(a, dtype=float) for a in (v, v_r, a_r))
        par = self.par
        has_task = par.dyn.J is not None
        if par.space == "task":
            J = self.jn.J(q)
            qd = np.linalg.solve(J, v)
            qd_r = np.linalg.solve(J, v_r)
            qdd_r = np.linalg.solve(J, a_r - self.jn.Jdot(q, qd) @ qd_r)
            Y = np.linalg.solve(J.T, self._joint_columns(q, qd, qd_r, qdd_r))
            x, xd_r, xdd_r = self.jn.x(q), v_r, a_r
            lift = None
        else:
            qd, qd_r, qdd_r = v, v_r, a_r
            Y = self._joint_columns(q, qd, qd_r, qdd_r)
            if has_task:
                J = self.jn.J(q)
                x, xd_r = self.jn.x(q), J @ qd_r
                xdd_r = J @ qdd_r + self.jn.Jdot(q, qd) @ qd_r
                lift = J.T
            else:
                x, xd_r, xdd_r, lift = q, qd_r, qdd_r, None
        for i, c in enumerate(par.columns):
            if c.kind in ("rigid", "viscous", "coulomb"):
                continue
            col = np.zeros(self.n)
            a = c.axis
            col[a] = {"hand_mass": xdd_r[a], "hand_damping": xd_r[a], "hand_stiffness": x[a], "exogenous": -1.0,
                      "lumped_mass": xdd_r[a], "lumped_damping": xd_r[a]}[c.kind]
            Y[:, i] = lift @ col if lift is not None else col
        return Y

    def Y(self, q: ArrayLike, v: ArrayLike, v_r: ArrayLike, a_r: ArrayLike) -> np.ndarray:
        """Base regressor, shape (n, p)."""
        return self.Y_full(q, v, v_r, a_r)[:, list(self.par.base)]

    def dynamics(self, q: ArrayLike, v: ArrayLike, v_r: ArrayLike, a_r: ArrayLike,
                 theta: ArrayLike | None = None) -> np.ndarray:
        """``Y theta`` (default: nominal base parameters)."""
        th = self.par.theta_nominal if theta is None else np.asarray(theta, dtype=float)
        return self.Y(q, v, v_r, a_r) @ th



def symbolic_regressor(par: Parameterization) -> sp.Matrix:
    """Sympy base regressor ``Y_q(q, qd, qd_r, qdd_r)`` (joint space)."""
    if par.space != "joint":
        raise ValueError("the symbolic regressor is formed in joint space; task space applies J^-T numerically")
    dyn = par.dyn
    ring = dyn.ring
    n = dyn.n
    qd = dyn.qd
    qdr = sp.symbols(" ".join(f"{q.name}_dr" for q in dyn.q), real=True, seq=True)
    qddr = sp.symbols(" ".join(f"{q.name}_ddr" for q in dyn.q), real=True, seq=True)
    den = ring.to_sympy(dyn.delta)
    cols = []
    for i in par.base:
        c = par.columns[i]
        s = c.symbol
        col = sp.zeros(n, 1)
        if c.kind in ("rigid", "viscous"):
            M = dyn.M.terms.get(s)
            if M is not None:
                Ms = sp.Matrix(n, n, lambda a, b, M=M: ring.to_sympy(M[a][b])) / den ** dyn.M.power
                Ds = [sp.Matrix(n, n, lambda a, b, k=k, s=s: ring.to_sympy(dyn.dM[k].terms[s][a][b]))
                      / den ** dyn.dM[k].power for k in range(n)]
                Cs = sp.Matrix(christoffel_C([D.tolist() for D in Ds], list(qd)))
                Gs = sp.Matrix([ring.to_sympy(x) for x in dyn.G.terms[s]]) / den ** dyn.G.power
                col += Ms * sp.Matrix(qddr) + Cs * sp.Matrix(qdr) + Gs
            F = dyn.F.terms.get(s)
            if F is not None:
                Fs = sp.Matrix(n, n, lambda a, b, F=F: ring.to_sympy(F[a][b]))
                col += Fs / den ** dyn.F.power * sp.Matrix(qdr)
        elif c.kind == "coulomb":
            col[c.axis] = sp.sign(qd[c.axis])
        elif c.kind == "exogenous" and dyn.J is None:
            col[c.axis] = -1
        else:
            raise ValueError(f"column {s} needs the task Jacobian; use the numeric regressor")
        cols.append(col)
    return sp.Matrix.hstack(*cols) if cols else sp.zeros(n, 0)

