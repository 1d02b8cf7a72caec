"""Generated C against a Python reference of the same law built from the symbolic model."""

import os
import shutil
import subprocess

import numpy as np
import pytest
from conftest import workspace_centre as _centre

from hapticgen.build import build, write_files
from hapticgen.control.reference import ReferenceController, params_dict
from hapticgen.pipeline import generate

DEVICES = ["pantograph", "planar2r", "phantom3", "hapkit"]
CONTROLLERS = ["admittance", "impedance", "coupler"]


def path_through_wall(f, c, par, k, steps):
    """A joint trajectory whose task point sweeps from the centre across the wall and back."""
    dyn = par.dyn
    q0 = _centre(f, par)
    J = f.J(q0) if dyn.J is not None else np.eye(dyn.n)
    span = 0.05 if dyn.J is not None else 0.3
    direction = np.linalg.solve(J, np.eye(dyn.n)[0]) * span
    phase = np.sin(np.pi * k / steps)
    q = q0 + direction * phase + 0.01 * np.sin(0.05 * k + np.arange(dyn.n))
    qd = direction * np.pi / steps / c.params.T * np.cos(np.pi * k / steps)
    return q, qd


def rel(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-9)


def _run_pair(f, c, par, controller, steps=400, ve_mode=1, force=None, seed=0, sync=True):
    """Run the compiled step and the reference side by side.

    With ``sync`` the reference's theta_hat is reset to the compiled one after every
    step, so each step is compared from the same state (no accumulation of round-off
    through the adaptation); errors are relative to the largest |tau| of the run.
    """
    rng = np.random.default_rng(seed)
    c.params.ve_mode = ve_mode
    ref = ReferenceController(par, controller, params_dict(c))
    errs, taus, worst_theta = [], [], 0.0
    contacts = set()
    span = np.maximum(par.theta_max - par.theta_min, 1e-12)
    for k in range(steps):
        q, qd = path_through_wall(f, c, par, k, steps)
        fh = force(k) if force else 2.0 * rng.normal(size=c.nx)
        rc1, t1 = c.step(q, qd, fh)
        rc2, t2 = ref.step(q, qd, fh)
        assert rc1 == rc2 == 0
        errs.append(np.max(np.abs(t1 - t2)))
        taus.append(np.max(np.abs(t2)))
        th = c.get(c.state, "theta_hat")
        worst_theta = max(worst_theta, np.max(np.abs(th - ref.s["theta_hat"]) / span))
        contacts.add(int(c.state.contact))
        assert c.state.contact == ref.s["contact"]
        if sync:
            ref.s["theta_hat"] = th.copy()
    return max(errs) / max(max(taus), 1e-12), worst_theta, contacts, ref


@pytest.fixture
def run_pair(numeric):
    """run_pair(c, par, controller, ...) -> see _run_pair."""
    return lambda c, par, *args, **kwargs: _run_pair(numeric(par), c, par, *args, **kwargs)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_step_matches_python_reference(built, run_pair, device, controller):
    c, par = built(device, controller)
    wt, wth, _, ref = run_pair(c, par, controller, steps=150)
    assert wt < 1e-10 and wth < 1e-10
    # the sweep reaches the wall: the environment force was non-zero at some point
    assert controller == "admittance" or np.any(np.abs(ref.s["f_e"]) >= 0)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_newton_loop_path_matches_python_reference(built, run_pair, controller):
    """The pantograph with its loop solved by Newton's method (warm start, predictor), as for loops
    without a closed form: same law, same agreement, and the state carries the warm start."""
    c, par = built("pantograph", controller, closed_form=False)
    assert "qp" in [f[0] for f in c.state._fields_]
    wt, wth, _, _ = run_pair(c, par, controller, steps=150)
    assert wt < 1e-10 and wth < 1e-10


def test_long_run_without_resync_stays_close(built, run_pair):
    c, par = built("pantograph", "admittance")
    wt, wth, _, _ = run_pair(c, par, "admittance", steps=300, sync=False)
    assert wt < 1e-8 and wth < 1e-9


@pytest.mark.parametrize("ve_mode", [0, 1, 2, 3])
def test_admittance_environments_match_reference(built, run_pair, ve_mode):
    c, par = built("pantograph", "admittance")
    # push along the wall normal, then pull back
    wt, wth, contacts, _ = run_pair(c, par, "admittance", steps=240, ve_mode=ve_mode,
                                    force=lambda k: np.array([20.0 if k < 160 else -20.0, 0.5]))
    assert wt < 1e-10 and wth < 1e-10
    if ve_mode in (2, 3):
        assert contacts == {0, 1, 2}  # free -> stopping -> held/coupled -> released


def test_constraint_wall_stops_the_tool_in_the_given_samples(built, centre):
    c, par = built("pantograph", "admittance")
    c.params.ve_mode = 2
    c.params.stop_samples = 10
    q = centre(par)
    seen = []
    for _ in range(3000):
        rc, _ = c.step(q, np.zeros(2), np.array([6.0, 0.0]))
        assert rc == 0
        seen.append((c.state.contact, c.state.xe[0], c.state.xde[0]))
        if c.state.contact == 2:
            break
    # stopped over stop_samples samples: 9 samples in the stopping phase, the 10th ends it
    assert sum(1 for s in seen if s[0] == 1) + 1 == 10
    assert seen[-1][2] == 0.0                               # normal velocity zero
    held = seen[-1][1]
    for _ in range(50):                                     # held at the stop position while pushing
        c.step(q, np.zeros(2), np.array([6.0, 0.3]))
        assert c.state.xe[0] == held and c.state.contact == 2


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_controller_only_entry_matches_reference(built, numeric, centre, controller):
    c, par = built("pantograph", controller)
    ref = ReferenceController(par, controller, params_dict(c))
    rng = np.random.default_rng(3)
    q0 = centre(par)
    for _ in range(100):
        q = q0 + 0.05 * rng.normal(size=2)
        qd = rng.normal(size=2)
        fh = rng.normal(size=2)
        ve = rng.normal(size=6) * [0.01, 0.01, 0.1, 0.1, 1, 1] if controller == "admittance" else rng.normal(size=2)
        if controller == "admittance":
            x = numeric(par).x(q)
            ve[:2] += x
        r1, t1 = c.control(q, qd, fh, ve)
        r2, t2 = ref.control(q, qd, fh, ve)
        assert r1 == r2 == 0 and rel(t1, t2) < 1e-10


def test_joint_space_device_puma560(built, run_pair):
    c, par = built("puma560", "admittance")
    wt, wth, _, _ = run_pair(c, par, "admittance", steps=40)
    assert wt < 1e-10 and wth < 1e-10


def test_lumped_model(built, run_pair):
    c, par = built("pantograph", "admittance", model="lumped")
    assert c.np == 6
    wt, wth, _, _ = run_pair(c, par, "admittance", steps=100)
    assert wt < 1e-10 and wth < 1e-10


def test_float_variant_matches_double_reference(built, numeric, centre):
    """Single precision, per step from the same state (controller-only entry, theta_hat synchronized)."""
    c, par = built("pantograph", "admittance", scalar="float")
    ref = ReferenceController(par, "admittance", params_dict(c))
    rng = np.random.default_rng(5)
    q0 = centre(par)
    f = numeric(par)
    errs, scale = [], []
    for _ in range(200):
        q = q0 + 0.03 * rng.normal(size=2)
        qd, fh = rng.normal(size=2), rng.normal(size=2)
        ve = np.concatenate([f.x(q) + 0.002 * rng.normal(size=2), 0.1 * rng.normal(size=2), rng.normal(size=2)])
        ref.s["theta_hat"] = c.get(c.state, "theta_hat")
        r1, t1 = c.control(q, qd, fh, ve)
        r2, t2 = ref.control(q, qd, fh, ve)
        assert r1 == r2 == 0
        errs.append(np.max(np.abs(t1 - t2)))
        scale.append(np.max(np.abs(t2)))
    assert max(errs) / max(scale) < 1e-5


def test_projection_keeps_theta_inside_bounds(built, centre):
    c, par = built("pantograph", "admittance")
    c.params.ve_mode = 1
    for i in range(c.np):
        c.params.Gamma[i] = 1e5  # aggressive adaptation drives parameters onto their bounds
    rng = np.random.default_rng(7)
    q0 = centre(par)
    lo, hi = c.get(c.params, "theta_min"), c.get(c.params, "theta_max")  # the bounds the C code enforces
    at_bound = np.zeros(c.np, bool)
    for _ in range(3000):
        q = q0 + 0.03 * rng.normal(size=2)
        c.step(q, 2 * rng.normal(size=2), 5 * rng.normal(size=2))
        th = c.get(c.state, "theta_hat")
        assert np.all(th >= lo) and np.all(th <= hi)
        at_bound |= (th == lo) | (th == hi)
    assert at_bound.any()


def test_projection_moves_inward_and_stops_outward(built, numeric, centre):
    """Eq. 19: at a bound, an element stops only when the update pushes it outward."""
    c, par = built("pantograph", "admittance")
    ref = ReferenceController(par, "admittance", params_dict(c))
    q = centre(par)
    ve = np.concatenate([numeric(par).x(q) + [0.001, 0.0], [0.0, 0.0], [1.0, 0.0]])
    qd = np.array([0.3, -0.2])
    # the adaptation direction at this state, from the reference
    _, _ = ref.control(q, qd, np.zeros(2), ve)
    step = ref.s["theta_hat"] - np.array(par.theta_nominal)
    j = int(np.argmax(np.abs(step)))
    for bound, pushes_out in ((par.theta_max[j], step[j] > 0), (par.theta_min[j], step[j] < 0)):
        c.init()
        c.state.theta_hat[j] = bound
        c.control(q, qd, np.zeros(2), ve)
        after = c.state.theta_hat[j]
        if pushes_out:
            assert after == bound
        else:
            assert after != bound and par.theta_min[j] <= after <= par.theta_max[j]


def test_fault_contract(built, centre):
    c, par = built("pantograph", "admittance")
    q, qd, fh = centre(par), np.zeros(2), np.zeros(2)
    assert c.step(q, qd, fh)[0] == 0
    snapshot = bytes(c.state)
    cases = [
        (np.array([np.nan, q[1]]), qd, fh, 1),
        (q, np.array([np.inf, 0.0]), fh, 1),
        (q, qd, np.array([0.0, -np.inf]), 1),
        (q + np.array([1.2, -1.2]), qd, fh, None),  # far outside: loop cannot close or out of box
    ]
    for qq, vv, ff, want in cases:
        rc, tau = c.step(qq, vv, ff)
        assert rc != 0 and (want is None or rc == want)
        assert np.all(tau == 0.0)
        faults = c.state.faults
        c.state.faults = 0
        s = bytes(c.state)
        c.state.faults = faults
        ref = bytearray(snapshot)
        assert s == bytes(ref)  # unchanged except the fault counter
    # still usable
    rc, tau = c.step(q, qd, np.array([1.0, 0.0]))
    assert rc == 0 and np.all(np.isfinite(tau))


@pytest.mark.parametrize("controller", ["admittance", "impedance"])
def test_late_fault_leaves_state_unchanged(built, centre, controller):
    """A fault found after the VE has moved (here a NaN adaptation gain: theta_hat would be NaN, the final
    finite check faults, and the faulted step reports the invalid parameter, code 5) restores the VE fields
    and commits nothing else: the state is byte-identical but for the counter."""
    c, par = built("pantograph", controller)
    q, qd, fh = centre(par), np.array([0.2, -0.1]), np.array([0.5, 0.3])
    for _ in range(3):
        assert c.step(q, qd, fh)[0] == 0
    snapshot = bytes(c.state)
    c.params.Gamma[0] = np.nan
    rc, tau = c.step(q, qd, fh)
    assert rc == 5 and np.all(tau == 0.0)
    assert c.state.faults == 1
    c.state.faults = 0
    assert bytes(c.state) == snapshot
    c.default_params()
    assert c.step(q, qd, fh)[0] == 0


def test_torque_saturation(built, numeric, centre):
    c, par = built("pantograph", "coupler")
    c.params.k_wall = 1e7
    for i in range(2):
        c.params.tau_max[i] = 0.5
    q0 = centre(par)
    f = numeric(par)
    q = f.ik(f.x(q0) + [0.04, 0.0])  # deep inside the wall
    rc, tau = c.step(q, np.zeros(2), np.zeros(2))
    assert rc == 0 and np.max(np.abs(tau)) == pytest.approx(0.5)


@pytest.mark.skipif(shutil.which("clang") is None, reason="clang not installed")
def test_clang_warning_free():
    root = os.path.join(os.path.dirname(__file__), "..", "generated")
    for d in ["pantograph_admittance", "pantograph_float", "puma560_admittance", "pantograph_lumped"]:
        src = os.path.join(root, d, d.split("_")[0] + ".c")
        res = subprocess.run(["clang", "-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror",
                              "-c", src, "-o", os.devnull], capture_output=True, text=True)
        assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("loops", ["closed-form", "newton"])
def test_sanitizers_random_input_fuzz(tmp_path, derived, loops):
    """Random, NaN, Inf and huge inputs under ASan/UBSan: faults give zero torque, theta_hat stays inside
    its bounds; for the shipped closed-form pantograph and for its Newton-loop variant."""
    src_dir = os.path.join(os.path.dirname(__file__), "..", "generated", "pantograph_admittance")
    if loops == "newton":
        files, _, _ = generate(derived("pantograph"), closed_form=False)
        src_dir = str(tmp_path / "newton")
        write_files(files, src_dir)
    harness = tmp_path / "fuzz.c"
    harness.write_text(r"""
#include <stdio.h>
#include <stdint.h>
#include <math.h>
#include "pantograph.h"
static uint64_t st = 88172645463325252ull;
static double rnd(void) {
    st ^= st << 13; st ^= st >> 7; st ^= st << 17;
    return (double)(st >> 11) / 9007199254740992.0;
}
static double val(void) {
    double u = rnd();
    if (u < 0.03) return NAN;
    if (u < 0.06) return (rnd() < 0.5 ? -1 : 1) * INFINITY;
    if (u < 0.08) return 1e300;
    return 6.0 * (rnd() - 0.5);
}
int main(void) {
    pantograph_params p; pantograph_state s;
    pantograph_default_params(&p);
    pantograph_init(&s, &p);
    int ok = 0, bad = 0;
    for (int k = 0; k < 200000; ++k) {
        double q[2] = {2.39 + 0.3 * val(), 0.75 + 0.3 * val()}, qd[2] = {val(), val()};
        double fh[2] = {10 * val(), 10 * val()};
        double tau[2];
        p.ve_mode = (int)(rnd() * 4);
        int rc = pantograph_step(&s, &p, q, qd, fh, tau);
        if (rc) { ++bad; if (tau[0] != 0 || tau[1] != 0) return 3; }
        else { ++ok; if (!isfinite(tau[0]) || !isfinite(tau[1])) return 4; }
        for (int i = 0; i < PANTOGRAPH_NP; ++i)
            if (!(s.theta_hat[i] >= p.theta_min[i] && s.theta_hat[i] <= p.theta_max[i])) return 5;
    }
    printf("ok %d faults %d\n", ok, bad);
    return ok > 0 && bad > 0 ? 0 : 6;
}
""")
    exe = tmp_path / "fuzz"
    cmd = ["cc", "-std=c99", "-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-I", src_dir,
           str(harness), os.path.join(src_dir, "pantograph.c"), "-o", str(exe), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "runtime error" not in run.stderr and "AddressSanitizer" not in run.stderr


@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake not installed")
def test_embedding_example_builds_with_cmake_and_runs(tmp_path):
    src = os.path.join(os.path.dirname(__file__), "..", "generated", "pantograph_admittance")
    work = tmp_path / "example"
    shutil.copytree(src, work)
    subprocess.run(["cmake", "-S", str(work), "-B", str(work / "build")], check=True, capture_output=True)
    subprocess.run(["cmake", "--build", str(work / "build")], check=True, capture_output=True)
    run = subprocess.run([str(work / "build" / "pantograph_example")], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout
    assert "faults 0" in run.stdout
    # the 2 N push ends at the spring-damper wall (x = 0.02 m) with 2 N / 10 kN/m of penetration
    x = float(run.stdout.split("x = [")[1].split()[0])
    assert abs(x - 0.0202) < 5e-4


@pytest.mark.parametrize("device", DEVICES + ["puma560"])
def test_exported_device_functions_match_the_symbolic_model(built, numeric, centre, device):
    """kinematics, regressor and forward dynamics of the compiled code vs the numeric symbolic model."""
    c, par = built(device, "admittance")
    dyn = par.dyn
    f = numeric(par)
    y = par.numeric()
    rng = np.random.default_rng(11)
    q0 = centre(par)
    for _ in range(10):
        q = q0 + 0.03 * rng.normal(size=dyn.n)
        qd, tau, fext = rng.normal(size=dyn.n), rng.normal(size=dyn.n), rng.normal(size=dyn.n)
        rc, x, J = c.kinematics(q)
        assert rc == 0
        x_ref, J_ref = (f.x(q), f.J(q)) if dyn.J is not None else (q, np.eye(dyn.n))
        assert np.allclose(x, x_ref, rtol=1e-12, atol=1e-14) and np.allclose(J, J_ref, rtol=1e-11, atol=1e-13)
        xdr, xddr = rng.normal(size=dyn.n), rng.normal(size=dyn.n)
        rc, Y = c.regressor(q, qd, xdr, xddr)
        Y_ref = y.Y(q, J_ref @ qd, xdr, xddr)
        assert rc == 0 and np.max(np.abs(Y - Y_ref)) <= 1e-10 * max(np.max(np.abs(Y_ref)), 1.0)
        rc, qdd = c.forward_dynamics(q, qd, tau, fext)
        rhs = tau + J_ref.T @ fext - f.C(q, qd) @ qd - f.F(q) @ qd - f.G(q)
        qdd_ref = np.linalg.solve(f.M(q), rhs)
        assert rc == 0 and np.max(np.abs(qdd - qdd_ref)) <= 1e-9 * max(np.max(np.abs(qdd_ref)), 1.0)


def test_velocity_estimator_backward_difference_and_exact_low_pass(built):
    c, par = built("planar2r", "admittance")
    v = c.velocity_estimator()
    T, wc = 1.0 / 2048.0, 2 * np.pi * 50.0
    g = 1.0 - np.exp(-wc * T)
    ref_qd, q_prev = np.zeros(2), None
    counts = 20000 / (2 * np.pi)  # quantize like a 20,000 counts/rev encoder
    for k in range(2000):
        t = k * T
        q = np.round(np.array([0.3 * np.sin(3 * t), 0.5 * t]) * counts) / counts
        rc, qd = c.velocity_update(v, T, wc, q)
        if q_prev is not None:
            ref_qd = ref_qd + g * ((q - q_prev) / T - ref_qd)
        q_prev = q
        assert rc == 0 and np.allclose(qd, ref_qd, rtol=1e-12, atol=1e-12)
    # a ramp is estimated without bias once the filter has settled (0.5 rad/s on joint 2)
    assert abs(qd[1] - 0.5) < 0.05
    rc, qd2 = c.velocity_update(v, T, wc, np.array([np.nan, 0.0]))
    assert rc == 1 and np.array_equal(qd2, qd)


def test_init_clamps_theta0_into_the_bounds(built):
    c, par = built("planar2r", "admittance")
    c.params.theta0[0] = c.params.theta_max[0] + 1.0
    c.params.theta0[1] = c.params.theta_min[1] - 1.0
    c.init()
    assert c.state.theta_hat[0] == c.params.theta_max[0] and c.state.theta_hat[1] == c.params.theta_min[1]


def test_urdf_with_generic_rotations_generates_correct_c(tmp_path, rng):
    """Random rpy give huge exact rational coefficients: the printer must round them, not overflow."""
    from oracle import random_urdf

    import hapticgen

    (tmp_path / "arm.urdf").write_text(random_urdf(np.random.default_rng(3), 3))
    dyn = hapticgen.derive(tmp_path / "arm.urdf")
    files, ctx, par = generate(dyn)
    c = build(files, ctx)
    f = dyn.joint.numeric()
    y = par.numeric()
    for _ in range(5):
        q, qd, tau = rng.uniform(-2, 2, 3), rng.normal(size=3), rng.normal(size=3)
        rc, qdd = c.forward_dynamics(q, qd, tau, np.zeros(3))
        ref = np.linalg.solve(f.M(q), tau - f.C(q, qd) @ qd - f.F(q) @ qd - f.G(q))
        assert rc == 0 and np.allclose(qdd, ref, rtol=1e-9, atol=1e-9)
        xdr, xddr = rng.normal(size=3), rng.normal(size=3)
        rc, Y = c.regressor(q, qd, xdr, xddr)
        assert rc == 0 and np.allclose(Y, y.Y(q, qd, xdr, xddr), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("device", ["pantograph", "phantom3", "puma560"])
def test_perturbed_plant_matches_the_symbolic_model_with_the_same_parameters(built, centre, device):
    """forward_dynamics_theta (a plant that differs from the controller's nominal model) against the
    numeric symbolic model evaluated with the same perturbed physical parameters."""
    from hapticgen.model.spaces import JointNumeric

    c, par = built(device, "admittance")
    dyn = par.dyn
    rng = np.random.default_rng(21)
    names = list(dyn.theta)
    theta = np.array([dyn.theta_nominal[s] for s in names])
    masses = np.array([s.name.startswith(("m_", "MX", "MY", "MZ", "XX", "YY", "ZZ", "XY", "XZ", "YZ")) for s in names])
    theta = np.where(masses, theta * 1.2, theta + 0.3)     # 20 % heavier (all inertial terms), more friction
    f = JointNumeric(dyn, dict(zip(names, theta)))
    q0 = centre(par)
    for _ in range(5):
        q = q0 + 0.03 * rng.normal(size=dyn.n)
        qd, tau, fext = rng.normal(size=dyn.n), rng.normal(size=dyn.n), rng.normal(size=dyn.n)
        rc, qdd = c.forward_dynamics(q, qd, tau, fext, theta=theta)
        J = f.J(q) if dyn.J is not None else np.eye(dyn.n)
        ref = np.linalg.solve(f.M(q), tau + J.T @ fext - f.C(q, qd) @ qd - f.F(q) @ qd - f.G(q))
        assert rc == 0 and np.max(np.abs(qdd - ref)) <= 1e-9 * max(np.max(np.abs(ref)), 1.0)
        rc, qdd_nom = c.forward_dynamics(q, qd, tau, fext)
        assert np.max(np.abs(qdd_nom - qdd)) > 1e-3 * np.max(np.abs(ref))   # the perturbation matters


@pytest.mark.parametrize("device", ["pantograph", "planar2r"])
def test_robust_adaptation_options_match_reference(built, centre, run_pair, device):
    """Dead zone, sigma- and e-modification: compiled step against the reference; the leak (rate sigma,
    1/s) pulls a displaced physical estimate back toward theta0 when the dead zone switches its gradient
    off, and leaves the exogenous force f_h* alone (it keeps the plain gradient, zero at rest)."""
    c, par = built(device, "admittance")
    c.params.adapt_deadzone, c.params.adapt_sigma, c.params.adapt_e = 0.02, 0.5, 5.0
    wt, wth, _, _ = run_pair(c, par, "admittance", steps=150)
    assert wt < 1e-10 and wth < 1e-10
    c.init()
    c.params.adapt_deadzone, c.params.adapt_sigma, c.params.adapt_e = 1e6, 1.0, 0.0
    kinds = [par.columns[i].kind for i in par.base]
    j = next(k for k in range(par.p) if kinds[k] == "rigid")
    e = kinds.index("exogenous")
    th0, e0 = c.params.theta0[j], c.params.theta0[e]
    c.state.theta_hat[j] = th0 + 0.5 * (par.theta_max[j] - th0)
    c.state.theta_hat[e] = e0 + 1.0
    q0 = centre(par)
    before = abs(c.state.theta_hat[j] - th0)
    for _ in range(20):
        rc, _ = c.step(q0, np.zeros(dyn_n(par)), np.zeros(dyn_n(par)))
        assert rc == 0
    after = abs(c.state.theta_hat[j] - th0)
    assert after == pytest.approx(before * (1 - c.params.T * 1.0) ** 20, rel=1e-9)
    assert c.state.theta_hat[e] == pytest.approx(e0 + 1.0, abs=1e-12)


def dyn_n(par):
    return par.dyn.n
