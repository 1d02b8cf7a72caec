r"""Parameterization stage: the Slotine–Li regressor ``Y_r`` and a minimal parameter set.

Property III of the paper (eq. 6):

.. math::

    M(x)\ddot x_r + C(x, \dot x)\dot x_r + F_d \dot x_r + G(x) - f_h^* = Y_r(x, \dot x, \dot x_r, \ddot x_r)\,\theta .

Joint space: the column of a physical parameter ``theta_k`` is
``Y_k = M_k qdd_r + C_k(q, qd) qd_r + F_k qd_r + G_k`` with ``M_k, G_k, F_k``
the coefficient matrices of the dynamics stage and ``C_k`` the Christoffel
matrix of ``M_k`` (so qd and qd_r stay separate inputs).  Task space:
``Y_x = J^{-T} Y_q(q, qd, qd_r = J^{-1} xd_r, qdd_r = J^{-1}(xdd_r - Jdot qd_r))``
plus the hand columns (per task axis ``M_H: xdd_r``, ``F_dH: xd_r``,
``K_H: x``, ``f_h*: -1``); no symbolic inverse of J is formed for the
numeric or generated regressor.

Base parameters (after Gautier): the full regressor is sampled at random
states (and random geometry, so that symbolic lengths are generic), columns
are taken greedily in a fixed order (per body ``ZZ, YZ, XZ, YY, XY, XX, MZ,
MY, MX, m``, proximal bodies first, so that classical groupings such as
``ZZ1R = ZZ1 + l1^2 m2`` appear), and every dependent column is expressed
as ``W_j = sum_i beta_ij W_i``.  For symbolic geometry ``beta`` is fitted as
a polynomial in the geometric parameters.  The grouping is then verified:
exactly in the ring for serial chains, numerically on the constraint
manifold at fresh geometry for closed chains (where passive angles make the
polynomial form non-unique).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property

import numpy as np
import sympy as sp

from ..model.dynamics import INERTIAL_NAMES, Dynamics
from ..model.spaces import JointNumeric, PolyEvaluator, _flatten

#: Order in which a body's parameters are offered as base columns.
COLUMN_ORDER = ("ZZ", "YZ", "XZ", "YY", "XY", "XX", "MZ", "MY", "MX", "m")

#: Default bounds of the hand model and the exogenous force (per task axis).  The hand-mass bound
#: is the largest hand mass the admittance loop is designed for (see ``hand_mass_max`` of
#: :func:`parameterize`): the hand's inertial force reaches the VE through the force sensor, and the
#: loop gain ``M_hat M_H / ((M + M_H) m_tool)`` must stay below 1, so a mass estimate allowed to
#: grow without bound destabilizes contact (SPEC section 6).
HAND_BOUNDS = {"MH": (0.0, 0.2), "BH": (0.0, 20.0), "KH": (0.0, 1000.0), "fh": (-40.0, 40.0)}

#: Default Gamma of the lumped model (paper, Table 1): M, B, f_h*.
LUMPED_GAMMA = (200.0, 1400.0, 4000.0)


@dataclass(frozen=True)
class Column:
    """One physical parameter (regressor column) of the full model.

    Attributes
    ----------
    symbol : sympy.Symbol
    kind : str
        ``rigid``, ``viscous``, ``coulomb``, ``hand_mass``, ``hand_damping``,
        ``hand_stiffness``, ``exogenous`` or ``lumped_mass``/``lumped_damping``.
    nominal, lower, upper : float
    axis : int
        Task axis (hand and lumped columns), joint index (friction), -1 otherwise.
    """

    symbol: sp.Symbol
    kind: str
    nominal: float
    lower: float
    upper: float
    axis: int = -1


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
    info: dict = field(default_factory=dict, compare=False)

    @property
    def p(self) -> int:
        """Number of (base) parameters."""
        return len(self.theta)

    @property
    def n(self) -> int:
        return self.dyn.n

    def numeric(self) -> RegressorNumeric:
        """Numeric regressor at the nominal geometry."""
        return RegressorNumeric(self)

    @cached_property
    def Y(self) -> sp.Matrix:
        """Symbolic base regressor (joint space only; task space uses ``J^-T`` numerically/in C)."""
        return symbolic_regressor(self)


# -----------------------------------------------------------------------------
# numeric evaluation of the full regressor


class _ColumnEvaluator:
    """Evaluates ``M_k, dM_k, G_k, F_k`` of every physical rigid/friction column at once."""

    def __init__(self, dyn: Dynamics, symbols: list):
        ring = dyn.ring
        n = dyn.n
        ng = len(ring.symbols)
        zero = ring.zero
        zM = [[zero] * n for _ in range(n)]
        zG = [zero] * n
        flatM, flatD, flatG, flatF = [], [], [], []
        for s in symbols:
            flatM += _flatten(dyn.M.terms.get(s, zM))[0]
            for k in range(n):
                flatD += _flatten(dyn.dM[k].terms.get(s, zM))[0]
            flatG += list(dyn.G.terms.get(s, zG))
            flatF += _flatten(dyn.F.terms.get(s, zM))[0]
        P = len(symbols)
        self.P, self.n = P, n
        self.M = (PolyEvaluator(flatM, ng, (P, n, n)), dyn.M.power)
        self.D = (PolyEvaluator(flatD, ng, (P, n, n, n)), dyn.dM[0].power if n else 0)
        self.G = (PolyEvaluator(flatG, ng, (P, n)), dyn.G.power)
        self.F = (PolyEvaluator(flatF, ng, (P, n, n)), dyn.F.power)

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

    def __init__(self, par: Parameterization, values: dict | None = None):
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

    def Y_full(self, q, v, v_r, a_r) -> np.ndarray:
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

    def Y(self, q, v, v_r, a_r) -> np.ndarray:
        """Base regressor, shape (n, p)."""
        return self.Y_full(q, v, v_r, a_r)[:, list(self.par.base)]

    def dynamics(self, q, v, v_r, a_r, theta=None) -> np.ndarray:
        """``Y theta`` (default: nominal base parameters)."""
        th = self.par.theta_nominal if theta is None else np.asarray(theta, dtype=float)
        return self.Y(q, v, v_r, a_r) @ th


# -----------------------------------------------------------------------------
# construction


def _physical_columns(dyn: Dynamics, space: str, model: str, hand: bool, friction: bool, coulomb: bool,
                      uncertainty: float, hand_mass_max: float) -> list:
    dev = dyn.device
    cols = []
    n = dyn.n
    axis_names = (["xyz"[a] for a in dev.task.axes] if (space == "task" and dev.task is not None)
                  else [q.name for q in dyn.q])
    if dev.task is not None:
        axis_names = ["xyz"[a] for a in dev.task.axes]
    if model == "lumped":
        f = dyn.joint.numeric()
        tn = dyn.task.numeric() if (dyn.J is not None and space == "task") else None
        from ..properties import workspace_samples

        qs = workspace_samples(dyn, f, np.random.default_rng(0), 200)
        diag = np.array([np.diag(tn.M(q) if tn is not None else f.M(q)) for q in qs])
        fdiag = np.array([np.diag(tn.F(q) if tn is not None else f.F(q)) for q in qs])
        hand_m = np.array(dev.hand.mass) if (dev.hand is not None) else np.zeros(n)
        hand_b = np.array(dev.hand.damping) if (dev.hand is not None) else np.zeros(n)
        for a in range(n):
            lo, hi, mid = diag[:, a].min(), diag[:, a].max(), np.median(diag[:, a])
            name = axis_names[a]
            # per axis, from the model's own workspace bounds m1 <= M_aa <= m2 (SPEC section 6)
            cols.append(Column(sp.Symbol(f"M_{name}", real=True), "lumped_mass", float(mid + hand_m[a]),
                               float(0.8 * lo), float(hi + hand_mass_max), a))
            b = float(np.median(fdiag[:, a]) + hand_b[a])
            cols.append(Column(sp.Symbol(f"B_{name}", real=True), "lumped_damping", b, 0.0,
                               float(2 * b + 10.0), a))
            cols.append(Column(sp.Symbol(f"fh_{name}", real=True), "exogenous", 0.0, *HAND_BOUNDS["fh"], a))
        return cols
    # rigid-body parameters, per body in COLUMN_ORDER
    by_body: dict = {}
    for s in dyn.theta:
        if s.name.startswith("fv_"):
            continue
        kind, body = s.name.split("_", 1)
        by_body.setdefault(body, {})[kind] = s
    for body in [b.name for b in dev.bodies]:
        params = by_body.get(body, {})
        groups = {"m": ("m",), "first": ("MX", "MY", "MZ"), "inertia": ("XX", "XY", "XZ", "YY", "YZ", "ZZ")}
        ref = {}
        for g, names in groups.items():
            vals = [abs(dyn.theta_nominal[params[nm]]) for nm in names if nm in params]
            ref[g] = max(vals) if vals else 0.0
        for kind in COLUMN_ORDER:
            if kind not in params:
                continue
            s = params[kind]
            nom = dyn.theta_nominal[s]
            g = next(k for k, v in groups.items() if kind in v)
            half = max(uncertainty * abs(nom), uncertainty * ref[g], 1e-9)
            lo, hi = nom - half, nom + half
            if kind == "m":
                lo = max(lo, 0.0)
            cols.append(Column(s, "rigid", nom, lo, hi))
    if friction:
        for t, j in enumerate(dev.movable_joints):
            s = sp.Symbol(f"fv_{j.name}", real=True)
            if s in dyn.theta_nominal:
                nom = dyn.theta_nominal[s]
                cols.append(Column(s, "viscous", nom, 0.5 * nom if nom > 0 else 0.0, 2 * nom if nom > 0 else 0.01, t))
    if coulomb:
        if dyn.kinematics.dependent:
            raise ValueError("Coulomb friction columns are supported for serial chains only")
        for k, j in enumerate(dev.movable_joints):
            cols.append(Column(sp.Symbol(f"fc_{j.name}", real=True), "coulomb", float(j.friction), 0.0,
                               max(2 * float(j.friction), 0.01), k))
    if hand:
        h = dev.hand
        for a in range(n):
            name = axis_names[a]
            for key, kind, nom in (("MH", "hand_mass", h.mass[a] if h else 0.0),
                                   ("BH", "hand_damping", h.damping[a] if h else 0.0),
                                   ("KH", "hand_stiffness", h.stiffness[a] if h else 0.0)):
                lo_b, hi_b = HAND_BOUNDS[key]
                if key == "MH":
                    hi_b = hand_mass_max
                cols.append(Column(sp.Symbol(f"{key}_{name}", real=True), kind, float(nom), lo_b, hi_b, a))
    if hand:  # the exogenous hand force f_h* belongs to the hand model
        for a in range(n):
            cols.append(Column(sp.Symbol(f"fh_{axis_names[a]}", real=True), "exogenous", 0.0, *HAND_BOUNDS["fh"], a))
    return cols


_WS_CACHE: dict = {}


def _sample_states(dyn: Dynamics, jn: JointNumeric, rng, count: int, space: str) -> list:
    from ..properties import workspace_samples

    # the workspace configurations (inverse kinematics on a grid) depend only on the device and
    # its geometry values: compute them once per (device, geometry)
    key = (dyn.device.fingerprint(), tuple(sorted((s.name, float(v)) for s, v in jn._values.items())),
           max(count, 50))
    if key not in _WS_CACHE:
        _WS_CACHE[key] = workspace_samples(dyn, jn, np.random.default_rng(0), max(count, 50))
    qs = _WS_CACHE[key]
    idx = rng.choice(len(qs), size=count, replace=len(qs) < count)
    out = []
    for i in idx:
        v = rng.normal(size=dyn.n)
        out.append((qs[i], v, rng.normal(size=dyn.n), rng.normal(size=dyn.n)))
    return out


def _stack(rn: RegressorNumeric, states) -> np.ndarray:
    return np.vstack([rn.Y_full(*s) for s in states])


def _greedy_independent(W: np.ndarray, tol: float = 1e-9):
    """Indices of columns that raise the rank, in order; and those that are identically zero."""
    norms = np.linalg.norm(W, axis=0)
    scale = norms.max() if norms.size else 1.0
    basis = np.zeros((W.shape[0], 0))
    keep, zero = [], []
    for j in range(W.shape[1]):
        if norms[j] <= 1e-12 * scale:
            zero.append(j)
            continue
        w = W[:, j] / norms[j]
        r = w - basis @ (basis.T @ w)
        r = r - basis @ (basis.T @ r)  # re-orthogonalize
        if np.linalg.norm(r) > tol * 1e3:
            keep.append(j)
            basis = np.hstack([basis, (r / np.linalg.norm(r))[:, None]])
    return keep, zero


def _rational(x: float, max_den: int = 10**6) -> sp.Rational:
    f = Fraction(float(x)).limit_denominator(max_den)
    return sp.Rational(f.numerator, f.denominator)


def parameterize(dyn: Dynamics, space: str | None = None, hand: bool | None = None, friction: bool = True,
                 coulomb: bool = False, model: str = "full", uncertainty: float = 0.2, seed: int = 0,
                 base: bool = True, hand_mass_max: float | None = None,
                 gamma_mass: float = LUMPED_GAMMA[0], gamma_damping: float = LUMPED_GAMMA[1]) -> Parameterization:
    """Build the linear parameterization of a derived device.

    Parameters
    ----------
    dyn : Dynamics
    space : {"task", "joint"}, optional
        Default: the device's task space if it declares one, else joint space.
    hand : bool, optional
        Include the hand's M_H, F_dH, K_H and the exogenous force f_h* (default: True
        if the device declares a hand).
    friction : bool
        Include joint viscous friction columns.
    coulomb : bool
        Include Coulomb friction columns ``sign(qd_j)`` (serial chains).
    model : {"full", "device", "lumped"}
        ``full``: device base parameters (+ hand: M_H, F_dH, K_H and f_h*); ``device``:
        device base parameters only; ``lumped``: per task axis ``[M, B, f_h*]`` with regressor row
        ``[xdd_r, xd_r, -1]`` (the paper's experiments).
    uncertainty : float
        Relative half-width of the default bounds of rigid-body parameters.
    seed : int
        Seed of the random samples (results are reproducible).
    base : bool
        Reduce to base parameters (otherwise every non-zero column is kept).
    hand_mass_max : float, optional
        Upper bound [kg] of the adapted hand mass per axis, and the margin the lumped mass bounds
        allow above the device's own workspace maximum of ``M_aa``: lumped ``M_a`` is bounded by
        ``[0.8 m1_a, m2_a + hand_mass_max]``.  Default ``max(0.2, 1.5 * nominal hand mass)``.
    gamma_mass, gamma_damping : float
        Adaptation gains of the paper's lumped mass and damping (Table 1: 200, 1400).  The full
        model's rigid-body and friction parameters get gains of the same effect: parameter ``k``
        with task-space inertia sensitivity ``mu_k`` (RMS over the workspace of
        ``||Y_k(q, 0, 0, e_a)||`` over the unit accelerations ``e_a``) gets
        ``Gamma_k = gamma_mass / (N mu_k^2)``, ``N`` the number of such parameters, so that the
        rendered mass they adapt together moves as fast as the lumped mass does; friction
        parameters likewise with ``Y_k(q, 0, e_a, 0)`` and ``gamma_damping``.

    Returns
    -------
    Parameterization
    """
    if model not in ("full", "device", "lumped"):
        raise ValueError(f"model must be 'full', 'device' or 'lumped', found {model!r}")
    if space is None:
        space = "task" if dyn.J is not None else "joint"
    if space not in ("task", "joint"):
        raise ValueError(f"space must be 'task' or 'joint', found {space!r}")
    if space == "task" and dyn.J is None:
        raise ValueError(f"{dyn.device.source}: no task space declared (use space='joint')")
    if hand is None:
        hand = dyn.device.hand is not None and model == "full"
    if model == "device":
        hand = False
    rng = np.random.default_rng(seed)
    if hand_mass_max is None:
        nominal_hand = max(dyn.device.hand.mass) if dyn.device.hand is not None else 0.0
        hand_mass_max = max(HAND_BOUNDS["MH"][1], 1.5 * nominal_hand)
    if not hand_mass_max >= 0:
        raise ValueError(f"hand_mass_max must be >= 0, found {hand_mass_max!r}")
    cols = _physical_columns(dyn, space, model, hand, friction, coulomb, uncertainty, float(hand_mass_max))
    P = len(cols)
    shell = Parameterization(dyn=dyn, space=space, model=model, columns=tuple(cols), base=tuple(range(P)),
                             beta={}, theta=(), theta_nominal=np.zeros(0), theta_min=np.zeros(0),
                             theta_max=np.zeros(0), gamma=np.zeros(0), base_expressions={}, verification="")
    nominal_values = dyn.device.parameter_values()
    geo = list(dyn.ring.parameters)
    n_states = max(30, 2 * P // max(dyn.n, 1) + 10)

    def W_at(values, count=n_states):
        """Full regressor stacked at random states sampled for this geometry."""
        rn = RegressorNumeric(shell, values)
        return _stack(rn, _sample_states(dyn, rn.jn, rng, count, space))

    # closed chains only close near the nominal geometry: perturb less
    spread = 0.05 if dyn.kinematics.dependent else 0.3

    def random_geometry():
        return {s: v * rng.uniform(1 - spread, 1 + spread) for s, v in nominal_values.items()}

    # structure at a generic geometry (symbolic lengths perturbed)
    W_gen = W_at(random_geometry() if geo else nominal_values)
    if base:
        keep, zero = _greedy_independent(W_gen)
    else:
        norms = np.linalg.norm(W_gen, axis=0)
        zero = [j for j in range(P) if norms[j] <= 1e-12 * norms.max()]
        keep = [j for j in range(P) if j not in zero]
    rank = int(np.linalg.matrix_rank(W_gen / np.maximum(np.linalg.norm(W_gen, axis=0), 1e-300)))
    dependent = [j for j in range(P) if j not in keep and j not in zero]

    # beta: dependent = W_keep @ beta; support from least squares at the nominal geometry,
    # values exact by coefficient matching where the ring form is canonical (serial chains)
    beta = {}
    exact_cols, numeric_cols = [], []
    lift_cache: dict = {}   # products of hand tables with powers of det(Phi_p), shared by the exact checks
    if dependent:
        W_nom = W_at(nominal_values)
        B = np.linalg.lstsq(W_nom[:, keep], W_nom[:, dependent], rcond=None)[0]
        for b_idx, j in enumerate(dependent):
            scale = np.linalg.norm(W_nom[:, j]) / np.maximum(np.linalg.norm(W_nom[:, keep], axis=0), 1e-300)
            support = [i for a, i in enumerate(keep) if abs(B[a, b_idx]) > 1e-9 * scale[a]]
            sol = None
            # exact coefficient matching in the ring: for closed chains an identity of the
            # numerators in the free ring is sufficient (it then holds on the constraint manifold);
            # relations that hold only on the manifold fall back to least squares
            # (hand columns: serial chains with a task map, see _column_tables)
            sol = _exact_beta(dyn, cols, j, support, nominal_values, lift_cache)
            if sol is not None:
                exact_cols.append(j)
                beta.update({(i, j): v for i, v in sol.items()})
            else:
                numeric_cols.append(j)
                for a, i in enumerate(keep):
                    if i in support:
                        beta[(i, j)] = sp.Rational(f"{B[a, b_idx]:.12g}")
    how_beta = f"{len(exact_cols)} dependent column(s) regrouped exactly by coefficient matching"
    if numeric_cols:
        how_beta += (f", {len(numeric_cols)} by least squares at the nominal geometry (12 significant digits"
                     + ("; valid at the nominal values of " + ", ".join(map(str, geo)) if geo else "") + ")")

    # base parameters
    theta, nom, lo, hi, gamma, exprs = [], [], [], [], [], {}
    kinds_gamma = {"lumped_mass": LUMPED_GAMMA[0], "lumped_damping": LUMPED_GAMMA[1], "exogenous": LUMPED_GAMMA[2],
                   "hand_mass": LUMPED_GAMMA[0], "hand_damping": LUMPED_GAMMA[1], "hand_stiffness": LUMPED_GAMMA[1]}
    corners = [nominal_values]
    if geo:
        dev_params = {p.symbol: p for p in dyn.device.parameters}
        corners += [dict(zip(geo, c)) for c in itertools.product(*[(dev_params[s].lower, dev_params[s].upper)
                                                                      for s in geo])]
    for i in keep:
        c = cols[i]
        group = [(j, beta[(i, j)]) for j in dependent if (i, j) in beta]
        expr = c.symbol + sum((b * cols[j].symbol for j, b in group), sp.Integer(0))
        sym = c.symbol if not group else sp.Symbol(c.symbol.name + "R", real=True)
        exprs[sym] = expr
        theta.append(sym)
        nv = c.nominal + sum(float(b.subs(nominal_values)) * cols[j].nominal for j, b in group)
        lows, highs = [], []
        for gv in corners:
            l_, h_ = c.lower, c.upper
            for j, b in group:
                bv = float(b.subs(gv))
                l_ += min(bv * cols[j].lower, bv * cols[j].upper)
                h_ += max(bv * cols[j].lower, bv * cols[j].upper)
            lows.append(l_)
            highs.append(h_)
        nom.append(nv)
        lo.append(min(lows))
        hi.append(max(highs))
        gamma.append(kinds_gamma.get(c.kind, 1.0))

    par = Parameterization(
        dyn=dyn, space=space, model=model, columns=tuple(cols), base=tuple(keep), beta=beta, theta=tuple(theta),
        theta_nominal=np.array(nom), theta_min=np.array(lo), theta_max=np.array(hi), gamma=np.array(gamma),
        base_expressions=exprs, verification="",
        info={"rank": rank, "zero_columns": [cols[j].symbol for j in zero], "samples": n_states,
              "dependent": [cols[j].symbol for j in dependent], "beta_method": how_beta,
              "exact_columns": [cols[j].symbol for j in exact_cols],
              "numeric_columns": [cols[j].symbol for j in numeric_cols]},
    )
    if model != "lumped":
        par = _with_scaled_gamma(par, gamma_mass, gamma_damping)
    verification = _verify_grouping(par, rng, lift_cache)
    return _replace(par, verification)


def _with_scaled_gamma(par: Parameterization, gamma_mass: float, gamma_damping: float) -> Parameterization:
    """``Gamma_k = gamma / (N mu_k^2)`` for rigid-body and friction parameters (see :func:`parameterize`)."""
    from ..properties import workspace_samples

    dyn = par.dyn
    rn = par.numeric()
    qs = workspace_samples(dyn, rn.jn, np.random.default_rng(0), 25)
    n, p = dyn.n, par.p
    zero = np.zeros(n)
    mass2, damp2 = np.zeros(p), np.zeros(p)
    for q in qs:
        for a in range(n):
            e = np.eye(n)[a]
            mass2 += np.sum(rn.Y(q, zero, zero, e) ** 2, axis=0)
            damp2 += np.sum(rn.Y(q, zero, e, zero) ** 2, axis=0)
    mass2 /= len(qs)
    damp2 /= len(qs)
    kinds = [par.columns[i].kind for i in par.base]
    gamma = np.array(par.gamma, dtype=float)
    for kind, mu2, g in (("rigid", mass2, gamma_mass), ("viscous", damp2, gamma_damping)):
        idx = [k for k in range(p) if kinds[k] == kind and mu2[k] > 1e-12 * max(mu2.max(), 1e-300)]
        for k in idx:
            gamma[k] = float(f"{g / (len(idx) * mu2[k]):.6g}")
    return dataclasses.replace(par, gamma=gamma)


HAND_KINDS = ("hand_mass", "hand_damping", "hand_stiffness", "exogenous")


def _column_tables(dyn, col):
    r"""Joint-form ``(M, G, F)`` of one column: ``(numerator, power of det(Phi_p))`` or ``None`` each.

    Device columns come from the dynamics stage.  A hand column of axis ``a`` enters the joint
    equations through ``J^T`` with ``xd_r = J qd_r`` and ``xdd_r = J qdd_r + Jdot qd_r``:
    ``hand_mass`` is a point-mass term ``M = J^T e_a e_a^T J`` (whose Christoffel matrix is
    ``J^T e_a e_a^T Jdot``, so M determines the column), ``hand_damping`` ``F = J^T e_a e_a^T J``,
    ``hand_stiffness`` ``G = J^T e_a x_a`` and ``exogenous`` ``G = -J^T e_a``.  For serial chains
    every power is 0.  Returns ``None`` for columns without a polynomial joint form (Coulomb;
    hand columns of a device without a task map).  See :func:`_common_tables`.
    """
    if col.kind in ("rigid", "viscous"):
        return [(q.terms[col.symbol], q.power) if col.symbol in q.terms else None for q in (dyn.M, dyn.G, dyn.F)]
    if col.kind not in HAND_KINDS or dyn.J is None:
        return None
    ring, n, a = dyn.ring, dyn.n, col.axis
    Ja, pJ = dyn.J.terms[None][a], dyn.J.power
    outer = [[ring.reduce(Ja[i] * Ja[j]) for j in range(n)] for i in range(n)]
    if col.kind == "hand_mass":
        return [(outer, 2 * pJ), None, None]
    if col.kind == "hand_damping":
        return [None, None, (outer, 2 * pJ)]
    if col.kind == "hand_stiffness":
        xa = dyn.x.terms[None][a]
        return [None, ([ring.reduce(Ja[i] * xa) for i in range(n)], pJ + dyn.x.power), None]
    return [None, ([-Ja[i] for i in range(n)], pJ), None]


def _common_tables(dyn, tables: list, keys: list | None = None, cache: dict | None = None) -> list:
    """Numerators of several columns' tables over a common power of ``det(Phi_p)`` per quantity
    (multiplying by ``det(Phi_p)^k``), so that they compare entry by entry; ``None`` kept.

    ``keys`` (one hashable per table, e.g. the column symbol) and ``cache`` memoize the products."""
    ring = dyn.ring
    top = [max((t[e][1] for t in tables if t[e] is not None), default=0) for e in range(3)]
    out = []
    for i, t in enumerate(tables):
        row = []
        for e in range(3):
            if t[e] is None:
                row.append(None)
                continue
            X, power = t[e]
            if power == top[e]:
                row.append(X)
                continue
            key = None if keys is None or cache is None else (keys[i], e, top[e])
            if key is not None and key in cache:
                row.append(cache[key])
                continue
            f = dyn.delta ** (top[e] - power)
            lifted = ([[ring.reduce(x * f) for x in r] for r in X] if isinstance(X[0], list)
                      else [ring.reduce(x * f) for x in X])
            if key is not None:
                cache[key] = lifted
            row.append(lifted)
        out.append(row)
    return out


def _motion_coefficients(ring, tables, n_motion):
    """Coefficient table of one column: {(quantity, entry, motion monomial): geometric coefficient (sympy)}."""
    out = {}
    geo_syms = ring.symbols[n_motion:]
    for qi, X in enumerate(tables):
        if X is None:
            continue
        for e, p in enumerate(_iter(X)):
            for mono, coef in ring.reduce(p).terms():
                key = (qi, e, mono[:n_motion])
                g = sp.Rational(int(coef.numerator), int(coef.denominator)) * sp.Mul(
                    *[sym**k for sym, k in zip(geo_syms, mono[n_motion:]) if k])
                out[key] = out.get(key, 0) + g
    return out


def _exact_beta(dyn, cols, j, support, nominal_values, cache: dict | None = None):
    """Solve column j = sum_{i in support} beta_i column i exactly by coefficient matching.

    Works in the normal form of the ring (serial chains), with coefficients in
    Q or, for symbolic geometry, in Q(geometry).  Returns {i: beta} or None if
    no exact solution exists.
    """
    ring = dyn.ring
    n_motion = 2 * len(ring.revolute) + len(ring.prismatic)
    tables = [_column_tables(dyn, cols[k]) for k in [j] + list(support)]
    if any(t is None for t in tables):
        return None
    tables = _common_tables(dyn, tables, [cols[k].symbol for k in [j] + list(support)], cache)
    tj = _motion_coefficients(ring, tables[0], n_motion)
    ti = [_motion_coefficients(ring, t, n_motion) for t in tables[1:]]
    keys = sorted(set(tj).union(*[set(t) for t in ti]))
    A = sp.Matrix([[t.get(k, 0) for t in ti] for k in keys])
    b = sp.Matrix([tj.get(k, 0) for k in keys])
    # pick independent rows numerically (at the nominal geometry), solve exactly, check every row exactly
    An = np.array(A.subs(nominal_values).evalf(), dtype=float) if A.free_symbols else np.array(A, dtype=float)
    rows, basis = [], np.zeros((0, An.shape[1]))
    for r in np.argsort(-np.abs(An).max(axis=1), kind="stable"):
        cand = np.vstack([basis, An[r]])
        if np.linalg.matrix_rank(cand) > len(rows):
            rows.append(int(r))
            basis = cand
        if len(rows) == len(support):
            break
    if len(rows) < len(support):
        return None
    sol = A.extract(rows, list(range(len(support)))).LUsolve(b.extract(rows, [0]))
    sol = sp.Matrix([sp.cancel(x) for x in sol])
    if any(sp.cancel(x) != 0 for x in (A * sol - b)):
        return None
    return {i: sol[k] for k, i in enumerate(support) if sol[k] != 0}


def _replace(par: Parameterization, verification: str) -> Parameterization:
    return dataclasses.replace(par, verification=verification)


def _verify_grouping(par: Parameterization, rng, cache: dict | None = None) -> str:
    """Check ``W_dep = W_base beta`` exactly (serial, device columns) or numerically."""
    dyn = par.dyn
    cols = par.columns
    dependent = [j for j in range(len(cols)) if j not in par.base and cols[j].symbol not in par.info["zero_columns"]]
    exact_ok = None
    involved = sorted(set(dependent) | {i for (i, j) in par.beta})
    tables = {k: _column_tables(dyn, cols[k]) for k in involved}
    if all(t is not None for t in tables.values()) and not par.info.get("numeric_columns"):
        tables = dict(zip(involved, _common_tables(dyn, [tables[k] for k in involved],
                                                   [cols[k].symbol for k in involved], cache)))
        ring = dyn.ring
        exact_ok = True
        for j in dependent:
            group = {i: par.beta[(i, j)] for i in par.base if (i, j) in par.beta}
            den = sp.Integer(1)
            for b in group.values():
                den = sp.lcm(den, sp.fraction(sp.together(b))[1])
            dq = ring.from_sympy(den)
            gq = {i: ring.from_sympy(sp.cancel(b * den)) for i, b in group.items()}
            # M, G, F of every column (M determines the Christoffel part, hence dM/dq is implied; it is
            # compared as well for device columns, whose dM comes separately from the dynamics stage)
            checks = [(lambda k, e=e: tables[k][e]) for e in range(3)]
            if all(cols[k].kind in ("rigid", "viscous") for k in involved):
                checks += [(lambda k, q=q: q.terms.get(cols[k].symbol)) for q in dyn.dM]
            for get in checks:
                Xj = get(j)
                acc = None if Xj is None else _scale(Xj, -dq)
                for i, bq in gq.items():
                    Xi = get(i)
                    if Xi is not None:
                        term = _scale(Xi, bq)
                        acc = term if acc is None else _addn(acc, term)
                if acc is not None and any(ring.reduce(x) != 0 for x in _iter(acc)):
                    exact_ok = False
    # numeric check at fresh geometry and states (always)
    # beta found by least squares holds at the nominal geometry only; exact beta at any geometry
    nominal = dyn.device.parameter_values()
    at_nominal = bool(par.info.get("numeric_columns"))
    values = nominal if at_nominal else {s: v * rng.uniform(0.8, 1.2) for s, v in nominal.items()}
    rn = RegressorNumeric(par, values)
    states = _sample_states(dyn, rn.jn, rng, 20, par.space)
    W = _stack(rn, states)
    Bfull = np.zeros((len(par.base), len(cols)))
    for a, i in enumerate(par.base):
        Bfull[a, i] = 1.0
        for j in range(len(cols)):
            if (i, j) in par.beta:
                Bfull[a, j] = float(par.beta[(i, j)].subs(values))
    resid = np.linalg.norm(W - W[:, list(par.base)] @ Bfull) / max(np.linalg.norm(W), 1e-300)
    par.info["numeric_residual"] = float(resid)
    where = "the nominal geometry" if at_nominal else "a fresh random geometry"
    text = (f"base grouping checked numerically at {where} and fresh states: relative residual {resid:.1e}; "
            f"beta: {par.info['beta_method']}")
    if exact_ok is True:
        hand = any(cols[k].kind in HAND_KINDS for k in involved)
        text = ("Property III exact: Y columns are the parameter coefficients of M, C, F, G"
                + (" (hand columns in joint form through J^T)" if hand else "")
                + "; every dependent column's M, dM/dq, G, F equal sum beta_ij of the base columns' "
                "(reduced to 0 in the ring); " + text)
    elif exact_ok is False:
        text = "EXACT CHECK FAILED: " + text
    elif dyn.kinematics.dependent:
        text += (" (closed chain: relations that hold only on the constraint manifold, where the ring form is not "
                 "unique, are checked numerically)")
    return text


def _scale(X, c):
    return [_scale(x, c) for x in X] if isinstance(X, list) else X * c


def _iter(x):
    if isinstance(x, list):
        for y in x:
            yield from _iter(y)
    else:
        yield x


def _addn(a, b):
    return [_addn(x, y) for x, y in zip(a, b)] if isinstance(a, list) else a + b


def _subn(a, b, ring):
    if a is None:
        return [_subn(None, y, ring) for y in b] if isinstance(b, list) else -b
    if b is None:
        return a
    return [_subn(x, y, ring) for x, y in zip(a, b)] if isinstance(a, list) else a - b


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
                from ..model.spaces import christoffel_C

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


__all__ = ["parameterize", "Parameterization", "RegressorNumeric", "Column", "INERTIAL_NAMES"]


def property_iii_residual(par: Parameterization, samples: int = 10, seed: int = 1) -> float:
    """Largest relative ``|Y_r theta - (M a_r + C v_r + F v_r + G + hand - f_h*)|`` at random states.

    The right-hand side is computed from the numeric dynamics (``M``, ``C``,
    ``F``, ``G`` and, in task space, ``M_x = J^-T M J^-1`` etc.), not from
    the regressor, at the nominal physical parameters; ``theta`` are the
    nominal *base* parameters, so this also checks the regrouping.
    """
    dyn = par.dyn
    rng = np.random.default_rng(seed)
    rn = par.numeric()
    f = rn.jn
    tn = dyn.task.numeric() if dyn.J is not None else None
    cols = {c.symbol: c for c in par.columns}
    use_F = any(c.kind == "viscous" for c in par.columns)
    worst = 0.0
    for q, v, vr, ar in _sample_states(dyn, f, rng, samples, par.space):
        lhs = rn.Y(q, v, vr, ar) @ par.theta_nominal
        if par.model == "lumped":
            rhs = np.zeros(dyn.n)
            for c in par.columns:
                rhs[c.axis] += {"lumped_mass": c.nominal * ar[c.axis], "lumped_damping": c.nominal * vr[c.axis],
                                "exogenous": -c.nominal}[c.kind]
        elif par.space == "task":
            rhs = tn.M(q) @ ar + tn.C(q, v) @ vr + tn.G(q) + (tn.F(q) @ vr if use_F else 0.0)
            x = f.x(q)
        else:
            rhs = f.M(q) @ ar + f.C(q, v) @ vr + f.G(q) + (f.F(q) @ vr if use_F else 0.0)
        if par.model != "lumped":
            # hand terms (diagonal per axis) and -f_h*, from the physical nominal values
            for c in cols.values():
                if c.kind in ("hand_mass", "hand_damping", "hand_stiffness", "exogenous"):
                    a = c.axis
                    if par.space == "task":
                        val = {"hand_mass": ar, "hand_damping": vr, "hand_stiffness": x}.get(c.kind)
                        rhs[a] += -c.nominal if val is None else c.nominal * val[a]
                    else:
                        J = f.J(q) if dyn.J is not None else np.eye(dyn.n)
                        Jd = f.Jdot(q, v) if dyn.J is not None else np.zeros((dyn.n, dyn.n))
                        xv = {"hand_mass": J @ ar + Jd @ vr, "hand_damping": J @ vr,
                              "hand_stiffness": f.x(q) if dyn.J is not None else q}.get(c.kind)
                        e = np.zeros(dyn.n)
                        e[a] = -1.0 if xv is None else xv[a]
                        rhs += J.T @ (c.nominal * e)
            for c in cols.values():
                if c.kind == "coulomb":
                    rhs[c.axis] += c.nominal * np.sign(v[c.axis])
        scale = max(np.max(np.abs(rhs)), 1e-300)
        worst = max(worst, float(np.max(np.abs(lhs - rhs)) / scale))
    return worst


def format_property_iii(par: Parameterization, residual: float) -> str:
    """Lines for ``hapticgen verify`` about Property III of one parameterization."""
    ok = residual < 1e-9 and not par.verification.startswith("EXACT CHECK FAILED")
    counts = {}
    for c in par.columns:
        counts[c.kind] = counts.get(c.kind, 0) + 1
    phys = ", ".join(f"{v} {k}" for k, v in counts.items())
    lines = [
        f"  [{'PASS' if ok else 'FAIL'}] Y_r theta = M a_r + C v_r + F v_r + G (+ hand - f_h*): {par.model} model in "
        f"{par.space} space, p = {par.p} base parameters (of {len(par.columns)} physical: {phys}; "
        f"{len(par.info['zero_columns'])} do not enter, {len(par.info['dependent'])} regrouped)",
        f"         {par.verification}",
        f"         numerically against the dynamics at random (q, v, v_r, a_r): max relative residual {residual:.1e}",
    ]
    return "\n".join(lines)
