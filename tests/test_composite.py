"""Composite adaptation (``adapt_composite``, issue 15 item 4): the compiled step against the Python reference, the
prediction error against the plant, and the filters' fault handling.

The reference (hapticgen/control/reference.py) evaluates the regressor from the symbolic model, not from the C, so
the agreement checks the C's filtered regressor, prediction error and gradient.  The prediction identity is checked
against the compiled plant model (a separately generated forward dynamics): driven with the plant's own
accelerations and the nominal parameters, ``Y(q, xd, xd, xdd) theta = f_u`` holds for the device columns.
"""

import numpy as np
import pytest
from test_codegen import path_through_wall, rel

from hapticgen.control.options import options_for
from hapticgen.control.reference import ReferenceController, params_dict
from hapticgen.pipeline import generate


@pytest.fixture
def composite(built):
    """composite(device, controller) -> (Controller, Parameterization), generated with adapt_composite = 1."""
    def get(device, controller="admittance"):
        c, par = built(device, controller, options=options_for(controller, adapt_composite=1.0))
        assert c.ctx["composite"]
        return c, par

    return get


@pytest.mark.parametrize("device", ["pantograph", "planar2r", "phantom3", "hapkit"])
@pytest.mark.parametrize("controller", ["admittance", "impedance"])
def test_composite_step_matches_the_reference(composite, numeric, device, controller):
    c, par = composite(device, controller)
    assert c.params.adapt_composite == 1.0
    c.params.adapt_deadzone = 0.01
    ref = ReferenceController(par, controller, params_dict(c))
    f, rng, worst_tau, worst_w, moved = numeric(par), np.random.default_rng(4), 0.0, 0.0, 0.0
    th0 = c.get(c.state, "theta_hat").copy()
    for k in range(200):
        q, qd = path_through_wall(f, c, par, k, 200)
        fh = 2.0 * rng.normal(size=c.nx)
        (rc1, t1), (rc2, t2) = c.step(q, qd, fh), ref.step(q, qd, fh)
        assert rc1 == rc2 == 0
        worst_tau = max(worst_tau, rel(t1, t2))
        W = c.get(c.state, "cf_W").reshape(c.nx, par.p)
        worst_w = max(worst_w, rel(W, ref.s["cf_W"]), rel(c.get(c.state, "cf_f"), ref.s["cf_f"]))
        ref.s["theta_hat"] = c.get(c.state, "theta_hat").copy()   # compare each step from the same estimates
    moved = np.max(np.abs(c.get(c.state, "theta_hat") - th0))
    assert worst_tau < 1e-9 and worst_w < 1e-9 and moved > 0
    assert np.any(c.get(c.state, "cf_W") != 0.0)


def test_composite_is_generated_only_when_asked(built, composite, derived):
    """The default controller has none of it (no field, no code: the step's cost is untouched); a generated one
    switched off at run time (adapt_composite = 0) leaves its filters at rest."""
    c, _ = built("pantograph")
    names = {f[0] for f in type(c.params)._fields_} | {f[0] for f in type(c.state)._fields_}
    assert not names & {"adapt_composite", "composite_bandwidth", "cf_W", "cf_f", "cf_xd"}
    files, ctx, _ = generate(derived("pantograph"))
    assert not ctx["composite"] and not any("composite" in text for text in files.values())
    c, _ = composite("pantograph")
    c.params.adapt_composite = 0.0
    for _ in range(20):
        assert c.step([2.2, 0.5], [0.1, -0.1], [0.5, 0.2])[0] == 0
    assert not np.any(c.get(c.state, "cf_W")) and not np.any(c.get(c.state, "cf_f"))


def test_the_prediction_error_vanishes_on_the_plant(built, numeric):
    """planar2r at its nominal parameters: the compiled plant's acceleration under J^T f_u with the declared hand
    attached (its mass and damping, no stiffness, no push: the hand force ``-M_H xdd - B_H xd`` on the device),
    and ``Y(q, xd, xd, xdd) theta0 = f_u``, the identity the composite term is built on (the device's and the
    hand's masses are regrouped together, so the hand is part of it)."""
    c, par = built("planar2r")
    f, rng = numeric(par), np.random.default_rng(2)
    hand = par.dyn.device.hand
    mh, bh = np.array(hand.mass, dtype=float), np.array(hand.damping, dtype=float)
    assert not np.any(hand.stiffness)
    for _ in range(5):
        q = np.array([0.3, 1.2]) + 0.2 * rng.normal(size=2)
        qd, fu = rng.normal(size=2), rng.normal(size=2)
        J, jdqd, z = f.J(q), f.Jdot(q, qd) @ qd, np.zeros(2)
        # the plant is affine in the external force: qdd = a0 + B fext, fext = -M_H (J qdd + Jdot qd) - B_H J qd
        a0 = c.forward_dynamics(q, qd, J.T @ fu, z)[1]
        B = np.column_stack([c.forward_dynamics(q, qd, J.T @ fu, e)[1] - a0 for e in np.eye(2)])
        qdd = np.linalg.solve(np.eye(2) + B @ np.diag(mh) @ J, a0 - B @ (mh * jdqd + bh * (J @ qd)))
        xd, xdd = J @ qd, J @ qdd + jdqd
        rc, Y = c.regressor(q, qd, xd, xdd)
        assert rc == 0
        pred = Y @ np.array(c.params.theta0[:])
        assert np.allclose(pred, fu, rtol=1e-9, atol=1e-9), (pred, fu)


def test_a_non_finite_filter_faults_and_is_not_committed(composite):
    c, _ = composite("pantograph")
    assert c.step([2.2, 0.5], [0.1, -0.1], [0.5, 0.2])[0] == 0
    saved = c.get(c.state, "cf_W").copy()
    c.state.cf_W[0] = float("inf")
    rc, tau = c.step([2.2, 0.5], [0.1, -0.1], [0.5, 0.2])
    assert rc == 4 and not np.any(tau)
    assert np.isinf(c.state.cf_W[0]) and np.array_equal(c.get(c.state, "cf_W")[1:], saved[1:])
    c.params.adapt_composite = float("nan")
    assert c.check_params() != 0
