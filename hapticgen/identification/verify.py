"""Identification stage 5: verification of the grouping and of Property III.

Property III of the paper (eq. 6): ``M xdd_r + C xd_r + F_d xd_r + G - f_h* = Y_r theta``.  The grouping
``W_dep = W_base beta`` is checked exactly in the ring where the tables are canonical, and always
numerically at a fresh geometry and fresh states; :func:`property_iii_residual` compares ``Y_r theta``
with the numeric dynamics computed without the regressor.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from .columns import HAND_KINDS
from .independent import sample_states, stack
from .regressor import Parameterization, RegressorNumeric
from .regroup import add_nested, column_tables, common_tables, iter_nested, scale_nested


def verify_grouping(par: Parameterization, rng: np.random.Generator, cache: dict | None = None) -> str:
    """Check ``W_dep = W_base beta`` exactly (serial, device columns) or numerically."""
    dyn = par.dyn
    cols = par.columns
    dependent = [j for j in range(len(cols)) if j not in par.base and cols[j].symbol not in par.info["zero_columns"]]
    exact_ok = None
    involved = sorted(set(dependent) | {i for (i, j) in par.beta})
    tables = {k: column_tables(dyn, cols[k]) for k in involved}
    if all(t is not None for t in tables.values()) and not par.info.get("numeric_columns"):
        tables = dict(zip(involved, common_tables(dyn, [tables[k] for k in involved],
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
                acc = None if Xj is None else scale_nested(Xj, -dq)
                for i, bq in gq.items():
                    Xi = get(i)
                    if Xi is not None:
                        term = scale_nested(Xi, bq)
                        acc = term if acc is None else add_nested(acc, term)
                if acc is not None and any(ring.reduce(x) != 0 for x in iter_nested(acc)):
                    exact_ok = False
    # numeric check at fresh geometry and states (always)
    # beta found by least squares holds at the nominal geometry only; exact beta at any geometry
    nominal = dyn.device.parameter_values()
    at_nominal = bool(par.info.get("numeric_columns"))
    values = nominal if at_nominal else {s: v * rng.uniform(0.8, 1.2) for s, v in nominal.items()}
    rn = RegressorNumeric(par, values)
    states = sample_states(dyn, rn.jn, rng, 20, par.space)
    W = stack(rn, states)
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
    for q, v, vr, ar in sample_states(dyn, f, rng, samples, par.space):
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
