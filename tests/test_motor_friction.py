"""Motor-side viscous friction of a coupled transmission (issue 17, point 1): ``transmission.damping`` gives each
motor's ``b_m,k`` a parameter ``bm_<motor>`` whose joint torque is ``G^T diag(b_m) G qd``.

References independent of the derivation: that matrix computed here with numpy from ``G``, Pinocchio's rigid
inverse dynamics (plus the hand-computed rotor and friction terms) for the generated plant's forward dynamics,
the numerical rank of the friction coefficient matrices for the base-parameter count, and the Python
reference controller for the compiled step's motor torques (the regressor's new column).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from oracle import pin_config, pin_model_from_device
from test_transmission import DIFFERENTIAL, IM, PARALLELOGRAM, _controller, planar2r_with_transmission

import hapticgen
from hapticgen.errors import DeviceError

pin = pytest.importorskip("pinocchio")

BM = (0.004, 0.007)   # b_m per motor [N m s/rad]


def _device(tmp_path, G, name="p2r_bm"):
    return planar2r_with_transmission(tmp_path, G, extra=f"  damping: [{BM[0]}, {BM[1]}]\n", name=name)


def _G(G) -> np.ndarray:
    return np.array([[float(sp.Rational(x)) for x in row] for row in G])


@pytest.mark.parametrize("G", [PARALLELOGRAM, DIFFERENTIAL], ids=["parallelogram", "differential"])
def test_the_friction_matrix_is_the_joints_plus_GT_diag_bm_G(tmp_path, G):
    dyn = hapticgen.derive(_device(tmp_path, G))
    bm = [sp.Symbol("bm_m1", real=True), sp.Symbol("bm_m2", real=True)]
    assert [dyn.theta_nominal[s] for s in bm] == list(BM)
    Gn = _G(G)
    joint = np.diag([j.damping for j in dyn.device.movable_joints])
    f = dyn.joint.numeric()
    for q in np.random.default_rng(3).uniform(-2, 2, (4, 2)):
        np.testing.assert_allclose(f.F(q), joint + Gn.T @ np.diag(BM) @ Gn, rtol=0, atol=1e-16)
    # the off-diagonal coupling is there (motor 2 of the parallelogram turns both joints)
    F = dyn.joint.F
    assert bm[1] in sp.expand(F[0, 1]).free_symbols


@pytest.mark.parametrize("G", [PARALLELOGRAM, DIFFERENTIAL], ids=["parallelogram", "differential"])
def test_base_viscous_parameters_are_the_rank_of_the_friction_matrices(tmp_path, G):
    """The viscous base columns span what ``fv_q1 E_11, fv_q2 E_22, bm_k g_k^T g_k`` span: 2 + 2 - 1 for both
    (``g_1^T g_1 + g_2^T g_2`` is diagonal for the differential; the parallelogram's ``g_1^T g_1 = E_11``)."""
    dyn = hapticgen.derive(_device(tmp_path, G))
    par = hapticgen.parameterize(dyn, space="joint", hand=False, friction=True)
    Gn = _G(G)
    mats = [np.diag([1.0, 0.0]), np.diag([0.0, 1.0])] + [np.outer(g, g) for g in Gn]
    rank = int(np.linalg.matrix_rank(np.stack([m.ravel() for m in mats])))
    assert sum(k == "viscous" for k in par.base_kinds) == rank == 3


def test_the_generated_plant_applies_the_motor_friction(tmp_path):
    """``<prefix>_forward_dynamics`` against Pinocchio's rigid model plus ``G^T diag(I_m) G`` and
    ``diag(b_joint) + G^T diag(b_m) G``, computed here."""
    path = _device(tmp_path, DIFFERENTIAL)
    c, par, ctx, files = _controller(path, "admittance")
    dev = par.dyn.device
    model = pin_model_from_device(dev)
    data = model.createData()
    Gn = _G(DIFFERENTIAL)
    Mrot = Gn.T @ np.diag([float(x) for x in IM]) @ Gn
    F = np.diag([j.damping for j in dev.movable_joints]) + Gn.T @ np.diag(BM) @ Gn
    rng = np.random.default_rng(5)
    for _ in range(6):
        q, qd, tau = rng.uniform(-2, 2, 2), rng.normal(size=2), rng.normal(size=2)
        qp = pin_config(model, q)
        M = pin.crba(model, data, qp)
        M = np.triu(M) + np.triu(M, 1).T + Mrot
        h = pin.rnea(model, data, qp, qd, np.zeros(2))
        want = np.linalg.solve(M, tau - h - F @ qd)
        rc, qdd = c.forward_dynamics(q, qd, tau, np.zeros(2))
        assert rc == 0 and np.max(np.abs(qdd - want)) <= 1e-10 * max(np.max(np.abs(want)), 1.0)


def test_the_compiled_step_adapts_the_motor_friction_as_the_reference(tmp_path):
    """The step's motor torques against ``G^-T`` of the Python reference's joint torques (whose regressor has the
    ``bm_`` column ``G^T diag(e_k) G qd_r`` from the numeric model), with the estimates followed."""
    from test_codegen import path_through_wall

    from hapticgen.control.reference import ReferenceController, params_dict

    c, par, ctx, files = _controller(_device(tmp_path, DIFFERENTIAL, name="p2r_tx"), "admittance")
    assert any(str(par.columns[i].symbol).startswith("bm_") for i in par.base)
    c.default_params()
    c.params.tau_max[0] = c.params.tau_max[1] = 1e6
    c.init()
    f = par.dyn.joint.numeric()
    G_inv_T = np.linalg.inv(_G(DIFFERENTIAL)).T
    ref = ReferenceController(par, "admittance", params_dict(c))
    rng = np.random.default_rng(2)
    worst, scale = 0.0, 0.0
    for k in range(120):
        q, qd = path_through_wall(f, c, par, k, 120)
        fh = 2.0 * rng.normal(size=2)
        rc1, t_motor = c.step(q, qd, fh)
        rc2, t_joint = ref.step(q, qd, fh)
        assert rc1 == rc2 == 0
        worst = max(worst, np.max(np.abs(t_motor - G_inv_T @ t_joint)))
        scale = max(scale, np.max(np.abs(t_joint)))
        theta = c.get(c.state, "theta_hat").copy()
        np.testing.assert_allclose(theta, ref.s["theta_hat"], rtol=1e-9, atol=1e-12)
        ref.s["theta_hat"] = theta
    assert scale > 0 and worst <= 1e-10 * scale


@pytest.mark.parametrize("extra,message", [
    ("  damping: [0.1, -0.1]\n", "transmission.damping[1]: expected a non-negative number, found -0.1"),
    ("  damping: [0.1]\n", "transmission.damping: expected 2 numbers"),
    ("  friction: [0.1, 0.1]\n", "transmission.friction: motor-side Coulomb friction of a coupled transmission is "
                                 "not modelled"),
    ("  damping: [0.1, 0.1]\nparameters: {bm_m2: 0.1}\n", "parameters.bm_m2: reserved name"),
])
def test_bad_motor_friction_is_refused_naming_file_and_key(tmp_path, extra, message):
    path = planar2r_with_transmission(tmp_path, PARALLELOGRAM, extra=extra, name="bad")
    with pytest.raises(DeviceError) as err:
        hapticgen.derive(path)
    assert message in str(err.value) and "bad.yaml" in str(err.value)


def test_without_damping_nothing_changes_and_zero_damping_is_bounded_as_a_joints(tmp_path):
    """No ``damping``: no ``bm_`` parameter; a declared ``[0, 0]``: parameters of nominal 0 in ``[0, 0.01]``, the
    bounds of a joint's zero damping."""
    dyn = hapticgen.derive(planar2r_with_transmission(tmp_path, PARALLELOGRAM))
    assert not [s for s in dyn.theta if s.name.startswith("bm_")]
    dyn = hapticgen.derive(planar2r_with_transmission(tmp_path, PARALLELOGRAM, extra="  damping: [0, 0]\n",
                                                      name="zero"))
    par = hapticgen.parameterize(dyn, space="joint", hand=False, friction=True)
    cols = {c.symbol.name: c for c in par.columns}
    assert [(cols[n].nominal, cols[n].lower, cols[n].upper) for n in ("bm_m1", "bm_m2")] == [(0.0, 0.0, 0.01)] * 2
