r"""Rotor inertia adapted in simulation (issue 17, check: "the rotor parameters are identified by the regressor ... and
adapted in simulation").

A planar 2R arm driven through capstans (ratio ``N = 10``) whose reflected rotor inertias ``N^2 I_m`` are 56 % and 82 %
of the diagonal of ``M`` (``Ia_q1 = 0.02``, ``Ia_q2 = 0.01`` kg m^2 against ``M = [[0.0354, 0.0028], [0.0028, 0.0122]]``
at ``q2 = 1.4``). Base parameters (``model="device"``: the device's own, no hand, no ``f_h*``): ``Ia_q1`` regroups into
``ZZ_link1R`` (joint 1 turns about a base-fixed axis), ``Ia_q2`` is a base parameter of its own. The plant's rotors are
off by -30 % (``Ia_q1``) and +40 % (``Ia_q2``) from the controller's nominal ``theta0``; every other physical parameter
is the nominal one. Parameter bounds ``uncertainty=0.5`` (+-50 % of nominal), so that the projection does not stop the
estimate before the true value (with the default 0.2 the +40 % rotor lies outside its bounds).

The loop: the generated controller-only entry ``<prefix>_control`` with an external VE trajectory (``ve = [x_e, xd_e,
xdd_e]``) and ``f_h = 0``, the exact joint velocity, and the generated plant ``<prefix>_forward_dynamics_theta`` with
the true physical parameters, integrated by RK4 over each sample (zero-order hold, no delay, no sensor effects: the
identification claim, not the sensing; free motion, so ``adapt_contact`` never acts). The trajectory is designed in
joint space (two sinusoids per joint, q1 in [-0.9, 0.9], q2 in [0.70, 2.30] rad; a common period of 10 s) so that ``cos
q2`` and ``sin q2`` vary enough to tell the inertia terms apart, and mapped to the task space by the hand-written 2R
kinematics.

Independent of the code under test: the 2R mass matrix written by hand (``M = M_links + diag(Ia)``; the compiled plant
must carry the true rotor inertias), the true base parameters from the hand derivation (a rotor inertia only adds a
constant to its joint's diagonal: ``ZZ_link1R`` moves by ``Delta Ia_q1``, ``Ia_q2`` by ``Delta Ia_q2``, nothing else
moves), and the tracking error from the hand-written kinematics of the plant's joints.

Measured (T = 1/2048 s, 20 s of the excitation; rotor error = ``|theta_hat - theta_true|``, initial -> mean (largest)
over the last 10 s, one period; tracking: RMS of ``|x - x_e|`` over the last 10 s):

- robust modifications off (``adapt_deadzone = 0``, ``adapt_sigma = 0``): ``ZZ_link1R`` 6.0e-3 -> 8.4e-4 (1.2e-3),
  ``Ia_q2`` 4.0e-3 -> 9.7e-4 (1.2e-3), -86 % and -76 %; tracking 0.13 mm. The other base parameters move too
  (``MY_link2`` 0 -> 2e-3 at 20 s, ``ZZ_link2R`` -4.3e-3 -> -3.5e-3): the slowest direction of the excitation (time
  constant about 7 s, estimated from the trajectory's mean ``Gamma^1/2 Y^T Y Gamma^1/2 / K_d``) mixes ``Ia_q2`` with
  ``ZZ_link2R``, ``MY_link2`` and ``ZZ_link1R``;
- defaults (dead zone 0.03 m/s, sigma 1/s): ``ZZ_link1R`` 6.0e-3 -> 4.4e-3 (6.3e-3), ``Ia_q2`` 4.0e-3 -> 3.4e-3
  (3.8e-3), -26 % and -15 %; tracking 2.75 mm (adaptation stops once ``|s| < 0.03 m/s``, ``|e| ~ dz / Lambda = 5.3
  mm``, and the leak pulls toward theta0; the estimate follows a periodic orbit);
- adaptation off (``Gamma = 0``, ``theta_hat = theta0``): tracking 5.9 mm.

The same holds with the plant's rotors at (+30 %, -40 %), (+40 %, +40 %) and (-30 %, -30 %) (not run here: off -75 ...
-90 %, largest error at most 0.31 of the initial one; defaults -14 ... -49 %).

Run ``python -m pytest -q -s tests/test_rotor_adaptation.py`` to print the table.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
import sympy as sp

import hapticgen
from hapticgen.build import build
from hapticgen.pipeline import generate

# the device, in numbers the hand derivation below uses (DH link frames at the distal end of each link)
A1, A2 = 0.2, 0.18                 # link lengths [m]
MASS1, MASS2 = 0.3, 0.2            # link masses [kg]
R1, R2 = 0.1, 0.09                 # joint axis to centre of mass [m]
IZZ1, IZZ2 = 0.001, 0.0006         # inertia about the centre of mass [kg m^2]
RATIO, IM1, IM2 = 10.0, 2.0e-4, 1.0e-4
DEVICE = f"""
name: rotor2r
description: planar 2R arm in a horizontal plane, capstan drives of ratio 10 (rotors about 60-80 % of M's diagonal)
gravity: [0, 0, -9.81]
dh:
  - {{joint: q1, type: revolute, a: {A1}, alpha: 0, d: 0, theta: 0, link: link1,
     mass: {MASS1}, com: [{R1 - A1}, 0, 0], inertia: [0.0001, 0, 0, {IZZ1}, 0, {IZZ1}], damping: 0.005,
     drive: {{rotor_inertia: {IM1}, ratio: {RATIO}}}}}
  - {{joint: q2, type: revolute, a: {A2}, alpha: 0, d: 0, theta: 0, link: link2,
     mass: {MASS2}, com: [{R2 - A2}, 0, 0], inertia: [0.0001, 0, 0, {IZZ2}, 0, {IZZ2}], damping: 0.005,
     drive: {{rotor_inertia: {IM2}, ratio: {RATIO}}}}}
task: {{link: link2, point: [0, 0, 0], axes: [x, y]}}
workspace: {{q1: [-1.2, 1.2], q2: [0.6, 2.4]}}
hand: {{mass: [0.1, 0.1], damping: [2.0, 2.0], stiffness: [0.0, 0.0]}}
"""
IA_NOMINAL = {"Ia_q1": RATIO**2 * IM1, "Ia_q2": RATIO**2 * IM2}
IA_TRUE = {"Ia_q1": 0.7 * IA_NOMINAL["Ia_q1"], "Ia_q2": 1.4 * IA_NOMINAL["Ia_q2"]}
#: the base parameters that carry the rotors (Ia_q1 regrouped into ZZ_link1R)
ROTOR_BASE = {"ZZ_link1R": "Ia_q1", "Ia_q2": "Ia_q2"}

# joint-space excitation: q_j(t) = qc_j + sum_k amp_jk sin(omega_jk t); frequencies 0.5, 1.3 / 0.8, 1.7 Hz
Q_CENTRE = np.array([0.0, 1.5])
Q_AMP = np.array([[0.7, 0.2], [0.6, 0.2]])
Q_OMEGA = 2 * np.pi * np.array([[0.5, 1.3], [0.8, 1.7]])
SECONDS, PERIOD = 20.0, 10.0


def mass_by_hand(q: np.ndarray, ia1: float, ia2: float) -> np.ndarray:
    r"""The planar 2R arm's joint-space mass matrix, (2, 2), with reflected rotor inertias ``ia1``, ``ia2``.

    ``M11 = I1 + m1 r1^2 + I2 + m2 (a1^2 + r2^2 + 2 a1 r2 cos q2) + Ia1``,
    ``M12 = I2 + m2 (r2^2 + a1 r2 cos q2)``, ``M22 = I2 + m2 r2^2 + Ia2``.
    """
    c2 = math.cos(q[1])
    m22 = IZZ2 + MASS2 * R2**2
    m12 = m22 + MASS2 * A1 * R2 * c2
    m11 = IZZ1 + MASS1 * R1**2 + m22 + MASS2 * (A1**2 + 2 * A1 * R2 * c2)
    return np.array([[m11 + ia1, m12], [m12, m22 + ia2]])


def task_by_hand(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple:
    """Tip position, velocity and acceleration of the 2R arm, each (n, 2), for joint samples (n, 2)."""
    s1, c1 = np.sin(q[:, 0]), np.cos(q[:, 0])
    s12, c12 = np.sin(q[:, 0] + q[:, 1]), np.cos(q[:, 0] + q[:, 1])
    w1, w12 = qd[:, 0], qd[:, 0] + qd[:, 1]
    a1, a12 = qdd[:, 0], qdd[:, 0] + qdd[:, 1]
    x = np.stack([A1 * c1 + A2 * c12, A1 * s1 + A2 * s12], axis=1)
    xd = np.stack([-A1 * s1 * w1 - A2 * s12 * w12, A1 * c1 * w1 + A2 * c12 * w12], axis=1)
    xdd = np.stack([-A1 * (c1 * w1**2 + s1 * a1) - A2 * (c12 * w12**2 + s12 * a12),
                    A1 * (-s1 * w1**2 + c1 * a1) + A2 * (-s12 * w12**2 + c12 * a12)], axis=1)
    return x, xd, xdd


def joint_trajectory(t: np.ndarray) -> tuple:
    """``q, qd, qdd`` of the excitation at times ``t`` (n,), each (n, 2)."""
    arg = Q_OMEGA * t[:, None, None]
    q = Q_CENTRE + (Q_AMP * np.sin(arg)).sum(axis=2)
    qd = (Q_AMP * Q_OMEGA * np.cos(arg)).sum(axis=2)
    qdd = -(Q_AMP * Q_OMEGA**2 * np.sin(arg)).sum(axis=2)
    return q, qd, qdd


class Rig:
    """The compiled controller, its plant with the true rotors, and the closed loop in Python.

    The loop calls the generated C through ctypes with preallocated buffers (the :class:`~hapticgen.build.Controller`
    wrappers cost about 30 us a call, four plant calls a sample).
    """

    def __init__(self, tmp_path) -> None:
        (tmp_path / "rotor2r.yaml").write_text(DEVICE)
        self.dyn = hapticgen.derive(tmp_path / "rotor2r.yaml")
        files, ctx, self.par = generate(self.dyn, controller="admittance", model="device", uncertainty=0.5)
        self.c = build(files, ctx)
        self.ctx = ctx
        names = [str(s) for s in self.dyn.theta]
        nominal = {str(s): v for s, v in self.dyn.theta_nominal.items()}
        self.plant_theta = np.ascontiguousarray([IA_TRUE.get(n, nominal[n]) for n in names], dtype=float)
        self.base_names = [str(s) for s in self.par.theta]
        true = {sp.Symbol(n, real=True): sp.Float(v) for n, v in zip(names, self.plant_theta)}
        self.base_true = np.array([float(sp.sympify(self.par.base_expressions[b]).xreplace(true))
                                   for b in self.par.theta])
        self.base0 = np.array(self.par.theta_nominal, dtype=float)
        self.T = float(self.c.params.T)
        self._runs: dict = {}
        P = ctypes.POINTER(ctypes.c_double)
        lib, p = self.c.lib, ctx["prefix"]
        self._fd = getattr(lib, f"{p}_forward_dynamics_theta")
        self._ctl = getattr(lib, f"{p}_control")
        self._fd.restype = self._ctl.restype = ctypes.c_int
        self._terms = getattr(lib, f"{p}_plant_terms")
        self._terms.restype = ctypes.c_int
        self.bufs = {k: np.zeros(n) for k, n in (("q", 2), ("qd", 2), ("tau", 2), ("zero", 2), ("qdd", 2), ("qp", 1),
                                                 ("ve", 6), ("M", 4), ("b", 2), ("x", 2), ("J", 4), ("Jdqd", 2))}
        self.ptr = {k: v.ctypes.data_as(P) for k, v in self.bufs.items()}
        self.ptr["theta"] = self.plant_theta.ctypes.data_as(P)

    def plant_mass(self, q: np.ndarray) -> np.ndarray:
        """``M(q)`` of the compiled plant at the true physical parameters (``<prefix>_plant_terms``), (2, 2)."""
        b, p = self.bufs, self.ptr
        b["q"][:] = q
        b["qd"][:] = 0.0
        assert self._terms(p["q"], p["qd"], p["theta"], p["qp"], p["M"], p["b"], p["x"], p["J"], p["Jdqd"]) == 0
        return b["M"].reshape(2, 2).copy()

    def _qdd(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        b, p = self.bufs, self.ptr
        b["q"][:] = q
        b["qd"][:] = qd
        assert self._fd(p["q"], p["qd"], p["tau"], p["zero"], p["theta"], p["qp"], p["qdd"]) == 0
        return b["qdd"].copy()

    def run(self, adapt: bool, deadzone: float, sigma: float) -> dict:
        """Simulate :data:`SECONDS` of the excitation; memoized per setting.

        Returns
        -------
        dict
            ``theta`` (n, p) theta_hat after each sample, ``err`` (n,) ``|x(q) - x_e|`` from the hand kinematics of
            the plant's joints, ``t`` (n,).
        """
        key = (adapt, deadzone, sigma)
        if key in self._runs:
            return self._runs[key]
        c, b, p, T = self.c, self.bufs, self.ptr, self.T
        c.default_params()
        c.params.adapt_deadzone, c.params.adapt_sigma = deadzone, sigma
        if not adapt:
            for j in range(self.par.p):
                c.params.Gamma[j] = 0.0
        assert c.init() == 0
        n = int(round(SECONDS / T))
        t = np.arange(n) * T
        qt, qdt, qddt = joint_trajectory(t)
        ve = np.concatenate(task_by_hand(qt, qdt, qddt), axis=1)
        q, qd = qt[0].copy(), qdt[0].copy()          # the plant starts on the trajectory
        qlog, theta = np.zeros((n, 2)), np.zeros((n, self.par.p))
        state, params = ctypes.byref(c.state), ctypes.byref(c.params)
        for k in range(n):
            b["q"][:], b["qd"][:], b["ve"][:] = q, qd, ve[k]
            assert self._ctl(state, params, p["q"], p["qd"], p["zero"], p["ve"], p["tau"]) == 0
            qlog[k] = q
            theta[k] = c.state.theta_hat[:]
            # RK4 over the sample, the torque held (b["tau"])
            k1 = self._qdd(q, qd)
            v2 = qd + 0.5 * T * k1
            k2 = self._qdd(q + 0.5 * T * qd, v2)
            v3 = qd + 0.5 * T * k2
            k3 = self._qdd(q + 0.5 * T * v2, v3)
            v4 = qd + T * k3
            k4 = self._qdd(q + T * v3, v4)
            q = q + T / 6 * (qd + 2 * v2 + 2 * v3 + v4)
            qd = qd + T / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x, _, _ = task_by_hand(qlog, np.zeros_like(qlog), np.zeros_like(qlog))
        out = {"t": t, "theta": theta, "err": np.linalg.norm(x - ve[:, :2], axis=1)}
        self._runs[key] = out
        return out

    def rotor_errors(self, run: dict) -> dict:
        """``|theta_hat - theta_true|`` of each rotor base parameter: after the first sample (``start``), and its
        mean and largest value over the last period of the excitation (``mean``, ``max``; with the robust
        modifications on, the estimate follows a periodic orbit, so one sample would be a matter of phase)."""
        last = run["t"] >= SECONDS - PERIOD
        out = {}
        for b in ROTOR_BASE:
            i = self.base_names.index(b)
            e = np.abs(run["theta"][:, i] - self.base_true[i])
            out[b] = {"start": float(e[0]), "mean": float(e[last].mean()), "max": float(e[last].max())}
        return out

    def tracking(self, run: dict) -> float:
        """RMS of ``|x - x_e|`` [m] over the last period of the excitation."""
        last = run["t"] >= SECONDS - PERIOD
        return float(np.sqrt(np.mean(run["err"][last] ** 2)))


@pytest.fixture(scope="module")
def rig(tmp_path_factory) -> Rig:
    return Rig(tmp_path_factory.mktemp("rotor"))


OFF = {"deadzone": 0.0, "sigma": 0.0}                   # the robust modifications off
DEFAULTS = {"deadzone": 0.03, "sigma": 1.0}             # control/options.py's adapt_deadzone, adapt_sigma


def test_the_plant_carries_the_true_rotors_and_the_base_parameters_move_as_derived_by_hand(rig):
    """The compiled plant's M against the hand-written 2R model with the true rotors; the controller's nominal
    M with the nominal ones; the true base parameters differ from theta0 by the rotor errors only."""
    f_nominal = rig.dyn.joint.numeric()
    for q2 in (0.7, 1.4, 2.3):
        q = np.array([0.3, q2])
        expected = mass_by_hand(q, IA_TRUE["Ia_q1"], IA_TRUE["Ia_q2"])
        assert np.max(np.abs(rig.plant_mass(q) - expected)) <= 1e-12 * np.max(np.abs(expected))
        expected0 = mass_by_hand(q, IA_NOMINAL["Ia_q1"], IA_NOMINAL["Ia_q2"])
        assert np.max(np.abs(f_nominal.M(q) - expected0)) <= 1e-12 * np.max(np.abs(expected0))
        # the rotors are a large part of the mass: over half of each diagonal entry
        assert IA_NOMINAL["Ia_q1"] > 0.5 * expected0[0, 0] and IA_NOMINAL["Ia_q2"] > 0.5 * expected0[1, 1]
    assert set(ROTOR_BASE) <= set(rig.base_names) and "Ia_q1" not in rig.base_names
    delta = {b: IA_TRUE[r] - IA_NOMINAL[r] for b, r in ROTOR_BASE.items()}
    for i, b in enumerate(rig.base_names):
        assert rig.base_true[i] - rig.base0[i] == pytest.approx(delta.get(b, 0.0), abs=1e-15), b
    # the true values lie inside the adaptation's bounds (the projection does not stop the estimate short)
    lo, hi = rig.c.get(rig.c.params, "theta_min"), rig.c.get(rig.c.params, "theta_max")
    assert np.all(lo < rig.base_true) and np.all(rig.base_true < hi)
    # the excitation stays inside the declared workspace
    q, _, _ = joint_trajectory(np.arange(0.0, SECONDS, 0.001))
    assert q[:, 0].min() > -1.2 and q[:, 0].max() < 1.2 and q[:, 1].min() > 0.6 and q[:, 1].max() < 2.4


def _table(rig: Rig, label: str, run: dict) -> str:
    rows = [f"{label}: tracking RMS over the last {PERIOD:g} s {1e3 * rig.tracking(run):.3f} mm"]
    for b, e in rig.rotor_errors(run).items():
        i = rig.base_names.index(b)
        rows.append(f"  {b}: theta0 {rig.base0[i]:.5f}, true {rig.base_true[i]:.5f}, at {SECONDS:g} s "
                    f"{run['theta'][-1, i]:.5f}; |error| first sample {e['start']:.2e}, over the last {PERIOD:g} s "
                    f"mean {e['mean']:.2e} ({e['mean'] / e['start'] - 1:+.0%}), max {e['max']:.2e}")
    return "\n".join(rows)


def test_rotor_estimates_move_to_the_plant_values_without_robust_modifications(rig):
    """Dead zone and leak off: over the last period the rotor estimates' error is at most half the initial one
    (its largest value; measured -80 % and -70 %, means -86 % and -76 %), the estimates moved in the direction of
    the plant's values, and the tracking error falls (measured 5.9 -> 0.13 mm RMS)."""
    adapted, fixed = rig.run(True, **OFF), rig.run(False, **OFF)
    print("\n" + _table(rig, "adaptation, robust modifications off", adapted))
    print(_table(rig, "adaptation off (theta_hat = theta0)", fixed))
    for b, e in rig.rotor_errors(adapted).items():
        i = rig.base_names.index(b)
        assert e["start"] == pytest.approx(abs(rig.base0[i] - rig.base_true[i]), rel=0.02)
        assert e["max"] <= 0.5 * e["start"], b
        assert np.sign(adapted["theta"][-1, i] - rig.base0[i]) == np.sign(rig.base_true[i] - rig.base0[i])
    assert np.all(fixed["theta"] == rig.base0)
    assert rig.tracking(adapted) <= 0.2 * rig.tracking(fixed)


def test_default_robust_modifications_bias_the_rotor_estimates_toward_theta0(rig):
    """With the default dead zone (0.03 m/s) and leak (sigma 1/s) the adaptation stops once ``|s| < 0.03 m/s``
    and the leak pulls toward theta0: the rotor estimates stay far from the plant's values (measured mean errors
    over the last period -26 % and -15 % of the initial ones, the largest ZZ_link1R error above the initial one),
    at least twice the error without the modifications; tracking lies between no adaptation and adaptation
    without them (measured 2.75 mm RMS)."""
    default, off, fixed = rig.run(True, **DEFAULTS), rig.run(True, **OFF), rig.run(False, **OFF)
    print("\n" + _table(rig, "adaptation, default dead zone 0.03 m/s and sigma 1/s", default))
    e_default, e_off = rig.rotor_errors(default), rig.rotor_errors(off)
    for b in ROTOR_BASE:
        assert e_default[b]["mean"] >= 2 * e_off[b]["mean"], b
    assert rig.tracking(off) < rig.tracking(default) < rig.tracking(fixed)
