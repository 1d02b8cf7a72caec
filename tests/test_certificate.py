"""The stability certificate: grid, verdict, worst point, nonlinear confirmations, CSV and PNG."""

import numpy as np

import hapticgen
from hapticgen.cli import main
from hapticgen.sim import experiments as ex
from hapticgen.sim.certificate import certify, workspace_points


def test_workspace_points_lie_in_the_declared_workspace():
    dyn = hapticgen.derive("planar2r")
    qs = workspace_points(dyn, 9)
    assert len(qs) == 9
    box = {r[0]: (r[1], r[2]) for r in dyn.device.workspace.ranges}   # planar2r declares q1, q2 ranges
    for q in qs:
        assert box["q1"][0] <= q[0] <= box["q1"][1] and box["q2"][0] <= q[1] <= box["q2"][1]


def test_light_hands_pass_and_the_simulation_agrees():
    """The pantograph's full model with hands of 0.05 to 0.1 kg at both walls: every point of the linearized
    loop is stable, and the nonlinear runs of the worst ones are stable too (measured: rho about 0.998)."""
    sim = ex.simulator("pantograph", "admittance", "full")
    cert = certify(sim, hapticgen.derive("pantograph"), n_points=4, hand_masses=(0.05, 0.1), n_hands=2, confirm=3)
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
    assert data.shape == (2 * 2 * 2, 2 + 5) and (tmp_path / f"{stem.name}.png").exists()
    assert rc == (0 if data[:, -1].all() else 1)
    assert main(["certify", "pantograph", "--hand-mass", "0.5:0.1", "-o", str(tmp_path)]) == 2   # LO > HI
