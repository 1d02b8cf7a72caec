"""Encoders on the motors (``Sensors.motor_encoders``, default): where a drive declares a ratio ``N`` (or a
transmission couples the joints), the simulator's encoder turns with the motor, so the joint reads
``E^-1 round(E q)``: ``N`` times the counts of a joint encoder.  The PHANToM's and the PUMA's encoders are on
their motors (Cavusoglu et al. 2002; Corke's toolbox), and with joint-side counts the PHANToM Premium's
impedance VE rendered 18 % light (the fifth session's finding, docs/simulation.md).

Checked: the encoder map from the device files (against the published ratios written out here), the quanta of
what the step read (the simulator's ``qm`` log) with and without it, and that a direct-drive device is
unaffected (the same run bit for bit)."""

from __future__ import annotations

import numpy as np
import pytest

from hapticgen.codegen.context import encoder_context
from hapticgen.device import load_device
from hapticgen.sim.simulate import Sensors

#: capstan ratios of the PHANToM Premium 1.5 (Cavusoglu, Feygin and Tendick 2002) as its file declares them
PHANTOM_RATIOS = (13.3, 11.2, 11.2)
#: gear ratios of the PUMA 560 (Corke's toolbox, the built-in's source)
PUMA_RATIOS = (-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686)


@pytest.mark.parametrize("device,ratios", [("phantom_premium", PHANTOM_RATIOS), ("puma560", PUMA_RATIOS)])
def test_the_encoders_turn_with_the_drives(device, ratios):
    enc = encoder_context(load_device(device))
    E = np.array([[float(v) for v in row] for row in enc["to_encoder"]])
    Einv = np.array([[float(v) for v in row] for row in enc["from_encoder"]])
    np.testing.assert_array_equal(E, np.diag(ratios))
    np.testing.assert_allclose(Einv @ E, np.eye(len(ratios)), atol=1e-15)


@pytest.mark.parametrize("device", ["pantograph", "planar2r", "delta3", "hapkit"])
def test_devices_without_drives_read_their_joints(device):
    assert encoder_context(load_device(device)) is None


def test_a_coupled_transmission_is_read_on_its_motors(tmp_path):
    from test_transmission import planar2r_with_transmission

    G = [[2, 1], [1, -1]]
    enc = encoder_context(load_device(str(planar2r_with_transmission(tmp_path, G))))
    E = np.array([[float(v) for v in row] for row in enc["to_encoder"]])
    np.testing.assert_allclose(E, np.array(G, dtype=float))
    np.testing.assert_allclose(np.array([[float(v) for v in r] for r in enc["from_encoder"]]) @ E, np.eye(2),
                               atol=1e-15)


def _quanta(qm: np.ndarray) -> list:
    """Per column, the smallest step between the distinct values read."""
    out = []
    for col in qm.T:
        d = np.diff(np.unique(col))
        out.append(float(d[d > 1e-12].min()))
    return out


@pytest.mark.slow
def test_the_step_reads_motor_counts(simulator):
    """A push of the PHANToM Premium's tool in free motion: with the encoders on the motors every joint reads in
    steps of 2 pi / (20 000 N), and the steps are multiples of it; on the joints, 2 pi / 20 000."""
    from hapticgen.sim import experiments as ex

    sim, _ = simulator("phantom_premium", "admittance", "full")
    quantum = 2 * np.pi / 20000
    for motor, want in ((True, [quantum / n for n in PHANTOM_RATIOS]), (False, [quantum] * 3)):
        r = ex.scenario_run(sim, ex.SCENARIOS["free"], {}, None, Sensors(motor_encoders=motor), 1.0)
        got = _quanta(r.qm)
        assert got == pytest.approx(want, rel=1e-6), (motor, got)
        for i, q in enumerate(want):
            steps = np.diff(np.unique(r.qm[:, i])) / q
            assert np.max(np.abs(steps - np.round(steps))) < 1e-6
        assert np.max(np.abs(r.qm - r.q)) <= max(want) / 2 * (1 + 1e-9)


@pytest.mark.slow
def test_a_direct_drive_device_is_unaffected(simulator):
    from hapticgen.sim import experiments as ex

    sim, _ = simulator("pantograph", "admittance", "full")
    a = ex.scenario_run(sim, ex.SCENARIOS["free"], {}, None, Sensors(motor_encoders=True), 0.5)
    b = ex.scenario_run(sim, ex.SCENARIOS["free"], {}, None, Sensors(motor_encoders=False), 0.5)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.qm, b.qm)


def test_simulate_takes_the_encoders_to_the_joints_on_request():
    from hapticgen.cli import build_parser

    p = build_parser()
    assert not p.parse_args(["simulate", "free"]).joint_encoders
    assert p.parse_args(["simulate", "free", "--joint-encoders"]).joint_encoders
