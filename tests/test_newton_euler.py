"""The recursive Newton–Euler form of the tree regressor against the expanded form and Pinocchio."""

import numpy as np
import pytest
import sympy as sp
from oracle import pin_config, pin_model_from_device, random_urdf

import hapticgen
from hapticgen import pipeline
from hapticgen.model.expressions import float_coefficients, geometry_values, ring_expr
from hapticgen.model.newton_euler import tree_regressor
from hapticgen.model.symbolic import christoffel

pin = pytest.importorskip("pinocchio")


def _symbols(nt):
    return sp.symbols(f"qd0:{nt}"), sp.symbols(f"qdr0:{nt}"), sp.symbols(f"qddr0:{nt}")


def _inputs(dyn, q, qd, qdr, qddr, syms):
    """Numeric values of the generator symbols (sin, cos, prismatic q) and the velocities."""
    ring, tree = dyn.ring, dyn.kinematics.tree
    vals = {}
    for i, name in enumerate(tree):
        if name in ring.revolute:
            vals[ring.sin[name]], vals[ring.cos[name]] = np.sin(q[i]), np.cos(q[i])
        else:
            vals[name] = q[i]
    for group, v in zip(syms, (qd, qdr, qddr)):
        vals.update(zip(group, v))
    return vals


def _compile(exprs, vals):
    """Numeric function of the symbols in ``vals`` (lambdify once; the recursive form is a DAG, so
    it is printed through a fast CSE instead of as a tree)."""
    keys = sorted(vals, key=str)
    exprs = [float_coefficients(e) for e in exprs]
    f = sp.lambdify(keys, exprs, "numpy", cse=lambda e: sp.cse(e, optimizations=None))
    return lambda v: np.array(f(*[v[k] for k in keys]), dtype=float)


def _expanded(dyn, sym, qd, qdr, qddr, geo):
    """Column of one parameter from the expanded polynomials (M_k qdd_r + C_k qd_r + G_k, Christoffel C)."""
    ring, tree = dyn.ring, dyn.kinematics.tree
    nt = len(tree)
    Mt, Gt = dyn.tree_M.terms[sym], dyn.tree_G.terms[sym]
    D = [[[ring.reduce(ring.diff(Mt[i][j], q)) for j in range(nt)] for i in range(nt)] for q in tree]
    col = []
    for i in range(nt):
        e = sum((ring_expr(ring, Mt[i][j], geo) * qddr[j] for j in range(nt)), sp.Integer(0))
        for j in range(nt):
            for k in range(nt):
                g = christoffel(ring, D, i, j, k)
                if g != 0:
                    e += ring_expr(ring, g, geo) * qd[k] * qdr[j]
        col.append(e + ring_expr(ring, Gt[i], geo))
    return col


def _device(derived, tmp_path, name):
    if name.startswith("urdf"):
        n = int(name[4:])
        (tmp_path / "arm.urdf").write_text(random_urdf(np.random.default_rng(40 + n), n))
        return hapticgen.derive(tmp_path / "arm.urdf")
    return derived(name)


@pytest.mark.parametrize("name", ["planar2r", "hapkit", "phantom3", "pantograph", "urdf2", "urdf3",
                                  pytest.param("urdf4", marks=pytest.mark.slow)])
def test_recursive_columns_equal_the_expanded_christoffel_columns(derived, tmp_path, name, rng):
    """qd_r != qd: every column equals M_k qdd_r + C_k(q, qd) qd_r + G_k with C the Christoffel matrix."""
    dyn = _device(derived, tmp_path, name)
    nt = len(dyn.kinematics.tree)
    syms = _symbols(nt)
    geo = geometry_values(dyn)
    rigid = [s for s in dyn.theta if s in dyn.tree_M.terms]
    ne = tree_regressor(dyn, rigid, *syms, geo)
    ref = [_expanded(dyn, s, *syms, geo) for s in rigid]
    vals = _inputs(dyn, np.zeros(nt), *np.zeros((3, nt)), syms)
    got = _compile([ne[i][b] for b in range(len(rigid)) for i in range(nt)], vals)
    want = _compile([ref[b][i] for b in range(len(rigid)) for i in range(nt)], vals)
    for _ in range(4):
        vals = _inputs(dyn, rng.uniform(-2, 2, nt), *rng.normal(size=(3, nt)), syms)
        w = want(vals)
        assert np.max(np.abs(got(vals) - w)) <= 1e-12 * max(1.0, np.max(np.abs(w)))


@pytest.mark.parametrize("name", ["puma560", "urdf3", "urdf4"])
def test_recursive_regressor_times_nominal_parameters_is_pinocchio_rnea(derived, tmp_path, name, rng):
    """qd_r = qd: sum_k Y_k theta_k is the inverse dynamics (Pinocchio's rnea, an independent implementation)."""
    dyn = _device(derived, tmp_path, name)
    n = dyn.n
    syms = _symbols(n)
    rigid = [s for s in dyn.theta if s in dyn.tree_M.terms]
    ne = tree_regressor(dyn, rigid, syms[0], syms[0], syms[2], geometry_values(dyn))
    theta = np.array([dyn.theta_nominal[s] for s in rigid])
    model = pin_model_from_device(dyn.device)
    data = model.createData()
    Y = _compile([ne[i][b] for i in range(n) for b in range(len(rigid))],
                 _inputs(dyn, np.zeros(n), *np.zeros((3, n)), syms))
    for _ in range(4):
        q, qd, qdd = rng.uniform(-2, 2, n), rng.normal(size=n), rng.normal(size=n)
        tau = pin.rnea(model, data, pin_config(model, q), qd, qdd)
        got = Y(_inputs(dyn, q, qd, qd, qdd, syms)).reshape(n, len(rigid)) @ theta
        assert np.max(np.abs(got - tau)) <= 1e-10 * max(1.0, np.max(np.abs(tau)))


def test_generated_c_in_recursive_form_matches_the_symbolic_regressor(tmp_path, rng, monkeypatch):
    """Force the recursive form on a small chain with prismatic, continuous and fixed joints."""
    import hapticgen.codegen.device_functions
    from hapticgen.build import build

    monkeypatch.setattr(hapticgen.codegen.device_functions, "EXPANDED_MAX_TREE", 0)
    (tmp_path / "arm.urdf").write_text(random_urdf(np.random.default_rng(5), 3))
    dyn = hapticgen.derive(tmp_path / "arm.urdf")
    files, ctx, par = pipeline.generate(dyn)
    assert ctx["regressor_form"] == "newton-euler"
    c = build(files, ctx)
    y = par.numeric()
    for _ in range(5):
        q, qd, xdr, xddr = rng.uniform(-2, 2, 3), rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        rc, Y = c.regressor(q, qd, xdr, xddr)
        ref = y.Y(q, qd, xdr, xddr)
        assert rc == 0 and np.max(np.abs(Y - ref)) <= 1e-10 * max(1.0, np.max(np.abs(ref)))


def test_unknown_column_is_a_clear_error(derived):
    dyn = derived("planar2r")
    with pytest.raises(ValueError, match="fv_q1 is not a rigid-body"):
        tree_regressor(dyn, [sp.Symbol("fv_q1", real=True)], *_symbols(2))
