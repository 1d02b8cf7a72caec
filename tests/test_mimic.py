"""Issue 16, point 8: a URDF ``<mimic>`` (or YAML ``mimic:``) joint is a linear coupling, not a coordinate.

The coupled system ``q_full = T q + c`` is checked against Pinocchio on the same URDF with the ``<mimic>``
elements removed (every joint independent): ``M = T^T M_full T``, ``G = T^T G_full``, ``C qd = T^T (C_full
T qd)``, the regressor against ``T^T rnea(T q + c, T qd, T qdd)`` plus the friction ``T^T (d * T qd + f *
sign(T qd))``; ``T`` and ``c`` are built here from the multipliers and offsets written into the test's URDF.
"""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
from oracle import pin_dynamics, pin_model_from_device

import hapticgen
from hapticgen import DeviceError

pin = pytest.importorskip("pinocchio")

LINK = ('<link name="{n}"><inertial><origin xyz="{c}" rpy="0.1 -0.2 0.3"/><mass value="{m}"/>'
        '<inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.03" iyz="0.0015" izz="0.025"/></inertial></link>')
JOINT = ('<joint name="j{i}" type="{t}"><parent link="l{p}"/><child link="l{i}"/><origin xyz="{o}" rpy="{r}"/>'
         '<axis xyz="{a}"/><limit lower="-2" upper="2.5" effort="1" velocity="1"/>'
         '<dynamics damping="{d}" friction="{f}"/>{x}</joint>')
#: (type, origin xyz, origin rpy, axis) of joints 1..3 of a spatial arm
ARMS = {
    "RRR": [("revolute", "0 0 0.1", "0 0 0", "0 0 1"), ("revolute", "0.3 0 0", "1.5707963 0 0", "0 0.6 0.8"),
            ("revolute", "0.25 0.05 0", "0.2 0.3 0", "1 0 0")],
    "RPP": [("revolute", "0 0 0.1", "0 0 0", "0 0 1"), ("prismatic", "0.3 0 0", "0.4 0 0", "0.6 0 0.8"),
            ("prismatic", "0.25 0.05 0", "0.2 0.3 0", "0 1 0")],
    "RRRR": [("revolute", "0 0 0.1", "0 0 0", "0 0 1"), ("revolute", "0.3 0 0", "1.5707963 0 0", "0 0.6 0.8"),
             ("revolute", "0.25 0.05 0", "0.2 0.3 0", "1 0 0"), ("revolute", "0.1 0 0.1", "0 0.5 0", "0 1 0")],
}
DAMPING, FRICTION = (0.1, 0.2, 0.3, 0.15), (0.01, 0.02, 0.03, 0.025)


def arm_urdf(arm: str, mimics: dict) -> str:
    """The arm with ``mimics = {i: (j, m, o)}``: joint ``i`` mimics joint ``j`` (``None``: no ``<mimic>``)."""
    links = ['<link name="l0"/>'] + [LINK.format(n=f"l{i}", c=f"0.1 {0.02 * i} -0.01", m=1.4 - 0.3 * i)
                                     for i in range(1, len(ARMS[arm]) + 1)]
    joints = []
    for i, (t, o, r, a) in enumerate(ARMS[arm], 1):
        x = ""
        if mimics.get(i) is not None:
            j, m, off = mimics[i]
            x = f'<mimic joint="j{j}" multiplier="{m}" offset="{off}"/>'
        joints.append(JOINT.format(i=i, t=t, p=i - 1, o=o, r=r, a=a, d=DAMPING[i - 1], f=FRICTION[i - 1], x=x))
    return '<robot name="mimic_arm">' + "".join(links + joints) + "</robot>"


def coupling(n_full: int, mimics: dict) -> tuple:
    """``(T, c, independent)`` with ``q_full = T q + c``, composing chains of mimics (joint numbers from 1)."""
    def resolve(i):
        if i not in mimics:
            return i, 1.0, 0.0
        k, m2, o2 = resolve(mimics[i][0])
        m, o = mimics[i][1], mimics[i][2]
        return k, m * m2, m * o2 + o
    independent = [i for i in range(1, n_full + 1) if i not in mimics]
    T, c = np.zeros((n_full, len(independent))), np.zeros(n_full)
    for i in range(1, n_full + 1):
        k, m, o = resolve(i)
        T[i - 1, independent.index(k)], c[i - 1] = m, o
    return T, c, [f"j{i}" for i in independent]


CASES = {  # name -> (arm, mimics)
    "revolute m=-2 o=0.2": ("RRR", {3: (2, -2, 0.2)}),
    "prismatic m=-1.5 o=0.05": ("RPP", {3: (2, -1.5, 0.05)}),
    "chain j4 -> j3 -> j2": ("RRRR", {3: (2, -1, 0.3), 4: (3, 2, -0.1)}),
}


@pytest.fixture(scope="module")
def derived_mimic(tmp_path_factory):
    memo = {}

    def get(case):
        if case not in memo:
            arm, mimics = CASES[case]
            path = tmp_path_factory.mktemp("mimic") / "arm.urdf"
            path.write_text(arm_urdf(arm, mimics))
            memo[case] = hapticgen.derive(path)
        return memo[case]

    return get


@pytest.mark.parametrize("case", list(CASES))
def test_the_coupled_dynamics_equal_pinocchio_on_the_independent_joints(derived_mimic, case):
    arm, mimics = CASES[case]
    dyn = derived_mimic(case)
    T, c, independent = coupling(len(ARMS[arm]), mimics)
    assert [q.name for q in dyn.q] == independent and dyn.device.independent == tuple(independent)
    model = pin.buildModelFromXML(arm_urdf(arm, {}))
    f = dyn.joint.numeric()
    rng = np.random.default_rng(7)
    err = 0.0
    for _ in range(20):
        q, qd = rng.uniform(-2, 2, T.shape[1]), rng.normal(size=T.shape[1])
        M, Cqd, G = pin_dynamics(model, T @ q + c, T @ qd)
        err = max(err, np.abs(f.M(q) - T.T @ M @ T).max(), np.abs(f.G(q) - T.T @ G).max(),
                  np.abs(f.C(q, qd) @ qd - T.T @ Cqd).max())
    assert err < 1e-9
    # viscous friction: the mimic's torque d_m (m qd) acts on its master as m * d_m m qd
    np.testing.assert_allclose(f.F(np.zeros(T.shape[1])), T.T @ np.diag(DAMPING[:len(ARMS[arm])]) @ T,
                               atol=1e-12)


def test_the_regressor_is_that_of_the_coupled_system(derived_mimic):
    arm, mimics = CASES["revolute m=-2 o=0.2"]
    dyn = derived_mimic("revolute m=-2 o=0.2")
    T, c, _ = coupling(3, mimics)
    par = hapticgen.parameterize(dyn, hand=False, coulomb=True)
    Y, theta = par.numeric().Y, np.array(par.theta_nominal, dtype=float)
    model = pin.buildModelFromXML(arm_urdf(arm, {}))
    data = model.createData()
    d, fc = np.array(DAMPING[:3]), np.array(FRICTION[:3])
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, v, a = rng.uniform(-2, 2, 2), rng.normal(size=2), rng.normal(size=2)
        tau = T.T @ (pin.rnea(model, data, T @ q + c, T @ v, T @ a) + d * (T @ v) + fc * np.sign(T @ v))
        np.testing.assert_allclose(Y(q, v, v, a) @ theta, tau, rtol=0, atol=1e-9)


def test_verify_holds_for_the_mimic_device(derived_mimic):
    dyn = derived_mimic("revolute m=-2 o=0.2")
    report = hapticgen.verify(dyn, samples=100)
    assert report.ok, report.format()
    assert "j1 in [-2, 2.5], j2 in [-2, 2.5] (from the joint limits)" in report.format()


def test_the_mimic_joint_has_no_symbols_and_changes_the_fingerprint(tmp_path, derived_mimic):
    dyn = derived_mimic("revolute m=-2 o=0.2")
    names = {s.name for s in dyn.ring.symbols} | {s.name for s in dyn.theta}
    assert not {n for n in names if n.endswith("j3")}
    prints = set()
    for k, mimics in enumerate([{}, {3: (2, -2, 0.2)}, {3: (2, 2, 0.2)}, {3: (2, -2, 0)}]):
        p = tmp_path / f"a{k}.urdf"
        p.write_text(arm_urdf("RRR", mimics))
        prints.add(hapticgen.load_device(p).fingerprint())
    assert len(prints) == 4
    again = hapticgen.derive(dyn.device)        # from the cache: the same coupled model
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(again.joint.numeric().M(q), dyn.joint.numeric().M(q), rtol=1e-14)


YAML = """name: planar3
dh:
  - {joint: q1, a: 0.3, alpha: 0, d: 0, theta: 0, mass: 1.0, com: [-0.15, 0, 0],
     inertia: [0.001, 0, 0, 0.008, 0, 0.008], damping: 0.02}
  - {joint: q2, a: 0.25, alpha: 0, d: 0, theta: 0, mass: 0.7, com: [-0.1, 0.01, 0],
     inertia: [0.001, 0, 0, 0.005, 0, 0.005], damping: 0.03}
  - {joint: q3, a: 0.1, alpha: 0, d: 0, theta: 0, mass: 0.3, com: [-0.05, 0, 0],
     inertia: [0.0005, 0, 0, 0.001, 0, 0.001], damping: 0.01{mimic}}
gravity: [0, -9.81, 0]
"""


def test_a_yaml_mimic_key_couples_the_joint(tmp_path):
    p = tmp_path / "planar3.yaml"
    p.write_text(YAML.replace("{mimic}", ", mimic: {joint: q2, multiplier: 3, offset: -0.4}"))
    dyn = hapticgen.derive(p)
    p.write_text(YAML.replace("{mimic}", ""))
    model = pin_model_from_device(hapticgen.load_device(p))
    T, c, independent = coupling(3, {3: (2, 3, -0.4)})
    assert [q.name for q in dyn.q] == ["q1", "q2"]
    f = dyn.joint.numeric()
    for q in np.random.default_rng(5).uniform(-3, 3, (10, 2)):
        M, _, G = pin_dynamics(model, T @ q + c, np.zeros(3))
        np.testing.assert_allclose(f.M(q), T.T @ M @ T, atol=1e-12)
        np.testing.assert_allclose(f.G(q), T.T @ G, atol=1e-12)
    assert f.F(np.zeros(2))[1, 1] == pytest.approx(0.03 + 9 * 0.01)


# --- what is refused, and why -------------------------------------------------------------------------------------

def error_of(path) -> str:
    with pytest.raises(DeviceError) as exc:
        hapticgen.load_device(path)
    msg = str(exc.value)
    assert str(path) in msg
    return msg


REFUSED = [  # (arm, mimics or a text edit, message fragments)
    ("RRR", {3: (2, -1.5, 0.2)}, ["joint 'j3' mimic: multiplier -3/2 (of joint 'j2'): a revolute joint can mimic "
                                  "only with an integer multiplier"]),
    ("RPP", {2: (1, 1, 0)}, ["joint 'j2' mimic: a prismatic joint cannot mimic the revolute joint 'j1'"]),
    ("RRR", {3: (22, 1, 0)}, ["joint 'j3' mimic: joint 'j22' is not defined, did you mean 'j2'? (joints: j1, j2)"]),
    ("RRR", {2: (3, 1, 0), 3: (2, 1, 0)}, ["mimic joints j2 -> j3 -> j2 form a cycle"]),
    ("RRR", {3: (2, 20, 0)}, ["of magnitude at most 12"]),
]


@pytest.mark.parametrize("arm,mimics,parts", REFUSED)
def test_couplings_that_cannot_be_honoured_are_refused(tmp_path, arm, mimics, parts):
    p = tmp_path / "arm.urdf"
    p.write_text(arm_urdf(arm, mimics))
    msg = error_of(p)
    for part in parts:
        assert part in msg, (part, msg)


def test_a_mimic_of_a_fixed_joint_and_a_fixed_mimic_are_refused(tmp_path):
    p = tmp_path / "arm.urdf"
    p.write_text(arm_urdf("RRR", {3: (2, 1, 0)}).replace('name="j2" type="revolute"', 'name="j2" type="fixed"'))
    assert "joint 'j3' mimic: joint 'j2' is fixed: only a revolute, continuous or prismatic joint" in error_of(p)
    p.write_text(arm_urdf("RRR", {3: (2, 1, 0)}).replace('name="j3" type="revolute"', 'name="j3" type="fixed"'))
    assert "joint 'j3' mimic: a fixed joint cannot mimic" in error_of(p)


def test_a_mimic_joint_cannot_be_actuated_and_the_mimic_keys_are_checked(tmp_path):
    p = tmp_path / "planar3.yaml"
    p.write_text(YAML.replace("{mimic}", ", mimic: {joint: q2, multipler: 2}") + "actuated: [q1, q2, q3]\n")
    msg = error_of(p)
    assert "dh[2].mimic: unknown key 'multipler', did you mean 'multiplier'?" in msg
    assert "actuated: 'q3' is a mimic joint (it moves with 'q2')" in msg
    p.write_text(YAML.replace("{mimic}", ", mimic: {joint: q2, offset: l}").replace(
        "name: planar3", "name: planar3\nparameters: {l: 0.1}"))
    assert "dh[2].mimic.offset: expected a number (parameters cannot be used here), found l" in error_of(p)


def test_a_mimic_joint_in_a_closed_chain_is_refused(tmp_path):
    panto = (pathlib.Path(hapticgen.__path__[0]) / "devices" / "pantograph.yaml").read_text()
    old = "axis: [0, 0, 1], damping: 0.0005}"
    assert old in panto
    p = tmp_path / "panto.yaml"
    p.write_text(panto.replace(old, "axis: [0, 0, 1], damping: 0.0005, mimic: {joint: q1}}", 1))
    assert "mimic: mimic joints are not supported in a device with loops" in error_of(p)


@pytest.mark.slow
def test_the_generated_controller_of_a_mimic_device_matches_the_symbolic_regressor(derived_mimic):
    """generate + compile for the mimic arm (the recursive regressor of newton_euler.py puts the mimic's axis,
    times its multiplier, on the master's column); the compiled regressor equals the symbolic one."""
    from hapticgen.build import build
    from hapticgen.pipeline import generate

    dyn = derived_mimic("revolute m=-2 o=0.2")
    files, ctx, par = generate(dyn)
    c = build(files, ctx)
    Y = par.numeric().Y
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, qd, qdr, qddr = rng.uniform(-1.5, 1.5, 2), rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        rc, Yc = c.regressor(q, qd, qdr, qddr)
        assert rc == 0
        np.testing.assert_allclose(Yc, Y(q, qd, qdr, qddr), rtol=1e-10, atol=1e-10)
    assert c.check_params() == 0
