"""The built-in ``phantom_premium`` (PHANToM Premium 1.5 type, parallelogram loop) against the published model.

A built-in since 22 December 2026: until then ``generate``'s certificate rejected it at a workspace corner, where
the certificate's 5 N push needed 83 % of the q1 drive's peak torque and saturated it; the certificate now pushes
at most half the force the drives hold at each point (:func:`hapticgen.sim.certificate.push_forces`).  Its
derivation took 6.5 minutes until TrigRing.reduce stopped using sympy's general
division (22 December 2026); it now takes about 10 s, and the checks that derive it are marked ``slow`` (about
1 minute, in .ci/run; they were ``long``, 25 minutes, outside it).

References, written out here independently of the device file (hapticgen/devices/phantom_premium.yaml):

- the paper's forward kinematics (Cavusoglu, Feygin and Tendick 2002, Presence 11(6)), base frame y up, origin at
  the tip at q = 0: ``x = s1 (l1 c2 + l2 s3)``, ``y = l2 - l2 c3 + l1 s2``, ``z = -l1 + c1 (l1 c2 + l2 s3)``;
- the paper's closed-form M(q) and G(q) with its segment parameters (a, c, be, df, base), plus the drives'
  reflected rotor inertia ``diag(N_i^2 J_m)`` (ratios 13.3, 11.2, 11.2, ``J_m`` = 1.08e-6 kg m^2);
- Pinocchio's tree (both sides of the cut loop) with the numeric loop-closure Jacobian S,
  ``M = S^T M_tree S``, ``G = S^T G_tree`` (the pantograph's oracle, tests/test_closed_chain.py), and C(q, qd) qd
  from Lagrange's equations applied by finite differences to its kinetic energy.

The fast tests check the device file (through Pinocchio) against the paper; the slow ones (the derivation takes
about 25 s) check hapticgen's derived model against Pinocchio, ``verify``, and the generated, compiled admittance
controller holding a 10 000 N/m wall with a 0.1 kg hand.
"""

import numpy as np
import pytest

from hapticgen.device import TreeFK, load_device

pin = pytest.importorskip("pinocchio")
from test_closed_chain import Oracle  # noqa: E402  (the pantograph's Pinocchio-tree oracle, reused)

DEVICE = "phantom_premium"
G0 = 9.81
#: the paper's lengths [m], masses [kg] and inertias [kg m^2]
L1, L2, L3, L5, L6 = 0.215, 0.170, 0.0325, -0.0368, 0.0527
MA, MC, MBE, MDF = 0.0202, 0.0249, 0.2359, 0.1906
IA = (0.4864e-4, 0.001843e-4, 0.4864e-4)
IC = (0.959e-4, 0.959e-4, 0.0051e-4)
IBE = (11.09e-4, 10.06e-4, 0.591e-4)
IDF = (7.11e-4, 0.629e-4, 6.246e-4)
IBASE_YY = 11.87e-4
#: drive trains: capstan ratios and the motor's rotor inertia
RATIOS, J_M = (13.3, 11.2, 11.2), 1.08e-6
WORKSPACE = ((-0.7, 0.7), (-0.1, 0.35), (0.05, 0.5))


def paper_x(q):
    """Tip position of the paper's forward kinematics, shape (3,)."""
    q1, q2, q3 = q
    r = L1 * np.cos(q2) + L2 * np.sin(q3)
    return np.array([np.sin(q1) * r, L2 - L2 * np.cos(q3) + L1 * np.sin(q2), -L1 + np.cos(q1) * r])


def paper_M(q):
    """The paper's closed-form joint-space inertia (3, 3) plus the drives' diag(N^2 J_m)."""
    _, q2, q3 = q
    iaxx, iayy, iazz = IA
    icxx, icyy, iczz = IC
    ibexx, ibeyy, ibezz = IBE
    idfxx, idfyy, idfzz = IDF
    m11 = (
        (4 * iayy + 4 * iazz + 8 * IBASE_YY + 4 * ibeyy + 4 * ibezz + 4 * icyy + 4 * iczz + 4 * idfyy + 4 * idfzz
         + 4 * L1**2 * MA + L2**2 * MA + L1**2 * MC + 4 * L3**2 * MC) / 8
        + (4 * ibeyy - 4 * ibezz + 4 * icyy - 4 * iczz + L1**2 * (4 * MA + MC)) / 8 * np.cos(2 * q2)
        + (4 * iayy - 4 * iazz + 4 * idfyy - 4 * idfzz - L2**2 * MA - 4 * L3**2 * MC) / 8 * np.cos(2 * q3)
        + L1 * (L2 * MA + L3 * MC) * np.cos(q2) * np.sin(q3)
    )
    m22 = (4 * (ibexx + icxx + L1**2 * MA) + L1**2 * MC) / 4
    m23 = -0.5 * L1 * (L2 * MA + L3 * MC) * np.sin(q2 - q3)
    m33 = (4 * iaxx + 4 * idfxx + L2**2 * MA + 4 * L3**2 * MC) / 4
    M = np.array([[m11, 0.0, 0.0], [0.0, m22, m23], [0.0, m23, m33]])
    return M + np.diag([n**2 * J_M for n in RATIOS])


def paper_G(q):
    """The paper's gravity torques, shape (3,)."""
    _, q2, q3 = q
    return np.array([0.0, 0.5 * G0 * (2 * L1 * MA + 2 * L5 * MBE + L1 * MC) * np.cos(q2),
                     0.5 * G0 * (L2 * MA + 2 * L3 * MC - 2 * L6 * MDF) * np.sin(q3)])


def lagrange_Cqd(M, q, qd, h=1e-5):
    """C(q, qd) qd = dM/dt qd - 1/2 d(qd^T M qd)/dq, by central differences of ``M``."""
    Mdot = (M(q + h * qd) - M(q - h * qd)) / (2 * h)
    grad = np.array([qd @ (M(q + h * e) - M(q - h * e)) @ qd / (4 * h) for e in np.eye(len(q))])
    return Mdot @ qd - grad


def samples(rng, k):
    lo, hi = np.array(WORKSPACE).T
    return [rng.uniform(lo, hi) for _ in range(k)]


@pytest.fixture(scope="module")
def oracle():
    return Oracle(load_device(DEVICE))


def oracle_G(o, q):
    full = o.tree(q)
    return o.S(q).T @ pin.computeGeneralizedGravity(o.model, o.data, full)


# -- the device file against the paper (no derivation) ---------------------------------------------------------

def test_tree_kinematics_is_the_papers_parallelogram(oracle, rng):
    """The numpy tree FK, loop closed by Newton: the tip is the paper's, the passive angles the parallelogram's."""
    dev = oracle.dev
    fk = TreeFK(dev)
    task = dev.task
    for q in samples(rng, 20):
        named = {"q1": q[0], "q2": q[1], "q3": q[2], "q4": q[2] - q[1], "q5": q[1] - q[2]}   # the parallelogram
        exact = np.array([named[n] for n in fk.coords])
        assert np.max(np.abs(fk.closure(exact))) < 1e-15
        tip = fk.point(fk.poses(exact), task.body, task.point)
        np.testing.assert_allclose(tip, paper_x(q), rtol=0, atol=1e-12)
        # Newton from the assembly configuration lands on that branch (to its 1e-12 m residual / l3)
        np.testing.assert_allclose(oracle.tree(q), exact, rtol=0, atol=1e-10)


def test_inertia_and_gravity_of_the_device_file_are_the_papers(oracle, rng):
    """Pinocchio's tree of the device file reduced by the loop Jacobian = the paper's M (+ the rotors) and G.

    This checks the three departures of the file from the paper's tables are exact: the be and df inertias moved
    from the shoulder axis to the COM, the parts of Ibe_xx, Idf_xx beyond a rigid body's bound carried by the
    q2, q3 drives, the placeholder mass on the yaw axis.
    """
    for q in samples(rng, 8):
        M_ref = paper_M(q)
        # the finite-difference S limits this oracle (seen: a few 1e-11 relative)
        assert np.max(np.abs(oracle.M(q) - M_ref)) / np.max(np.abs(M_ref)) < 1e-9
        np.testing.assert_allclose(oracle_G(oracle, q), paper_G(q), rtol=0, atol=1e-9)


def test_coriolis_of_the_device_file_is_the_papers(oracle, rng):
    for q in samples(rng, 3):
        qd = rng.normal(size=3) * 2
        ref = lagrange_Cqd(paper_M, q, qd)
        scale = np.max(np.abs(paper_M(q))) * np.max(np.abs(qd)) ** 2
        # nested finite differences in the Pinocchio oracle (seen: about 1e-7 relative)
        assert np.max(np.abs(oracle.Cqd(q, qd) - ref)) / scale < 2e-6


def test_drives_are_declared_on_the_motor_coordinates():
    dev = load_device(DEVICE)
    assert dev.independent == ("q1", "q2", "q3") and set(dev.dependent) == {"q4", "q5"}
    drives = {j.name: j.drive for j in dev.joints if j.drive is not None}
    assert set(drives) == {"q1", "q2", "q3"}
    assert [float(drives[n].ratio) for n in ("q1", "q2", "q3")] == list(RATIOS)
    assert float(drives["q1"].inertia) == pytest.approx(13.3**2 * J_M, rel=1e-15)
    # q2, q3: the rotor plus the published joint-axis inertia beyond a rigid body's bound (Ixx - Iyy - Izz)
    assert float(drives["q2"].inertia) == pytest.approx(11.2**2 * J_M + IBE[0] - IBE[1] - IBE[2], rel=1e-12)
    assert float(drives["q3"].inertia) == pytest.approx(11.2**2 * J_M + IDF[0] - IDF[1] - IDF[2], rel=1e-12)


# -- hapticgen's derived model, verify, generate, and the wall (the derivation takes minutes) ------------------

@pytest.fixture(scope="module")
def derived_numeric(derived, joint_numeric):
    dyn = derived(DEVICE)
    return dyn, joint_numeric(dyn)


@pytest.mark.slow
def test_derived_model_matches_pinocchio_and_the_paper(derived_numeric, oracle, rng):
    dyn, f = derived_numeric
    for q in samples(rng, 6):
        np.testing.assert_allclose(f.x(q), paper_x(q), rtol=0, atol=1e-12)
        M_ref = oracle.M(q)
        assert np.max(np.abs(f.M(q) - M_ref)) / np.max(np.abs(M_ref)) < 1e-9
        assert np.max(np.abs(f.M(q) - paper_M(q))) / np.max(np.abs(M_ref)) < 1e-12
        np.testing.assert_allclose(f.G(q), oracle_G(oracle, q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(f.G(q), paper_G(q), rtol=0, atol=1e-12)
        qd = rng.normal(size=3) * 2
        scale = np.max(np.abs(M_ref)) * np.max(np.abs(qd)) ** 2
        assert np.max(np.abs(f.C(q, qd) @ qd - oracle.Cqd(q, qd))) / scale < 2e-6
        assert np.max(np.abs(f.C(q, qd) @ qd - lagrange_Cqd(paper_M, q, qd))) / scale < 1e-8


@pytest.mark.slow
def test_verify_passes(derived, capsys):
    from hapticgen.cli import main

    derived(DEVICE)   # derived once per session (the cache is the session's)
    assert main(["verify", DEVICE]) == 0, capsys.readouterr().out


@pytest.mark.slow
def test_a_stiff_wall_holds_f_over_k_with_a_light_hand(simulator, derived):
    """10 000 N/m with a 0.1 kg hand at the workspace centre, pushed with what the certificate pushes there: half
    the force the drives hold along x, from the paper's kinematics (q1 alone takes an x force at q1 = 0, with the
    lever ``l1 cos q2 + l2 sin q3``; the yaw axis is vertical, so no weight on it) and the drives' peak torque
    ``N k_t i_max``.  The 5 N push of the wall scenario is 75 % of that drive's peak torque here: it held, but
    saturated 1 % of the judged second (seen before the certificate sized its push)."""
    import dataclasses

    from hapticgen.sim import experiments as ex
    from hapticgen.sim.certificate import PUSH_SHARE, push_forces
    from hapticgen.sim.simulate import Hand

    sim, _ = simulator(DEVICE, "admittance", "full")   # generated and compiled (the C controller and its plant)
    q = tuple(float(v) for v in sim.ctx["start"])
    assert q[0] == 0.0
    held = 13.3 * 0.129 / (L1 * np.cos(q[1]) + L2 * np.sin(q[2]))
    push = push_forces(sim, derived(DEVICE), [q])[0]
    assert push == pytest.approx(PUSH_SHARE * held, rel=1e-9) and 3.0 < push < 3.5
    k_wall = 10000.0
    sc = dataclasses.replace(ex.SCENARIOS["wall"], amplitude=push)
    res, m = ex.run(sc, sim, overrides={"k_wall": k_wall}, hand=Hand(0.1, 2.0, 0.0), duration=2.0)
    assert m["stable"] and m["faults"] == 0 and m["saturated_fraction"] == 0.0, m
    assert abs(m["penetration_steady"] - push / k_wall) < 0.1 * push / k_wall, m["penetration_steady"]
