"""Joint-space M, C(q, qd) qd and G against Pinocchio (crba, nonLinearEffects, gravity)."""

import numpy as np
import pytest
from oracle import pin_dynamics, pin_model_from_device, random_urdf

import hapticgen
from hapticgen.device.urdf import load_urdf

pin = pytest.importorskip("pinocchio")

RTOL = 1e-9


def rel(a, b, scale=None):
    scale = np.max(np.abs(b)) if scale is None else scale
    return np.max(np.abs(a - b)) / max(scale, 1e-300)


def compare(f, model, n, rng, trials=5):
    for _ in range(trials):
        q = rng.uniform(-2.5, 2.5, n)
        qd = rng.normal(size=n) * 2
        M, Cqd, G = pin_dynamics(model, q, qd)
        assert rel(f.M(q), M) < RTOL
        # C qd is compared relative to the size of M qd^2 terms (it vanishes for 1-DOF)
        scale = max(np.max(np.abs(Cqd)), np.max(np.abs(M)) * np.max(np.abs(qd)) ** 2 * 1e-3)
        assert rel(f.C(q, qd) @ qd, Cqd, scale) < RTOL
        if np.max(np.abs(G)) > 0:
            assert rel(f.G(q), G) < RTOL
        else:
            assert np.max(np.abs(f.G(q))) < 1e-12


@pytest.mark.parametrize(
    "n,kinds",
    [
        (1, ("revolute",)),
        (2, ("prismatic", "revolute")),
        (3, ("revolute", "continuous", "prismatic")),
        (4, ("continuous", "revolute", "prismatic", "revolute")),
    ],
)
def test_random_urdf_chains_match_pinocchio(tmp_path, n, kinds):
    rng = np.random.default_rng(100 + n)
    text = random_urdf(rng, n, kinds=kinds, with_fixed=True)
    path = tmp_path / "chain.urdf"
    path.write_text(text)
    dev = hapticgen.load_device(path)
    assert [j.type for j in dev.movable_joints] == [("revolute" if k == "continuous" else k) for k in (kinds * n)[:n]]
    assert any(j.type == "fixed" for j in dev.joints)
    f = hapticgen.derive(dev).joint.numeric()
    # the URDF goes to Pinocchio's own parser: no hapticgen code on the oracle side
    compare(f, pin.buildModelFromXML(text), n, rng)


@pytest.mark.slow
def test_random_6dof_urdf_matches_pinocchio(tmp_path):
    rng = np.random.default_rng(6)
    text = random_urdf(rng, 6)
    dev = load_urdf(tmp_path / "c.urdf", text)
    f = hapticgen.derive(dev, cache=False).joint.numeric()
    compare(f, pin.buildModelFromXML(text), 6, rng)


@pytest.mark.parametrize("name", ["planar2r", "hapkit", "phantom3", "puma560"])
def test_builtin_serial_devices_match_pinocchio(derived, name, rng):
    dyn = derived(name)
    compare(dyn.joint.numeric(), pin_model_from_device(dyn.device), dyn.n, rng)


def fl(x) -> str:
    return repr(float(x))


def dh_rows_to_urdf(rows):
    """Test-owned DH -> URDF conversion with numpy (standard DH)."""

    def rx(a):
        return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

    links, joints = ['<link name="base"/>'], []
    prev_post = (np.zeros(3), 0.0)  # translation, alpha of the previous row
    for i, r in enumerate(rows):
        a, alpha, d, m, com, inertia = r
        t, al = prev_post
        joints.append(
            f'<joint name="q{i + 1}" type="revolute"><parent link="{"base" if i == 0 else f"l{i}"}"/>'
            f'<child link="l{i + 1}"/><origin xyz="{fl(t[0])} {fl(t[1])} {fl(t[2])}" rpy="{fl(al)} 0 0"/>'
            '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
        )
        # DH frame i = joint frame * Tz(d) Tx(a) Rx(alpha)
        c = np.array([a, 0.0, d]) + rx(alpha) @ np.array(com)
        ixx, iyy, izz = inertia
        links.append(
            f'<link name="l{i + 1}"><inertial><origin xyz="{fl(c[0])} {fl(c[1])} {fl(c[2])}" rpy="{fl(alpha)} 0 0"/>'
            f'<mass value="{m!r}"/><inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"/>'
            "</inertial></link>"
        )
        prev_post = (np.array([a, 0.0, d]), alpha)
    return '<robot name="dh">' + "".join(links) + "".join(joints) + "</robot>"


def test_dh_yaml_and_urdf_of_the_same_arm_agree(tmp_path, rng):
    rows = [
        (0.0, np.pi / 2, 0.3, 2.0, [0.0, -0.05, 0.0], (0.02, 0.03, 0.025)),
        (0.4, 0.0, 0.0, 3.0, [-0.2, 0.0, 0.02], (0.01, 0.05, 0.05)),
        (0.05, -np.pi / 2, 0.1, 1.5, [-0.02, 0.01, 0.05], (0.008, 0.009, 0.004)),
    ]
    yaml_rows = "\n".join(
        f"  - {{joint: q{i + 1}, a: {a!r}, alpha: {'pi/2' if al > 0 else ('-pi/2' if al < 0 else 0)}, d: {d!r}, "
        f"link: l{i + 1}, mass: {m!r}, com: {[float(x) for x in c]!r}, "
        f"inertia: [{J[0]!r}, 0, 0, {J[1]!r}, 0, {J[2]!r}]}}"
        for i, (a, al, d, m, c, J) in enumerate(rows)
    )
    (tmp_path / "arm.yaml").write_text("name: arm\ndh:\n" + yaml_rows + "\n")
    (tmp_path / "arm.urdf").write_text(dh_rows_to_urdf(rows))
    f_dh = hapticgen.derive(tmp_path / "arm.yaml").joint.numeric()
    f_urdf = hapticgen.derive(tmp_path / "arm.urdf").joint.numeric()
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, 3), rng.normal(size=3)
        assert rel(f_dh.M(q), f_urdf.M(q)) < RTOL
        assert rel(f_dh.C(q, qd), f_urdf.C(q, qd)) < RTOL
        assert rel(f_dh.G(q), f_urdf.G(q)) < RTOL
    # and both against Pinocchio's URDF parser
    compare(f_dh, pin.buildModelFromXML(dh_rows_to_urdf(rows)), 3, rng)


def test_mdh_table_matches_pinocchio(tmp_path, rng):
    """Modified DH: T = Rx(alpha) Tx(a) Rz(q) Tz(d); the URDF is written from that formula here."""
    rows = [(0.0, 0.0, 0.2), (0.0, np.pi / 2, 0.0), (0.35, 0.0, 0.05)]  # (a_{i-1}, alpha_{i-1}, d_i)
    masses = [1.0, 2.0, 1.2]
    yaml_rows, links, joints = [], ['<link name="base"/>'], []
    for i, (a, al, d) in enumerate(rows):
        yaml_rows.append(
            f"  - {{joint: q{i + 1}, a: {a!r}, alpha: {'pi/2' if al else 0}, d: {d!r}, link: l{i + 1}, "
            f"mass: {masses[i]!r}, com: [0.1, 0.02, 0.0], inertia: [0.01, 0, 0, 0.02, 0, 0.015]}}"
        )
        # joint frame = Rx(al) Tx(a); link frame = joint frame * Rz(q) * Tz(d)
        joints.append(
            f'<joint name="q{i + 1}" type="revolute"><parent link="{"base" if i == 0 else f"l{i}"}"/>'
            f'<child link="l{i + 1}"/><origin xyz="{a!r} 0 0" rpy="{al!r} 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
        )
        links.append(
            f'<link name="l{i + 1}"><inertial><origin xyz="0.1 0.02 {d!r}"/><mass value="{masses[i]!r}"/>'
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial></link>'
        )
    (tmp_path / "m.yaml").write_text("name: m\nmdh:\n" + "\n".join(yaml_rows) + "\n")
    text = '<robot name="m">' + "".join(links) + "".join(joints) + "</robot>"
    compare(hapticgen.derive(tmp_path / "m.yaml").joint.numeric(), pin.buildModelFromXML(text), 3, rng)


def test_yaml_wrapping_a_urdf_adds_haptic_metadata(tmp_path, rng):
    text = random_urdf(np.random.default_rng(7), 3, kinds=("revolute",), with_fixed=False)
    (tmp_path / "arm.urdf").write_text(text)
    (tmp_path / "arm.yaml").write_text(
        "name: wrapped\nurdf: arm.urdf\ngravity: [0, 0, -9.81]\n"
        "task: {link: l3, point: [0.1, 0, 0], axes: [x, y, z]}\n"
        "hand: {mass: [0.2, 0.2, 0.2], damping: [1, 1, 1], stiffness: [0, 0, 0]}\n"
    )
    dev = hapticgen.load_device(tmp_path / "arm.yaml")
    assert dev.name == "wrapped" and dev.task is not None and dev.hand.mass == (0.2, 0.2, 0.2)
    dyn = hapticgen.derive(dev)
    compare(dyn.joint.numeric(), pin.buildModelFromXML(text), 3, rng)
    # the task point against Pinocchio's frame placement
    model = pin.buildModelFromXML(text)
    data = model.createData()
    q = rng.uniform(-1, 1, 3)
    pin.forwardKinematics(model, data, q)
    oMi = data.oMi[model.getJointId("j3")]
    assert np.allclose(dyn.joint.numeric().x(q), oMi.act(np.array([0.1, 0.0, 0.0])), atol=1e-12)
