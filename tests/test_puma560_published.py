"""Issue 17, point 2: the built-in ``puma560`` against the published PUMA 560 model.

The reference is Corke's Robotics Toolbox model (robotics-toolbox-python ``roboticstoolbox/models/DH/Puma560.py``;
robotics-toolbox-matlab ``mdl_puma560.m``), after Corke and Armstrong-Helouvry (ICRA 1994) with the link inertias
of Armstrong, Khatib and Burdick (ICRA 1986).  Its table is written out below and turned into a Pinocchio model
here, joint by joint with ``pin.SE3`` (standard DH: ``T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``), without
reading hapticgen's device file or parsed model.  That model is first checked against the toolbox's own published
numbers (its tests, ``tests/test_DHRobot.py``: ``gravload``, ``inertia`` with the motors' inertia, ``coriolis``,
``itorque`` at the nominal pose), then with the two edits the built-in documents (link 1 given a mass and inertia,
link 3 izz 0.0125 -> 0.0225) against hapticgen's derivation at random states.

The convention: hapticgen's DH rows are the toolbox's, without joint offsets, so q is the toolbox's q.  This is
not assumed: the gravity torques at the ready and nominal poses agree with the published ones, and the forward
kinematics at the ready pose puts the wrist above the shoulder ("arm up"), which the mirrored box the built-in had
before (q2 in [-3.9, 0.7]) turns upside down.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from oracle import pin_dynamics

pin = pytest.importorskip("pinocchio")

DEG = math.pi / 180
#: Corke's table, per link: d, a, alpha [m, rad], mass [kg], centre of mass in the link frame [m],
#: principal moments about it [kg m^2] (no products of inertia), motor inertia Jm [kg m^2], gear ratio G,
#: motor viscous friction B [N m s], motor Coulomb friction Tc = (Tc+, Tc-) [N m], joint limits [deg].
TABLE = [
    (0.0, 0.0, math.pi / 2, 0.0, (0, 0, 0), (0, 0.35, 0), 200e-6, -62.6111, 1.48e-3, (0.395, -0.435), (-160, 160)),
    (0.0, 0.4318, 0.0, 17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539), 200e-6, 107.815, 0.817e-3,
     (0.126, -0.071), (-45, 225)),
    (0.15005, 0.0203, -math.pi / 2, 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.0125), 200e-6, -53.7063,
     1.38e-3, (0.132, -0.105), (-225, 45)),
    (0.4318, 0.0, math.pi / 2, 0.82, (0, 0.019, 0), (1.8e-3, 1.3e-3, 1.8e-3), 33e-6, 76.0364, 71.2e-6,
     (11.2e-3, -16.9e-3), (-110, 170)),
    (0.0, 0.0, -math.pi / 2, 0.34, (0, 0, 0), (0.3e-3, 0.4e-3, 0.3e-3), 33e-6, 71.923, 82.6e-6,
     (9.26e-3, -14.5e-3), (-100, 100)),
    (0.0, 0.0, 0.0, 0.09, (0, 0, 0.032), (0.15e-3, 0.15e-3, 0.04e-3), 33e-6, 76.686, 36.7e-6,
     (3.96e-3, -10.5e-3), (-266, 266)),
]
#: The edits the built-in documents: link 1's mass and inertia (the table has none), link 3's izz.
EDITS = {0: (5.0, (0.2, 0.35, 0.2)), 2: (4.8, (0.066, 0.086, 0.0225))}

#: The toolbox's standard poses.
QZ = np.zeros(6)
QR = np.array([0, math.pi / 2, -math.pi / 2, 0, 0, 0])      # ready, arm up
QS = np.array([0, 0, -math.pi / 2, 0, 0, 0])                # stretched along x
QN = np.array([0, math.pi / 4, math.pi, 0, math.pi / 4, 0])  # nominal

# Published by the toolbox's tests (robotics-toolbox-python tests/test_DHRobot.py: test_gravload, test_rne,
# test_inertia, test_coriolis, test_itorque), at QN, with the motors' inertia Jm G^2 on M's diagonal.
GRAVLOAD_QN = [0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0]
INERTIA_QN = [[3.6594, -0.4044, 0.1006, -0.0025, 0.0000, -0.0000],
              [-0.4044, 4.4137, 0.3509, 0.0000, 0.0024, 0.0000],
              [0.1006, 0.3509, 0.9378, 0.0000, 0.0015, 0.0000],
              [-0.0025, 0.0000, 0.0000, 0.1925, 0.0000, 0.0000],
              [0.0000, 0.0024, 0.0015, 0.0000, 0.1713, 0.0000],
              [-0.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.1941]]
CORIOLIS_QN = [[-0.1735, -2.0494, -0.1178, -0.0002, -0.0045, 0.0001],   # at qd = [1, 2, 3, 1, 2, 3]
               [0.6274, 1.1572, 1.9287, -0.0015, -0.0003, -0.0000],
               [-0.3608, -0.7734, -0.0018, -0.0009, -0.0064, -0.0000],
               [0.0011, 0.0005, -0.0001, 0.0002, 0.0002, -0.0001],
               [-0.0002, 0.0028, 0.0046, -0.0002, -0.0000, -0.0000],
               [0.0001, 0.0000, 0.0000, 0.0000, 0.0000, 0]]
ITORQUE_QN = [3.1500, 9.4805, 3.6189, 0.1901, 0.3519, 0.5823]          # M(QN) qdd at qdd = [1, 2, 3, 1, 2, 3]
# The ready pose: no value found in the toolbox's tests; the independent model's (checked at QN above) is the
# reference, G(QR) = [0, -0.7752, 0.2489, 0, 0, 0] N m to four decimals.  The stretched pose gives the largest
# |G2| of the workspace, 46.0069 N m (issue 17's 46.0).
GRAVLOAD_QR = [0.0, -0.7752, 0.2489, 0.0, 0.0, 0.0]
GRAVLOAD_QS = [0.0, 46.0069, 8.7722, 0.0, 0.0283, 0.0]


def dh_post(d: float, a: float, alpha: float):
    """``Tz(d) Tx(a) Rx(alpha)``: the DH frame i in the frame of joint i (after ``Rz(q_i)``)."""
    c, s = math.cos(alpha), math.sin(alpha)
    return pin.SE3(np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]]), np.array([a, 0.0, d]))


def published_model(edits: dict = EDITS, rotors: bool = False):
    """Pinocchio model of the table, with ``edits`` (link index -> mass, moments; default the built-in's) and
    optionally the motors' reflected inertia ``Jm G^2`` as armature."""
    model = pin.Model()
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    parent, placement = 0, pin.SE3.Identity()
    for i, (d, a, alpha, m, com, moments, *_rest) in enumerate(TABLE):
        m, moments = edits.get(i, (m, moments))
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"q{i + 1}")
        post = dh_post(d, a, alpha)
        # inertia about the centre of mass, given in DH frame i, placed in the joint frame
        model.appendBodyToJoint(jid, post.act(pin.Inertia(m, np.array(com, float), np.diag(moments))),
                                pin.SE3.Identity())
        parent, placement = jid, post
    if rotors:
        model.armature = np.array([row[6] * row[7] ** 2 for row in TABLE])
    return model


def gravity(model, q):
    return pin.computeGeneralizedGravity(model, model.createData(), q)


@pytest.fixture(scope="module")
def puma(derived):
    return derived("puma560")


def test_the_independent_model_reproduces_the_published_toolbox_numbers():
    model = published_model(edits={}, rotors=True)
    data = model.createData()
    M = pin.crba(model, data, QN)
    M = np.triu(M) + np.triu(M, 1).T
    qd = np.array([1.0, 2, 3, 1, 2, 3])
    np.testing.assert_allclose(M, INERTIA_QN, atol=5e-5)
    np.testing.assert_allclose(gravity(model, QN), GRAVLOAD_QN, atol=5e-5)
    np.testing.assert_allclose(pin.computeCoriolisMatrix(model, data, QN, qd), CORIOLIS_QN, atol=5e-5)
    np.testing.assert_allclose(M @ qd, ITORQUE_QN, atol=5e-5)


def test_link_one_edit_changes_no_dynamics():
    """Link 1's centre of mass lies on the q1 and q2 axes and its inertia about the q1 axis stays 0.35."""
    rng = np.random.default_rng(1)
    a, b, b1 = published_model(edits={}), published_model(), published_model(edits={0: EDITS[0]})
    for _ in range(5):
        q, qd = rng.uniform(-3, 3, 6), rng.normal(size=6)
        for x, y in zip(pin_dynamics(a, q, qd), pin_dynamics(b1, q, qd)):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)
    # link 3's izz does change M (that edit is not free)
    assert np.max(np.abs(pin_dynamics(a, QN, qd)[0] - pin_dynamics(b, QN, qd)[0])) > 1e-3


def test_the_builtin_matches_the_independent_model_at_random_states(puma, joint_numeric):
    """With the motors' reflected inertia (the built-in's drive trains) as Pinocchio's armature."""
    f = joint_numeric(puma)
    model = published_model(rotors=True)
    rng = np.random.default_rng(17)
    for _ in range(20):
        q = rng.uniform(-4.7, 4.7, 6)
        qd = rng.normal(size=6) * 2
        M, Cqd, G = pin_dynamics(model, q, qd)
        scale = np.max(np.abs(M))
        assert np.max(np.abs(f.M(q) - M)) / scale < 1e-9
        assert np.max(np.abs(f.C(q, qd) @ qd - Cqd)) / (scale * np.max(np.abs(qd)) ** 2) < 1e-9
        assert np.max(np.abs(f.G(q) - G)) / np.max(np.abs(G)) < 1e-9


def test_the_drive_trains_add_the_reflected_motor_inertia_to_the_diagonal(puma, joint_numeric):
    f = joint_numeric(puma)
    rigid = published_model()
    reflected = np.array([row[6] * row[7] ** 2 for row in TABLE])
    np.testing.assert_allclose(reflected, [0.784, 2.325, 0.577, 0.191, 0.171, 0.194], atol=1e-3)   # the issue's
    for q in (QN, QR, QS):
        np.testing.assert_allclose(f.M(q) - pin_dynamics(rigid, q, np.zeros(6))[0], np.diag(reflected), atol=1e-12)
    lam = min(np.linalg.eigvalsh(f.M(q)).min() for q in np.random.default_rng(5).uniform(-3, 3, (50, 6)))
    assert lam > 0.15   # 3.9e-5 without the motors (the last link alone)


def test_the_published_gravity_torques_at_the_ready_and_nominal_poses(puma, joint_numeric):
    f = joint_numeric(puma)
    model = published_model()
    for q, published in ((QN, GRAVLOAD_QN), (QR, GRAVLOAD_QR), (QS, GRAVLOAD_QS)):
        np.testing.assert_allclose(gravity(model, q), published, atol=5e-5)
        np.testing.assert_allclose(f.G(q), published, atol=5e-5)
        np.testing.assert_allclose(f.G(q), gravity(model, q), rtol=1e-12, atol=1e-12)


def test_the_standard_poses_lie_in_the_workspace_and_the_limits(puma):
    dev = puma.device
    box = {nm: (lo, hi) for nm, lo, hi in dev.workspace.ranges}
    limits = [tuple(float(v) for v in j.limits) for j in dev.movable_joints]
    published = [(lo * DEG, hi * DEG) for *_, (lo, hi) in TABLE]
    np.testing.assert_allclose(limits, published, rtol=1e-15)
    np.testing.assert_allclose([box[f"q{k + 1}"] for k in range(6)], published, rtol=1e-15)
    # QN's q3 = pi lies past the q3 limit 45 deg; the same configuration q3 = -pi is inside (the toolbox's
    # own tests use it)
    qn = QN.copy()
    qn[2] -= 2 * math.pi
    model = published_model()
    for q in (QZ, QR, QS, qn):
        for k, (lo, hi) in enumerate(published):
            assert lo <= q[k] <= hi and box[f"q{k + 1}"][0] <= q[k] <= box[f"q{k + 1}"][1]
    np.testing.assert_allclose(gravity(model, qn), gravity(model, QN), atol=1e-12)


def test_the_convention_ready_is_arm_up_and_the_old_box_was_upside_down():
    """Forward kinematics in the published model (the shoulder at the base origin): at the ready pose the elbow is
    a2 = 0.4318 m straight above the shoulder and the wrist centre a2 + d4 = 0.8636 m; at the stretched pose the
    wrist is 0.8636 m out along x.  The centre of the published limits' box (q2 = 90 deg, q3 = -90 deg) is the
    ready pose; at the centre of the mirrored box the built-in had before (q2 in [-3.9, 0.7], q3 in [-0.8, 3.9])
    the upper arm points down into the pedestal."""
    model = published_model()
    data = model.createData()

    def elbow_wrist(q):
        pin.forwardKinematics(model, data, q)
        return data.oMi[3].translation.copy(), data.oMi[5].translation.copy()

    elbow, wrist = elbow_wrist(QR)
    np.testing.assert_allclose(elbow, [0, 0, 0.4318], atol=1e-12)
    np.testing.assert_allclose(wrist, [0.0203, -0.15005, 0.8636], atol=1e-12)
    np.testing.assert_allclose(elbow_wrist(QS)[1], [0.8636, -0.15005, -0.0203], atol=1e-12)
    centre = [(lo + hi) / 2 * DEG for *_, (lo, hi) in TABLE]
    assert centre[1] == pytest.approx(math.pi / 2) and centre[2] == pytest.approx(-math.pi / 2)
    assert elbow_wrist(np.array([0, (-3.9 + 0.7) / 2, (-0.8 + 3.9) / 2, 0, 0, 0]))[0][2] < -0.4


def test_the_joint_friction_is_the_published_motor_friction_reflected(puma, joint_numeric):
    """Viscous B G^2 and Coulomb |Tc| |G| (mean of the two directions), computed here from the table."""
    joints = puma.device.movable_joints
    viscous = [row[8] * row[7] ** 2 for row in TABLE]
    coulomb = [(row[9][0] - row[9][1]) / 2 * abs(row[7]) for row in TABLE]
    np.testing.assert_allclose([float(j.damping) for j in joints], viscous, rtol=1e-12)
    np.testing.assert_allclose([float(j.friction) for j in joints], coulomb, rtol=1e-12)
    np.testing.assert_allclose(viscous, [5.80, 9.50, 3.98, 0.41, 0.43, 0.22], atol=5e-3)   # issue 17's numbers
    # the viscous friction reaches the dynamics: F(q) = diag(B G^2)
    np.testing.assert_allclose(joint_numeric(puma).F(QN), np.diag(viscous), rtol=1e-12, atol=1e-15)
