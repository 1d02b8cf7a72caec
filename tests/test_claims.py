"""The paper's claims (SPEC sections 3 and 6), examined quantitatively in the default pantograph setup:
20 000 counts/rev encoders, velocity by backward difference and a 100 Hz low-pass, a one-sample
computation delay, a 0.1 kg hand (2 N s/m) behind the force sensor, 2048 Hz, Table 1's gains.

Each test states the condition under which a claim holds and, where it fails, asserts the failure
too, so that the documented boundary (docs/simulation.md) cannot drift silently.  Stability is
``hapticgen.sim.experiments.metrics``' criterion (no fault, < 1 % saturation, no sustained oscillation).
"""

import numpy as np
import pytest

from hapticgen.control.gains import paper_overrides
from hapticgen.sim import experiments as ex
from hapticgen.sim.simulate import Hand, PlantEffects, Sensors

IDEAL = Sensors(counts_per_rev=0, exact_velocity=True, delay=0)


@pytest.fixture
def sim(simulator):
    """sim(controller, model) -> the pantograph's Simulator (compiled once per session)."""
    return lambda controller="admittance", model="full": simulator("pantograph", controller, model)[0]


def hand(mass):
    return Hand((mass, mass), (2.0, 2.0), (0.0, 0.0))


# ------------------------------------------------------------------------------------------------
# the conventional coupler (Fig. 5 right): which plant effect limits it


def test_coupler_stiffness_limits_and_the_effect_that_decides_them(sim):
    """Rigid plant: the coupler is stable far beyond the paper's 4000 N/m at 40 N s/m, limited by the
    computation delay and the velocity estimate together (each alone allows more); virtual damping
    raises the limit.  The paper's instability at 4000 N/m, 40 N s/m appears with 6-7 ms of
    first-order amplifier lag (5 ms still renders it)."""
    c = sim("coupler")
    k = {b: ex.largest_stable_stiffness(c, b, iterations=8) for b in (0.0, 10.0, 40.0)}
    assert k[0.0] < k[10.0] < k[40.0]
    assert k[40.0] > 4 * 4000.0
    k_ideal = ex.largest_stable_stiffness(c, 40.0, iterations=8, sensors=IDEAL)
    k_delay = ex.largest_stable_stiffness(c, 40.0, iterations=8,
                                          sensors=Sensors(counts_per_rev=0, exact_velocity=True, delay=1))
    k_noise = ex.largest_stable_stiffness(c, 40.0, iterations=8, sensors=Sensors(delay=0))
    assert k_ideal > 2 * max(k_delay, k_noise) and min(k_delay, k_noise) > 1.3 * k[40.0]
    k5 = ex.largest_stable_stiffness(c, 40.0, iterations=8, effects=PlantEffects(amplifier_tau=5e-3))
    k7 = ex.largest_stable_stiffness(c, 40.0, iterations=8, effects=PlantEffects(amplifier_tau=7e-3))
    assert k7 < 4000.0 < k5 < 2 * 4000.0


# ------------------------------------------------------------------------------------------------
# the adaptive admittance controller at stiff walls (case 1)


def plain(s):
    """Overrides that restore the paper's loop: the plain admittance VE of eq. (12) (no hand-inertia
    compensation), Table 1's K_d, Lambda and f_h* gain, adaptation in contact as eq. (19)."""
    c = s.controller
    c.default_params()
    return paper_overrides(s.ctx["theta_kinds"], list(c.params.Gamma), s.ctx["nx"])


@pytest.mark.parametrize("model, stable_hands, unstable_hand", [("lumped", (0.0, 0.1, 0.25), 0.35),
                                                                 ("full", (0.0, 0.1), 0.2)])
@pytest.mark.parametrize("k_wall", [10000.0, 16000.0])
def test_plain_admittance_renders_stiff_walls_only_for_light_hands(sim, model, stable_hands, unstable_hand, k_wall):
    """The plain VE of eq. (12) (hand_comp = 0, the controller before the compensation): stable, steady
    penetration under 1 mm (5 N / k plus tracking), for hand masses up to 0.25 kg (lumped,
    M_H / m_tool = 0.71) or 0.1 kg (full model, 0.29), with up to 4 samples of delay; the limits are
    asserted too, so that the old failure stays visible: a hand as heavy as the tool (lumped) or 0.2 kg
    (full), or 6 samples of delay, make the contact buzz."""
    s = sim("admittance", model)
    off = plain(s)
    for mh in stable_hands:
        _, m = ex.run("wall", s, overrides={**off, "k_wall": k_wall}, hand=hand(mh))
        assert m["stable"] and m["faults"] == 0, (mh, m)
        assert 0.0 < m["penetration_steady"] < 1e-3
        assert abs(m["penetration_steady"] - 5.0 / k_wall) < 0.2 * 5.0 / k_wall
    _, m = ex.run("wall", s, overrides={**off, "k_wall": k_wall}, hand=hand(unstable_hand))
    assert not m["stable"]
    if model == "full":   # the regression case: a 0.3 kg hand buzzes with the paper's loop
        assert not ex.run("wall", s, overrides={**off, "k_wall": k_wall}, hand=hand(0.3))[1]["stable"]
    if k_wall == 10000.0:   # and the delay beyond which it fails: 4 samples hold, 6 do not
        _, m = ex.run("wall", s, overrides=off, hand=hand(0.1), sensors=Sensors(delay=4))
        assert m["stable"]
        _, m = ex.run("wall", s, overrides=off, hand=hand(0.1), sensors=Sensors(delay=6))
        assert not m["stable"]


@pytest.mark.parametrize("model", ["lumped", "full"])
@pytest.mark.parametrize("k_wall", [10000.0, 16000.0])
def test_hand_inertia_compensation_holds_stiff_walls_for_heavier_hands(sim, model, k_wall):
    """With the generated defaults (the mass-bound gains of control/gains.py and the hand-inertia
    compensation at the top of the default 0.05-0.5 kg range), hands of 0.05 to 0.5 kg hold both walls:
    stable, no saturation, steady penetration within 10 % of 5 N / k, theta_hat inside its bounds (the
    projection guarantees it; checked).  The 0.2 to 0.5 kg hands that buzz with the paper's loop (above)
    do not."""
    s = sim("admittance", model)
    c = s.controller
    for mh in (0.05, 0.1, 0.2, 0.3, 0.5):
        res, m = ex.run("wall", s, overrides={"k_wall": k_wall}, hand=hand(mh))
        assert m["stable"] and m["faults"] == 0 and m["saturated_fraction"] == 0.0, (mh, m)
        assert abs(m["penetration_steady"] - 5.0 / k_wall) < 0.1 * 5.0 / k_wall, (mh, m)
        lo, hi = c.get(c.params, "theta_min"), c.get(c.params, "theta_max")
        assert np.all(res.theta_hat >= lo) and np.all(res.theta_hat <= hi)


def test_adaptive_admittance_against_the_coupler_under_one_plant_effect_each(sim):
    """Where one implementation effect limits the coupler (3 samples of delay, 2 ms amplifier lag,
    5000 counts/rev), the adaptive admittance controller still renders 16 000 N/m.  The amplifier lag
    that makes the coupler unstable at 4000 N/m (7 ms) leaves the adaptive controller stable at
    4000 and 16 000 N/m with the device-derived gains (control/gains.py; with Table 1's it buzzed at
    4000), so the paper's pair of observations appears in one simulated plant; 12 ms destabilize
    4000 N/m too (10 ms did before the adaptation step dropped in contact, adapt_contact = 0.1; with 1 they
    still do)."""
    cases = [(Sensors(delay=3), PlantEffects()), (Sensors(), PlantEffects(amplifier_tau=2e-3)),
             (Sensors(counts_per_rev=5000), PlantEffects())]
    for sens, eff in cases:
        kc = ex.largest_stable_stiffness(sim("coupler"), 40.0, iterations=7, sensors=sens, effects=eff)
        _, m = ex.run("wall", sim("admittance", "lumped"), overrides={"k_wall": 16000.0}, sensors=sens, effects=eff)
        assert kc < 16000.0 and m["stable"], (sens, eff, kc, m)
    lag = PlantEffects(amplifier_tau=7e-3)
    assert ex.largest_stable_stiffness(sim("coupler"), 40.0, iterations=7, effects=lag) < 4000.0
    s = sim("admittance", "lumped")
    assert ex.run("wall", s, overrides={"k_wall": 4000.0}, effects=lag)[1]["stable"]
    assert not ex.run("wall", s, overrides={"k_wall": 4000.0}, effects=PlantEffects(amplifier_tau=12e-3))[1]["stable"]
    assert not ex.run("wall", s, overrides={"k_wall": 4000.0, "adapt_contact": 1.0},
                      effects=PlantEffects(amplifier_tau=10e-3))[1]["stable"]
    assert ex.run("wall", s, overrides={"k_wall": 16000.0}, effects=lag)[1]["stable"]
    _, m = ex.run("wall", s, overrides={**plain(s), "k_wall": 4000.0}, effects=lag)
    assert not m["stable"]


# ------------------------------------------------------------------------------------------------
# case 2: the constraint-based wall


def _walls(sim, push, gap):
    s = sim("admittance", "lumped")
    s.controller.default_params()
    start = s.controller.params.wall_offset - 0.02      # the scenarios start 0.02 m from the wall
    out = {}
    for name in ("wall", "constraint", "double_mass"):
        base = ex.SCENARIOS[name]
        sc = ex.Scenario(name, "admittance", "", 4.0, "push", push, {**base.params, "wall_offset": start + gap})
        res, m = ex.run(sc, s)
        xen = res.xe[:, 0] - (start + gap)
        out[name] = (m, res.xd[int(np.argmax(xen > 0)), 0])
    return out


def test_constraint_wall_penetrates_least_when_reached_slowly(sim):
    """From 2 mm away (contact at about 0.07-0.09 m/s) the constraint wall penetrates least of all
    walls at the same push, and its penetration hardly grows with the push (rigid), where the
    spring-damper wall's is push / k."""
    w5, w10 = _walls(sim, 5.0, 2e-3), _walls(sim, 10.0, 2e-3)
    for w, push in ((w5, 5.0), (w10, 10.0)):
        pen = {k: v[0]["penetration_steady"] for k, v in w.items()}
        assert pen["constraint"] < pen["wall"] < pen["double_mass"], pen
        assert w["constraint"][0]["stable"] and w["wall"][0]["stable"]
        assert abs(pen["wall"] - push / 10000.0) < 0.1 * push / 10000.0
    assert w10["constraint"][0]["penetration_steady"] < 1.6 * w5["constraint"][0]["penetration_steady"]


def test_constraint_wall_penetration_at_speed_is_the_stopping_distance(sim):
    """The tool stops over N = stop_samples samples: it penetrates about v N T / 2 (0.7 mm at the
    0.3 m/s of the default 20 mm run-up, more than the spring-damper wall's 0.5 mm), so the claim of
    least penetration holds for approach speeds below about 2 f / (k N T) = 0.2 m/s at 5 N."""
    w = _walls(sim, 5.0, 0.02)
    m, v = w["constraint"]
    c = sim("admittance", "lumped").controller
    c.default_params()
    stop = v * c.params.stop_samples * c.params.T / 2
    assert v > 0.2 and abs(m["penetration_steady"] - stop) < 0.15 * stop
    assert m["penetration_steady"] > w["wall"][0]["penetration_steady"]


# ------------------------------------------------------------------------------------------------
# free motion: the perceived tool


@pytest.mark.parametrize("model", ["full", "lumped"])
def test_free_motion_perceived_mass_admittance_and_impedance(sim, model):
    """Default sensing and hand: admittance renders m_tool = 0.35 kg, the impedance-type VE
    (AC)^-1 = 0.25 kg and damping A^-1 beta = 5 N s/m, each within 15 %."""
    _, m = ex.run("free", sim("admittance", model))
    assert m["stable"] and abs(m["perceived_mass"] - 0.35) < 0.15 * 0.35
    _, m = ex.run("impedance_free", sim("impedance", model))
    assert m["stable"] and abs(m["perceived_mass"] - 0.25) < 0.15 * 0.25
    assert abs(m["perceived_damping"] - 5.0) < 0.15 * 5.0


def test_literal_eq13_loses_mass_to_the_f_h_adaptation_lag_and_the_velocity_estimate(sim):
    """Eq. (13) with the device's velocity fed back (imp_velocity = 0): the tracking error s enters
    the VE through (1 - beta) xd_bar, amplified by (1 - beta) / beta at low frequency.  Ideal sensing:
    s comes from f_h* lagging the sine push, about b_VE / (A Gamma_f) kg of mass lost, so the mass
    approaches the internal model's as Gamma_f grows; default sensing: the estimate's lag tau_v
    removes (1 - beta) tau_v / A more, and the rendered mass turns negative."""
    s = sim("impedance", "lumped")
    c = s.controller
    c.default_params()
    gamma = c.get(c.params, "Gamma")
    fh = [k == "exogenous" for k in s.ctx["theta_kinds"]]
    masses = []
    for gf in (4000.0, 16000.0, 64000.0):
        g = np.where(fh, gf, gamma)
        _, m = ex.run("impedance_free", s, sensors=IDEAL,
                      overrides={"imp_velocity": 0, "Gamma": (type(c.params.Gamma))(*g)})
        masses.append(m["perceived_mass"])
    # the internal model (imp_velocity = 1) with Table 1's f_h* gain, where the claim was measured (its
    # rendered mass moves with Gamma_f too: 0.250 kg at the generated default, 0.267 at 4000)
    g = np.where(fh, 4000.0, gamma)
    _, ref = ex.run("impedance_free", s, sensors=IDEAL, overrides={"Gamma": (type(c.params.Gamma))(*g)})
    assert masses[0] < masses[1] < masses[2] and abs(masses[2] - ref["perceived_mass"]) < 0.05 * 0.25
    assert masses[0] < 0.6 * ref["perceived_mass"]
    _, m = ex.run("impedance_free", s, overrides={"imp_velocity": 0})
    assert m["perceived_mass"] < 0.0


# ------------------------------------------------------------------------------------------------
# adaptation: drift, perturbed plants


def _bounds_and_drift(res, c):
    lo, hi = c.get(c.params, "theta_min"), c.get(c.params, "theta_max")
    at = ex.at_bounds(res.theta_hat, lo, hi)
    late = res.t >= 5.0
    i10 = int(np.searchsorted(res.t, 10.0))
    drift = np.abs(res.theta_hat[-1] - res.theta_hat[i10]) / (hi - lo) / (res.t[-1] - res.t[i10]) * 60.0
    return at[late].mean(axis=0), drift


def test_sixty_seconds_of_push_and_slide_plain_projection_drifts_the_default_does_not(sim):
    """Lumped model (the paper's), 60 s on the constraint wall with quantized encoders: with plain
    projection (no dead zone, no leak, eq. 19's step in contact too) the masses sit on their upper bounds
    most of the time (velocity noise biases their gradient by Gamma Lambda E[n^2]) and the dampings drift
    upward; with the defaults no parameter touches a bound after the first 5 s and nothing drifts."""
    s = sim("admittance", "lumped")
    c = s.controller
    kinds = s.ctx["theta_kinds"]
    mass = np.array([k == "lumped_mass" for k in kinds])
    damp = np.array([k == "lumped_damping" for k in kinds])
    res, m = ex.run("sliding", s, overrides={"adapt_deadzone": 0.0, "adapt_sigma": 0.0, "adapt_contact": 1.0},
                    duration=60.0)
    frac, drift = _bounds_and_drift(res, c)
    assert m["stable"] and frac[mass].max() > 0.5 and drift[damp].max() > 0.05
    res, m = ex.run("sliding", s, duration=60.0)
    frac, drift = _bounds_and_drift(res, c)
    assert m["stable"] and frac.max() == 0.0 and drift.max() < 0.02


@pytest.mark.parametrize("factor", [0.8, 1.2])
def test_full_model_tracks_the_tool_with_plant_masses_twenty_percent_off(sim, factor):
    """Every inertial parameter of the plant scaled by 0.8 or 1.2 (the controller keeps the nominal
    theta0): at the wall and sliding along the constraint wall the device follows the tool (largest
    |x - x_e| after the run-up under 2 mm, at impact; under 0.2 mm over the last second) and theta_hat
    stays inside its bounds."""
    s = sim("admittance", "full")
    c = s.controller
    names = s.ctx["plant_theta_names_flat"]
    inertial = np.array([n.split("_")[0] in ("m", "MX", "MY", "MZ", "XX", "YY", "ZZ", "XY", "XZ", "YZ")
                         for n in names])
    theta = np.where(inertial, factor * s.nominal_theta, s.nominal_theta)
    for scenario in ("wall", "sliding"):
        res, m = ex.run(scenario, s, plant_theta=theta)
        lo, hi = c.get(c.params, "theta_min"), c.get(c.params, "theta_max")
        last = res.t >= res.t[-1] - 1.0
        assert m["stable"] and m["tracking_error"] < 2e-3
        assert np.max(np.linalg.norm((res.x - res.xe)[last], axis=1)) < 2e-4
        assert np.all((res.theta_hat >= lo) & (res.theta_hat <= hi))
