"""The stability certificate: grid, verdict, worst point, nonlinear confirmations, CSV and PNG; the operating
point and the rules of the verdict (hapticgen/sim/certificate.py's docstring); agreement with the simulation."""

import os
import sys

import numpy as np
import pytest
from scipy.linalg import expm

import hapticgen
from hapticgen.cli import main
from hapticgen.sim import certificate as ce
from hapticgen.sim import experiments as ex
from hapticgen.sim.certificate import certify, workspace_points
from hapticgen.sim.executor import SimSpec, run_cases
from hapticgen.sim.jacobians import operating_point, scenario_run
from hapticgen.sim.linearize import _expm, linearize, spectral_radius
from hapticgen.sim.simulate import Sensors

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))


@pytest.fixture(scope="module")
def panto():
    return ex.simulator("pantograph", "admittance", "full")


def test_workspace_points_lie_in_the_declared_workspace():
    dyn = hapticgen.derive("planar2r")
    qs = workspace_points(dyn, 9)
    assert len(qs) == 9 and len(workspace_points(dyn, 50)) == 50   # as many as asked (a 7 x 7 grid has 49)
    box = {r[0]: (r[1], r[2]) for r in dyn.device.workspace.ranges}   # planar2r declares q1, q2 ranges
    for q in qs:
        assert box["q1"][0] <= q[0] <= box["q1"][1] and box["q2"][0] <= q[1] <= box["q2"][1]


def test_light_hands_pass_and_the_simulation_agrees(panto):
    """The pantograph's full model with hands of 0.05 to 0.1 kg at both walls: every point of the linearized
    loop is stable, and the nonlinear runs of the worst ones are stable too (measured: rho about 0.998)."""
    cert = certify(panto, hapticgen.derive("pantograph"), n_points=4, hand_masses=(0.05, 0.1), n_hands=2, confirm=3)
    assert cert.passed and len(cert.points) == 4 * 2 * 2
    assert cert.worst.rho == max(p.rho for p in cert.points) < 1.0
    assert len(cert.confirmations) == 3 and all(ok for _, ok in cert.confirmations) and cert.agreement == 1.0
    assert cert.format().startswith("PASS: 16 of 16 points stable")


def test_a_parallel_certificate_equals_the_serial_one():
    sim = ex.simulator("pantograph", "admittance", "lumped")
    dyn = hapticgen.derive("pantograph")
    kw = {"n_points": 4, "n_hands": 2, "stiffnesses": (10000.0,), "confirm": 0}
    a, b = certify(sim, dyn, **kw), certify(sim, dyn, jobs=2, **kw)
    assert np.array_equal(a.table()[1], b.table()[1])


def test_certify_cli_writes_the_table_and_exits_with_the_verdict(tmp_path):
    rc = main(["certify", "pantograph", "--points", "2", "--hands", "2", "--hand-mass", "0.05:0.5", "--confirm", "1",
               "-o", str(tmp_path)])
    stem = tmp_path / "certificate_pantograph_admittance_full"
    data = np.loadtxt(f"{stem}.csv", delimiter=",", skiprows=1)
    assert data.shape == (2 * 2 * 2, 2 + 6) and (tmp_path / f"{stem.name}.png").exists()
    assert rc == (0 if data[:, -2].all() else 1) and np.all(data[:, -1] == 5.0)   # stable; the push [N]
    assert main(["certify", "pantograph", "--hand-mass", "0.5:0.1", "-o", str(tmp_path)]) == 2   # LO > HI


# -- the operating point ---------------------------------------------------------------------------------

Q = (2.2, 0.5)        # a pantograph configuration inside the workspace


def test_the_lean_scenario_run_is_the_experiment_run(panto):
    """experiments.scenario_run (which run calls, and the operating-point searches use) gives run's result."""
    over, hand, sensors = {"k_wall": 20000.0, "b_wall": 300.0}, ce._hand(0.2, 2), Sensors(delay=2)
    res, _ = ex.run("wall", panto, overrides=over, hand=hand, sensors=sensors, q0=Q, duration=1.5)
    lean = scenario_run(panto, ex.SCENARIOS["wall"], over, hand, sensors, 1.5, Q)
    for key in ("x", "tau", "fh", "theta_hat"):
        assert np.array_equal(getattr(res, key), getattr(lean, key)), key


def test_the_estimates_are_frozen_at_their_mean_over_the_judged_second(panto):
    sc, over, hand, sensors = ex.SCENARIOS["wall"], {"k_wall": 16000.0, "b_wall": 300.0}, ce._hand(0.3, 2), Sensors()
    op = operating_point(panto, sc, over, hand, sc.duration, sensors=sensors, q0=Q, estimates="window", substeps=1,
                         continuation=1.0)
    sensed = scenario_run(panto, sc, over, hand, sensors, sc.duration, Q, substeps=1)
    mean = sensed.theta_hat[sensed.t >= sensed.t[-1] - 1.0].mean(axis=0)
    frozen = np.array(type(panto.controller.params).from_buffer_copy(op["params"]).theta0[:])
    assert np.allclose(frozen, mean, rtol=0, atol=1e-15)
    assert not np.allclose(frozen, sensed.theta_hat[-1], rtol=0, atol=1e-9)   # not the last sample


def test_the_continuation_settles_where_the_run_from_the_start_does(panto):
    """Continuing the sensed run in its own loop (no quantization) reaches the equilibrium that the ideal-sensing
    run from the start reaches: the same penetration (the position along the wall is free: the hand has no
    stiffness) and the same margin."""
    sc, over, hand, sensors = ex.SCENARIOS["wall"], {"k_wall": 16000.0, "b_wall": 300.0}, ce._hand(0.3, 2), Sensors()
    ops = [operating_point(panto, sc, over, hand, sc.duration, sensors=sensors, q0=Q, estimates="window",
                           substeps=1, continuation=t) for t in (1.0, 0.0)]
    assert abs(ops[0]["x"][0] - ops[1]["x"][0]) < 1e-8 and np.abs(ops[0]["qd"]).max() < 1e-3   # the normal is x
    rho = [linearize(panto, sc, over, hand, sensors, op=op).spectral_radius for op in ops]
    assert abs(rho[0] - rho[1]) < 1e-5


def test_the_push_is_sized_to_what_the_drives_hold():
    """planar2r with its drives limited to 3.5 N m: where the 5 N push needs more than PUSH_LIMIT of the force the
    drives hold (the stretched corners), the certificate pushes PUSH_SHARE of it; elsewhere 5 N.  The held force is
    recomputed from the compiled plant: G from its accelerations at rest (``qdd = M^-1 (tau - G)``: M from unit
    torques), J from the compiled kinematics; the force at which one drive reaches tau_max holding both."""
    sim, dyn = ex.simulator("planar2r", "admittance", "full"), hapticgen.derive("planar2r")
    c, qs = sim.controller, [(-1.5, 0.4), (1.5, 0.4), (0.0, 1.5), (0.5, 1.0)]
    c.params.tau_max[:] = [3.5, 3.5]
    try:
        pushes = ce.push_forces(sim, dyn, qs)
        tau_max = np.array(c.params.tau_max[:])
        for q, push in zip(qs, pushes):
            z = np.zeros(2)
            a0 = c.forward_dynamics(q, z, z, z)[1]
            minv = np.column_stack([c.forward_dynamics(q, z, e, z)[1] - a0 for e in np.eye(2)])
            g = -np.linalg.solve(minv, a0)
            jn = np.abs(c.kinematics(q)[2].T @ np.array([1.0, 0.0]))
            held = np.min((tau_max - np.abs(g)) / jn)
            expected = None if ce.PUSH_LIMIT * held >= 5.0 else ce.PUSH_SHARE * held
            assert (push is None) == (expected is None) and (push is None or push == pytest.approx(expected, 1e-9))
        assert pushes[0] is not None and pushes[1] is not None and pushes[2] is None
    finally:
        c.default_params()


def test_an_operating_point_that_never_settles_says_why(panto):
    """Drives too weak for the push (0.6 N m where the hold needs 0.67): every run is pushed through the wall and
    out of the workspace box, and the error says so instead of only "no settled run".  The other reasons, from
    the run's record: a held but saturated torque (the PHANToM Premium's corner: 79 % at its limits) and
    motion."""
    import types

    from hapticgen.sim.jacobians import _why

    sc, hand = ex.SCENARIOS["wall"], ce._hand(0.1, 2)
    over = {"k_wall": 10000.0, "b_wall": 300.0, "tau_max": [0.6, 0.6]}
    with pytest.raises(RuntimeError, match=r"no settled run .*the last: the step faulted \(2: outside the workspace "
                                           r"box\)"):
        operating_point(panto, sc, over, hand, sc.duration, q0=Q, substeps=1)
    panto.controller.params.tau_max[:] = [1.5, 2.0]
    res = types.SimpleNamespace(rc=np.zeros(4, dtype=int), qd=np.full((4, 2), 0.03))
    assert _why(panto, res, 0.79, True) == "the torque at tau_max (1.5, 2) in 79 % of its last second"
    assert _why(panto, res, 0.0, True) == "joint speeds 0.03 rad/s at its end or no contact"
    panto.controller.default_params()


def test_the_matrix_exponential_matches_scipy():
    rng = np.random.default_rng(3)
    for scale in (1e-4, 0.3, 5.0, 80.0):
        M = rng.normal(size=(8, 8)) * scale
        assert np.abs(_expm(M) - expm(M)).max() <= 1e-12 * np.abs(expm(M)).max()


# -- drift modes -----------------------------------------------------------------------------------------

def test_eigenvalues_within_the_drift_tolerance_of_one_are_not_judged(panto):
    tol = ce.drift_tolerance(panto, 4.0)
    assert tol == pytest.approx(float(panto.controller.params.T) / 4.0)   # a time constant of the run's length
    assert spectral_radius(np.diag([1 + 0.5 * tol, 0.9]), tol) == 0.9
    assert spectral_radius(np.diag([1 + 2.0 * tol, 0.9]), tol) == 1 + 2.0 * tol
    assert spectral_radius(np.diag([1 + 1e-5, 0.9])) == 1 + 1e-5                   # the default: 1e-6


def test_the_drift_is_the_slide_along_the_wall_that_the_simulation_calls_stable():
    """A pantograph (lumped) point whose largest eigenvalue, 1 + 1.6e-5, is real: its mode moves the tool along
    the wall only (the hand has no stiffness), the 4 s run is stable, and the certificate does not fail it."""
    sim = ex.simulator("pantograph", "admittance", "lumped")
    q, mh, d, k = (2.5080097669883035, 0.3989943367218099), 0.40491278743235315, 4, 13175.017140028132
    over, hand, sensors, sc = {"k_wall": k, "b_wall": 300.0}, ce._hand(mh, 2), Sensors(delay=d), ex.SCENARIOS["wall"]
    op = operating_point(sim, sc, over, hand, sc.duration, sensors=sensors, q0=q, estimates=ce.ESTIMATES,
                         substeps=ce.SUBSTEPS, continuation=ce.CONTINUATION)
    loop = linearize(sim, sc, over, hand, sensors, op=op)
    ev, V = np.linalg.eig(loop.A)
    j = int(np.argmax(np.abs(ev)))
    assert 1 + 1e-6 < ev[j].real < 1 + ce.drift_tolerance(sim, sc.duration) and abs(ev[j].imag) < 1e-12
    xdir = loop.C[:2] @ V[:, j].real
    assert abs(xdir[0]) < 1e-3 * abs(xdir[1])                           # along y, the wall's tangent
    assert ce.point_rho(sim, q, mh, d, k, 300.0) < 1.0
    assert ex.run("wall", sim, overrides=over, hand=hand, sensors=sensors, q_contact=q)[1]["stable"]


# -- agreement with the nonlinear simulation ---------------------------------------------------------------

def _verdicts(case):
    spec, q, mh, d, k = case
    sim = ex.simulator_for(spec)
    linear = ce.point_margin(sim, q, mh, d, k, 300.0)[0] < 1.0 - 1e-9
    import certificate_agreement as ca

    return linear, bool(ca.nonlinear(sim, q, mh, d, k)["stable"])


def _confusion(device, model, grid, n=200):
    import certificate_agreement as ca

    spec = SimSpec(device, "admittance", model)
    v = np.array(run_cases(_verdicts, [(spec, *p) for p in ca.sample_points(device, n, grid)], jobs=2))
    return len(v), float(np.mean(v[:, 0] == v[:, 1])), v


def test_the_certificate_agrees_with_the_simulation_on_the_issues_ranges():
    """200 random points each of the pantograph's full and lumped models over issue 15's ranges (hands 0.05-0.5
    kg, delays 1-4, walls 10 000-60 000 N/m; benchmarks/certificate_agreement.py): at least 95 % agreement
    (measured 99.5 and 100 %).  The loop is stable at nearly every one of these points, so this checks that the
    certificate does not reject them; the next two tests check that it rejects the unstable ones."""
    for model in ("full", "lumped"):
        n, agreement, _ = _confusion("pantograph", model, "issue")
        assert n >= 200 and agreement >= 0.95, (model, agreement)


def test_the_certificate_finds_the_unstable_points_beyond_the_hand_range():
    """Twice the declared hand range and delays to 6 samples, where 14 % of the points are unstable in the
    simulation: the certificate rejects most of those (measured 25 of 28; agreement 93.5 %, where a verdict of
    "stable" everywhere would agree on 86 %)."""
    n, agreement, v = _confusion("pantograph", "full", "stress")
    unstable = ~v[:, 1]
    assert unstable.sum() >= 20 and np.mean(~v[unstable, 0]) >= 0.85 and agreement >= 0.9


@pytest.mark.slow
def test_the_3000_point_certificate_agrees_with_the_simulation():
    """The grid of the timing (50 workspace points x 10 hands of 0.05-0.5 kg x delays 1-3 x 10 000 and 16 000
    N/m): every point also in the nonlinear simulation.  At least 95 % agreement, and the points the certificate
    rejects are mostly unstable there too.  With the defaults of issue 15 (adapt_contact 0.1) the certificate
    rejects none of them (before: 26, 21 unstable in the simulation); that it rejects the unstable points is
    checked beyond the hand range (test_the_certificate_finds_the_unstable_points_beyond_the_hand_range)."""
    sim = ex.simulator("pantograph", "admittance", "full")
    cert = certify(sim, hapticgen.derive("pantograph"), n_points=50, hand_masses=(0.05, 0.5), n_hands=10,
                   delays=(1, 2, 3), confirm=0, jobs=2)
    spec = SimSpec("pantograph", "admittance", "full")
    nl = np.array(run_cases(_nonlinear_case, [(spec, p.q, p.hand_mass, p.delay, p.k_wall) for p in cert.points],
                            jobs=2))
    lin = np.array([p.stable for p in cert.points])
    assert len(lin) == 3000 and np.mean(lin == nl) >= 0.95, (np.mean(lin == nl), (~lin).sum(), (~nl).sum())
    assert not (~lin).any() or np.mean(~nl[~lin]) >= 0.7


def _nonlinear_case(case):
    import certificate_agreement as ca

    spec, q, mh, d, k = case
    return bool(ca.nonlinear(ex.simulator_for(spec), q, mh, d, k)["stable"])


@pytest.mark.slow   # a Dask cluster: about 25 s
def test_a_certificate_on_a_dask_cluster_equals_the_serial_one():
    distributed = pytest.importorskip("distributed")
    sim = ex.simulator("pantograph", "admittance", "full")
    dyn = hapticgen.derive("pantograph")
    kw = {"n_points": 2, "hand_masses": (0.05, 0.5), "n_hands": 2, "delays": (1, 2), "stiffnesses": (16000.0,),
          "confirm": 0}
    serial = certify(sim, dyn, **kw)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        remote = certify(sim, dyn, scheduler=cl.scheduler_address, **kw)
    assert np.array_equal(serial.table()[1], remote.table()[1])
