"""Discrete-time analysis: the linearized sampled loop against exact references.

* 1-DOF mass-damper with the coupler: the stability boundary of hapticgen's linearization (of the
  generated C controller and plant, ZOH, velocity estimate) against the exact discrete-time
  characteristic polynomial (ZOH of 1/(m s^2 + b s), H(z) = K + B (z - 1)/(T z)) judged by the
  Jury test, and Colgate's passivity condition b > K T / 2 + |B| inside the stable region;
* the pantograph: linear prediction of the largest stable stiffness against the nonlinear
  simulation's bisection.
"""

import ctypes

import numpy as np
import pytest

from hapticgen import pipeline
from hapticgen.sim import analysis as an
from hapticgen.sim import experiments as ex
from hapticgen.sim.simulate import Hand, Sensors, Simulator

MASS, B_PHYS, T = 0.5, 2.0, 1.0 / 2048.0
SLIDER = f"""
name: slider
description: 1-DOF prismatic mass-damper (analysis test)
gravity: [0, 0, -9.81]
links:
  - {{name: base}}
  - {{name: cart, mass: {MASS}, com: [0, 0, 0], inertia: [0.001, 0, 0, 0.001, 0, 0.001]}}
joints:
  - {{name: d1, type: prismatic, parent: base, child: cart, axis: [1, 0, 0], damping: {B_PHYS}}}
task: {{link: cart, point: [0, 0, 0], axes: [x]}}
workspace: {{x: [-0.05, 0.05]}}
hand: {{mass: [0.0], damping: [0.0], stiffness: [0.0]}}
"""
NO_HAND = Hand((0.0,), (0.0,), (0.0,))
BACKWARD_DIFFERENCE = Sensors(counts_per_rev=0, velocity_bandwidth=1e9, delay=0)   # g = 1: (q_k - q_k-1) / T
UNSATURATED = {"tau_max": (ctypes.c_double * 1)(1000.0)}   # the 5 N push must not meet the 5 N default limit


def jury_stable(a) -> bool:
    """Jury's stability test of the real polynomial a[0] z^n + ... + a[n] (all roots in |z| < 1)."""
    a = np.asarray(a, dtype=float)
    if a[0] < 0:
        a = -a
    n = len(a) - 1
    p1 = np.polyval(a, 1.0)
    pm1 = np.polyval(a, -1.0)
    if not (p1 > 0 and (-1) ** n * pm1 > 0 and abs(a[-1]) < a[0]):
        return False
    row = a[::-1].copy()           # a_n ... a_0, reduced until two coefficients are left
    while len(row) > 3:
        b = np.array([row[0] * row[k] - row[-1] * row[-1 - k] for k in range(len(row) - 1)])
        if not abs(b[0]) > abs(b[-1]):
            return False
        row = b
    return True


def exact_char_poly(K, B, m=MASS, b=B_PHYS, T=T):
    """1 + H(z) G(z) = 0 with G(z) the ZOH equivalent of 1/(m s^2 + b s) and H(z) = K + B (z - 1)/(T z)."""
    a = b / m
    e = np.exp(-a * T)
    n1, n0 = (a * T - 1 + e) / (m * a * a), (1 - e - a * T * e) / (m * a * a)
    den = np.polymul([1.0, -1.0], [1.0, -e])                        # (z - 1)(z - e)
    # T z den + (K T z + B (z - 1)) (n1 z + n0)
    return np.polyadd(np.polymul([T, 0.0], den), np.polymul([K * T + B, -B], [n1, n0]))


def exact_k_max(B, hi=1e7):
    lo = 1.0
    assert jury_stable(exact_char_poly(lo, B))
    for _ in range(60):
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if jury_stable(exact_char_poly(mid, B)) else (lo, mid)
    return lo


@pytest.fixture(scope="module")
def slider_coupler(tmp_path_factory):
    path = tmp_path_factory.mktemp("dev") / "slider.yaml"
    path.write_text(SLIDER)
    files, ctx, _ = pipeline.generate(str(path), controller="coupler")
    return Simulator(files, ctx)


def test_jury_agrees_with_roots():
    rng = np.random.default_rng(3)
    for _ in range(300):
        p = np.concatenate([[1.0], rng.uniform(-1.5, 1.5, size=3)])
        assert jury_stable(p) == bool(np.all(np.abs(np.roots(p)) < 1.0))


@pytest.mark.parametrize("B", [0.0, 0.5, 1.5])
def test_coupler_boundary_matches_the_exact_characteristic_polynomial(slider_coupler, B):
    """Within 2 % of the exact discrete-time boundary (measured: well under 1 %)."""
    k_exact = exact_k_max(B)
    k_lin = an.largest_stable_stiffness(slider_coupler, B, k_lo=100.0, k_hi=1e6, iterations=16,
                                        scenario="coupler", hand=NO_HAND, sensors=BACKWARD_DIFFERENCE,
                                        overrides=UNSATURATED)
    assert abs(k_lin - k_exact) < 0.02 * k_exact, (k_lin, k_exact)


def test_colgate_passive_region_is_found_stable(slider_coupler):
    """Every (K, B) with b > K T / 2 + |B| is stable in the linearized loop."""
    Bs = np.linspace(0.0, 0.9 * B_PHYS, 6)
    for B in Bs:
        k_passive = 2.0 * (B_PHYS - B) / T
        ks = np.linspace(0.05, 0.99, 8) * k_passive
        rho, _ = an.zwidth_map(slider_coupler, ks, [B], scenario="coupler", b0=B, hand=NO_HAND,
                               sensors=BACKWARD_DIFFERENCE, overrides=UNSATURATED)
        assert np.all(rho < 1.0), (B, rho)


def test_linear_model_against_the_simulation_for_the_coupler():
    """Pantograph coupler, default setup: the linear bisection agrees with the nonlinear one within
    20 % at b = 10 and 40 N s/m (quantization, absent from the linear model, costs the nonlinear
    loop about 10 % at 40 N s/m), and within 5 % without encoder quantization."""
    sim = ex.simulator("pantograph", "coupler")
    for b in (10.0, 40.0):
        kl = an.largest_stable_stiffness(sim, b, scenario="coupler", iterations=8)
        kn = ex.largest_stable_stiffness(sim, b, iterations=8)
        assert abs(kl - kn) < 0.2 * kn, (b, kl, kn)
    smooth = Sensors(counts_per_rev=0)
    kl = an.largest_stable_stiffness(sim, 40.0, scenario="coupler", iterations=8, sensors=smooth)
    kn = ex.largest_stable_stiffness(sim, 40.0, iterations=8, sensors=smooth)
    assert abs(kl - kn) < 0.05 * kn, (kl, kn)


def test_min_tool_mass_bound_predicts_the_simulation():
    """The bound the paper leaves open, admittance, 2048 Hz, the default 0.1 kg hand, the plain VE of
    eq. (12) (hand_comp = 0): the linearized free-motion loop's smallest stable m_tool (about the hand's
    mass: the sensor feeds the hand's inertial force back to the VE) separates stable from buzzing
    nonlinear runs within 10 %."""
    sim = ex.simulator("pantograph", "admittance", "lumped")
    c = sim.controller
    c.default_params()
    off = {"hand_comp": type(c.params.hand_comp)(0.0, 0.0)}
    m0 = an.min_stable_tool_mass(sim, overrides=off)
    assert 0.08 < m0 < 0.13
    for factor, expect in ((0.9, False), (1.1, True)):
        for sens in (Sensors(counts_per_rev=0, exact_velocity=True, delay=0), Sensors()):
            _, m = ex.run("free", sim, overrides={**off, "m_tool": factor * m0}, sensors=sens)
            assert m["stable"] == expect, (factor, sens, m)
    # without a hand mass the bound is the sampled-data one and grows with T
    light = Hand((0.0, 0.0), (2.0, 2.0), (100.0, 100.0))
    m_fast, m_slow = (an.min_stable_tool_mass(sim, T=T, hand=light, overrides=off) for T in (1 / 2048, 1 / 1024))
    assert m_fast < m_slow < 0.02


def test_hand_inertia_compensation_lifts_the_hand_mass_bound():
    """With the default compensation (m_c = 0.275 kg) the sampled loop through the hand has the gain
    (M_H - m_c) / (m_tool + m_c): the linear model finds no hand-set bound on m_tool down to its search
    limit, and the nonlinear simulation (default sensing) renders a 0.05 kg tool stably with hands of
    0.1 to 0.5 kg, perceived within 15 %; the plain VE buzzes there."""
    sim = ex.simulator("pantograph", "admittance", "lumped")
    assert an.min_stable_tool_mass(sim, m_lo=0.005) == 0.005
    c = sim.controller
    c.default_params()
    off = {"hand_comp": type(c.params.hand_comp)(0.0, 0.0)}
    for mh in (0.1, 0.3, 0.5):
        h = Hand((mh, mh), (2.0, 2.0), (100.0, 100.0))
        _, m = ex.run("free", sim, overrides={"m_tool": 0.05}, hand=h)
        assert m["stable"] and abs(m["perceived_mass"] - 0.05) < 0.15 * 0.05, (mh, m)
        _, m = ex.run("free", sim, overrides={**off, "m_tool": 0.05}, hand=h)
        assert not m["stable"], mh


def test_rendered_impedance_of_the_admittance_tool_and_passivity():
    """Free motion, admittance, ideal sensing in the loop: at low frequency the hand feels the tool,
    |Z| ~ m_tool w (within 10 % at 0.5-2 Hz), and the rendered one-port is passive there."""
    sim = ex.simulator("pantograph", "admittance", "lumped")
    L = an.linearize(sim, an._rest_scenario("admittance"), sensors=Sensors(counts_per_rev=0, exact_velocity=True,
                                                                         delay=0))
    f = np.array([0.5, 1.0, 2.0])
    Z = an.rendered_impedance(L, f)
    m = np.abs(Z) / (2 * np.pi * f)
    assert np.all(np.abs(m - 0.35) < 0.1 * 0.35), m
    ss = L.ss()
    assert ss.dt == L.dt and ss.nstates == L.A.shape[0]


def test_zwidth_cli(tmp_path):
    from hapticgen.cli import main

    assert main(["zwidth", "pantograph", "--n", "4", "-o", str(tmp_path)]) == 0
    data = np.loadtxt(tmp_path / "zwidth_pantograph_coupler.csv", delimiter=",", skiprows=1)
    assert data.shape == (16, 4) and (tmp_path / "zwidth_pantograph_coupler.png").exists()
    # stiff and undamped is unstable, soft and damped is stable
    soft = data[(data[:, 0] == data[:, 0].min()) & (data[:, 1] == data[:, 1].max())]
    stiff = data[(data[:, 0] == data[:, 0].max()) & (data[:, 1] == 0.0)]
    assert soft[0, 3] == 1.0 and stiff[0, 3] == 0.0
