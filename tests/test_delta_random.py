"""A delta whose legs all differ (tests/deltas.py, seeded: lengths +-6 %, leg angles +-0.08 rad, to 0.01 mm
and 1e-5 rad), so that the delta's correctness and speed do not rest on the built-in's symmetry (issue 18,
checks): its reduced dynamics against Pinocchio with a numeric closure Jacobian, ``verify`` and ``generate
--compile`` (with the quick certificate) through the command line, and the step's hip torques by virtual work
with ``J_a`` from Pinocchio's frame Jacobians.  The times are reported by ``benchmarks/derive_scaling.py
--devices``; none is asserted here."""

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
from deltas import write_random_delta  # noqa: E402
from test_delta import PinDelta, random_platform  # noqa: E402

SEED = 1
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def random_delta(tmp_path_factory):
    import hapticgen

    path = write_random_delta(str(tmp_path_factory.mktemp("delta")), SEED)
    dyn = hapticgen.derive(path, progress=False)
    return path, dyn, dyn.joint.numeric()


def test_the_legs_differ(random_delta):
    path, dyn, _ = random_delta
    dev = dyn.device
    offsets = {tuple(float(v) for v in j.origin.p) for j in dev.joints if j.name.startswith("kb")}
    assert len(offsets) == 3    # three different thighs


def test_reduced_dynamics_match_pinocchio(random_delta, rng):
    path, dyn, f = random_delta
    oracle = PinDelta(dyn.device)
    for p in random_platform(rng, 8):
        qt = f.tree(p)
        assert np.max(np.abs(oracle.closure(qt))) < 1e-12
        qd = rng.normal(size=3) * 0.2
        M_ref, Cqd_ref, G_ref, F_ref = oracle.dynamics(qt, qd)
        rel = lambda got, ref: np.max(np.abs(got - ref)) / np.max(np.abs(ref))   # noqa: E731
        assert rel(f.M(p), M_ref) < 1e-9
        assert rel(f.C(p, qd) @ qd, Cqd_ref) < 1e-9
        assert rel(f.G(p), G_ref) < 1e-9
        assert rel(f.F(p), F_ref) < 1e-9


def test_verify_and_generate_compile_on_the_command_line(random_delta, tmp_path, capsys):
    from hapticgen.cli import main

    path, _, _ = random_delta
    assert main(["verify", path, "-q"]) == 0, capsys.readouterr().out
    out = tmp_path / "out"
    assert main(["generate", path, "--compile", "-o", str(out)]) == 0, capsys.readouterr().out
    assert "PASS" in (out / "CERTIFICATE.txt").read_text()
    assert (out / f"delta_random{SEED}.c").exists()


def test_the_step_drives_the_hips_by_virtual_work(random_delta, rng):
    """``tau_a = J_a^-T f`` with ``J_a`` the hip rows of ``S = d q_tree / d x`` from Pinocchio's closure Jacobian
    and ``f`` the task-space force of the Python reference run in platform coordinates."""
    from hapticgen.build import build
    from hapticgen.control.reference import ReferenceController, params_dict
    from hapticgen.pipeline import generate

    path, dyn, f = random_delta
    oracle = PinDelta(dyn.device)
    hips = [oracle.coords.index(f"hip{i}") for i in range(3)]
    files, ctx, par = generate(dyn)
    c = build(files, ctx)
    c.params.tau_max[:] = [1e3] * 3
    assert c.init() == 0
    ref = ReferenceController(par, "admittance", params_dict(c))
    ref.motors = None
    worst, peak = 0.0, 0.0
    for k in range(40):
        t = k / 2048.0
        x = np.array([0.01 * np.sin(6 * t), 0.005 * np.cos(4 * t), 0.11 + 0.01 * np.sin(5 * t)])
        xd = np.array([0.06 * np.cos(6 * t), -0.02 * np.sin(4 * t), 0.05 * np.cos(5 * t)])
        qt = f.tree(x)
        Ja = oracle.S(qt)[0][hips]
        fh = np.array([0.2, -0.1, 0.3])
        rc, tau_a = c.step(qt[hips], Ja @ xd, fh)
        rr, force = ref.step(x, xd, fh)
        assert rc == 0 and rr == 0, k
        want = np.linalg.solve(Ja.T, force)
        worst, peak = max(worst, float(np.max(np.abs(tau_a - want)))), max(peak, float(np.max(np.abs(want))))
    assert peak > 1e-3 and worst <= 1e-9 * peak
