"""Issue 18, point 5: every simulation command works on a three-axis task space (the built-in phantom3).

``simulate`` (every scenario through the Python API, the wall and free-motion ones also through
``hapticgen.cli.main``), ``zwidth`` and ``certify`` (both ways), with physical checks: a 10 000 N/m wall pushed with 5 N
holds f/k along its normal (whichever axis it faces) while the other axes stay put, the free-motion tool
renders m_tool, the Z-width map has a stable region, the certificate passes the declared hand range.  The
scenarios' hands are given once for every axis (``Hand.per_axis``); a 1-axis device takes the first entry.
"""

import numpy as np
import pytest

from hapticgen.cli import main
from hapticgen.sim import analysis as an
from hapticgen.sim import experiments as ex
from hapticgen.sim.certificate import certify
from hapticgen.sim.simulate import Hand

DEVICE = "phantom3"
#: Short runs: the push ramps from 0.5 s to 1 s and the metrics judge the last second.
DURATION = 2.0
K_WALL, PUSH = 10000.0, 5.0


def test_a_hand_is_given_once_for_every_axis():
    assert Hand(0.1, 2.0, 100.0).per_axis(3) == Hand((0.1,) * 3, (2.0,) * 3, (100.0,) * 3)
    sliding = ex.SCENARIOS["sliding"].hand
    assert sliding.per_axis(3).stiffness == (0.0, 100.0, 100.0)
    assert sliding.per_axis(2).stiffness == (0.0, 100.0) and sliding.per_axis(1).stiffness == (0.0,)
    assert Hand((0.3, 0.2), 1.0, 0.0).per_axis(2) == Hand((0.3, 0.2), (1.0, 1.0), (0.0, 0.0))
    with pytest.raises(ValueError, match="hand.mass"):
        Hand((), 1.0, 0.0).per_axis(3)


def test_the_push_follows_the_wall_normal():
    f = ex.force_profile("slide", 3.0, np.linspace(0.0, 3.0, 50), 3)
    for normal in ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], list(np.ones(3) / np.sqrt(3.0))):
        R = ex.normal_frame(normal)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
        np.testing.assert_allclose(R[:, 0], normal, atol=1e-15)
        np.testing.assert_allclose((f @ R.T) @ normal, f[:, 0], atol=1e-12)   # the push goes into the wall
    assert np.array_equal(ex.normal_frame([1.0, 0.0, 0.0]), np.eye(3))
    assert np.array_equal(ex.normal_frame([-1.0, 0.0, 0.0]), -np.eye(3))


@pytest.mark.slow
@pytest.mark.parametrize("name", list(ex.SCENARIOS))
def test_every_scenario_runs_on_three_axes(simulator, name):
    sc = ex.SCENARIOS[name]
    sim, _ = simulator(DEVICE, sc.controller, "full")
    res, m = ex.run(name, sim, duration=DURATION)
    assert res.x.shape == (round(DURATION * 2048), 3) and res.fh.shape[1] == 3 and res.tau.shape[1] == 3
    assert res.info["hand"] == sc.hand.per_axis(3)
    assert m["faults"] == 0 and m["saturated_fraction"] < 0.01, m
    if name == "tapping":   # the tool hops off the wall between taps (the "stable" verdict depends on their phase
        # in the judged second: the pantograph's 2 s run is "unstable" too); each tap meets it (pantograph 2.5 mm)
        assert 0.0 < m["penetration_max"] < 5e-3, m
    else:
        assert m["stable"], m


@pytest.mark.parametrize("normal", [(1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)],
                         ids=["x", "floor", "y"])
def test_a_stiff_wall_holds_f_over_k_along_its_normal_and_the_other_axes_stay(simulator, normal):
    sim, _ = simulator(DEVICE, "admittance", "full")
    over = {"k_wall": K_WALL} if normal[0] == 1.0 else {"k_wall": K_WALL, "wall_normal": list(normal)}
    res, m = ex.run("wall", sim, overrides=over, hand=Hand(0.1, 2.0, 0.0), duration=DURATION)
    assert m["stable"] and m["faults"] == 0 and m["saturated_fraction"] == 0.0, m
    assert abs(m["penetration_steady"] - PUSH / K_WALL) < 0.05 * PUSH / K_WALL, m["penetration_steady"]
    n = np.asarray(normal)
    last = res.t >= res.t[-1] - 0.5
    moved = res.x[last].mean(axis=0) - res.x[0]
    assert moved @ n == pytest.approx(ex.APPROACH + PUSH / K_WALL, rel=0.01)
    assert np.linalg.norm(moved - (moved @ n) * n) < 2e-4, moved          # the tangent axes: under 0.2 mm
    fh = res.fh[last].mean(axis=0)
    assert fh @ n == pytest.approx(PUSH, rel=0.01) and np.linalg.norm(fh - (fh @ n) * n) < 0.01, fh


def test_free_motion_renders_the_tool_mass_on_three_axes(simulator):
    sim, _ = simulator(DEVICE, "admittance", "full")
    for mh in (0.05, 0.5):
        _, m = ex.run("free", sim, hand=Hand(mh, 2.0, 100.0), duration=DURATION)
        assert m["stable"] and m["saturated_fraction"] == 0.0, m
        assert abs(m["perceived_mass"] - 0.35) < 0.15 * 0.35, (mh, m["perceived_mass"])
    for normal in ([0.0, 1.0, 0.0], [0.0, 0.0, -1.0]):   # the sine along y, along z (against gravity's axis)
        _, m = ex.run("free", sim, overrides={"wall_normal": normal}, duration=DURATION)
        assert m["stable"] and abs(m["perceived_mass"] - 0.35) < 0.15 * 0.35, (normal, m["perceived_mass"])


def test_zwidth_map_and_rendered_mass_of_the_linearized_three_axis_loop(simulator):
    sim, _ = simulator(DEVICE, "admittance", "full")
    ks, bs = np.geomspace(500.0, 200000.0, 4), np.linspace(0.0, 900.0, 4)
    rho, loops = an.zwidth_map(sim, ks, bs, scenario="wall")
    assert rho.shape == (4, 4) and np.all(np.isfinite(rho))
    assert np.mean(rho < 1.0) >= 0.75 and np.all(rho[bs >= 300.0] < 1.0), rho   # the generated wall damping
    assert loops[0].B.shape[1] == 3 and loops[0].C.shape[0] == 9
    rest = an.linearize(sim, an._rest_scenario("admittance"))
    for axis in range(3):   # the admittance tool's mass along each axis, Im Z / w at 1 Hz
        Z = an.rendered_impedance(rest, [1.0], axis=axis)
        assert float(np.imag(Z[0])) / (2 * np.pi) == pytest.approx(0.35, rel=0.02)


def test_certificate_passes_the_declared_hands_on_three_axes(simulator, derived):
    sim, _ = simulator(DEVICE, "admittance", "full")
    cert = certify(sim, derived(DEVICE), n_points=2, hand_masses=(0.05, 0.5), n_hands=2, confirm=2)
    assert len(cert.points) == 8 and all(len(p.q) == 3 for p in cert.points)
    assert cert.passed and cert.agreement == 1.0, cert.format()


def test_a_one_axis_device_takes_the_first_entry(simulator):
    sim, _ = simulator("hapkit", "admittance", "full")
    for name in ("wall", "sliding"):
        res, m = ex.run(name, sim, duration=DURATION)
        assert res.x.shape[1] == 1 and res.info["hand"] == ex.SCENARIOS[name].hand.per_axis(1)
        assert m["stable"] and m["faults"] == 0, (name, m)
    _, m = ex.run("wall", sim, duration=DURATION)
    assert abs(m["penetration_steady"] - PUSH / K_WALL) < 0.05 * PUSH / K_WALL, m["penetration_steady"]
    rho, _ = an.zwidth_map(sim, [1000.0, 20000.0], [0.0, 300.0])   # the linearized plant with a 1-axis hand
    assert np.all(rho < 1.0), rho


@pytest.mark.slow
def test_a_joint_space_device_runs_with_one_hand_axis_per_joint(simulator):
    """puma560 (no task point): the "task" axes are its six joints.  Its admittance loop in joint coordinates
    saturates (not judged here); the run must go through with a six-axis hand and logs."""
    sim, _ = simulator("puma560", "admittance", "full")
    res, m = ex.run("free", sim, duration=DURATION)
    assert res.x.shape[1] == 6 and res.info["hand"] == Hand(0.1, 2.0, 100.0).per_axis(6) and m["faults"] == 0


def _csv(path):
    return np.genfromtxt(path, delimiter=",", names=True)


def _printed_metrics(out: str) -> dict:
    """The metrics ``hapticgen simulate`` prints, one indented ``name value`` line each."""
    return dict(ln.split() for ln in out.splitlines() if ln.startswith("  ") and len(ln.split()) == 2)


@pytest.mark.slow
def test_cli_simulate_wall_and_free_motion_on_phantom3(tmp_path, capsys):
    assert main(["simulate", "wall", "--device", DEVICE, "--duration", str(DURATION), "-o", str(tmp_path), "-q"]) == 0
    d = _csv(tmp_path / "wall.csv")
    assert {"x_0", "x_1", "x_2", "fh_2", "tau_2"} <= set(d.dtype.names)
    last = d["t"] >= d["t"][-1] - 0.5
    assert np.mean(d["x_0"][last]) - d["x_0"][0] == pytest.approx(ex.APPROACH + PUSH / K_WALL, rel=0.01)
    assert max(abs(np.mean(d[f"x_{a}"][last]) - d[f"x_{a}"][0]) for a in (1, 2)) < 2e-4
    assert (tmp_path / "wall.png").stat().st_size > 0
    out = capsys.readouterr().out
    assert "device phantom3" in out and _printed_metrics(out)["stable"] == "True"
    assert main(["simulate", "free", "--device", DEVICE, "--hand-mass", "0.2", "--duration", str(DURATION),
                 "-o", str(tmp_path), "-q"]) == 0
    m = _printed_metrics(capsys.readouterr().out)
    assert m["stable"] == "True" and abs(float(m["perceived_mass"]) - 0.35) < 0.15 * 0.35, m
    assert (tmp_path / "free.csv").exists()


@pytest.mark.slow
def test_cli_zwidth_and_certify_on_phantom3(tmp_path, capsys):
    assert main(["zwidth", DEVICE, "--controller", "admittance", "--n", "4", "-o", str(tmp_path)]) == 0
    d = _csv(tmp_path / "zwidth_phantom3_admittance.csv")
    assert len(d) == 16 and np.all(np.isfinite(d["spectral_radius"])) and d["stable"].mean() >= 0.75
    assert (tmp_path / "zwidth_phantom3_admittance.png").stat().st_size > 0
    assert main(["certify", DEVICE, "--points", "2", "--hands", "2", "--confirm", "1", "-o", str(tmp_path)]) == 0
    assert capsys.readouterr().out.count("PASS: 8 of 8 points stable") == 1
    d = _csv(tmp_path / "certificate_phantom3_admittance_full.csv")
    assert {"q0", "q1", "q2"} <= set(d.dtype.names) and np.all(d["stable"] == 1)


def test_the_coupler_has_an_operating_point_on_phantom3(simulator):
    sim, _ = simulator(DEVICE, "coupler", "full")
    rho, _ = an.zwidth_map(sim, [4000.0], [40.0], scenario="coupler")
    assert np.isfinite(rho[0, 0])


@pytest.mark.parametrize("device", ["phantom3", "hapkit"])
def test_the_coupler_holds_the_devices_weight(built, centre, device):
    """Off the wall and at rest, the compiled coupler's torque is the device's gravity torque, against Pinocchio's
    tree built from the device description (computeGeneralizedGravity); no symbolic code involved."""
    from oracle import pin_dynamics, pin_model_from_device

    c, par = built(device, "coupler")
    model = pin_model_from_device(par.dyn.device)
    q0 = centre(par)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = q0 + 0.05 * rng.normal(size=q0.size)
        c.init()
        rc, tau = c.step(q, np.zeros(q0.size), np.zeros(c.nx))
        assert rc == 0
        G = pin_dynamics(model, q, np.zeros(q0.size))[2]
        assert np.max(np.abs(G)) > 1e-4   # the weight is there to hold (the hapkit's paddle is nearly balanced)
        np.testing.assert_allclose(tau, G, rtol=1e-9, atol=1e-12)
