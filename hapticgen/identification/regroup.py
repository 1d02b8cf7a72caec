r"""Identification stage 3: exact regrouping of the dependent columns, ``W_j = sum_i beta_ij W_i``.

The support of ``beta`` comes from least squares at the nominal geometry; its values are found exactly
by coefficient matching in the ring (over Q, or Q(geometry) for symbolic lengths) where the ring form
is canonical (serial chains; for closed chains an identity of the numerators over a common power of
``det(Phi_p)``), and otherwise kept from least squares to 12 significant digits.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp
from sympy.polys.matrices import DomainMatrix
from sympy.polys.matrices.exceptions import DMNonInvertibleMatrixError

from .columns import HAND_KINDS, Column

if TYPE_CHECKING:
    from sympy.polys.rings import PolyElement

    from ..model.dynamics import Dynamics
    from ..model.symbolic import TrigRing


def column_tables(dyn: Dynamics, col: Column) -> list | None:
    r"""Joint-form ``(M, G, F)`` of one column: ``(numerator, power of det(Phi_p))`` or ``None`` each.

    Device columns come from the dynamics stage.  A hand column of axis ``a`` enters the joint
    equations through ``J^T`` with ``xd_r = J qd_r`` and ``xdd_r = J qdd_r + Jdot qd_r``:
    ``hand_mass`` is a point-mass term ``M = J^T e_a e_a^T J`` (whose Christoffel matrix is
    ``J^T e_a e_a^T Jdot``, so M determines the column), ``hand_damping`` ``F = J^T e_a e_a^T J``,
    ``hand_stiffness`` ``G = J^T e_a x_a`` and ``exogenous`` ``G = -J^T e_a``.  For serial chains
    every power is 0.  Returns ``None`` for columns without a polynomial joint form (Coulomb;
    hand columns of a device without a task map).  See :func:`common_tables`.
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



def common_tables(dyn: Dynamics, tables: list, keys: list | None = None, cache: dict | None = None) -> list:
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



def motion_coefficients(ring: TrigRing, tables: list, n_motion: int) -> dict:
    """Coefficient table of one column: {(quantity, entry, motion monomial): geometric coefficient (sympy)}."""
    out = {}
    geo_syms = ring.symbols[n_motion:]
    for qi, X in enumerate(tables):
        if X is None:
            continue
        for e, p in enumerate(iter_nested(X)):
            for mono, coef in ring.reduce(p).terms():
                key = (qi, e, mono[:n_motion])
                g = sp.Rational(int(coef.numerator), int(coef.denominator)) * sp.Mul(
                    *[sym**k for sym, k in zip(geo_syms, mono[n_motion:]) if k])
                out[key] = out.get(key, 0) + g
    return out



def exact_beta(dyn: Dynamics, cols: list, j: int, support: list, nominal_values: dict,
               cache: dict | None = None) -> dict | None:
    """Solve column j = sum_{i in support} beta_i column i exactly by coefficient matching.

    Works in the normal form of the ring (serial chains), with coefficients in
    Q or, for symbolic geometry, in Q(geometry).  Returns {i: beta} or None if
    no exact solution exists.
    """
    ring = dyn.ring
    n_motion = 2 * len(ring.revolute) + len(ring.prismatic)
    tables = [column_tables(dyn, cols[k]) for k in [j] + list(support)]
    if any(t is None for t in tables):
        return None
    tables = common_tables(dyn, tables, [cols[k].symbol for k in [j] + list(support)], cache)
    tj = motion_coefficients(ring, tables[0], n_motion)
    ti = [motion_coefficients(ring, t, n_motion) for t in tables[1:]]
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
    sol = _solve_exactly(A, b, rows)
    if sol is None:
        return None
    return {i: sol[k] for k, i in enumerate(support) if sol[k] != 0}


def _solve_exactly(A: sp.Matrix, b: sp.Matrix, rows: list) -> list | None:
    r"""The solution of ``A[rows] x = b[rows]`` if it solves every row of ``A x = b`` exactly, else None.

    Computed in sympy's dense domain matrices over ``Q`` (or the field ``Q(geometry)`` where the coefficients
    use geometric parameters), not on expression trees: the coefficients of a device with irrational geometry
    are rationals with large, unrelated denominators, on which ``cancel`` of expressions took minutes.  The
    solution is returned in the form ``sympy.cancel`` gives it (``p/q``, expanded), as before.

    Parameters
    ----------
    A : sympy.Matrix, shape (k, m)
    b : sympy.Matrix, shape (k, 1)
    rows : list of int
        ``m`` rows of ``A`` that are independent (numerically, at the nominal geometry).

    Returns
    -------
    list of sympy.Expr or None
        ``x``, of length ``m``; None if the square system is singular or another row does not hold.
    """
    syms = sorted(A.free_symbols | b.free_symbols, key=str)
    K = sp.QQ.frac_field(*syms) if syms else sp.QQ
    dA = DomainMatrix([[K.from_sympy(x) for x in row] for row in A.tolist()], A.shape, K)
    db = DomainMatrix([[K.from_sympy(x)] for x in b], b.shape, K)
    try:
        x = dA.extract(rows, list(range(A.shape[1]))).lu_solve(db.extract(rows, [0]))
    except (ZeroDivisionError, DMNonInvertibleMatrixError):
        return None
    if not (dA * x - db).is_zero_matrix:
        return None
    return [sp.cancel(v) if syms else v for v in x.to_Matrix()]



def regroup(dyn: Dynamics, cols: list, keep: list, dependent: list, W_nom: np.ndarray | None, nominal_values: dict,
            cache: dict | None = None) -> tuple:
    """``beta`` of every dependent column over the kept ones.

    Parameters
    ----------
    dyn : Dynamics
    cols : list of Column
    keep, dependent : list of int
        Independent and dependent column indices (:func:`~hapticgen.identification.independent.independent_columns`).
    W_nom : numpy.ndarray or None
        The full regressor stacked at the nominal geometry (``None`` if there is no dependent column).
    nominal_values : dict
        Geometric parameter symbol -> nominal value.
    cache : dict, optional
        Memo of lifted tables shared with the verification stage.

    Returns
    -------
    beta : dict
        ``(i, j) -> sympy.Expr``.
    exact_cols, numeric_cols : list of int
        Dependent columns regrouped exactly, and by least squares.
    how : str
        One sentence for the report.
    """
    beta, exact_cols, numeric_cols = {}, [], []
    if dependent:
        B = np.linalg.lstsq(W_nom[:, keep], W_nom[:, dependent], rcond=None)[0]
        for b_idx, j in enumerate(dependent):
            scale = np.linalg.norm(W_nom[:, j]) / np.maximum(np.linalg.norm(W_nom[:, keep], axis=0), 1e-300)
            support = [i for a, i in enumerate(keep) if abs(B[a, b_idx]) > 1e-9 * scale[a]]
            # exact coefficient matching in the ring: for closed chains an identity of the
            # numerators in the free ring is sufficient (it then holds on the constraint manifold);
            # relations that hold only on the manifold fall back to least squares
            # (hand columns: serial chains with a task map, see column_tables)
            sol = exact_beta(dyn, cols, j, support, nominal_values, cache)
            if sol is not None:
                exact_cols.append(j)
                beta.update({(i, j): v for i, v in sol.items()})
            else:
                numeric_cols.append(j)
                for a, i in enumerate(keep):
                    if i in support:
                        beta[(i, j)] = sp.Rational(f"{B[a, b_idx]:.12g}")
    geo = list(dyn.ring.parameters)
    how = f"{len(exact_cols)} dependent column(s) regrouped exactly by coefficient matching"
    if numeric_cols:
        how += (f", {len(numeric_cols)} by least squares at the nominal geometry (12 significant digits"
                + ("; valid at the nominal values of " + ", ".join(map(str, geo)) if geo else "") + ")")
    return beta, exact_cols, numeric_cols, how


def scale_nested(X: list | PolyElement, c: PolyElement) -> list | PolyElement:
    """Every element of a nested list (or a single element) times ``c``."""
    return [scale_nested(x, c) for x in X] if isinstance(X, list) else X * c


def iter_nested(x: list | PolyElement) -> Iterator[PolyElement]:
    """The elements of a nested list, depth first."""
    if isinstance(x, list):
        for y in x:
            yield from iter_nested(y)
    else:
        yield x


def add_nested(a: list | PolyElement, b: list | PolyElement) -> list | PolyElement:
    """Element-wise sum of two nested lists of the same shape."""
    return [add_nested(x, y) for x, y in zip(a, b)] if isinstance(a, list) else a + b
