"""Coupled transmissions (issue 17, point 1): motors driving combinations of joints, ``theta_m = G q``.

References independent of the derivation: the planar 2R's kinetic energy written by hand (the mass matrix as
its Hessian in the joint velocities, plus ``G^T diag(I_m) G``), Pinocchio's rigid model built from the device
tree (M, inverse dynamics) plus the hand-computed ``G^T diag(I_m) G``, the numerical rank of Pinocchio's joint
torque regressor stacked with the columns ``G^T diag(e_k) G qdd``, the Python reference controller's joint
torques mapped by ``G^-T`` (virtual work) for the compiled step's motor torques, and a simulated wall whose
steady penetration is f / k.
"""

from __future__ import annotations

import ctypes
import pathlib

import numpy as np
import pytest
import sympy as sp
from oracle import pin_config, pin_model_from_device, random_urdf

import hapticgen
from hapticgen.errors import DeviceError

pin = pytest.importorskip("pinocchio")

DEVICES = pathlib.Path(hapticgen.__file__).parent / "devices"

#: The capstan-driven parallelogram (motor 2 turns the second link's absolute angle q1 + q2) and a differential.
PARALLELOGRAM = [[1, 0], [1, 1]]
DIFFERENTIAL = [["1/2", "1/2"], ["1/2", "-1/2"]]
IM = ("0.002", "0.003")


def _yaml_matrix(G) -> str:
    return "[" + ", ".join("[" + ", ".join(f"'{x}'" if isinstance(x, str) else str(x) for x in row) + "]"
                           for row in G) + "]"


def planar2r_with_transmission(tmp_path: pathlib.Path, G, extra: str = "", name: str = "p2r_tx") -> pathlib.Path:
    """A copy of the built-in planar2r (its file is not edited) with a top-level ``transmission:``."""
    text = (DEVICES / "planar2r.yaml").read_text().replace("name: planar2r", f"name: {name}")
    text += (f"transmission:\n  motors: [m1, m2]\n  joints: [q1, q2]\n  matrix: {_yaml_matrix(G)}\n"
             f"  rotor_inertia: [{IM[0]}, {IM[1]}]\n{extra}")
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def _exact(G) -> sp.Matrix:
    return sp.Matrix([[sp.Rational(x) for x in row] for row in G])


def _hand_mass_matrix_2r() -> tuple:
    r"""The planar 2R's M from its kinetic energy, written here: a body with frame origin ``o`` and angle ``phi``
    has ``T = 1/2 m |o'|^2 + o' . (phi' z x R mc) + 1/2 ZZ phi'^2 = 1/2 m |o'|^2 + phi' (R mc x o')_z + 1/2 ZZ
    phi'^2`` (barycentric: first moments and inertia about the link frame, which sits at the distal end of each
    link: DH a1 = 3/10, a2 = 1/4)."""
    q1, q2, qd1, qd2 = sp.symbols("q1 q2 qd1 qd2", real=True)
    a1, a2 = sp.Rational(3, 10), sp.Rational(1, 4)

    def e(t):
        return sp.Matrix([sp.cos(t), sp.sin(t)])

    def T(m, MX, MY, ZZ, o, phi):
        od = o.diff(q1) * qd1 + o.diff(q2) * qd2
        phid = phi.diff(q1) * qd1 + phi.diff(q2) * qd2
        R = sp.Matrix([[sp.cos(phi), -sp.sin(phi)], [sp.sin(phi), sp.cos(phi)]])
        mc = R * sp.Matrix([MX, MY])
        return m * (od.T * od)[0] / 2 + phid * (mc[0] * od[1] - mc[1] * od[0]) + ZZ * phid**2 / 2

    s = {nm: sp.Symbol(nm, real=True) for nm in ("m_link1 MX_link1 MY_link1 ZZ_link1 m_link2 MX_link2 MY_link2 "
                                                  "ZZ_link2").split()}
    o1 = a1 * e(q1)
    o2 = o1 + a2 * e(q1 + q2)
    kin = (T(s["m_link1"], s["MX_link1"], s["MY_link1"], s["ZZ_link1"], o1, q1)
           + T(s["m_link2"], s["MX_link2"], s["MY_link2"], s["ZZ_link2"], o2, q1 + q2))
    M = sp.hessian(sp.expand(kin), (qd1, qd2))
    return M, (q1, q2)


@pytest.mark.parametrize("G", [PARALLELOGRAM, DIFFERENTIAL], ids=["parallelogram", "differential"])
def test_symbolic_mass_matrix_is_links_plus_GT_diag_Im_G_exactly(tmp_path, G):
    dyn = hapticgen.derive(planar2r_with_transmission(tmp_path, G))
    Im = [sp.Symbol("Im_m1", real=True), sp.Symbol("Im_m2", real=True)]
    assert [dyn.theta_nominal[s] for s in Im] == [0.002, 0.003]
    assert dyn.device.transmission.G == _exact(G)          # exact rationals, 1/2 not 0.5
    Gx = _exact(G)
    M_hand, (q1, q2) = _hand_mass_matrix_2r()
    M_expected = M_hand + Gx.T * sp.diag(*Im) * Gx
    M = dyn.joint.M
    # the derivation's q symbols may carry other assumptions: compare through the names
    names = {s.name: s for s in M.free_symbols}
    sub = {q1: names.get("q1", q1), q2: names.get("q2", q2)}
    sub.update({s: names[s.name] for s in M_expected.free_symbols if s.name in names})
    pyth = {sp.sin(sub[q])**2: 1 - sp.cos(sub[q])**2 for q in (q1, q2)}      # sin^2 + cos^2 = 1
    diff = (M - M_expected.xreplace(sub)).applyfunc(lambda x: sp.expand(sp.expand(sp.expand_trig(x)).subs(pyth)))
    assert diff == sp.zeros(2, 2), diff
    # the off-diagonal coupling is there: the parallelogram's motor 2 gives Im_m2 on every entry
    assert all(Im[1] in sp.expand(M[i, j]).free_symbols for i in range(2) for j in range(2))
    # constant: no Coriolis term from the rotors
    assert all(Im[k] not in sp.expand(dyn.joint.dM[i][a, b]).free_symbols
               for k in range(2) for i in range(2) for a in range(2) for b in range(2))


def _arm_with_transmission(tmp_path, seed: int = 21) -> tuple:
    """A random spatial 3-joint URDF wrapped by a YAML file whose transmission drives j3 and j2 (in that order)."""
    rng = np.random.default_rng(seed)
    text = random_urdf(rng, 3, kinds=("revolute", "prismatic", "continuous"))
    (tmp_path / "arm.urdf").write_text(text)
    (tmp_path / "arm.yaml").write_text(
        "name: tx_arm\nurdf: arm.urdf\ntransmission:\n  motors: [ma, mb]\n  joints: [j3, j2]\n"
        "  matrix: [[2, 1], ['1/3', -1]]\n  rotor_inertia: [0.0004, 0.0007]\n")
    # theta_m = G [q3, q2]: over the device's coordinates (q1, q2, q3) the rows are
    Gfull = np.array([[0.0, 1.0, 2.0], [0.0, -1.0, 1.0 / 3.0]])
    return text, Gfull, np.array([0.0004, 0.0007])


def test_mass_matrix_and_inverse_dynamics_against_pinocchio_plus_coupled_rotors(tmp_path):
    text, Gfull, Im = _arm_with_transmission(tmp_path)
    dyn = hapticgen.derive(tmp_path / "arm.yaml")
    model = pin_model_from_device(dyn.device)          # rigid: Pinocchio has no coupled armature
    data = model.createData()
    f = dyn.joint.numeric()
    coupled = Gfull.T @ np.diag(Im) @ Gfull
    assert np.count_nonzero(np.abs(coupled[1:, 1:] - np.diag(np.diag(coupled[1:, 1:]))) > 0) == 2
    damping = np.array([j.damping for j in dyn.device.movable_joints])
    rng = np.random.default_rng(9)
    for _ in range(8):
        q, qd, qdd = rng.uniform(-2, 2, 3), rng.normal(size=3), rng.normal(size=3)
        qp = pin_config(model, q)
        M_pin = pin.crba(model, data, qp)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        assert np.max(np.abs(f.M(q) - M_pin - coupled)) <= 1e-12
        tau = pin.rnea(model, data, qp, qd, qdd) + coupled @ qdd + damping * qd
        assert np.max(np.abs(f.tau(q, qd, qdd) - tau)) <= 1e-9 * max(np.max(np.abs(tau)), 1.0)


def test_closed_chain_transmission_on_the_actuated_joints(tmp_path, derived):
    """The pantograph with a differential on its actuated q3, q1 (the loop closure's S is the identity on the
    actuated coordinates, so M gains G^T diag(I_m) G on them exactly), and a passive joint is refused."""
    text = (DEVICES / "pantograph.yaml").read_text()
    tx = "transmission:\n  motors: [left, right]\n  joints: [q3, q1]\n  matrix: [[1, 1], [1, -1]]\n"
    (tmp_path / "panto.yaml").write_text(text + tx + "  rotor_inertia: [4e-4, 5e-4]\n")
    dyn = hapticgen.derive(tmp_path / "panto.yaml")
    rigid = derived("pantograph").joint.numeric()
    f = dyn.joint.numeric()
    G = np.array([[1.0, 1.0], [-1.0, 1.0]])              # columns (q1, q3): motor rows over [q3, q1] reordered
    coupled = G.T @ np.diag([4e-4, 5e-4]) @ G
    centre = rigid.ik([0.0, 0.24])
    for dq in ([0, 0], [0.1, -0.05], [-0.08, 0.06]):
        q = centre + np.array(dq)
        assert np.max(np.abs(f.M(q) - rigid.M(q) - coupled)) <= 1e-12
    (tmp_path / "passive.yaml").write_text(text + tx.replace("[q3, q1]", "[q2, q1]"))
    with pytest.raises(DeviceError, match="transmission.joints: 'q2' is a passive joint"):
        hapticgen.derive(tmp_path / "passive.yaml")


def _rank(W: np.ndarray) -> int:
    return int(np.linalg.matrix_rank(W, tol=1e-9 * np.abs(W).max()))


def _stacked_rank(model, Gfull: np.ndarray, n: int, samples: int = 60) -> int:
    """Rank of Pinocchio's torque regressor with one column ``G^T diag(e_k) G qdd`` per motor."""
    data = model.createData()
    rng = np.random.default_rng(4)
    W = []
    for _ in range(samples):
        q, v, a = rng.uniform(-3, 3, n), rng.normal(size=n), rng.normal(size=n)
        Y = pin.computeJointTorqueRegressor(model, data, pin_config(model, q), v, a)
        rot = np.stack([np.outer(g, g) @ a for g in Gfull], axis=1)
        W.append(np.hstack([Y, rot]))
    return _rank(np.vstack(W))


def test_base_parameter_count_equals_the_rank_of_the_stacked_regressor(tmp_path):
    text, Gfull, _ = _arm_with_transmission(tmp_path)
    dyn = hapticgen.derive(tmp_path / "arm.yaml")
    par = hapticgen.parameterize(dyn, space="joint", hand=False, friction=False)
    model = pin.buildModelFromXML(text)
    assert par.p == _stacked_rank(model, Gfull, 3)
    plain = hapticgen.parameterize(hapticgen.derive(_write(tmp_path, "plain.urdf", text)), space="joint",
                                   hand=False, friction=False)
    assert par.p > plain.p
    # the planar 2R: the parallelogram's rotors regroup with the links' ZZ (g_1^T g_1 = E_11 and g_2^T g_2 =
    # [[1, 1], [1, 1]] are ZZ_link1's and ZZ_link2's coefficients); the differential's second one does not
    for G, extra in ((PARALLELOGRAM, 0), (DIFFERENTIAL, 1)):
        dyn = hapticgen.derive(planar2r_with_transmission(tmp_path, G))
        p = hapticgen.parameterize(dyn, space="joint", hand=False, friction=False).p
        Gn = np.array([[float(sp.Rational(x)) for x in row] for row in G])
        assert p == _stacked_rank(pin_model_from_device(dyn.device), Gn, 2) == 4 + extra


def _write(tmp_path, name, text):
    (tmp_path / name).write_text(text)
    return tmp_path / name


def _controller(path, controller):
    from hapticgen.build import build
    from hapticgen.pipeline import generate

    dyn = hapticgen.derive(path)
    files, ctx, par = generate(dyn, controller=controller)
    return build(files, ctx), par, ctx, files


@pytest.mark.parametrize("controller", ["impedance", "admittance"])
def test_compiled_motor_torques_are_G_inverse_transpose_of_the_reference_joint_torques(tmp_path, controller):
    from test_codegen import path_through_wall

    from hapticgen.control.reference import ReferenceController, params_dict

    path = planar2r_with_transmission(tmp_path, DIFFERENTIAL)
    c, par, ctx, files = _controller(path, controller)
    header = files["p2r_tx.h"]
    assert "tau[0]: motor m1 (theta_m1 = 1/2 q1 + 1/2 q2)" in header
    assert "tau[1]: motor m2 (theta_m2 = 1/2 q1 - 1/2 q2)" in header
    c.default_params()
    c.params.tau_max[0] = c.params.tau_max[1] = 1e6      # no saturation: the reference saturates joint-side
    c.init()
    f = par.dyn.joint.numeric()
    G = np.array([[0.5, 0.5], [0.5, -0.5]])
    G_inv_T = np.linalg.inv(G).T                          # numpy's, not the generator's literals
    ref = ReferenceController(par, controller, params_dict(c))
    rng = np.random.default_rng(1)
    worst, scale = 0.0, 0.0
    for k in range(150):
        q, qd = path_through_wall(f, c, par, k, 150)
        fh = 2.0 * rng.normal(size=2)
        rc1, t_motor = c.step(q, qd, fh)
        rc2, t_joint = ref.step(q, qd, fh)
        assert rc1 == rc2 == 0
        worst = max(worst, np.max(np.abs(t_motor - G_inv_T @ t_joint)))
        scale = max(scale, np.max(np.abs(t_joint)))
        # virtual work: the same power through the transmission, tau_m . theta_m_dot = tau . qd
        assert t_motor @ (G @ qd) == pytest.approx(t_joint @ qd, rel=1e-9, abs=1e-12)
        ref.s["theta_hat"] = c.get(c.state, "theta_hat").copy()
    assert scale > 0 and worst <= 1e-10 * scale
    # the exported inverse map: joint torques from motor torques, tau = G^T tau_m (in place too)
    arr = (ctypes.c_double * 2)(*t_motor)
    c.lib.p2r_tx_joint_torques(arr, arr)
    assert np.max(np.abs(np.array(arr[:]) - G.T @ t_motor)) <= 1e-15 * np.max(np.abs(t_motor))


def test_motor_side_saturation_and_the_torque_limits_from_the_motors(tmp_path):
    path = planar2r_with_transmission(tmp_path, PARALLELOGRAM,
                                      extra="  torque_constant: [0.05, 0.04]\n  current_max: [2, 3]\n")
    dyn = hapticgen.derive(path)
    assert dyn.device.drive_tau_max() == {"q1": pytest.approx(0.1), "q2": pytest.approx(0.12)}
    c, par, ctx, _ = _controller(path, "impedance")
    c.default_params()
    assert list(c.params.tau_max) == pytest.approx([0.1, 0.12])
    c.init()
    from conftest import workspace_centre
    q = workspace_centre(par.dyn.joint.numeric(), par)
    rc, t = c.step(q, np.array([3.0, -3.0]), np.array([40.0, -40.0]))
    assert rc == 0 and np.all(np.abs(t) <= [0.1, 0.12])


def _simulator(path, controller):
    from hapticgen.pipeline import generate
    from hapticgen.sim.simulate import Simulator

    files, ctx, _ = generate(hapticgen.derive(path), controller=controller)
    sim = Simulator(files, ctx)
    sim.controller.default_params()
    sim.controller.init()
    return sim


def test_a_wall_through_the_transmission_is_stable_and_holds_f_over_k(tmp_path):
    """The wall scenario (10 000 N/m, a 5 N push, a 0.1 kg hand) on the parallelogram-driven 2R: stable, f/k, and
    at rest the joint torques G^T tau_m of the logged motor torques balance the measured hand force (the plane is
    horizontal: no gravity torque)."""
    from hapticgen.sim import experiments as ex
    from hapticgen.sim.simulate import Hand

    path = planar2r_with_transmission(tmp_path, PARALLELOGRAM)
    res, m = ex.run("wall", _simulator(path, "admittance"), hand=Hand(0.1, 2.0, 0.0))
    assert m["stable"] and m["faults"] == 0 and m["saturated_fraction"] == 0.0, m
    assert m["penetration_steady"] == pytest.approx(5.0 / 10000.0, rel=0.1)
    G = np.array(PARALLELOGRAM, dtype=float)
    last = res.t >= res.t[-1] - 0.5
    f = hapticgen.derive(path).joint.numeric()
    tau_joint = G.T @ res.tau[last].mean(axis=0)
    expected = -f.J(res.q[last].mean(axis=0)).T @ res.fh[last].mean(axis=0)
    assert np.max(np.abs(tau_joint - expected)) <= 0.02 * np.max(np.abs(expected))


def test_the_linearized_loop_through_the_transmission_agrees_with_the_simulation(tmp_path):
    """The sampled loop linearized (analysis, the certificate's model) feeds the plant A^T tau: stable where the
    nonlinear run above is (fed the motor torques as joint torques, its spectral radius was 1.003)."""
    from hapticgen.control.options import options_for
    from hapticgen.sim.certificate import certify

    path = planar2r_with_transmission(tmp_path, PARALLELOGRAM)
    dyn, o = hapticgen.derive(path), options_for("admittance")
    lo, hi = dyn.device.hand_mass_range(dyn.n)
    cert = certify(_simulator(path, "admittance"), dyn, n_points=4, hand_masses=(min(lo), max(hi)), n_hands=2,
                   delays=(1,), stiffnesses=(float(o.k_wall),), b_wall=float(o.b_wall))
    assert max(p.rho for p in cert.points) < 1.0, [p.rho for p in cert.points]


def test_the_coupler_through_the_transmission_renders_the_same_wall_as_the_rigid_arm(tmp_path):
    """The coupler (tau = J^T f_wall, no adaptation to hide a wrong torque map): the parallelogram-driven 2R
    renders the wall as the built-in planar2r does (its rotors only add inertia; without the simulator's motor ->
    joint conversion the same run is unstable).  Both read joint-side encoders: on the motors the parallelogram's
    counts would differ from the rigid arm's (0.5 % in the penetration)."""
    from hapticgen.sim import experiments as ex
    from hapticgen.sim.simulate import Sensors

    joint_encoders = Sensors(motor_encoders=False)
    path = planar2r_with_transmission(tmp_path, PARALLELOGRAM)
    _, m = ex.run("coupler", _simulator(path, "coupler"), sensors=joint_encoders)
    _, m0 = ex.run("coupler", _simulator("planar2r", "coupler"), sensors=joint_encoders)
    assert m["stable"] and m0["stable"] and m["faults"] == 0, m
    assert m["penetration_steady"] == pytest.approx(m0["penetration_steady"], rel=1e-3)


@pytest.mark.parametrize("extra,message", [
    ("matrix: [[1, 2], [2, 4]]", "transmission.matrix: expected an invertible matrix"),
    ("matrix: [[1, 0, 0], [0, 1, 0]]", "transmission.matrix: expected a square 2 x 2 matrix"),
    ("matrix: [[1, 0], [0]]", "transmission.matrix: expected a square 2 x 2 matrix"),
    ("matrix: [[1, x], [0, 1]]", "transmission.matrix[0][1]"),
    ("matrix: [[1, 0], [0, 1]]\n  rotor_inertia: [1, -1]", "transmission.rotor_inertia[1]: expected a non-negative"),
    ("matrix: [[1, 0], [0, 1]]\n  rotor_inertia: [1]", "transmission.rotor_inertia: expected 2 numbers"),
    ("matrix: [[1, 0], [0, 1]]\n  torque_constant: [1, 1]", "'torque_constant' given without 'current_max'"),
    ("matrix: [[1, 0], [0, 1]]\n  gear: 3", "transmission: unknown key 'gear'"),
])
def test_bad_transmissions_are_refused_naming_file_and_key(tmp_path, extra, message):
    text = (DEVICES / "planar2r.yaml").read_text()
    text += f"transmission:\n  motors: [m1, m2]\n  joints: [q1, q2]\n  {extra}\n"
    path = _write(tmp_path, "bad.yaml", text)
    with pytest.raises(DeviceError) as err:
        hapticgen.derive(path)
    assert message in str(err.value) and "bad.yaml" in str(err.value)


@pytest.mark.parametrize("head,message", [
    ("  motors: [m1]\n  joints: [q1, q2]\n  matrix: [[1, 0]]", "expected as many motors as joints"),
    ("  motors: [m1, m2]\n  joints: [q1, q9]\n  matrix: [[1, 0], [0, 1]]", "transmission.joints: unknown joint 'q9'"),
    ("  motors: [m1, m1]\n  joints: [q1, q2]\n  matrix: [[1, 0], [0, 1]]", "transmission.motors: each name once"),
    ("  joints: [q1, q2]\n  matrix: [[1, 0], [0, 1]]", "transmission.motors: missing"),
])
def test_bad_names_are_refused(tmp_path, head, message):
    text = (DEVICES / "planar2r.yaml").read_text() + "transmission:\n" + head + "\n"
    with pytest.raises(DeviceError, match=message):
        hapticgen.derive(_write(tmp_path, "bad.yaml", text))


def test_a_drive_on_a_transmission_joint_and_a_reserved_name_are_refused(tmp_path):
    path = planar2r_with_transmission(tmp_path, PARALLELOGRAM, extra="drives:\n  q2: {reflected_inertia: 0.001}\n")
    with pytest.raises(DeviceError, match="'q2' is driven by the transmission"):
        hapticgen.derive(path)
    path = planar2r_with_transmission(tmp_path, PARALLELOGRAM, extra="parameters: {Im_m1: 0.1}\n")
    with pytest.raises(DeviceError, match="parameters.Im_m1: reserved name"):
        hapticgen.derive(path)


def test_no_transmission_no_change(derived):
    """A device without a transmission: no context entry, no conversion in the generated code."""
    from hapticgen.codegen.context import transmission_context

    dev = derived("planar2r").device
    assert dev.transmission is None and dev.motor_slots == () and transmission_context(dev, "double") is None
