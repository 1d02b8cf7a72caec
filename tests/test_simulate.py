"""The closed-loop simulator: its plant against an independent integration of the symbolic model."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hapticgen.model.spaces import JointNumeric
from hapticgen.sim.simulate import Hand, Sensors


def _zero_torque(sim):
    """Controller with theta_hat pinned at 0 and K_d = 0: tau = 0 (the plant runs open loop)."""
    c = sim.controller
    for j in range(sim.ctx["np"]):
        c.params.theta_min[j] = c.params.theta_max[j] = c.params.theta0[j] = 0.0
    for a in range(sim.ctx["nx"]):
        c.params.Kd[a] = 0.0
    c.params.ve_mode = 0
    c.init()


@pytest.mark.parametrize("device", ["pantograph", "planar2r"])
def test_plant_with_hand_matches_an_independent_integration(simulator, device):
    """Open loop (tau = 0), perturbed plant parameters, hand mass/damping/stiffness and a varying f*:
    the C driver's RK4 against scipy's RK45 (rtol 1e-10) on the numeric symbolic model."""
    sim, par = simulator(device)
    dyn = par.dyn
    _zero_torque(sim)
    names = list(dyn.theta)
    theta = np.array([dyn.theta_nominal[s] * (1.2 if not s.name.startswith("fv_") else 1.0) +
                      (0.2 if s.name.startswith("fv_") else 0.0) for s in names])
    f = JointNumeric(dyn, dict(zip(names, theta)))
    hand = Hand(mass=(0.3, 0.2), damping=(3.0, 1.0), stiffness=(50.0, 20.0))
    T, n = 1.0 / 2048.0, 400
    tt = np.arange(n) * T
    fstar = np.stack([0.8 * np.sin(20 * tt), 0.5 * np.cos(13 * tt)], axis=1)
    q0 = np.array(sim.ctx["start"])
    res = sim.run(fstar, q0, plant_theta=theta, hand=hand, sensors=Sensors(counts_per_rev=0, delay=0), substeps=4)
    assert not res.rc.any() and not np.abs(res.tau).max() > 0
    x0 = f.x(q0)
    M_H, B_H, K_H = (np.diag(v) for v in (hand.mass, hand.damping, hand.stiffness))

    def rhs(_, y, fs):
        q, qd = y[:2], y[2:]
        J = f.J(q)
        fk = fs - M_H @ (f.Jdot(q, qd) @ qd) - B_H @ (J @ qd) - K_H @ (f.x(q) - x0)
        A = f.M(q) + J.T @ M_H @ J
        rhs_ = -f.C(q, qd) @ qd - f.F(q) @ qd - f.G(q) + J.T @ fk
        return np.concatenate([qd, np.linalg.solve(A, rhs_)])

    y = np.concatenate([q0, np.zeros(2)])
    err = 0.0
    for k in range(n):
        err = max(err, np.max(np.abs(f.x(y[:2]) - res.x[k])))
        y = solve_ivp(rhs, (0, T), y, args=(fstar[k],), rtol=1e-10, atol=1e-12).y[:, -1]
    travel = np.max(np.abs(res.x - res.x[0]))
    assert travel > 1e-3            # the hand moved the device noticeably
    assert err < 1e-7 * max(travel, 1.0)


def test_simulation_is_deterministic_and_logs_every_signal(simulator):
    sim, par = simulator("pantograph")
    n = 2048
    fstar = np.zeros((n, 2))
    fstar[:, 0] = np.minimum(np.arange(n) / 1024.0, 1.0) * 2.0
    s = Sensors(force_noise=0.05, force_resolution=0.01)
    r1 = sim.run(fstar, sim.ctx["start"], sensors=s)
    sim.controller.init()
    r2 = sim.run(fstar, sim.ctx["start"], sensors=s)
    assert not r1.rc.any()
    for k in ("x", "xd", "xe", "fh", "tau", "f_ff", "f_fb", "theta_hat"):
        assert np.array_equal(getattr(r1, k), getattr(r2, k)), k
    # the force sensor's resolution shows in the log
    assert np.allclose(np.round(r1.fh / 0.01) * 0.01, r1.fh)


def test_bad_plant_parameters_are_a_clear_error(simulator):
    sim, _ = simulator("pantograph")
    with pytest.raises(ValueError, match="plant_theta: expected 14"):
        sim.run(np.zeros((10, 2)), sim.ctx["start"], plant_theta=np.ones(3))


def test_plant_effects_reduce_to_the_rigid_plant_in_their_limits(simulator):
    """Open loop, a very stiff, well-damped handle behaves as a rigid one carrying the handle's mass in
    the hand's; closed loop, a 10 us amplifier behaves as an ideal one (same inputs)."""
    from hapticgen.sim.simulate import PlantEffects

    sim, par = simulator("pantograph")
    n = 1024
    fstar = np.zeros((n, 2))
    fstar[:, 0] = np.minimum(np.arange(n) / 512.0, 1.0)
    ideal = Sensors(counts_per_rev=0, exact_velocity=True, delay=0)
    q0 = sim.ctx["start"]
    _zero_torque(sim)
    rigid = sim.run(fstar, q0, hand=Hand((0.15, 0.15), (2.0, 2.0), (0.0, 0.0)), sensors=ideal, substeps=8)
    stiff = sim.run(fstar, q0, hand=Hand((0.1, 0.1), (2.0, 2.0), (0.0, 0.0)), sensors=ideal, substeps=8,
                    effects=PlantEffects(handle_mass=0.05, handle_stiffness=1e6, handle_damping=400.0))
    travel = np.ptp(rigid.x[:, 0])
    assert travel > 1e-3 and np.max(np.abs(stiff.x - rigid.x)) < 0.01 * travel
    sim, par = simulator("pantograph")   # default parameters again: closed loop
    no_hand = Hand((0.0, 0.0), (0.0, 0.0), (0.0, 0.0))   # (a hand mass behind the sensor makes the loop marginal)
    base = sim.run(fstar, q0, hand=no_hand, sensors=ideal, substeps=64)
    sim.controller.init()
    # amplifier 20x faster than the sample (substeps resolve it: the input is not smooth at sample instants)
    fast = sim.run(fstar, q0, hand=no_hand, sensors=ideal, substeps=64,
                   effects=PlantEffects(amplifier_tau=sim.controller.params.T / 20))
    assert np.max(np.abs(fast.x - base.x)) < 0.02 * np.ptp(base.x[:, 0])
    sim.controller.init()
    slow = sim.run(fstar, q0, hand=no_hand, sensors=ideal, substeps=64, effects=PlantEffects(amplifier_tau=5e-3))
    assert np.max(np.abs(slow.x - base.x)) > 0.01 * np.ptp(base.x[:, 0])   # the option does something
