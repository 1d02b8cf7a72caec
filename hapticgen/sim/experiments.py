r"""The paper's experiments as simulation scenarios, and the metrics that judge them.

A scenario fixes the controller, the virtual environment and the exogenous hand force ``f_h*(t)``
(the hand model of eq. 2 and the sensors are options of the run).  Defaults are Table 1 of the
paper: m_tool 0.35 kg, K_d 10, Lambda 100, Gamma (200, 1400, 4000) for the lumped model; the walls
of each experiment; 2048 Hz; the wall 0.02 m from the workspace centre along the first task axis (+x),
on a device with any number of task axes.  The scenarios' hands are given as one value for every axis
(:class:`~hapticgen.sim.simulate.Hand`, resolved per axis by :meth:`~hapticgen.sim.simulate.Hand.per_axis`);
the forces push along the first axis, ``slide`` and ``sine`` add a component along the second (none on a
1-axis device).

Metrics (all along the wall normal ``n`` unless noted, device position ``x_n = n . x``):

* ``penetration_max``, ``penetration_steady``: largest and final-second mean of ``x_n - offset``;
* ``oscillation``: peak-to-peak of ``x_n`` over the last 0.5 s, ``oscillation_ratio`` its ratio to
  the 0.5 s before; ``chatter``: RMS of the sample-to-sample torque change over the last second,
  relative to ``tau_max`` (a limit cycle at the sample rate barely moves the device but shows here);
  ``saturated_fraction``: fraction of the last second's samples with a joint torque at ``tau_max``.
  A contact run is **stable** when it did not fault, ``saturated_fraction < 1 %`` and its oscillation
  is not sustained: below 0.1 mm peak-to-peak (``OSC_LIMIT``; felt as buzzing above that, and the
  encoder quantum at the pantograph's link length is about 0.03 mm) or decaying (less than 0.7 times
  the previous half second's, ``DECAY_RATIO``: a lightly damped wall that still rings is stable, a
  limit cycle or a growing oscillation is not).  Free-motion runs are judged by faults and saturation
  only.  Chatter is reported, not judged: with quantized encoders it is dominated by velocity noise
  through ``Lambda`` and ``K_d`` (bounded roughness, not a growing oscillation);
* ``perceived_mass``, ``perceived_damping``: least-squares fit of the measured hand force to
  ``m xdd + b xd`` along x (free motion; along the wall normal where that is another direction, as the
  push is), after a zero-phase 20 Hz low-pass of force and velocity (``FIT_BANDWIDTH``);
* ``tracking_error``: largest ``|x - x_e|`` after the first 0.5 s;
* ``theta_at_bounds``: parameters whose final estimate is within 1e-9 (relative) of a bound;
  ``theta_rate``: parameter convergence, the largest peak-to-peak of an estimate over the last
  second as a fraction of its range.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp
from scipy.signal import butter, sosfiltfilt

from ..pipeline import generate
from .bisection import log_bisection
from .executor import SimSpec
from .simulate import Hand, PlantEffects, Sensors, SimResult, Simulator
from .walls import APPROACH, contact_setup, normal_frame, set_params
from .walls import approach_start as approach_start  # re-exported: part of this module's interface before walls.py

if TYPE_CHECKING:
    import ctypes

    from numpy.typing import ArrayLike

    from ..device.model import Device
    from ..identification.regressor import Parameterization
    from ..model.dynamics import Dynamics

DEFAULT_SENSORS = Sensors()

#: Stability criterion: an oscillation is sustained when its peak-to-peak over the last 0.5 s is at
#: least OSC_LIMIT [m] and at least DECAY_RATIO times that of the 0.5 s before (not decaying).
OSC_LIMIT = 1e-4
DECAY_RATIO = 0.7

#: Bandwidth [Hz] of the zero-phase low-pass applied before fitting the perceived mass and damping
#: (the human motion band: users move at a few Hz).
FIT_BANDWIDTH = 20.0


@dataclass(frozen=True)
class Scenario:
    """One experiment: controller, VE settings (params overrides) and the hand force profile."""

    name: str
    controller: str
    description: str
    duration: float
    force: str                     # profile name, see force_profile()
    amplitude: float               # N
    params: dict = field(default_factory=dict)
    hand: Hand = Hand(mass=0.1, damping=2.0, stiffness=0.0)   # every task axis (Hand.per_axis)


SCENARIOS = {
    "free": Scenario("free", "admittance", "free motion: 1 Hz sine push against a compliant hand (100 N/m)", 6.0,
                     "sine", 0.5, {"ve_mode": 0}, Hand(0.1, 2.0, 100.0)),
    "chirp": Scenario("chirp", "admittance", "free motion: 0.2-5 Hz chirp push (0.5 N) against a compliant hand",
                      8.0, "chirp", 0.5, {"ve_mode": 0}, Hand(0.1, 2.0, 100.0)),
    "wall": Scenario("wall", "admittance", "case 1: ramp-and-hold push into a spring-damper wall "
                     "(10 000 N/m, 300 N s/m)", 4.0, "push", 5.0, {"ve_mode": 1, "k_wall": 10000.0, "b_wall": 300.0}),
    "constraint": Scenario("constraint", "admittance", "case 2: constraint-based rigid wall, ramp-and-hold push",
                           4.0, "push", 5.0, {"ve_mode": 2}),
    "tapping": Scenario("tapping", "admittance", "case 2: tapping the constraint-based wall (5 N pulses)", 4.0,
                        "tap", 5.0, {"ve_mode": 2}),
    "sliding": Scenario("sliding", "admittance", "case 2: pushing (3 N) into the constraint wall and sliding "
                        "along it (2 N, 0.5 Hz, along y, against a hand stiffness of 100 N/m along every axis but x)",
                        6.0, "slide", 3.0, {"ve_mode": 2}, Hand(0.1, 2.0, (0.0, 100.0))),
    "double_mass": Scenario("double_mass", "admittance", "case 3: plastic impact with a double mass-spring-damper",
                            4.0, "push", 5.0, {"ve_mode": 3}),
    "impedance_free": Scenario("impedance_free", "impedance", "impedance-type VE in free motion (the wall moved out "
                               "of reach): 1 Hz sine push against a compliant hand (100 N/m)", 6.0, "sine", 0.5,
                               {"wall_offset": 10.0}, Hand(0.1, 2.0, 100.0)),
    "impedance": Scenario("impedance", "impedance", "impedance-type VE: push into a spring-damper wall "
                          "(1000 N/m, 20 N s/m)", 4.0, "push", 5.0, {"k_wall": 1000.0, "b_wall": 20.0}),
    "coupler": Scenario("coupler", "coupler", "conventional spring-damper coupling (4000 N/m, 40 N s/m), the "
                        "paper's baseline", 4.0, "push", 5.0, {"k_wall": 4000.0, "b_wall": 40.0}),
}


def force_profile(kind: str, amplitude: float, t: np.ndarray, nx: int) -> np.ndarray:
    """Exogenous hand force ``f_h*`` (n, nx), in the frame of a wall along the first axis (:func:`scenario_force`
    turns it onto the wall normal): ``push`` ramps along +x from 0.5 s to 1 s and holds; ``tap`` gives 0.2 s
    pulses every 0.7 s; ``slide`` pushes and adds 2 N (0.5 Hz) along y; ``sine`` is a 1 Hz sine along x
    (0.7 Hz, 70 % along y); ``chirp`` sweeps 0.2 -> 5 Hz along x.  Nothing along the further axes (z, ...);
    on a 1-axis device the components along y are left out."""
    f = np.zeros((len(t), nx))
    ramp = np.clip((t - 0.5) / 0.5, 0.0, 1.0)
    if kind == "push":
        f[:, 0] = amplitude * ramp
    elif kind == "tap":
        f[:, 0] = amplitude * (((t - 0.5) % 0.7) < 0.2) * (t > 0.5)
    elif kind == "slide":
        f[:, 0] = amplitude * ramp
        if nx > 1:
            f[:, 1] = 2.0 * np.sin(2 * np.pi * 0.5 * np.maximum(t - 1.0, 0.0))
    elif kind == "chirp":   # 0.2 -> 5 Hz linear sweep along x over the run, after a 0.5 s rest
        tt = np.maximum(t - 0.5, 0.0)
        span = max(float(t[-1]) - 0.5, 1e-9) if len(t) else 1.0
        f[:, 0] = amplitude * np.sin(2 * np.pi * (0.2 * tt + 0.5 * (5.0 - 0.2) / span * tt ** 2)) * (t > 0.5)
    elif kind == "sine":
        f[:, 0] = amplitude * np.sin(2 * np.pi * 1.0 * t)
        if nx > 1:
            f[:, 1] = 0.7 * amplitude * np.sin(2 * np.pi * 0.7 * t)
    else:
        raise ValueError(f"unknown force profile {kind!r}: expected push, tap, slide, sine or chirp")
    return f


def scenario_force(sc: Scenario, params: ctypes.Structure, t: np.ndarray, nx: int) -> np.ndarray:
    """``sc``'s exogenous force profile at ``t`` (:func:`force_profile`), its first axis along the wall normal in
    ``params`` (:func:`normal_frame`: unchanged for the default normal along +x, mirrored along -x, a wall met
    from the other side, :func:`contact_setup`; turned onto any other normal, e.g. a floor along z)."""
    f = force_profile(sc.force, sc.amplitude, t, nx)
    R = normal_frame(np.array(params.wall_normal[:], dtype=float))
    if np.array_equal(R, np.eye(nx)):
        return f
    return -f if np.array_equal(R, -np.eye(nx)) else f @ R.T


def metrics(res: SimResult, params: ctypes.Structure) -> dict:
    """The metrics of the module docstring for one run (``params``: the controller's params struct)."""
    normal = np.array(params.wall_normal[:], dtype=float)
    xn = res.x @ normal
    pen = xn - params.wall_offset
    T = res.t[1] - res.t[0]
    last = res.t >= res.t[-1] - 1.0
    tau_max = np.array(params.tau_max[:], dtype=float)
    saturated = np.mean(np.any(np.abs(res.tau) >= tau_max * (1 - 1e-12), axis=1)[last])
    half = res.t >= res.t[-1] - 0.5
    prev = (res.t >= res.t[-1] - 1.0) & ~half
    osc = float(np.ptp(xn[half]))
    osc_prev = float(np.ptp(xn[prev])) if prev.any() else osc
    sustained = osc >= OSC_LIMIT and osc >= DECAY_RATIO * osc_prev
    dtau = np.diff(res.tau[last], axis=0) / tau_max
    chatter = float(np.sqrt(np.mean(dtau ** 2))) if len(dtau) else 0.0
    contact = bool(np.any(pen[last] > 0))
    out = {
        "faults": int(np.count_nonzero(res.rc)),
        "penetration_max": float(max(pen.max(), 0.0)),
        "penetration_steady": float(pen[last].mean()),
        "oscillation": osc,
        "oscillation_ratio": float(osc / osc_prev) if osc_prev > 0 else 0.0,
        "saturated_fraction": float(saturated),
        "chatter": chatter,
        "contact": contact,
        "stable": bool(not np.any(res.rc) and saturated < 0.01 and not (sustained and contact)),
        "tracking_error": float(np.max(np.linalg.norm((res.x - res.xe)[res.t >= 0.5], axis=1))),
    }
    # perceived mass and damping along the push's first axis: f_h ~ m xdd + b xd, both sides low-passed without phase
    # (the relation is linear, so it survives the filter), because sample-rate jitter from velocity
    # quantization in xdd would otherwise bias the least-squares mass toward zero (errors in variables)
    sos = butter(4, FIT_BANDWIDTH, fs=1.0 / T, output="sos")
    d = normal_frame(normal)[:, 0]   # the push's first axis: x for the default normal (and its mirror)
    d = np.abs(d) if np.array_equal(np.abs(d), np.eye(len(d))[0]) else d
    v = sosfiltfilt(sos, res.xd @ d)
    f = sosfiltfilt(sos, res.fh @ d)
    A = np.stack([np.gradient(v, T), v], axis=1)[res.t >= 0.5]
    coef, *_ = np.linalg.lstsq(A, f[res.t >= 0.5], rcond=None)
    out["perceived_mass"], out["perceived_damping"] = float(coef[0]), float(coef[1])
    lo = np.array(params.theta_min[:], dtype=float)
    hi = np.array(params.theta_max[:], dtype=float)
    out["theta_at_bounds"] = int(np.count_nonzero(at_bounds(res.theta_hat[-1], lo, hi)))
    # parameter convergence: the largest change of an estimate over the last second, per range
    out["theta_rate"] = float(np.max(np.ptp(res.theta_hat[last], axis=0) / np.maximum(hi - lo, 1e-300)))
    return out


def at_bounds(theta_hat: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Which estimates sit on a projection bound (within 1e-9 of the range), same shape as ``theta_hat``."""
    tol = 1e-9 * np.maximum(np.abs(hi - lo), 1e-300)
    return (theta_hat - lo <= tol) | (hi - theta_hat <= tol)


def for_controller(sc: Scenario, controller: str) -> Scenario:
    """``sc`` run by another controller: same push and hand, the wall left to the caller's overrides."""
    if sc.controller == controller:
        return sc
    return Scenario(sc.name, controller, sc.description, sc.duration, sc.force, sc.amplitude,
                    {k: v for k, v in sc.params.items() if k not in ("k_wall", "b_wall")}, sc.hand)


def simulator(device: Dynamics | Device | str | os.PathLike = "pantograph", controller: str = "admittance",
              model: str = "full", **par_kwargs) -> Simulator:
    """Generate and compile ``controller`` for ``device`` with its simulator driver.

    A device given by name or path gets a :class:`~hapticgen.sim.executor.SimSpec` (``sim.spec``), so that
    sweeps can rebuild the same simulator in worker processes (:func:`simulator_for`).
    """
    files, ctx, _ = generate(device, controller=controller, model=model, **par_kwargs)
    sim = Simulator(files, ctx)
    if isinstance(device, (str, os.PathLike)):
        name = os.fspath(device)
        if os.path.exists(name):
            name = os.path.abspath(name)
        sim.spec = SimSpec(name, controller, model, tuple(sorted(par_kwargs.items())))
    return sim


_SIMULATORS: dict = {}   # per process: a sweep's worker builds each simulator once


def simulator_for(spec: SimSpec) -> Simulator:
    """The simulator of ``spec`` in this process, generated and compiled on its first request."""
    if spec not in _SIMULATORS:
        _SIMULATORS[spec] = simulator(spec.device, spec.controller, spec.model, **dict(spec.par_kwargs))
    return _SIMULATORS[spec]


def scenario_run(sim: Simulator, sc: Scenario, overrides: dict, hand: Hand | None, sensors: Sensors,
                 duration: float, q0: ArrayLike | None = None, plant_theta: ArrayLike | None = None,
                 effects: PlantEffects | None = None, substeps: int = 4,
                 q_contact: ArrayLike | None = None) -> SimResult:
    """:func:`run` without the metrics (the same parameters, wall and run; see :func:`run`).

    The operating-point searches of :mod:`hapticgen.sim.jacobians` need the run's end state and a few checks
    only; the metrics (filters and fits) cost as much as a short run.
    """
    c = sim.controller
    c.default_params()
    params = {**sc.params, **overrides}
    if q_contact is not None:
        q0, params = contact_setup(c, sim.ctx["start"], q_contact, params)
    start = sim.ctx["start"] if q0 is None else [float(v) for v in q0]
    set_params(c.params, params)
    if (q0 is not None or "wall_normal" in params) and "wall_offset" not in params:
        # the wall APPROACH beyond the start along its normal (the compiled default is that of the default normal)
        rc, x0, _ = c.kinematics(start)
        if rc:
            raise ValueError(f"q0 = {list(start)}: outside the device's assembly (kinematics returned {rc})")
        params["wall_offset"] = float(np.dot(c.get(c.params, "wall_normal"), x0)) + APPROACH
        set_params(c.params, params)
    c.init()
    T = float(c.params.T)
    t = np.arange(int(round(duration / T))) * T
    fstar = scenario_force(sc, c.params, t, sim.ctx["nx"])
    kw = {} if effects is None else {"effects": effects}
    return sim.run(fstar, start, plant_theta=plant_theta, hand=hand or sc.hand, sensors=sensors, substeps=substeps,
                   **kw)


def run(scenario: Scenario | str, sim: Simulator | None = None,
        device: Dynamics | Device | str | os.PathLike = "pantograph", model: str = "full",
        overrides: dict | None = None, hand: Hand | None = None, sensors: Sensors = DEFAULT_SENSORS,
        plant_theta: ArrayLike | None = None, duration: float | None = None, substeps: int = 4,
        effects: PlantEffects | None = None, q0: ArrayLike | None = None,
        q_contact: ArrayLike | None = None) -> tuple[SimResult, dict]:
    """Run one scenario: returns (SimResult, metrics).

    ``overrides``: params fields to set (lists are accepted for array fields); a ``wall_normal`` of any
    direction (a unit vector with one entry per task axis; default the first axis) puts the wall 0.02 m
    beyond the start along it unless ``wall_offset`` is set, and the push goes along it
    (:func:`scenario_force`).  ``hand``: default the scenario's, on every task axis (:class:`Hand`).  ``q0``:
    the independent coordinates to start from (default the workspace centre, ``ctx["start"]``); the wall then
    sits 0.02 m beyond the start along its normal, as it does from the centre, unless ``wall_offset`` is set.
    ``q_contact`` instead: the configuration where the wall is met (its task point lies on the wall); the
    run starts :data:`APPROACH` before it along the normal (:func:`approach_start`), so that the contact
    happens at that configuration, e.g. a point of the declared workspace.  Unless ``wall_normal`` is
    set, the default normal is flipped where needed so that the wall faces the workspace centre (the
    approach starts on the centre's side), and the exogenous force with it.
    """
    sc = SCENARIOS[scenario] if isinstance(scenario, str) else scenario
    if sim is None:
        sim = simulator(device, sc.controller, model)
    elif sim.ctx["controller"] != sc.controller:
        raise ValueError(f"scenario {sc.name!r} needs the {sc.controller} controller, the simulator has "
                         f"{sim.ctx['controller']}")
    res = scenario_run(sim, sc, overrides or {}, hand, sensors, duration or sc.duration, q0, plant_theta, effects,
                       substeps, q_contact)
    return res, metrics(res, sim.controller.params)


def largest_stable_stiffness(sim: Simulator, b_wall: float, k_lo: float = 500.0, k_hi: float = 200000.0,
                             iterations: int = 10, scenario: str = "wall", **run_kwargs) -> float:
    """Bisection (in log k) for the largest wall stiffness at damping ``b_wall`` whose push is stable.

    Assumes one stability boundary in [k_lo, k_hi]; returns k_lo if even k_lo is unstable and k_hi if
    k_hi is stable.
    """
    sc = for_controller(SCENARIOS[scenario], sim.ctx["controller"])

    def stable(k):
        try:
            _, m = run(sc, sim, overrides={"k_wall": k, "b_wall": b_wall}, duration=3.0, **run_kwargs)
        except RuntimeError:   # the device left its assembly: unstable
            return False
        return m["stable"]

    return log_bisection(stable, k_lo, k_hi, iterations)


def true_parameters(par: Parameterization, hand: Hand, fstar: ArrayLike, x0: ArrayLike,
                    plant_values: dict | None = None) -> np.ndarray:
    r"""The base parameters the controller should converge to for a simulated plant and hand, shape (p,).

    ``plant_values``: physical parameter symbol -> value (default: nominal).  The hand of eq. (2)
    with rest position ``x0`` and constant exogenous force ``fstar`` appears in the regressor as
    ``M_H xdd_r + B_H xd_r + K_H x - f_h*`` with ``f_h* = fstar + K_H x0``.
    """
    dyn = par.dyn
    vals = dict(dyn.theta_nominal if plant_values is None else plant_values)
    vals.update(dyn.device.parameter_values())
    hand = hand.per_axis(dyn.n)
    fh = np.asarray(fstar, dtype=float) + np.asarray(hand.stiffness) * np.asarray(x0, dtype=float)
    per_kind = {"hand_mass": hand.mass, "hand_damping": hand.damping, "hand_stiffness": hand.stiffness,
                "exogenous": fh}
    for col in par.columns:
        if col.kind in per_kind:
            vals[col.symbol] = float(per_kind[col.kind][col.axis])
    return np.array([float(sp.sympify(par.base_expressions[s]).xreplace(vals)) for s in par.theta])


def lyapunov(res: SimResult, par: Parameterization, hand: Hand, theta_true: ArrayLike, gamma: ArrayLike) -> np.ndarray:
    r"""The Lyapunov function of eq. (17) along a run, shape (n,):
    ``V = 1/2 s^T (M_x(q) + M_H) s + 1/2 (theta_hat - theta)^T Gamma^-1 (theta_hat - theta)``
    (task space, the hand attached rigidly)."""
    tn = par.dyn.task.numeric()
    MH = np.diag(hand.per_axis(par.dyn.n).mass)
    th = res.theta_hat - np.asarray(theta_true)
    vs = np.array([s @ (tn.M(q) + MH) @ s for q, s in zip(res.q, res.s)])
    return 0.5 * vs + 0.5 * np.sum(th * th / np.asarray(gamma), axis=1)
