"""The built-in ``delta3`` (hapticgen/devices/delta3.yaml, a Novint Falcon type 3-DOF delta, issue 18) against
independent oracles.

The device's independent coordinates are the platform position (three virtual prismatic joints px, py, pz);
the hips, knees and parallelogram angles are passive, closed by three point loops.  Oracles, written out here
independently of the device file and of hapticgen's derivation:

- the closed-form inverse kinematics of the Falcon's delta (Stamper 1997, libnifalcon's constants): in leg i's
  frame (the base turned by phi_i about z, hip at (r, s, 0)), the effector point p + Rz(phi_i) (c, f, 0) is at
  (u, v, w) from the hip; the parallelogram's angle is ``theta3 = acos(v / b)``, its in-plane reach
  ``L = d + e + b sin(theta3)``, and the knee ``a (cos theta1, sin theta1)`` lies on the circle of radius a about
  the hip and on the circle of radius L about (u, w) (the circle-sphere intersection), on the knee-outward branch.
  The device file models the parallelogram as one rod of length b + d + e from the knee axis (the exact offsets
  made the derivation too slow): the file is checked to 1e-9 against this closed form with (b + d + e, 0) in
  place of (b, d + e), and its hip angles against the published (b, d + e) to the stated 0.03 rad;
- Pinocchio's tree (loops cut, ``oracle.pin_model_from_device``) with frames at the loop points: the closure
  Jacobian ``Phi_q`` from Pinocchio's frame Jacobians (exact), ``S = [I; -Phi_p^-1 Phi_a]``,
  ``M = S^T M_tree S``, ``G = S^T G_tree``, ``F = S^T F_tree S`` and
  ``C(q, qd) qd = S^T (M_tree Sdot qd + C_tree(S qd) S qd)``, with ``Sdot qd`` from the loop points' classical
  accelerations (``-Phi_p^-1 d/dt(Phi_q) S qd``) and the bracket from ``rnea`` minus gravity.

The derivation of this 12-joint device (``--max-joints 12``) takes 25 to 80 s here (its dM/dq): the tests that derive
it are ``slow``; the fast ones check the device file (the project's numeric loop solver, ``TreeFK``) against the
closed form and against Pinocchio's kinematics.
"""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

from hapticgen.device import TreeFK, load_device

pin = pytest.importorskip("pinocchio")
from oracle import pin_model_from_device  # noqa: E402

DEVICE = "delta3"   # the built-in (hapticgen/devices/delta3.yaml)
DELTA3_FILE = pathlib.Path(__file__).resolve().parent.parent / "hapticgen" / "devices" / "delta3.yaml"

#: libnifalcon's FalconGeometry.h [m, rad]
A, B, C_U, D, E, F_V = 0.060, 0.1025, 0.014, 0.01125, 0.01125, -0.025
R_U, S_V = 0.037233758, -0.027330909
PHI = (np.pi / 2 + np.pi / 12, -np.pi / 6 + np.pi / 12, -5 * np.pi / 6 + np.pi / 12)
#: the device file's one-rod parallelogram: length b + d + e from the knee axis, no offset
B_ROD, OFFSET_ROD = B + D + E, 0.0
#: the declared workspace box (x, y, z) [m]
BOX = ((-0.025, 0.025), (-0.025, 0.025), (0.09, 0.13))


def closed_form_leg(p: np.ndarray, phi: float, b: float = B_ROD, offset: float = OFFSET_ROD) -> tuple:
    """Stamper's inverse kinematics of one leg: (hip theta1, knee relative to the thigh, pi/2 - theta3) [rad].

    Parameters
    ----------
    p : ndarray, shape (3,)
        Platform position in the base frame [m].
    phi : float
        The leg's angle about the base z axis [rad].
    b, offset : float
        The parallelogram's side and the sum d + e of its joint offsets [m] (default: the device file's rod;
        ``B, D + E`` for the published Falcon).
    """
    cp, sp = np.cos(phi), np.sin(phi)
    u = cp * p[0] + sp * p[1] - R_U + C_U      # effector joint point relative to the hip, leg frame
    v = -sp * p[0] + cp * p[1] - S_V + F_V
    w = p[2]
    theta3 = np.arccos(v / b)
    reach = offset + b * np.sin(theta3)        # the knee-to-effector distance in the (u, w) plane
    rho, beta = np.hypot(u, w), np.arctan2(w, u)
    theta1 = beta - np.arccos((A * A + rho * rho - reach * reach) / (2 * A * rho))   # knee outward
    knee_abs = np.arctan2(w - A * np.sin(theta1), u - A * np.cos(theta1))
    return theta1, knee_abs - theta1, np.pi / 2 - theta3


def random_platform(rng, k: int) -> list:
    """``k`` platform positions uniform in the declared workspace box, shape (3,) each."""
    return [np.array([rng.uniform(lo, hi) for lo, hi in BOX]) for _ in range(k)]


def _f(x) -> float:
    return float(x) if not hasattr(x, "subs") else float(x.subs({}))


class PinDelta:
    """Pinocchio tree of the cut device plus the exact loop-closure Jacobian from frame Jacobians."""

    def __init__(self, device) -> None:
        self.dev = device
        self.model = pin_model_from_device(device)
        self.coords = [j.name for j in device.movable_joints]
        assert [self.model.names[i] for i in range(1, self.model.njoints)] == self.coords
        assert all(jm.nq == 1 for jm in self.model.joints[1:])       # q_pin is the tree coordinates
        self.ind = [self.coords.index(n) for n in device.independent]
        self.dep = [self.coords.index(n) for n in device.dependent]
        joint_of = {j.child: j for j in device.joints}
        self.frames = []
        for lp in device.loops:
            pair = []
            for body, point in ((lp.body_a, lp.point_a), (lp.body_b, lp.point_b)):
                j = joint_of[body]
                assert j.type != "fixed" and np.allclose(self._matrix(j.post), np.eye(4))   # body frame = joint frame
                placement = pin.SE3(np.eye(3), np.array([_f(x) for x in point]))
                pair.append(self.model.addFrame(pin.Frame(f"{lp.name}_{body}", self.model.getJointId(j.name),
                                                          placement, pin.FrameType.OP_FRAME)))
            self.frames.append(tuple(pair))
        self.data = self.model.createData()
        self.damping = np.array([_f(j.damping) for j in device.movable_joints])

    @staticmethod
    def _matrix(tr) -> np.ndarray:
        out = np.eye(4)
        out[:3, :3] = np.array([_f(x) for x in tr.R]).reshape(3, 3)
        out[:3, 3] = [_f(x) for x in tr.p]
        return out

    def closure(self, qt: np.ndarray) -> np.ndarray:
        """Loop-closure residual (9,) of Pinocchio's forward kinematics."""
        pin.framesForwardKinematics(self.model, self.data, qt)
        return np.concatenate([self.data.oMf[a].translation - self.data.oMf[b].translation for a, b in self.frames])

    def phi_q(self, qt: np.ndarray) -> np.ndarray:
        """d Phi / d q_tree (9, 12) from the frames' world-aligned linear Jacobians."""
        pin.computeJointJacobians(self.model, self.data, qt)
        pin.updateFramePlacements(self.model, self.data)
        rows = []
        for a, b in self.frames:
            Ja = pin.getFrameJacobian(self.model, self.data, a, pin.LOCAL_WORLD_ALIGNED)[:3]
            Jb = pin.getFrameJacobian(self.model, self.data, b, pin.LOCAL_WORLD_ALIGNED)[:3]
            rows.append(Ja - Jb)
        return np.vstack(rows)

    def S(self, qt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``S = d q_tree / d q`` (12, 3) and ``Phi_p`` (9, 9)."""
        P = self.phi_q(qt)
        Pp = P[:, self.dep]
        S = np.zeros((len(qt), len(self.ind)))
        S[self.ind] = np.eye(len(self.ind))
        S[self.dep] = -np.linalg.solve(Pp, P[:, self.ind])
        return S, Pp

    def dynamics(self, qt: np.ndarray, qd: np.ndarray) -> tuple:
        """Reduced ``(M (3, 3), C qd (3,), G (3,), F (3, 3))`` at the closed tree configuration ``qt``."""
        S, Pp = self.S(qt)
        Mt = pin.crba(self.model, self.data, qt)
        Mt = np.triu(Mt) + np.triu(Mt, 1).T
        Gt = pin.computeGeneralizedGravity(self.model, self.data, qt)
        vt = S @ qd
        # Sdot qd: the loop points' classical accelerations at zero tree acceleration give d/dt(Phi_q) vt
        pin.forwardKinematics(self.model, self.data, qt, vt, np.zeros_like(qt))
        pin.updateFramePlacements(self.model, self.data)
        drift = np.concatenate([
            pin.getFrameClassicalAcceleration(self.model, self.data, a, pin.LOCAL_WORLD_ALIGNED).linear
            - pin.getFrameClassicalAcceleration(self.model, self.data, b, pin.LOCAL_WORLD_ALIGNED).linear
            for a, b in self.frames])
        at = np.zeros_like(qt)
        at[self.dep] = -np.linalg.solve(Pp, drift)
        h = pin.rnea(self.model, self.data, qt, vt, at) - Gt     # M_tree Sdot qd + C_tree(vt) vt
        return S.T @ Mt @ S, S.T @ h, S.T @ Gt, S.T @ np.diag(self.damping) @ S


@pytest.fixture(scope="module")
def device():
    return load_device(DEVICE)


# ---------------------------------------------------------------------------- fast: the device file itself


def test_the_file_holds_the_published_falcon_geometry(device):
    fk = TreeFK(device)
    assert device.independent == ("px", "py", "pz") and len(device.dependent) == 9
    assert len(device.movable_joints) == 12 and device.task.axes == (0, 1, 2)
    home = fk.poses(np.array([dict(device.assembly)[n] for n in fk.coords]))
    for i, phi in enumerate(PHI):
        Rz = np.array([[np.cos(phi), -np.sin(phi), 0], [np.sin(phi), np.cos(phi), 0], [0, 0, 1]])
        hip = next(j for j in device.joints if j.name == f"hip{i}")
        np.testing.assert_allclose(PinDelta._matrix(hip.origin)[:3, 3], Rz @ [R_U, S_V, 0], atol=1e-15)
        np.testing.assert_allclose(PinDelta._matrix(hip.origin)[:3, :3], Rz, atol=1e-15)
        # thigh a, then the rod b + d + e from the knee axis
        np.testing.assert_allclose(np.linalg.norm(home[f"knee{i}"][:3, 3] - home[f"thigh{i}"][:3, 3]), A, rtol=1e-14)
        np.testing.assert_allclose(home[f"shin{i}"][:3, 3], home[f"knee{i}"][:3, 3], atol=1e-15)
        lp = device.loops[i]
        np.testing.assert_allclose([_f(x) for x in lp.point_a], [B_ROD, 0, 0], atol=1e-15)
        np.testing.assert_allclose([_f(x) for x in lp.point_b], Rz @ [C_U, F_V, 0], atol=1e-15)


def test_the_closed_form_is_libnifalcons_theta1(rng):
    """The geometric circle intersection above against libnifalcon's IK (FalconKinematicStamper::IK): the
    tangent half-angle quadratic ``l2 t^2 + l1 t + l0 = 0`` and its root ``t = (-l1 - sqrt(l1^2 - 4 l0 l2)) / (2 l2)``,
    ``theta1 = 2 atan(t)``, with the published b, d, e: the sign convention the device file's hip angle follows."""
    for p in random_platform(rng, 10):
        for phi in PHI:
            P = np.array([[np.cos(phi), np.sin(phi), 0], [-np.sin(phi), np.cos(phi), 0], [0, 0, 1]]) @ p \
                - np.array([R_U, S_V, 0.0])
            s3 = np.sin(np.arccos((P[1] + F_V) / B))
            common = P[2] ** 2 + P[0] ** 2 + 2 * C_U * P[0] + A * A + C_U * C_U - (D + E + B * s3) ** 2
            l0 = common - 2 * A * P[0] - 2 * A * C_U
            l1 = -4 * A * P[2]
            l2 = common + 2 * A * P[0] + 2 * A * C_U
            theta1 = 2 * np.arctan((-l1 - np.sqrt(l1 * l1 - 4 * l0 * l2)) / (2 * l2))
            assert theta1 == pytest.approx(closed_form_leg(p, phi, B, D + E)[0], abs=1e-12)


def test_loop_solver_matches_the_closed_form_inverse_kinematics(device, rng):
    """The project's numeric loop solver (TreeFK) lands on Stamper's closed form, knee-outward branch."""
    fk = TreeFK(device)
    oracle = PinDelta(device)
    corners = [np.array(c) for c in np.array(np.meshgrid(*BOX)).T.reshape(-1, 3)]
    for p in random_platform(rng, 20) + corners:
        qt, res = fk.solve_passive(p)
        assert res < 1e-12
        assert np.max(np.abs(oracle.closure(qt))) < 1e-12          # closes in Pinocchio's kinematics too
        for i, phi in enumerate(PHI):
            want = closed_form_leg(p, phi)
            got = [qt[fk.coords.index(f"{n}{i}")] for n in ("hip", "kb", "kc")]
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_the_one_rod_model_stays_within_the_stated_error_of_the_published_falcon(device):
    """The file's hips against Stamper's kinematics with the published b, d, e: within 0.03 rad (seen 0.0294)."""
    fk = TreeFK(device)
    worst = 0.0
    for p in np.array(np.meshgrid(*[np.linspace(lo, hi, 3) for lo, hi in BOX])).T.reshape(-1, 3):
        qt, _ = fk.solve_passive(p)
        for i, phi in enumerate(PHI):
            worst = max(worst, abs(qt[fk.coords.index(f"hip{i}")] - closed_form_leg(p, phi, B, D + E)[0]))
    assert 0.01 < worst < 0.03, worst
    home = closed_form_leg(np.array([0.0, 0.0, 0.11]), PHI[0], B, D + E)[0]
    assert abs(home - dict(device.assembly)["hip0"]) < 1e-3                  # the same home posture


def test_the_workspace_box_is_far_from_singular(device):
    """|det Phi_p| and cond(d theta_hips / dx) on the box's 3x3x3 grid (corners, edge and face centres).

    cond J itself is 1 (the task is the platform position, the independent coordinates); the hips' Jacobian is
    the one a motor-side controller would invert.
    """
    fk = TreeFK(device)
    oracle = PinDelta(device)
    hips = [device.dependent.index(f"hip{i}") for i in range(3)]
    dets, conds = [], []
    for p in np.array(np.meshgrid(*[np.linspace(lo, hi, 3) for lo, hi in BOX])).T.reshape(-1, 3):
        qt, res = fk.solve_passive(p)
        S, Pp = oracle.S(qt)
        dets.append(abs(np.linalg.det(Pp)))
        conds.append(np.linalg.cond(S[oracle.dep][hips]))
    qt, _ = fk.solve_passive(np.array([0.0, 0.0, 0.11]))
    home = abs(np.linalg.det(oracle.S(qt)[1]))
    assert min(dets) > 0.4 * home and max(conds) < 3.0, (min(dets) / home, max(conds))   # seen: 0.49, 2.17


# ---------------------------------------------------------------------------- slow: the derived model


@pytest.fixture(scope="module")
def derived_delta(device):
    import hapticgen

    dyn = hapticgen.derive(DEVICE, progress=False)
    return dyn, dyn.joint.numeric()


@pytest.mark.slow
def test_reduced_dynamics_match_pinocchio_with_the_closure_jacobian(device, derived_delta, rng):
    dyn, f = derived_delta
    oracle = PinDelta(device)
    for p in random_platform(rng, 8):
        qt = f.tree(p)
        assert np.max(np.abs(oracle.closure(qt))) < 1e-12
        qd = rng.normal(size=3) * 0.2                                  # m/s
        M_ref, Cqd_ref, G_ref, F_ref = oracle.dynamics(qt, qd)
        rel = lambda got, ref: np.max(np.abs(got - ref)) / np.max(np.abs(ref))   # noqa: E731
        assert rel(f.M(p), M_ref) < 1e-9
        assert rel(f.C(p, qd) @ qd, Cqd_ref) < 1e-9
        assert rel(f.G(p), G_ref) < 1e-9
        assert rel(f.F(p), F_ref) < 1e-9
        np.testing.assert_allclose(f.x(p), p, atol=1e-15)
        np.testing.assert_allclose(f.J(p), np.eye(3), atol=1e-15)


@pytest.mark.slow
def test_derived_model_solves_the_hips_of_the_closed_form(derived_delta, rng):
    dyn, f = derived_delta
    coords = [q.name for q in dyn.kinematics.tree]
    for p in random_platform(rng, 10):
        qt = f.tree(p)
        for i, phi in enumerate(PHI):
            want = closed_form_leg(p, phi)
            got = [qt[coords.index(f"{n}{i}")] for n in ("hip", "kb", "kc")]
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_verify_passes(derived_delta, capsys):
    from hapticgen.cli import main

    assert main(["verify", DEVICE, "--max-joints", "12", "-q"]) == 0, capsys.readouterr().out


@pytest.mark.slow
def test_generated_full_model_controller_compiles_and_its_plant_matches(derived_delta, rng):
    from hapticgen.build import build
    from hapticgen.pipeline import generate

    dyn, f = derived_delta
    files, ctx, par = generate(dyn, controller="admittance", model="full")
    c = build(files, ctx)
    for p in random_platform(rng, 10):
        qd, tau, fext = rng.normal(size=3) * 0.2, rng.normal(size=3), rng.normal(size=3)
        rc, x, J = c.kinematics(p)
        assert rc == 0 and np.allclose(x, p, atol=1e-14) and np.allclose(J, np.eye(3), atol=1e-13)
        rc, qdd = c.forward_dynamics(p, qd, tau, fext)
        ref = np.linalg.solve(f.M(p), tau + fext - f.C(p, qd) @ qd - f.F(p) @ qd - f.G(p))
        assert rc == 0 and np.max(np.abs(qdd - ref)) <= 1e-9 * max(np.max(np.abs(ref)), 1.0)


@pytest.mark.slow
def test_the_step_drives_the_hips_by_virtual_work(derived_delta, rng):
    """The generated step reads the hips and outputs hip torques: against J_a^-T f, with J_a = d theta_hips / d x
    by central differences of the closed-form inverse kinematics above and f the task-space force of the Python
    reference run in platform coordinates (the same law without the motors' map): measured 7e-11 of a 0.15 N m
    peak (the finite differences of the closed form limit it), asserted to 1e-7."""
    from hapticgen.build import build
    from hapticgen.control.reference import ReferenceController, params_dict
    from hapticgen.pipeline import generate

    dyn, _ = derived_delta
    files, ctx, par = generate(dyn)
    c = build(files, ctx)
    c.params.tau_max[:] = [1e3] * 3     # no saturation on either side
    assert c.init() == 0
    ref = ReferenceController(par, "admittance", params_dict(c))
    ref.motors = None                   # the reference in the coordinates: platform position in, force out

    def hips(x):
        return np.array([closed_form_leg(x, phi)[0] for phi in PHI])

    worst, peak = 0.0, 0.0
    for k in range(60):
        t = k / 2048.0
        x = np.array([0.01 * np.sin(6 * t), 0.005 * np.cos(4 * t), 0.11 + 0.01 * np.sin(5 * t)])
        xd = np.array([0.06 * np.cos(6 * t), -0.02 * np.sin(4 * t), 0.05 * np.cos(5 * t)])
        Ja = np.column_stack([(hips(x + e) - hips(x - e)) / 2e-7 for e in np.eye(3) * 1e-7])
        fh = np.array([0.2, -0.1, 0.3])
        rc, tau_a = c.step(hips(x), Ja @ xd, fh)
        rr, f = ref.step(x, xd, fh)
        assert rc == 0 and rr == 0, k
        want = np.linalg.solve(Ja.T, f)
        worst, peak = max(worst, float(np.max(np.abs(tau_a - want)))), max(peak, float(np.max(np.abs(want))))
    assert peak > 1e-3 and worst <= 1e-7 * peak   # the finite differences of the closed form limit it


def test_without_coordinates_the_delta_is_derived_in_its_platform_position(tmp_path, device):
    """The file without ``coordinates:`` (the hips, actuated, would be the coordinates: one 9 x 9 closure block,
    and a derivation that ran 13 minutes in issue 18): the platform's joints are chosen, the hips become the
    motors, and the device is the built-in's to its fingerprint (the same derivation, the same cache entry)."""
    from hapticgen.model.coordinates import choose_coordinates, coordinates_note, passive_components
    from hapticgen.model.kinematics import derive_kinematics

    text = "\n".join(line for line in open(DELTA3_FILE).read().splitlines() if not line.startswith("coordinates:"))
    path = tmp_path / "delta3.yaml"
    path.write_text(text)
    natural = load_device(str(path))
    assert natural.independent == ("hip0", "hip1", "hip2") and not natural.motors
    chosen = choose_coordinates(natural)
    assert chosen.independent == ("px", "py", "pz") and chosen.motors == ("hip0", "hip1", "hip2")
    assert chosen.fingerprint() == device.fingerprint()
    assert [len(passive_components(derive_kinematics(d))) for d in (natural, chosen)] == [1, 3]
    note = coordinates_note(natural, chosen)
    assert "derived in px, py, pz" in note and "3 independent blocks, in the actuated joints 1" in note
    assert "hip0, hip1, hip2" in note and coordinates_note(device, device) == ""
    for name in ("pantograph", "planar2r"):        # one loop; a serial chain: unchanged
        dev = load_device(name)
        assert choose_coordinates(dev) is dev
    # without assembly values for the platform's joints (the loop solver's start) the file's coordinates stay
    path.write_text(text.replace("assembly: {px: 0.0, py: 0.0, pz: 0.11, ", "assembly: {"))
    bare = load_device(str(path))
    assert "px" not in dict(bare.assembly) and choose_coordinates(bare) is bare
    # coordinates: equal to actuated: is a choice too (the note says "declare coordinates: to choose")
    hips = "[hip0, hip1, hip2]"
    path.write_text(text.replace(f"actuated: {hips}", f"coordinates: {hips}\nactuated: {hips}"))
    kept = load_device(str(path))
    assert kept.coordinates_declared and not kept.motors and choose_coordinates(kept) is kept
    assert not natural.coordinates_declared and load_device("delta3").coordinates_declared
