"""The passivity observer and controller at the hand port (``po_mode``, templates/law_admittance.c.j2): the
compiled step against the Python reference, the energy property the controller keeps, the buzzing case of
benchmarks/passivity.py as measured, and invalid parameters."""

import numpy as np
import pytest
from test_codegen import _centre, path_through_wall

from hapticgen.control.reference import ReferenceController, params_dict

NAN, INF = float("nan"), float("inf")


def _inputs(f, c, par, k, steps, rng):
    """A path through the wall with a hand force that alternately pushes and is pushed (energy both ways)."""
    q, qd = path_through_wall(f, c, par, k, steps)
    J = f.J(q) if par.dyn.J is not None else np.eye(par.dyn.n)
    xd = J @ qd
    sign = 1.0 if (k // 25) % 2 else -1.0
    return q, qd, sign * 4.0 * xd + 0.5 * rng.normal(size=c.nx)


@pytest.mark.parametrize("device", ["pantograph", "hapkit", "phantom3"])
def test_passivity_layer_matches_reference(built, joint_numeric, device):
    """po_mode 2: tau, the energy, beta and the VE tool agree with the reference along a path on which the
    controller acts, both at its bound and below it."""
    c, par = built(device, "admittance")
    f = joint_numeric(par.dyn)
    c.params.po_mode, c.params.po_energy_max, c.params.po_beta_max = 2, 2e-4, 0.2
    c.init()
    ref = ReferenceController(par, "admittance", params_dict(c))
    rng = np.random.default_rng(1)
    worst, limited, below = 0.0, 0, 0
    for k in range(300):
        q, qd, fh = _inputs(f, c, par, k, 300, rng)
        (rc1, t1), (rc2, t2) = c.step(q, qd, fh), ref.step(q, qd, fh)
        assert rc1 == rc2 == 0
        worst = max(worst, np.max(np.abs(t1 - t2)) / max(np.max(np.abs(t2)), 1e-9))
        for name in ("po_energy", "po_beta", "po_dissipated"):
            assert getattr(c.state, name) == pytest.approx(ref.s[name], rel=1e-9, abs=1e-15), (k, name)
        for name in ("xe", "xde"):
            assert np.allclose(c.get(c.state, name), ref.s[name], rtol=1e-12, atol=1e-15), (k, name)
        beta = c.state.po_beta
        limited += beta == c.params.po_beta_max
        below += 0.0 < beta < c.params.po_beta_max
        ref.s["theta_hat"] = c.get(c.state, "theta_hat").copy()
    assert worst < 1e-10
    assert limited > 0 and below > 0 and c.state.po_dissipated > 0.0


def _closed_loop(c, fd, steps=2048, hand_k=200.0, hand_b=0.5):
    """The compiled step against its own plant model (semi-implicit Euler, 4 substeps) and a massless hand
    (spring-damper at the start, pushing with a 2 Hz, 1 N sine): per sample (E, beta, dissipated, work)."""
    T = c.params.T
    q = np.array(c.ctx["start"], dtype=float)
    qd = np.zeros_like(q)
    x0 = c.kinematics(q)[1]
    out, x_prev, tau = [], x0, np.zeros_like(q)
    for k in range(steps):
        _, x, J = c.kinematics(q)
        fh = np.zeros(c.nx)
        fh[0] = np.sin(2 * np.pi * 2.0 * k * T)
        fh = fh - hand_k * (x - x0) - hand_b * (J @ qd)
        rc, tau = c.step(q, qd, fh)
        assert rc == 0
        out.append((c.state.po_energy, c.state.po_beta, c.state.po_dissipated, float(fh @ (x - x_prev))))
        x_prev = x
        for _ in range(4):
            _, x, J = c.kinematics(q)
            fe = -hand_k * (x - x0) - hand_b * (J @ qd)
            fe[0] += np.sin(2 * np.pi * 2.0 * k * T)
            qdd = fd(q, qd, tau, fe)[1]
            qd = qd + T / 4 * qdd
            q = q + T / 4 * qd
    return np.array(out)


def test_controller_keeps_the_observed_energy_at_its_floor(built):
    """An active VE (negative tool damping) in closed loop: the observer alone sees energy leave through the hand
    port (E < 0); with the controller, E is never above po_energy_max, never below 0 unless beta is at its bound
    in that sample, and its bookkeeping is exact: E_k = min(E_{k-1} + f_h . dx, E_max) + what the controller
    dissipated in sample k."""
    c, _ = built("hapkit", "admittance")
    c.params.b_tool = -2.0
    c.params.po_mode = 1
    c.init()
    observed = _closed_loop(c, c.forward_dynamics)
    assert observed[:, 0].min() < -1e-3
    emax = c.params.po_energy_max
    for bmax in (0.05, 1.0):
        c.params.po_mode, c.params.po_beta_max = 2, bmax
        c.init()
        E, beta, diss, work = _closed_loop(c, c.forward_dynamics).T
        assert np.all(E <= emax)
        below = E < -1e-12 * emax
        assert np.all(beta[below] == bmax)
        assert diss[-1] > 0.0 and np.any((beta > 0) & (beta < bmax))
        prev = np.concatenate([[0.0], E[:-1]])
        d = np.diff(np.concatenate([[0.0], diss]))
        assert np.allclose(E, np.minimum(prev + work, emax) + d, rtol=0, atol=1e-12)
        assert E[-1] >= 0.0 and E.min() > 0.1 * observed[:, 0].min()
    assert not below.any()   # beta up to 1 m/(N s): E never below 0 in this run (measured)


def _buzz(sim, po_mode):
    from hapticgen.control.gains import paper_overrides
    from hapticgen.sim import experiments as ex
    from hapticgen.sim.simulate import Hand

    c = sim.controller
    paper = paper_overrides(sim.ctx["theta_kinds"], list(c.params.Gamma), sim.ctx["nx"])
    _, m = ex.run("wall", sim, overrides={**paper, "k_wall": 16000.0, "po_mode": po_mode},
                  hand=Hand((0.3, 0.3), (2.0, 2.0), (0.0, 0.0)))
    return m, c.state.po_energy, c.state.po_dissipated


def test_buzzing_paper_loop_is_seen_but_not_stopped(simulator):
    """benchmarks/passivity.py, buzz: the paper's loop with a 0.3 kg hand buzzes on the pantograph's 16 000 N/m
    wall (4.3 mm peak to peak at 16 Hz, 16 % of the last second saturated); the observer sees the energy leave
    (E < 0 at the end), the controller dissipates, and the loop still buzzes (measured: 4.0 mm, 13 %)."""
    sim, _ = simulator("pantograph", "admittance", "full")
    off, _, _ = _buzz(sim, 0)
    assert not off["stable"] and off["oscillation"] > 2e-3 and off["saturated_fraction"] > 0.05
    seen, energy, _ = _buzz(sim, 1)
    assert seen["oscillation"] == off["oscillation"]       # the observer alone changes nothing
    assert energy < -0.02
    on, energy, dissipated = _buzz(sim, 2)
    assert dissipated > 0.01 and energy >= 0.0
    assert not on["stable"] and on["oscillation"] > 2e-3 and on["saturated_fraction"] > 0.05


def _state_bytes(c):
    faults = c.state.faults
    c.state.faults = 0
    out = bytes(c.state)
    c.state.faults = faults
    return out


@pytest.mark.parametrize("field, value, mode", [
    ("po_energy_max", NAN, 1), ("po_energy_max", -1.0, 2), ("po_energy_max", -INF, 2),
    ("po_beta_max", NAN, 2), ("po_beta_max", INF, 2), ("po_beta_max", -0.5, 2),
])
def test_invalid_parameter_faults_and_leaves_the_state(built, joint_numeric, field, value, mode):
    """An invalid parameter of a layer that is on: refused at once (the layer's own check faults, and the faulted
    step's whole parameter check reports it: code 5), tau = 0, the state unchanged but for the fault counter;
    the value is invalid with the layer off too (check_params names it), and the step runs again once it is
    restored."""
    c, par = built("pantograph", "admittance")
    f = joint_numeric(par.dyn)
    rng = np.random.default_rng(2)
    c.params.po_mode = mode
    for k in range(5):
        assert c.step(*_inputs(f, c, par, k, 50, rng))[0] == 0
    snapshot = _state_bytes(c)
    good = getattr(c.params, field)
    setattr(c.params, field, value)
    rc, tau = c.step(*_inputs(f, c, par, 5, 50, rng))
    assert rc == 5 and np.all(tau == 0.0) and c.state.faults == 1
    assert _state_bytes(c) == snapshot
    c.params.po_mode = 0
    assert c.param_name(c.check_params()) == field
    setattr(c.params, field, good)
    rc, tau = c.step(*_inputs(f, c, par, 6, 50, rng))
    assert rc == 0 and np.all(np.isfinite(tau))


def test_late_fault_restores_the_layer_and_the_tool(built, joint_numeric):
    """A fault after the controller moved the tool (NaN adaptation gain: found non-finite in finish_step, reported
    as the invalid parameter, code 5) restores the tool and the layer's fields with the other VE fields: the
    state is byte-identical but for the fault counter."""
    c, par = built("pantograph", "admittance")
    f = joint_numeric(par.dyn)
    c.params.po_mode, c.params.po_energy_max, c.params.po_beta_max = 2, 2e-4, 0.2
    rng = np.random.default_rng(5)
    k = 0
    while c.state.po_beta == 0.0 or k < 20:
        assert c.step(*_inputs(f, c, par, k, 300, rng))[0] == 0
        k += 1
    snapshot = _state_bytes(c)
    c.params.Gamma[0] = NAN
    for j in range(k, k + 30):
        rc, tau = c.step(*_inputs(f, c, par, j, 300, rng))
        assert rc == 5 and np.all(tau == 0.0)
        assert _state_bytes(c) == snapshot


@pytest.mark.parametrize("mode", [-1, 3, 2 ** 31 - 1])
def test_other_modes_are_invalid(built, joint_numeric, mode):
    """po_mode outside 0, 1, 2 is an invalid parameter (it used to mean off): check_params names it, and the step
    returns 5 within the parameter check's cycle; until then the layer is off (the energy untouched)."""
    c, par = built("pantograph", "admittance")
    f = joint_numeric(par.dyn)
    rng = np.random.default_rng(3)
    c.params.po_mode = mode
    assert c.param_name(c.init()) == "po_mode"
    rcs = []
    for k in range(c.ctx["n_param_samples"]):
        rc, tau = c.step(*_inputs(f, c, par, k, 40, rng))
        rcs.append(rc)
        if rc:
            break
    assert rcs[-1] == 5 and set(rcs[:-1]) <= {0} and np.all(tau == 0.0)
    assert c.state.po_energy == 0.0 and c.state.po_dissipated == 0.0


def test_overflowing_energy_faults_without_crashing(built, joint_numeric):
    """Huge finite inputs: the energy overflows to Inf - Inf = NaN with an uncapped observer; the step faults
    (code 4) or returns a finite, saturated tau, and the next ordinary sample works."""
    c, par = built("pantograph", "admittance")
    c.params.po_mode, c.params.po_energy_max = 2, INF
    q = _centre(joint_numeric(par.dyn), par)
    assert c.step(q, np.zeros(2), np.zeros(2))[0] == 0
    for fh in ([1e308, -1e308], [-1e308, 1e308], [1e200, 0.0]):
        rc, tau = c.step(q + 1e-3, np.array([0.3, -0.2]), np.array(fh))
        assert (rc == 4 and np.all(tau == 0.0)) or (rc == 0 and np.all(np.isfinite(tau)))
        assert np.isfinite(c.state.po_energy) or c.state.po_energy == INF
    c.init()
    assert c.step(q, np.zeros(2), np.array([0.5, 0.0]))[0] == 0


def test_float_variant_compiles_the_layer(built, joint_numeric):
    """The float build runs the layer (same code path, float arithmetic): finite torques, the controller acts."""
    c, par = built("pantograph", "admittance", scalar="float")
    f = joint_numeric(par.dyn)
    c.params.po_mode, c.params.po_energy_max, c.params.po_beta_max = 2, 2e-4, 0.02
    c.init()
    rng = np.random.default_rng(4)
    for k in range(100):
        rc, tau = c.step(*_inputs(f, c, par, k, 100, rng))
        assert rc == 0 and np.all(np.isfinite(tau))
    assert c.state.po_dissipated > 0.0

