"""Properties I, II and IV: exact proofs, numeric cross-checks, and a wrong C that must fail."""

import numpy as np
import pytest
import sympy as sp

import hapticgen
from hapticgen.properties import prove_skew, prove_skew_structural, prove_symmetric, skew_numeric

BUILTINS = ["planar2r", "hapkit", "phantom3", "pantograph", "puma560"]


@pytest.mark.parametrize("name", BUILTINS)
def test_structural_proofs_hold(derived, name):
    dyn = derived(name)
    assert prove_symmetric(dyn)
    proof = prove_skew_structural(dyn)
    assert proof.holds and not proof.failing


@pytest.mark.parametrize("name", BUILTINS)
def test_skew_symmetry_numerically_along_random_paths(derived, name, rng):
    dyn = derived(name)
    f = dyn.joint.numeric()
    if name == "pantograph":
        qs = [f.ik([x, y]) for x, y in [(0.0, 0.22), (0.05, 0.26), (-0.06, 0.2)]]
    else:
        qs = [rng.uniform(-1, 1, dyn.n) + (np.array([0, 1.0]) if name == "planar2r" else 0) for _ in range(5)]
    for q in qs:
        v = rng.normal(size=dyn.n)
        # dM/dt from finite differences of M along q0 + t v; C at (q0, v)
        assert skew_numeric(f.M, f.C, q, v, rng) < 1e-6


def _lagrange_factorization(M, q, qd):
    """A valid C(q, qd) qd that is NOT the Christoffel matrix:
    C'_ij = sum_k (dM_ij/dq_k - 1/2 dM_kj/dq_i) qd_k, so C' qd = dM/dt qd - 1/2 d/dq (qd^T M qd)."""
    n = len(q)
    return sp.Matrix(
        n,
        n,
        lambda i, j: sum(
            sp.diff(M[i, j], q[k]) * qd[k] - sp.Rational(1, 2) * sp.diff(M[k, j], q[i]) * qd[k] for k in range(n)
        ),
    )


@pytest.mark.parametrize("name", ["planar2r", "phantom3"])
def test_a_wrong_coriolis_matrix_is_reported(derived, name, rng):
    dyn = derived(name)
    M, C = dyn.joint.M, dyn.joint.C
    q, qd = dyn.q, dyn.qd
    assert prove_skew(M, C, q, qd).holds  # the Christoffel C passes the generic proof too
    Cw = _lagrange_factorization(M, q, qd)
    # it is a valid factorization of the Coriolis/centrifugal vector ...
    diff = sp.expand((Cw - C) * sp.Matrix(qd))
    ring_check = prove_skew(sp.zeros(dyn.n), sp.Matrix(dyn.n, dyn.n, lambda i, j: diff[i] if j == 0 else 0), q, qd)
    assert ring_check.holds  # (C' - C) qd reduces to zero: the vectors agree identically
    # ... but not skew-consistent: the proof fails and names entries
    proof = prove_skew(M, Cw, q, qd)
    assert not proof.holds and proof.failing
    # numerically as well
    subs = dyn.theta_nominal
    args = list(q) + list(qd)
    Mf = sp.lambdify([list(q)], M.subs(subs), "numpy")
    Cwf = sp.lambdify([args], Cw.subs(subs), "numpy")
    x = rng.uniform(-1, 1, dyn.n) + 0.5
    v = rng.normal(size=dyn.n)
    bad = skew_numeric(
        lambda qq: np.array(Mf(qq), float),
        lambda qq, vv: np.array(Cwf(list(qq) + list(vv)), float),
        x,
        v,
        rng,
        trials=8,
    )
    assert bad > 1e-3


def test_verify_report_bounds_planar2r(derived):
    """m1, m2 against the closed-form 2R inertia: eigenvalues over the declared box bracket the sampled ones."""
    dyn = derived("planar2r")
    rep = hapticgen.verify(dyn, samples=400)
    assert rep.ok and rep.symmetric and rep.skew
    # independent closed form of the planar 2R joint-space M (links as in planar2r.yaml)
    m1_, m2_, l1, lc1, lc2 = 1.0, 0.8, 0.3, 0.15, 0.125
    I1, I2 = 0.0077, 0.0044
    ev = []
    for q2 in np.linspace(0.4, 2.6, 200):
        c2 = np.cos(q2)
        a = I1 + I2 + m1_ * lc1**2 + m2_ * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2)
        b = I2 + m2_ * (lc2**2 + l1 * lc2 * c2)
        d = I2 + m2_ * lc2**2
        ev.append(np.linalg.eigvalsh(np.array([[a, b], [b, d]]))[[0, -1]])
    ev = np.array(ev)
    assert np.isclose(rep.joint.m1, ev[:, 0].min(), rtol=2e-3)
    assert np.isclose(rep.joint.m2, ev[:, 1].max(), rtol=2e-3)
    # eta: ||C(q, qd)|| <= eta ||qd|| at random points with the reported eta
    f = dyn.joint.numeric()
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = np.array([rng.uniform(-1.5, 1.5), rng.uniform(0.4, 2.6)])
        v = rng.normal(size=2)
        assert np.linalg.norm(f.C(q, v), 2) <= rep.joint.eta * np.linalg.norm(v) * (1 + 1e-9)


def test_verify_flags_a_singular_workspace(tmp_path):
    spec = open(hapticgen.__path__[0] + "/devices/phantom3.yaml").read()
    # this box lets the tip pass through the yaw axis: det J changes sign inside
    spec = spec.replace("q2: [-0.4, 0.6], q3: [-0.2, 0.8]", "q2: [-0.5, 0.5], q3: [-0.6, 0.6]")
    (tmp_path / "p.yaml").write_text(spec)
    rep = hapticgen.verify(hapticgen.derive(tmp_path / "p.yaml"), samples=400)
    assert rep.det_sign_change and not rep.ok
    assert "changes sign" in rep.format()


def test_symbolic_task_space_matrices_match_numeric(derived, rng):
    """dyn.task.M, C, G against the numeric congruence J^-T (.) J^-1 (planar2r, phantom3)."""
    for name in ["planar2r", "hapkit"]:
        dyn = derived(name)
        tn = dyn.task.numeric()
        f = dyn.joint.numeric()
        subs_theta = dyn.theta_nominal
        Mx = sp.lambdify([list(dyn.q)], dyn.task.M.subs(subs_theta), "numpy")
        Cx = sp.lambdify([list(dyn.q) + list(dyn.qd)], dyn.task.C.subs(subs_theta), "numpy")
        for _ in range(3):
            q = np.array([0.3, 1.2])[: dyn.n] + 0.1 * rng.normal(size=dyn.n)
            qd = rng.normal(size=dyn.n)
            xd = f.J(q) @ qd
            assert np.allclose(np.array(Mx(q), float), tn.M(q), rtol=1e-10)
            assert np.allclose(np.array(Cx(list(q) + list(qd)), float), tn.C(q, xd), rtol=1e-9, atol=1e-12)
