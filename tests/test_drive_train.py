"""Drive trains (issue 17, point 1): a joint's rotor inertia behind a transmission, its motor friction and torque limit.

References independent of the derivation: the reflected-inertia model written by hand (1 DOF, and the closed
chain's ``S^T diag(Ia) S`` with ``S`` from finite differences of the loop solution), Pinocchio's ``armature``
(CRBA adds it to the diagonal) for M and the inverse dynamics, and the numerical rank of Pinocchio's joint
torque regressor stacked with the armature columns ``qdd_j e_j``.
"""

from __future__ import annotations

import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp
from oracle import pin_config, random_urdf

import hapticgen
from hapticgen.control.options import params_fields
from hapticgen.errors import DeviceError

pin = pytest.importorskip("pinocchio")

DEVICES = pathlib.Path(hapticgen.__file__).parent / "devices"

ONE_DOF = """
name: rotor1
gravity: [0, 0, -9.81]
links:
  - {name: base}
  - {name: arm, mass: 0.3, com: [0.05, 0, 0], inertia: [0.00005, 0, 0, 0.0002, 0, 0.00025]}
joints:
  - {name: q1, type: revolute, parent: base, child: arm, axis: [0, 0, 1], damping: 0.001,
     drive: {rotor_inertia: 1.2e-5, ratio: 10.0, damping: 1e-5, friction: 0.002, torque_constant: 0.05,
             current_max: 3.0}}
"""


def planar2r_with_drives(tmp_path: pathlib.Path, q1: str, q2: str) -> pathlib.Path:
    """A temporary copy of the built-in planar2r (its file is not edited) with ``drive:`` keys on both rows."""
    text = (DEVICES / "planar2r.yaml").read_text()
    rows = text.split("damping: 0.02}")
    assert len(rows) == 3
    text = rows[0] + f"damping: 0.02, drive: {q1}}}" + rows[1] + f"damping: 0.02, drive: {q2}}}" + rows[2]
    text = text.replace("name: planar2r", "name: planar2r_drive")
    path = tmp_path / "planar2r_drive.yaml"
    path.write_text(text)
    return path


P2R_Q1 = "{rotor_inertia: 1.2e-5, ratio: 10.0, damping: 1e-5, friction: 0.001, torque_constant: 0.045, current_max: 10}"
P2R_Q2 = "{reflected_inertia: 0.0008, ratio: -8, torque_constant: 0.06, current_max: 10}"


def test_one_dof_mass_is_link_inertia_plus_reflected_rotor_exactly(tmp_path):
    (tmp_path / "r.yaml").write_text(ONE_DOF)
    dyn = hapticgen.derive(tmp_path / "r.yaml")
    joint = dyn.device.joints[0]
    # exact: N^2 I_m = 100 * 12/10^6, no rounding anywhere
    assert joint.drive.inertia == sp.Rational(10) ** 2 * sp.Rational(12, 10**6) == sp.Rational(3, 2500)
    ZZ, Ia = sp.Symbol("ZZ_arm", real=True), sp.Symbol("Ia_q1", real=True)
    M = dyn.joint.M
    assert M.shape == (1, 1) and sp.expand(M[0, 0] - (ZZ + Ia)) == 0
    assert sp.expand(dyn.joint.dM[0][0, 0]) == 0 and sp.expand(dyn.joint.C[0, 0]) == 0
    # the hand-derived value: izz about the COM + m c^2 (parallel axes) + N^2 I_m, exactly
    values = {ZZ: sp.Rational(25, 100000) + sp.Rational(3, 10) * sp.Rational(5, 100) ** 2, Ia: joint.drive.inertia}
    assert M[0, 0].xreplace(values) == sp.Rational(25, 100000) + sp.Rational(75, 100000) + sp.Rational(3, 2500)
    assert dyn.theta_nominal[Ia] == float(sp.Rational(3, 2500))
    # motor friction reflected: N^2 b_m and |N| f_m added to the joint's own
    assert joint.damping == pytest.approx(0.001 + 100 * 1e-5, rel=1e-15)
    assert joint.friction == pytest.approx(10 * 0.002, rel=1e-15)
    assert dyn.theta_nominal[sp.Symbol("fv_q1", real=True)] == joint.damping
    assert dyn.device.drive_tau_max() == {"q1": pytest.approx(10 * 0.05 * 3.0, rel=1e-15)}


def _drive_arm(tmp_path, rng_seed: int, n: int, kinds=("revolute",)) -> tuple:
    """A random serial URDF wrapped by a YAML file whose top-level ``drives:`` gives every joint a rotor."""
    rng = np.random.default_rng(rng_seed)
    text = random_urdf(rng, n, kinds=kinds)
    (tmp_path / "arm.urdf").write_text(text)
    Im = rng.uniform(1e-5, 5e-4, n)
    N = rng.uniform(5, 60, n) * rng.choice([-1, 1], n)
    bm = rng.uniform(1e-5, 1e-4, n)
    fm = rng.uniform(1e-3, 1e-2, n)
    lines = [f"  j{i + 1}: {{rotor_inertia: {float(Im[i])!r}, ratio: {float(N[i])!r}, damping: {float(bm[i])!r}, "
             f"friction: {float(fm[i])!r}}}"
             for i in range(n)]
    (tmp_path / "arm.yaml").write_text("name: drive_arm\nurdf: arm.urdf\ndrives:\n" + "\n".join(lines) + "\n")
    return text, Im, N, bm, fm


@pytest.mark.parametrize("n,kinds", [(3, ("revolute",)), (3, ("revolute", "prismatic", "continuous"))])
def test_serial_arm_with_rotors_matches_pinocchio_armature(tmp_path, n, kinds):
    text, Im, N, bm, fm = _drive_arm(tmp_path, 40 + len(kinds), n, kinds)
    dyn = hapticgen.derive(tmp_path / "arm.yaml")
    model = pin.buildModelFromXML(text)            # armature 0: the rigid tree, for rnea
    armed = pin.buildModelFromXML(text)
    armed.armature = N**2 * Im                     # Pinocchio's CRBA adds it to the diagonal
    data, adata = model.createData(), armed.createData()
    f = dyn.joint.numeric()
    par = hapticgen.parameterize(dyn, space="joint", hand=False, coulomb=True)
    y = par.numeric()
    physical = np.array([c.nominal for c in par.columns])
    damping = 0.1 + N**2 * bm                       # random_urdf's <dynamics damping="0.1"> plus N^2 b_m
    coulomb = np.abs(N) * fm
    rng = np.random.default_rng(7)
    for _ in range(6):
        q, qd, qdd = rng.uniform(-2, 2, n), rng.normal(size=n), rng.normal(size=n)
        qp = pin_config(model, q)
        M_pin = pin.crba(armed, adata, qp)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        assert np.max(np.abs(f.M(q) - M_pin)) <= 1e-9 * np.max(np.abs(M_pin))
        tau = pin.rnea(model, data, qp, qd, qdd) + armed.armature * qdd + damping * qd + coulomb * np.sign(qd)
        # the regressor's physical columns (Ia_j among them) with the physical nominal values
        assert np.max(np.abs(y.Y_full(q, qd, qd, qdd) @ physical - tau)) <= 1e-9 * np.max(np.abs(tau))
        # the base regressor: a random URDF's rotated frames are regrouped by least squares to 12 digits
        assert np.max(np.abs(y.Y(q, qd, qd, qdd) @ par.theta_nominal - tau)) <= 1e-7 * np.max(np.abs(tau))
        assert np.max(np.abs(f.tau(q, qd, qdd) + coulomb * np.sign(qd) - tau)) <= 1e-9 * np.max(np.abs(tau))


def _rank(W: np.ndarray) -> int:
    return int(np.linalg.matrix_rank(W, tol=1e-9 * np.abs(W).max()))


def test_base_parameters_gain_one_per_rotor_not_combined(tmp_path):
    n = 3
    text, *_ = _drive_arm(tmp_path, 11, n)
    (tmp_path / "plain.urdf").write_text(text)
    plain = hapticgen.parameterize(hapticgen.derive(tmp_path / "plain.urdf"), space="joint", hand=False,
                                   friction=False)
    dyn = hapticgen.derive(tmp_path / "arm.yaml")
    par = hapticgen.parameterize(dyn, space="joint", hand=False, friction=False)
    # the first joint turns about the base z axis: its rotor regroups with link 1's inertia about that axis
    # (M[0,0] gains a constant either way); every further rotor is a base parameter of its own
    assert par.p == plain.p + (n - 1)
    names = {str(s) for s in par.theta}
    assert "Ia_j1" not in names and {"Ia_j2", "Ia_j3"} <= names
    assert any(sp.Symbol("Ia_j1", real=True) in sp.sympify(e).free_symbols for e in par.base_expressions.values())
    # against the numerical rank of Pinocchio's regressor stacked with the armature columns qdd_j e_j
    model = pin.buildModelFromXML(text)
    data = model.createData()
    rng = np.random.default_rng(3)
    W, Wy = [], []
    y = par.numeric()
    for _ in range(60):
        q, v, a = rng.uniform(-3, 3, n), rng.normal(size=n), rng.normal(size=n)
        W.append(np.hstack([pin.computeJointTorqueRegressor(model, data, pin_config(model, q), v, a), np.diag(a)]))
        Wy.append(y.Y_full(q, v, v, a))
    assert _rank(np.vstack(W)) == par.p == _rank(np.vstack(Wy))
    # and the planar 2R: 4 base parameters, 5 with rotors (q1's regroups with ZZ_link1R)
    p2r = hapticgen.parameterize(hapticgen.derive(planar2r_with_drives(tmp_path, P2R_Q1, P2R_Q2)), space="joint",
                                 hand=False, friction=False)
    assert p2r.p == 5 and "Ia_q2" in {str(s) for s in p2r.theta}


def test_closed_chain_rotors_enter_the_tree_before_the_reduction(tmp_path, derived):
    """Pantograph with rotors on the actuated q1, q3 and the passive q2: M = M_rigid + S^T diag(Ia) S, with S the
    tree velocities per actuated velocity by central differences of the loop solution."""
    text = (DEVICES / "pantograph.yaml").read_text()
    text += ("drives:\n  q1: {rotor_inertia: 3.3e-6, ratio: 11.0, torque_constant: 0.0302, current_max: 4.0}\n"
             "  q2: {reflected_inertia: 2e-4}\n  q3: {rotor_inertia: 3.3e-6, ratio: 11.0}\n")
    (tmp_path / "panto.yaml").write_text(text)
    dyn = hapticgen.derive(tmp_path / "panto.yaml")
    rigid = derived("pantograph").joint.numeric()
    f = dyn.joint.numeric()
    Ia = np.array([11.0**2 * 3.3e-6, 2e-4, 11.0**2 * 3.3e-6, 0.0])
    assert [dyn.theta_nominal[sp.Symbol(f"Ia_{q}", real=True)] for q in ("q1", "q2", "q3")] == \
        pytest.approx(Ia[:3], rel=1e-15)
    centre = rigid.ik([0.0, 0.24])
    h = 1e-6
    for dq in ([0, 0], [0.1, -0.05], [-0.08, 0.06]):
        q = centre + np.array(dq)
        S = np.column_stack([(f.tree(q + h * e) - f.tree(q - h * e)) / (2 * h) for e in np.eye(2)])
        expected = rigid.M(q) + S.T @ np.diag(Ia) @ S
        assert np.max(np.abs(f.M(q) - expected)) <= 1e-7 * np.max(np.abs(expected))
    assert dyn.device.drive_tau_max() == {"q1": pytest.approx(11.0 * 0.0302 * 4.0)}


def test_tau_max_default_from_the_drive(tmp_path):
    dyn = hapticgen.derive(planar2r_with_drives(tmp_path, P2R_Q1, P2R_Q2))
    par = hapticgen.parameterize(dyn)
    fields = {f.name: f for f in params_fields(dyn, par, "admittance")}
    assert fields["tau_max"].default == [pytest.approx(10 * 0.045 * 10, rel=1e-15), pytest.approx(8 * 0.06 * 10)]
    # a joint without k_t, i_max keeps the option's default; an explicit option wins
    dyn1 = hapticgen.derive(planar2r_with_drives(tmp_path, P2R_Q1, "{reflected_inertia: 0.0008}"))
    par1 = hapticgen.parameterize(dyn1)
    assert {f.name: f for f in params_fields(dyn1, par1, "admittance")}["tau_max"].default == \
        [pytest.approx(4.5), 5.0]
    from hapticgen.control.options import options_for
    assert {f.name: f for f in params_fields(dyn, par, options_for("admittance", tau_max=2.0))}["tau_max"].default \
        == [2.0, 2.0]


BAD = [
    ("{rotor_inertia: -1e-5, ratio: 10}", "joint 'q1'", "drive.rotor_inertia", "non-negative"),
    ("{rotor_inertia: 1e-5, ratio: 0}", "joint 'q1'", "drive.ratio", "non-zero"),
    ("{rotor_inertia: .nan, ratio: 10}", "joint 'q1'", "drive.rotor_inertia", "finite"),
    ("{rotor_inertia: 1e-5, ratio: 'nan'}", "joint 'q1'", "drive.ratio", "finite"),
    ("{rotor_inertia: 1e-5, ratoi: 10}", "joint 'q1'", "drive: unknown key 'ratoi'", "did you mean 'ratio'"),
    ("{rotor_inertia: 1e-5, reflected_inertia: 1e-3}", "joint 'q1'", "drive", "not both"),
    ("{torque_constant: 0.05}", "joint 'q1'", "drive", "'torque_constant' given without 'current_max'"),
    ("{torque_constant: -0.05, current_max: 3}", "joint 'q1'", "drive.torque_constant", "positive"),
    ("{reflected_inertia: -2}", "joint 'q1'", "drive.reflected_inertia", "non-negative"),
    ("{ratio: l1}", "joint 'q1'", "drive.ratio", "undeclared"),
    ("[1, 2]", "dh[0]", "dh[0].drive", "expected a mapping"),
]


@pytest.mark.parametrize("drive,joint,key,what", BAD)
def test_bad_drive_values_name_file_joint_and_key(tmp_path, drive, joint, key, what):
    path = planar2r_with_drives(tmp_path, drive, "{}")
    with pytest.raises(DeviceError) as exc:
        hapticgen.load_device(path)
    msg = str(exc.value)
    assert str(path) in msg and joint in msg and key in msg and what in msg, msg


def test_bad_drive_placement_is_reported(tmp_path):
    (tmp_path / "r.yaml").write_text(ONE_DOF.replace("damping: 0.001,", "damping: 0.001, type: fixed,", 1)
                                     .replace("type: revolute, ", ""))
    with pytest.raises(DeviceError, match=r"(?s)r.yaml.*joint 'q1' drive: a fixed joint has no coordinate"):
        hapticgen.load_device(tmp_path / "r.yaml")
    text = (DEVICES / "pantograph.yaml").read_text()
    (tmp_path / "p.yaml").write_text(text + "drives:\n  q5: {reflected_inertia: 1e-4}\n  q2: {torque_constant: 0.1, "
                                     "current_max: 1}\n")
    with pytest.raises(DeviceError) as exc:
        hapticgen.load_device(tmp_path / "p.yaml")
    msg = str(exc.value)
    assert "drives: unknown joint 'q5'" in msg and "joint 'q2' drive: torque_constant and current_max" in msg
    assert "passive joint" in msg
    (tmp_path / "d.yaml").write_text(ONE_DOF + "drives:\n  q1: {ratio: 2}\n")
    with pytest.raises(DeviceError, match="drives.q1: joint 'q1' already has a 'drive:' key"):
        hapticgen.load_device(tmp_path / "d.yaml")
    (tmp_path / "n.yaml").write_text(ONE_DOF + "parameters: {Ia_q1: 0.1}\n")
    with pytest.raises(DeviceError, match="parameters.Ia_q1: reserved name"):
        hapticgen.load_device(tmp_path / "n.yaml")


def test_devices_without_drives_keep_their_fingerprint(tmp_path):
    """The drive fields are outside Joint's repr: a device without drives hashes as before, one with drives
    differently (so the cache and the generated code of the built-ins do not change)."""
    base = hapticgen.load_device(DEVICES / "planar2r.yaml")
    empty = hapticgen.load_device(planar2r_with_drives(tmp_path, "{}", "{}"))
    driven = hapticgen.load_device(planar2r_with_drives(tmp_path, P2R_Q1, P2R_Q2))
    assert base.fingerprint() == hapticgen.load_device("planar2r").fingerprint()
    assert driven.fingerprint() != empty.fingerprint()
    assert math.isclose(driven.joints[0].damping, 0.02 + 100 * 1e-5)


def _cli(*args: str, cwd: pathlib.Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hapticgen.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def test_verify_passes_on_a_device_with_drives(tmp_path):
    path = planar2r_with_drives(tmp_path, P2R_Q1, P2R_Q2)
    res = _cli("verify", str(path), cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "result: all properties hold" in res.stdout and "p = 5 base parameters" in res.stdout


def test_generate_compile_on_a_device_with_drives(tmp_path):
    """``hapticgen generate --compile`` (the certificate skipped: the slow test below runs it); the tau_max
    defaults |N| k_t i_max in the generated C."""
    path = planar2r_with_drives(tmp_path, P2R_Q1, P2R_Q2)
    res = _cli("generate", str(path), "-o", str(tmp_path / "out"), "--compile", "--no-certify", cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "compiled    ok" in res.stdout
    source = (tmp_path / "out" / "planar2r_drive.c").read_text()
    assert "p->tau_max[0] = 4.5;" in source and "p->tau_max[1] = 4.8;" in source


@pytest.mark.slow
def test_generate_certified_on_a_device_with_drives_and_its_plant(tmp_path):
    """``hapticgen generate --compile`` with the stability certificate, and the compiled plant (the simulator's)
    against the model whose M matches Pinocchio's armature above."""
    path = planar2r_with_drives(tmp_path, P2R_Q1, P2R_Q2)
    res = _cli("generate", str(path), "-o", str(tmp_path / "out"), "--compile", cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    from hapticgen.build import build
    from hapticgen.pipeline import generate

    dyn = hapticgen.derive(path)
    files, ctx, par = generate(dyn)
    c = build(files, ctx)
    f = dyn.joint.numeric()
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = np.array([0.3, 1.4]) + 0.2 * rng.normal(size=2)
        qd, tau, fext = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        rc, qdd = c.forward_dynamics(q, qd, tau, fext)
        ref = np.linalg.solve(f.M(q), tau + f.J(q).T @ fext - f.C(q, qd) @ qd - f.F(q) @ qd - f.G(q))
        assert rc == 0 and np.max(np.abs(qdd - ref)) <= 1e-9 * max(np.max(np.abs(ref)), 1.0)
