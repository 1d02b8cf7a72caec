"""Issue 15, item 2: transparency kept with the device-derived gains, on every built-in task-space device.

Free motion (the ``free`` and ``impedance_free`` scenarios: 1 Hz sine push against a compliant hand, default
sensing), the perceived mass fitted from the separately integrated plant's motion and the measured hand force:
within 15 % of m_tool = 0.35 kg (admittance) and of (A C)^-1 = 0.25 kg (impedance), for the lightest and the
heaviest declared hand, and the run neither faults nor saturates.
"""

import numpy as np
import pytest

from hapticgen.sim import experiments as ex
from hapticgen.sim.simulate import Hand

TARGET = {"free": 0.35, "impedance_free": 0.25}
#: The lumped model cannot represent the planar2r's coupled task-space inertia (0.25 to 4.5 kg over its
#: workspace): the admittance controller renders 0.42 kg, and ``generate`` refuses that model (its certificate).
REFUSED = pytest.mark.xfail(strict=True, reason="planar2r lumped admittance renders about 0.42 kg; refused by "
                            "generate's certificate")
CASES = [(sc, d, m) for sc in TARGET for d in ("pantograph", "planar2r", "phantom3", "hapkit")
         for m in ("full", "lumped")]


@pytest.mark.parametrize("scenario, device, model",
                         [pytest.param(*c, marks=REFUSED) if c == ("free", "planar2r", "lumped") else c for c in CASES])
def test_perceived_mass_within_15_percent_for_light_and_heavy_hands(simulator, device, model, scenario):
    s, _ = simulator(device, ex.SCENARIOS[scenario].controller, model)
    nx = s.ctx["nx"]
    for mh in (0.05, 0.5):
        _, m = ex.run(scenario, s, hand=Hand((mh,) * nx, (2.0,) * nx, (100.0,) * nx))
        assert m["stable"] and m["saturated_fraction"] == 0.0, (mh, m)
        assert abs(m["perceived_mass"] - TARGET[scenario]) < 0.15 * TARGET[scenario], (mh, m["perceived_mass"])


@pytest.mark.parametrize("device", ["pantograph", "planar2r", "phantom3", "hapkit"])
def test_impedance_gains_keep_the_f_h_loop_damped_and_its_lag_small(device, derived):
    """The impedance VE's K_d and Gamma_f (control/gains.py) against the task-space mass bounds computed here
    from M_x = J^-T M J^-1 of the joint-space model: the f_h* loop's damping ratio with the heaviest direction
    and hand at least 0.15, its frequency with the lightest at most 200 rad/s, K_d between 10 and 40, and the
    mass the tracking lag costs at 1 Hz, (b_v^2 + w^2 m_v^2) / (Gamma_f - M w^2), at most 10 % of m_v unless one
    of the bounds holds with equality."""
    import hapticgen
    from hapticgen.control.options import params_fields
    from hapticgen.model.workspace import workspace_samples

    dyn = derived(device)
    par = hapticgen.parameterize(dyn)
    f = dyn.joint.numeric()
    ev = []
    for q in workspace_samples(dyn, f, np.random.default_rng(1), 200):
        Ji = np.linalg.inv(f.J(q))
        ev.append(np.linalg.eigvalsh(Ji.T @ f.M(q) @ Ji)[[0, -1]])
    m1, m2 = np.min(ev, axis=0)[0], np.max(ev, axis=0)[1]
    fields = {fd.name: fd.default for fd in params_fields(dyn, par, "impedance")}
    lo, hi = dyn.device.hand_mass_range(dyn.n)
    mv, bv, w = 1.0 / (fields["A"] * fields["C"]), fields["beta"] / fields["A"], 2 * np.pi
    for k, kind in enumerate(par.base_kinds):
        if kind != "exogenous":
            continue
        a = par.columns[par.base[k]].axis
        g, kd = fields["Gamma"][k], fields["Kd"][a]
        zeta = kd / (2 * np.sqrt(g * (m2 + hi[a])))
        rate = np.sqrt(g / (m1 + lo[a]))
        loss = (bv ** 2 + (w * mv) ** 2) / (g - (m2 + hi[a]) * w * w)
        assert 10.0 <= kd <= 40.0 * (1 + 1e-4)
        assert zeta >= 0.15 * (1 - 1e-3) and rate <= 200.0 * (1 + 1e-5)
        assert loss <= 0.1 * mv * (1 + 1e-3) or rate == pytest.approx(200.0, rel=1e-4) \
            or kd == pytest.approx(40.0, rel=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", list(TARGET))
@pytest.mark.parametrize("device", ["delta3", "phantom_premium"])
def test_the_spatial_built_ins_keep_it_too(simulator, device, scenario):
    """The delta (motors other than its coordinates) and the PHANToM Premium-type arm (capstan drives, encoders
    on the motors), full model: the same 15 % with the lightest and the heaviest hand."""
    s, _ = simulator(device, ex.SCENARIOS[scenario].controller, "full")
    nx = s.ctx["nx"]
    for mh in (0.05, 0.5):
        _, m = ex.run(scenario, s, hand=Hand((mh,) * nx, (2.0,) * nx, (100.0,) * nx))
        assert m["stable"] and m["saturated_fraction"] == 0.0, (mh, m)
        assert abs(m["perceived_mass"] - TARGET[scenario]) < 0.15 * TARGET[scenario], (mh, m["perceived_mass"])


@pytest.mark.slow
def test_joint_side_encoders_cost_the_phantom_premiums_impedance_ve_its_mass(simulator):
    """The fifth session's finding kept visible: with its encoders on the joints (20 000 counts per joint turn:
    one count of q1 moves the tip 0.08 mm) the impedance VE renders about 0.205 kg for 0.25 (18 % light); on
    the motors, as on the device (13.3x and 11.2x finer), within 15 %."""
    from hapticgen.sim.simulate import Sensors

    s, _ = simulator("phantom_premium", "impedance", "full")
    hand = Hand((0.1,) * 3, (2.0,) * 3, (100.0,) * 3)
    _, joint = ex.run("impedance_free", s, hand=hand, sensors=Sensors(motor_encoders=False))
    _, motor = ex.run("impedance_free", s, hand=hand)
    assert joint["perceived_mass"] < 0.85 * 0.25 < motor["perceived_mass"] < 1.15 * 0.25, \
        (joint["perceived_mass"], motor["perceived_mass"])
