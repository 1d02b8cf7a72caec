"""Property III: the regressor Y_r and the base parameters, against independent references."""

import numpy as np
import pytest
import sympy as sp
from oracle import pin_config, pin_model_from_device, random_urdf

import hapticgen
from hapticgen.identification.parameterization import property_iii_residual

pin = pytest.importorskip("pinocchio")

BUILTINS = ["planar2r", "hapkit", "phantom3", "pantograph", "puma560"]


def pinocchio_rank(model, n, rng, samples=60):
    """Rank of Pinocchio's joint torque regressor over random states; a joint with armature (a drive train's
    reflected inertia) adds its own column, ``qdd_i`` in row i."""
    data = model.createData()
    W = []
    rotors = [i for i in range(n) if model.armature[i] != 0.0]
    for _ in range(samples):
        q, v, a = rng.uniform(-3, 3, n), rng.normal(size=n), rng.normal(size=n)
        Y = np.atleast_2d(pin.computeJointTorqueRegressor(model, data, pin_config(model, q), v, a))
        W.append(np.hstack([Y, np.diag(np.atleast_1d(a))[:, rotors]]) if rotors else Y)
    W = np.vstack(W)
    return np.linalg.matrix_rank(W, tol=1e-9 * np.abs(W).max())


@pytest.mark.parametrize("n,kinds", [(2, ("revolute",)), (3, ("prismatic", "revolute", "continuous")),
                                     (4, ("revolute", "prismatic"))])
def test_base_count_equals_pinocchio_regressor_rank_and_matches_rnea(tmp_path, n, kinds, rng):
    text = random_urdf(np.random.default_rng(200 + n), n, kinds=kinds)
    (tmp_path / "c.urdf").write_text(text)
    dyn = hapticgen.derive(tmp_path / "c.urdf")
    par = hapticgen.parameterize(dyn, space="joint", hand=False, friction=False)
    model = pin.buildModelFromXML(text)
    assert par.p == pinocchio_rank(model, n, rng)
    y = par.numeric()
    data = model.createData()
    for _ in range(5):
        q, qd, qdd = rng.uniform(-2, 2, n), rng.normal(size=n), rng.normal(size=n)
        tau = pin.rnea(model, data, pin_config(model, q), qd, qdd)
        got = y.Y(q, qd, qd, qdd) @ par.theta_nominal
        assert np.max(np.abs(got - tau)) / np.max(np.abs(tau)) < 1e-9


@pytest.mark.parametrize("name", ["planar2r", "phantom3", "puma560", "hapkit"])
def test_builtin_base_counts_equal_pinocchio_rank(derived, name, rng):
    dyn = derived(name)
    par = hapticgen.parameterize(dyn, space="joint", hand=False, friction=False)
    assert par.p == pinocchio_rank(pin_model_from_device(dyn.device), dyn.n, rng)


def test_known_counts(derived):
    # planar 2R in a horizontal plane: 4 base parameters without friction
    assert hapticgen.parameterize(derived("planar2r"), space="joint", hand=False, friction=False).p == 4
    # PUMA 560 without friction: 36 for the links (the classic result), 40 with the motors' reflected inertias
    # (drive trains): those of q1 and q2 regroup with link inertias about the same axes, the other four are new
    par = hapticgen.parameterize(derived("puma560"), space="joint", hand=False, friction=False)
    assert par.p == 40
    assert sum(s.name.startswith("Ia_") for s in par.theta) == 4


@pytest.mark.parametrize("name", BUILTINS)
@pytest.mark.parametrize("space", ["joint", "task"])
def test_regressor_with_separate_reference_velocity(derived, name, space, rng):
    """Y(q, v, v_r, a_r) theta = M a_r + C(q, v) v_r + F v_r + G with v_r != v (plus hand terms)."""
    dyn = derived(name)
    if space == "task" and dyn.J is None:
        pytest.skip("joint-space device")
    for kw in (dict(hand=False, friction=False), dict(hand=False), dict()):
        par = hapticgen.parameterize(dyn, space=space, **kw)
        assert property_iii_residual(par, samples=6) < 1e-9


def test_regressor_terms_one_by_one_planar2r(derived, rng):
    """Explicit reference: joint space, hand and friction off; C(q, qd) qd_r differs from C(q, qd_r) qd_r."""
    dyn = derived("planar2r")
    par = hapticgen.parameterize(dyn, space="joint", hand=False, friction=False)
    y = par.numeric()
    f = dyn.joint.numeric()
    q, qd, qdr, qddr = np.array([0.3, 1.1]), np.array([0.7, -1.3]), np.array([-0.4, 0.9]), np.array([1.5, 0.2])
    ref = f.M(q) @ qddr + f.C(q, qd) @ qdr + f.G(q)
    assert np.allclose(y.Y(q, qd, qdr, qddr) @ par.theta_nominal, ref, rtol=1e-12, atol=1e-15)
    wrong = f.M(q) @ qddr + f.C(q, qdr) @ qdr
    assert not np.allclose(y.Y(q, qd, qdr, qddr) @ par.theta_nominal, wrong, rtol=1e-6)


def test_symbolic_geometry_regroups_exactly(tmp_path):
    (tmp_path / "s.yaml").write_text(
        "name: sym2r\nparameters:\n  l1: {nominal: 0.3, min: 0.29, max: 0.31}\n"
        "  l2: {nominal: 0.25, min: 0.24, max: 0.26}\n"
        "dh:\n  - {joint: q1, a: l1, link: link1, mass: 1.0, com: [-0.15, 0, 0],"
        " inertia: [0.0005, 0, 0, 0.0077, 0, 0.0077]}\n"
        "  - {joint: q2, a: l2, link: link2, mass: 0.8, com: [-0.125, 0, 0],"
        " inertia: [0.0004, 0, 0, 0.0044, 0, 0.0044]}\n"
    )
    dyn = hapticgen.derive(tmp_path / "s.yaml")
    par = hapticgen.parameterize(dyn, space="joint", hand=False, friction=False)
    l1, l2 = sp.symbols("l1 l2", real=True)
    S = {s.name: s for s in par.base_expressions}
    e = par.base_expressions
    names = {nm: sp.Symbol(nm, real=True) for nm in ["ZZ_link1", "MX_link1", "m_link1", "m_link2", "ZZ_link2",
                                                     "MX_link2"]}
    # DH frames at the distal ends: the classical groupings with symbolic lengths
    assert sp.expand(e[S["ZZ_link1R"]] - (names["ZZ_link1"] + 2 * l1 * names["MX_link1"]
                                          + l1**2 * (names["m_link1"] + names["m_link2"]))) == 0
    assert sp.expand(e[S["MX_link2R"]] - (names["MX_link2"] + l2 * names["m_link2"])) == 0
    assert sp.expand(e[S["ZZ_link2R"]] - (names["ZZ_link2"] - l2**2 * names["m_link2"])) == 0
    assert par.verification.startswith("Property III exact")
    # nominal values follow the expressions
    nominal = {c.symbol: c.nominal for c in par.columns}
    nominal.update({l1: 0.3, l2: 0.25})
    for k, sym in enumerate(par.theta):
        assert np.isclose(float(e[sym].subs(nominal)), par.theta_nominal[k], rtol=1e-12)
        assert par.theta_min[k] <= par.theta_nominal[k] <= par.theta_max[k]


def test_lumped_model_is_the_papers(derived):
    par = hapticgen.parameterize(derived("pantograph"), model="lumped")
    assert par.p == 6 and [s.name for s in par.theta] == ["M_x", "B_x", "fh_x", "M_y", "B_y", "fh_y"]
    assert list(par.gamma) == [200.0, 1400.0, 4000.0] * 2
    y = par.numeric()
    q = y.jn.ik([0.0, 0.24])
    Y = y.Y(q, np.array([0.1, 0.2]), np.array([0.3, -0.4]), np.array([5.0, 6.0]))
    assert np.allclose(Y, [[5.0, 0.3, -1, 0, 0, 0], [0, 0, 0, 6.0, -0.4, -1]])
    # nominal lumped mass lies inside the sampled task-space inertia range (+ hand)
    assert np.all(par.theta_min < par.theta_nominal) and np.all(par.theta_nominal < par.theta_max)


def test_symbolic_regressor_matches_numeric(derived, rng):
    dyn = derived("phantom3")
    par = hapticgen.parameterize(dyn, space="joint", hand=False)
    Ys = par.Y
    qdr = sp.symbols("q1_dr q2_dr q3_dr", real=True)
    qddr = sp.symbols("q1_ddr q2_ddr q3_ddr", real=True)
    q, v, vr, ar = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    subs = dict(zip(dyn.q, q)) | dict(zip(dyn.qd, v)) | dict(zip(qdr, vr)) | dict(zip(qddr, ar))
    Yn = np.array(Ys.subs(subs).evalf(), dtype=float)
    assert np.allclose(Yn, par.numeric().Y(q, v, vr, ar), rtol=1e-10, atol=1e-13)


def test_closed_chain_regroups_exactly_with_symbolic_lengths(derived):
    """Pantograph with symbolic a, b: the grouping is rational in b and exact (free-ring identity)."""
    par = hapticgen.parameterize(derived("pantograph"), space="joint", hand=False, friction=False)
    assert par.p == 7
    assert par.verification.startswith("Property III exact")
    a, b = sp.symbols("a b", real=True)
    n = {nm: sp.Symbol(nm, real=True) for nm in ["ZZ_prox_left", "m_dist_left", "MX_dist_right", "ZZ_dist_left",
                                                 "MX_dist_left"]}
    e = {s.name: v for s, v in par.base_expressions.items()}
    assert sp.simplify(e["ZZ_prox_leftR"] - (n["ZZ_prox_left"] + a**2 * n["m_dist_left"]
                                             + a**2 / b * n["MX_dist_right"])) == 0
    assert sp.simplify(e["ZZ_dist_leftR"] - (n["ZZ_dist_left"] + b * n["MX_dist_right"])) == 0
    assert sp.simplify(e["MX_dist_leftR"] - (n["MX_dist_left"] + n["MX_dist_right"])) == 0
    # and the grouping holds at a geometry other than the nominal one
    assert par.info["numeric_residual"] < 1e-12


@pytest.mark.parametrize("name", ["planar2r", "phantom3", "hapkit", "pantograph"])
def test_hand_column_relations_are_exact_in_task_space(derived, name):
    """Hand columns that are linearly related to device columns (a tip point mass is a hand mass; a tip
    weight is a constant force along gravity, regrouped into f_h*, which is offered first) are regrouped
    with exact rational beta and proved in joint form through J^T (closed chains: numerators over a
    common power of det(Phi_p), an identity in the free ring)."""
    par = hapticgen.parameterize(derived(name))
    assert par.space == "task" and not par.info["numeric_columns"]
    hand = ("hand_mass", "exogenous")
    assert any((par.columns[i].kind in hand) != (par.columns[j].kind in hand) for (i, j) in par.beta)
    assert par.verification.startswith("Property III exact")
    # f_h* is never regrouped into a physical parameter: its estimate keeps a constant regressor
    assert not any(par.columns[j].kind == "exogenous" for (_, j) in par.beta)


def test_exact_grouping_check_rejects_a_wrong_beta(derived, rng):
    """The exact check can fail: a beta off by 1e-6 relative is caught by the ring reduction."""
    from hapticgen.identification.verify import verify_grouping as _verify_grouping

    par = hapticgen.parameterize(derived("phantom3"))
    (i, j), b = next(((k, v) for k, v in par.beta.items() if par.columns[k[0]].kind == "exogenous"))
    wrong = dict(par.beta)
    wrong[(i, j)] = b * sp.Rational(1000001, 1000000)
    fields = {f: getattr(par, f) for f in par.__dataclass_fields__}
    fields["beta"] = wrong
    bad = type(par)(**fields)
    assert _verify_grouping(bad, rng).startswith("EXACT CHECK FAILED")
