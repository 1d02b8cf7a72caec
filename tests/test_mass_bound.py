"""The rendered-mass bound (params ``mass_bound``, ``mass_tol``; issue 15, item 4).

After the element-wise projection, the step keeps the device model's mass at the current configuration within
``mass_tol`` of the nominal one, ``(1 - tol) M(q, theta0) < M(q, theta_hat) < (1 + tol) M(q, theta0)`` (task space:
``M_x = J^-T M J^-1``), by moving the device parameters toward theta0.  Checked: the compiled step against the
Python reference with the bound active, and the invariant itself from the symbolic model's regressor (numpy
eigenvalues), which the C computes through its own printed regressor and a Cholesky test.
"""

import numpy as np
import pytest
from test_codegen import params_dict, path_through_wall

from hapticgen.control.reference import ReferenceController


def _mass_pair(par, q, th0, th):
    """(M0, M) of the device columns in the parameterization's space, from the regressor's xdd_r columns."""
    reg, n = par.numeric(), par.dyn.n
    z = np.zeros(n)
    dev = np.array([not k.startswith(("hand_", "lumped_")) and k != "exogenous" for k in par.base_kinds])
    Y0 = reg.Y(q, z, z, z)
    cols = [reg.Y(q, z, z, e) - Y0 for e in np.eye(n)]
    M0 = np.column_stack([c[:, dev] @ th0[dev] for c in cols])
    M = np.column_stack([c[:, dev] @ th[dev] for c in cols])
    return M0, M


def _drive(c, par, f, steps, rng):
    """Steps through the wall with a heavy adaptation gain (the estimates run to the box); yields (q, rc)."""
    for k in range(steps):
        q, qd = path_through_wall(f, c, par, k, steps)
        rc, _ = c.step(q, qd, 2.0 * rng.normal(size=c.nx))
        yield q, rc


def _relative_mass(par, q, th0, th) -> float:
    """max |eig(M0^-1/2 M M0^-1/2) - 1|: how far the model's mass at q is from the nominal one."""
    M0, M = _mass_pair(par, q, th0, th)
    L = np.linalg.cholesky(M0)
    return float(np.max(np.abs(np.linalg.eigvalsh(np.linalg.solve(L, np.linalg.solve(L, M).T)) - 1.0)))


def _run(built, numeric, device, bound: int, tol: float = 0.1) -> list:
    """(q, theta_hat) after each step of the run through the wall, the adaptation gains 1000 times the defaults."""
    c, par = built(device, "admittance")
    f = numeric(par)
    for j in range(par.p):
        c.params.Gamma[j] = c.params.Gamma[j] * 1e3
    c.params.mass_bound, c.params.mass_tol = bound, tol
    out = []
    for q, rc in _drive(c, par, f, 120, np.random.default_rng(1)):
        assert rc == 0
        out.append((q, np.array(c.get(c.state, "theta_hat"))))
    return out


@pytest.mark.parametrize("device", ["pantograph", pytest.param("planar2r", marks=pytest.mark.slow),
                                    pytest.param("phantom3", marks=pytest.mark.slow)])
def test_the_rendered_mass_stays_within_the_tolerance(built, numeric, device):
    par = built(device, "admittance")[1]
    th0 = np.array(par.theta_nominal, dtype=float)
    worst = max(_relative_mass(par, q, th0, th) for q, th in _run(built, numeric, device, 1)[::3])
    assert worst <= 0.1 * (1 + 1e-9), worst
    # without the bound the same run leaves the tolerance: the test exercises the bound
    free = [_relative_mass(par, q, th0, th) for q, th in _run(built, numeric, device, 0)[::3]]
    assert sum(r > 0.1 for r in free) > 5, max(free)


@pytest.mark.parametrize("device", ["pantograph", pytest.param("phantom3", marks=pytest.mark.slow)])
def test_the_compiled_bound_matches_the_reference(built, numeric, device):
    c, par = built(device, "admittance")
    f = numeric(par)
    for j in range(par.p):
        c.params.Gamma[j] = c.params.Gamma[j] * 1e3
    c.params.mass_bound, c.params.mass_tol = 1, 0.1
    ref = ReferenceController(par, "admittance", params_dict(c))
    rng = np.random.default_rng(2)
    span = np.maximum(par.theta_max - par.theta_min, 1e-12)
    for k in range(150):
        q, qd = path_through_wall(f, c, par, k, 150)
        fh = 2.0 * rng.normal(size=c.nx)
        rc1, t1 = c.step(q, qd, fh)
        rc2, t2 = ref.step(q, qd, fh)
        assert rc1 == rc2 == 0
        np.testing.assert_allclose(t1, t2, rtol=1e-9, atol=1e-9 * max(1.0, np.max(np.abs(t2))))
        th = np.array(c.get(c.state, "theta_hat"))
        # the bisection's grid is 2^-10 of the segment; both take the same grid point unless a test sits on an edge
        assert np.max(np.abs(th - ref.s["theta_hat"]) / span) < 2e-3
        ref.s["theta_hat"] = th.copy()


def test_off_by_default_and_validated(built):
    c, _ = built("pantograph", "admittance")
    assert c.params.mass_bound == 0 and c.params.mass_tol == pytest.approx(0.25)
    c.params.mass_tol = 1.0
    assert c.param_name(c.check_params()) == "mass_tol"
    c.params.mass_tol, c.params.mass_bound = 0.25, 2
    assert c.param_name(c.check_params()) == "mass_bound"
