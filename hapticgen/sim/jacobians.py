"""Jacobians of the sampled loop's pieces at an operating point, by central differences of the generated C.

The controller step (the compiled C, physical estimates frozen, the f_h* estimates adapting) and the
plant with the hand attached (the generated forward dynamics); see :mod:`hapticgen.sim.linearize`.  The
operating point they are taken at (:func:`operating_point`) is the end of simulated runs
(:func:`hapticgen.sim.experiments.scenario_run`: the experiment's run without its metrics).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from . import experiments as ex
from .experiments import scenario_run
from .simulate import Hand, PlantEffects, Sensors, SimResult, Simulator

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..build import Controller

_RC = {1: "non-finite input", 2: "outside the workspace box", 3: "singular", 4: "non-finite result", 5: "bad params"}
#: State fields that are not dynamics of the loop: frozen estimates, Newton warm starts and their predictors.
_NOT_STATE = ("theta_hat", "qp", "qpd", "qfk", "qfkd", "cf_xd", "cf_f", "cf_W")   # cf_: feed frozen estimates only


def _at_rest(sim: Simulator, res: SimResult, contact: bool, window: float = 1.0) -> tuple[bool, float]:
    """Did the run end at rest (no fault, its last ``window`` seconds below 1 % saturated, joint speeds below
    0.02 rad/s; a soft wall behind 300 N s/m may still creep: close enough) and, for a push, in contact?  Also
    the saturated fraction of that window."""
    c = sim.controller
    last = res.t >= res.t[-1] - window
    tau_max = np.array(c.params.tau_max[:], dtype=float)
    sat = float(np.mean(np.any(np.abs(res.tau[last]) >= tau_max * (1 - 1e-12), axis=1)))
    pen = float(np.dot(c.get(c.params, "wall_normal"), res.x[-1]) - c.params.wall_offset)
    ok = not res.rc.any() and sat < 0.01 and np.max(np.abs(res.qd[-1])) < 0.02 and (not contact or pen > 0.0)
    return bool(ok), sat


def _why(sim: Simulator, res: SimResult, sat: float, contact: bool) -> str:
    """Why a run did not come to rest (for :func:`operating_point`'s message; the header's return codes)."""
    rc = int(res.rc[res.rc != 0][0]) if res.rc.any() else 0
    tm = ", ".join(f"{t:g}" for t in sim.controller.params.tau_max)
    return (f"the step faulted ({rc}: {_RC.get(rc, 'fault')})" if rc else
            f"the torque at tau_max ({tm}) in {100 * sat:.0f} % of its last second" if sat >= 0.01 else
            f"joint speeds {np.max(np.abs(res.qd[-1])):.2g} rad/s at its end" + (" or no contact" if contact else ""))


def _freeze(sim: Simulator, overrides: dict, th: np.ndarray) -> dict:
    """``overrides`` with the physical estimates frozen at ``th`` (theta0 = th, their Gamma 0); f_h* still adapts."""
    c = sim.controller
    arr = type(c.params.Gamma)
    live = bytes(c.params)   # the defaults' Gamma, without losing the parameters of the run just made
    c.default_params()
    gamma = [g if k == "exogenous" else 0.0
             for g, k in zip(overrides.get("Gamma", c.params.Gamma), sim.ctx["theta_kinds"])]
    ctypes.memmove(ctypes.addressof(c.params), live, len(live))
    return {**overrides, "theta0": arr(*th), "Gamma": arr(*gamma)}


def _continue(sim: Simulator, sc: ex.Scenario, res: SimResult, frozen: dict, hand: Hand | None, sensors: Sensors,
              seconds: float, plant_theta: ArrayLike | None, effects: PlantEffects | None, substeps: int) -> SimResult:
    """Continue the run that ended in ``res`` (the controller's state as it left it) for ``seconds`` in the same
    loop without quantization and sensor noise, the push held, the physical estimates set to ``frozen``'s
    theta0 and no longer adapting.  (The simulator starts its delay line empty: the torque is zero for
    ``delay`` samples, a small kick the loop settles from.)"""
    c = sim.controller
    ex.set_params(c.params, {k: frozen[k] for k in ("theta0", "Gamma")})
    for j, k in enumerate(sim.ctx["theta_kinds"]):
        if k != "exogenous":
            c.state.theta_hat[j] = frozen["theta0"][j]
    n = int(round(seconds / float(c.params.T)))
    fstar = np.tile(ex.scenario_force(sc, c.params, res.t[-1:], sim.ctx["nx"]), (n, 1))
    quiet = replace(sensors, counts_per_rev=0.0, force_noise=0.0, force_resolution=0.0)
    kw = {} if effects is None else {"effects": effects}
    return sim.run(fstar, res.q[-1], plant_theta=plant_theta, hand=hand or sc.hand, sensors=quiet,
                   substeps=substeps, qd0=res.qd[-1], **kw)


def _settle_from_sensed(sim: Simulator, sc: ex.Scenario, overrides: dict, hand: Hand | None, sensors: Sensors,
                        duration: float, q0, plant_theta, effects, estimates: str, substeps: int,
                        continuation: float, contact: bool, q_contact=None) -> tuple:
    """The sensed run and, with ``continuation`` > 0, its continuation without quantization (:func:`_continue`):
    ``(overrides with the frozen estimates, continuation run or None, settled, saturated fraction)``."""
    try:
        sensed = scenario_run(sim, sc, overrides, hand, sensors, duration, q0, plant_theta, effects, substeps,
                              q_contact)
    except RuntimeError:   # the sensed run left the assembly: keep the estimates of the ideal run
        return overrides, None, False, 0.0
    last = sensed.t >= sensed.t[-1] - 1.0
    th = sensed.theta_hat[-1] if estimates == "end" else sensed.theta_hat[last].mean(axis=0)
    if not np.all(np.isfinite(th)):
        return overrides, None, False, 0.0
    overrides = _freeze(sim, overrides, th)
    if continuation <= 0 or sensed.rc[-1]:
        return overrides, None, False, 0.0
    try:
        res = _continue(sim, sc, sensed, overrides, hand, sensors, continuation, plant_theta, effects, substeps)
    except RuntimeError:
        return overrides, None, False, 0.0
    # judged on its second half: its first samples see the sensed run's last torque replaced by a new one
    return (overrides, res, *_at_rest(sim, res, contact, 0.5 * continuation))


def operating_point(sim: Simulator, scenario: ex.Scenario | str, overrides: dict | None = None,
                    hand: Hand | None = None, duration: float = 3.0, plant_theta: ArrayLike | None = None,
                    sensors: Sensors | None = None, effects: PlantEffects | None = None,
                    q0: ArrayLike | None = None, estimates: str = "end", substeps: int = 4,
                    continuation: float = 0.0, q_contact: ArrayLike | None = None) -> dict:
    """Simulate ``scenario`` with ideal sensing and return the state at its end.

    ``q0``: the start configuration (default the workspace centre), or ``q_contact``: where the wall is met
    (see :func:`hapticgen.sim.experiments.run`).  The estimates theta_hat are frozen there.  With ``sensors``
    (and ``effects``) given, they are first taken from a run with those sensors (quantized encoders drive the
    mass estimates onto their bounds, and the loop's stability depends on where they sit): its last sample,
    or with ``estimates="window"`` their mean over its last second; the ideal-sensing run then settles with
    theta_hat fixed at those values.  With ``continuation`` > 0 the sensed run is first continued for so
    many seconds in its own loop without quantization (from its end state: no second impact transient to
    wait for); the ideal-sensing run from the start only if that does not come to rest.  A run from the start
    that does not come to rest is repeated with more wall damping (the equilibrium does not depend on it: at
    rest the wall's damper exerts no force).  ``substeps``: RK4 steps per sample of every run.

    Returns a dict with the plant's ``q``, ``qd``, the applied torque ``tau``, the measured force ``fh``, the
    constant exogenous force ``fstar``, the controller state (bytes of the struct) and the hand.  Raises
    RuntimeError when no run settles, naming why the last did not (a fault, the torque at ``tau_max``, motion).
    """
    sc = ex.SCENARIOS[scenario] if isinstance(scenario, str) else scenario
    ideal = Sensors(counts_per_rev=0, exact_velocity=True, delay=0)
    overrides = dict(overrides or {})
    c = sim.controller
    # a push against a wall in reach must end in contact
    contact = (sc.force == "push" and sc.amplitude > 0 and sc.params.get("ve_mode", 1) != 0
               and sc.params.get("wall_offset", 0.0) < 1.0)
    res, settled, sat, why = None, False, 0.0, "none ran"   # why: why the last run did not come to rest
    if sensors is not None and c.np:
        overrides, res, settled, sat = _settle_from_sensed(sim, sc, overrides, hand, sensors, duration, q0,
                                                           plant_theta, effects, estimates, substeps,
                                                           continuation, contact, q_contact)
    b_req = overrides.get("b_wall")
    for b_run in [] if settled else [None] if b_req is None else [b_req, 4.0 * b_req + 50.0, 16.0 * b_req + 400.0]:
        run_over = overrides if b_run is None else {**overrides, "b_wall": b_run}
        try:
            res = scenario_run(sim, sc, run_over, hand, ideal, duration, q0, plant_theta, None, substeps, q_contact)
        except RuntimeError as exc:
            why = str(exc)
            continue
        settled, sat = _at_rest(sim, res, contact)
        if settled:
            break
        why = _why(sim, res, sat, contact)
    if not settled:
        raise RuntimeError(f"operating point of {sc.name!r}: no settled run (with ideal sensing, even with more "
                           f"wall damping; the last: {why})")
    if b_req is not None:
        c.params.b_wall = b_req
    T = float(c.params.T)
    t_end = (round(duration / T) - 1) * T   # the last sample of a run from the start (a continuation holds it)
    fstar = ex.scenario_force(sc, c.params, np.array([t_end]), sim.ctx["nx"])[-1]
    return {"q": res.q[-1].copy(), "qd": res.qd[-1].copy(), "tau": res.tau[-1].copy(), "fh": res.fh[-1].copy(),
            "fstar": fstar, "state": bytes(c.state), "params": bytes(c.params),
            "hand": (hand or sc.hand).per_axis(sim.ctx["nx"]),
            "x": res.x[-1].copy(), "metrics": {"saturated_fraction": sat}, "scenario": sc.name}



def _real_fields(struct):
    """(name, length) of the real-valued fields of a ctypes struct that are loop states."""
    out = []
    for name, ctype in struct._fields_:
        array = issubclass(ctype, ctypes.Array)
        if name not in _NOT_STATE and (ctype._type_ if array else ctype) in (ctypes.c_double, ctypes.c_float):
            out.append((name, ctype._length_ if array else 1))
    return out



def _state_access(c: Controller, elems: list) -> tuple:
    """``(read, write)`` of the state elements ``elems`` ((field, index or None)) of ``c.state`` as one vector,
    through a numpy view of the struct's memory (every element is a real at an aligned offset)."""
    size = ctypes.sizeof(c.real)
    offsets = np.array([getattr(type(c.state), n).offset + (i or 0) * size for n, i in elems], dtype=int)
    if np.any(offsets % size):
        raise RuntimeError("linearization: a real field of the state struct is not aligned")
    view = np.ctypeslib.as_array((c.real * (ctypes.sizeof(c.state) // size)).from_address(ctypes.addressof(c.state)))
    idx = offsets // size

    def read() -> np.ndarray:
        return view[idx].astype(float)

    def write(z: np.ndarray) -> None:
        view[idx] = z

    return read, write


def controller_jacobians(c: Controller, op: dict, overrides: dict, reduce: bool = True,
                         kinds: Sequence[str] = ()) -> tuple:
    """Linearize the compiled step at the operating point: (Az, Bz, Cz, Dz, names).

    The physical estimates are frozen (their Gamma set to 0); the exogenous force estimates
    (``kinds`` of the base parameters, "exogenous") keep adapting and are states of the loop: with a
    constant regressor column they are a linear integrator of s, as fast as Gamma_f makes them.
    """
    nq = c.nq
    elems = []
    for name, ln in _real_fields(type(c.state)):
        elems += [(name, i) for i in range(ln)] if hasattr(getattr(c.state, name), "__len__") else [(name, None)]
    elems += [("theta_hat", j) for j, k in enumerate(kinds) if k == "exogenous"]
    names = tuple(n if i is None else f"{n}[{i}]" for n, i in elems)
    base_state = op["state"]
    params = type(c.params).from_buffer_copy(op["params"])
    ex.set_params(params, overrides)
    gamma = [g if (j < len(kinds) and kinds[j] == "exogenous") else 0.0 for j, g in enumerate(params.Gamma)]
    params.Gamma = (type(params.Gamma))(*gamma)
    saved = bytes(c.params)
    ctypes.memmove(ctypes.addressof(c.params), ctypes.addressof(params), ctypes.sizeof(params))

    read_z, write_z = _state_access(c, elems)
    # the compiled step called directly on preallocated inputs (84 calls per linearization of a 2-DOF device)
    fn = getattr(c.lib, f"{c.ctx['prefix']}_step")
    fn.restype = ctypes.c_int
    yin, tau_out = np.zeros(2 * nq + c.nx, dtype=c.np_real), np.zeros(nq, dtype=c.np_real)
    ptr = ctypes.POINTER(c.real)
    args = (ctypes.byref(c.state), ctypes.byref(c.params), yin[:nq].ctypes.data_as(ptr),
            yin[nq:2 * nq].ctypes.data_as(ptr), yin[2 * nq:].ctypes.data_as(ptr), tau_out.ctypes.data_as(ptr))

    sensed = _sensed(c)

    def step(z, y):
        ctypes.memmove(ctypes.addressof(c.state), base_state, len(base_state))
        write_z(z)
        yin[:] = sensed(y)
        rc = fn(*args)
        if rc:
            raise RuntimeError(f"linearization: the controller step faulted (rc {rc}) near the operating point")
        return read_z(), tau_out.astype(float)

    try:
        ctypes.memmove(ctypes.addressof(c.state), base_state, len(base_state))
        z0 = read_z()
        y0 = np.concatenate([op["q"], np.zeros(nq), op["fh"]])
        nz, ny = len(z0), len(y0)
        Az, Cz = np.zeros((nz, nz)), np.zeros((nq, nz))
        Bz, Dz = np.zeros((nz, ny)), np.zeros((nq, ny))
        for j in range(nz):
            h = 1e-6 * max(1.0, abs(z0[j]))
            e = np.zeros(nz)
            e[j] = h
            zp, tp = step(z0 + e, y0)
            zm, tm = step(z0 - e, y0)
            Az[:, j], Cz[:, j] = (zp - zm) / (2 * h), (tp - tm) / (2 * h)
        for j in range(ny):
            h = 1e-6 * max(1.0, abs(y0[j]))
            e = np.zeros(ny)
            e[j] = h
            zp, tp = step(z0, y0 + e)
            zm, tm = step(z0, y0 - e)
            Bz[:, j], Dz[:, j] = (zp - zm) / (2 * h), (tp - tm) / (2 * h)
    finally:
        ctypes.memmove(ctypes.addressof(c.params), saved, len(saved))
        ctypes.memmove(ctypes.addressof(c.state), base_state, len(base_state))
    if not reduce:
        return Az, Bz, Cz, Dz, names
    # keep the states that reach the torque, directly or through other states (the rest, e.g. the
    # fields of another VE mode or logged signals, are carried along unchanged and never feed back)
    tol = 1e-12 * max(1.0, np.abs(Az).max(), np.abs(Cz).max())
    keep = set(np.flatnonzero(np.abs(Cz).max(axis=0) > tol))
    while True:
        more = {j for j in range(nz) if j not in keep and np.abs(Az[sorted(keep), j]).max(initial=0.0) > tol}
        if not more:
            break
        keep |= more
    keep = sorted(keep)
    return Az[np.ix_(keep, keep)], Bz[keep], Cz[:, keep], Dz, tuple(names[j] for j in keep)



def _sensed(c: Controller) -> Callable[[np.ndarray], np.ndarray]:
    """``y -> y``, or, where the motors are not the coordinates, ``[q, qd, fh] -> [q_a(q), J_a(q) qd, fh]``: what the
    step reads (hapticgen.model.motors)."""
    if not c.ctx.get("motors"):
        return lambda y: y
    nq = c.nq

    def motors(y: np.ndarray) -> np.ndarray:
        rc, qa, qda, _ = c.motors(y[:nq], y[nq:2 * nq])
        if rc:
            raise RuntimeError(f"linearization: the motors' closure failed (rc {rc}) near the operating point")
        return np.concatenate([qa, qda, y[2 * nq:]])

    return motors


def _geometry(c: Controller, theta: np.ndarray):
    """``kin(q) -> (x, J, P)`` with ``P = M^-1 J^T`` (qdd is affine in the external force), once per configuration."""
    nq, nx = c.nq, c.nx
    memo = {}

    def kin(q: np.ndarray) -> tuple:
        key = q.tobytes()
        if key not in memo:
            rc, x, J = c.kinematics(q)
            if rc:
                raise RuntimeError("linearization: the plant left its assembly near the operating point")
            _, a0 = c.forward_dynamics(q, np.zeros(nq), np.zeros(nq), np.zeros(nx), theta=theta)
            P = np.zeros((nq, nx))
            for a in range(nx):
                _, ae = c.forward_dynamics(q, np.zeros(nq), np.zeros(nq), np.eye(nx)[a], theta=theta)
                P[:, a] = ae - a0
            memo[key] = (x, J, P)
        return memo[key]

    return kin


def plant_jacobians(sim: Simulator, op: dict, effects: PlantEffects, plant_theta: ArrayLike | None = None) -> tuple:
    """Continuous plant with the hand attached, linearized at (q, qd = 0, tau_op)."""
    c = sim.controller
    nq, nx = c.nq, c.nx
    theta = sim.nominal_theta if plant_theta is None else np.asarray(plant_theta, dtype=float)
    hand = op["hand"].per_axis(nx)
    MH, BH, KH = (np.asarray(v, dtype=float) for v in (hand.mass, hand.damping, hand.stiffness))
    _, x_start, _ = c.kinematics(np.asarray(sim.ctx["start"], dtype=float))
    x0 = x_start  # the hand's rest position: the run's start (as in the simulator)

    kin = _geometry(c, theta)
    # the controller's outputs are motor torques where a transmission is declared (the plant takes A^T tau) or
    # where the motors are other joints than the coordinates (J_a(q)^T tau, differentiated with q below)
    from_motor = sim.from_motor if sim.from_motor is not None else np.eye(nq)
    motors = bool(c.ctx.get("motors"))

    def to_plant(q, tau):
        if motors:
            return c.motors(q, np.zeros(nq))[3].T @ tau
        return from_motor @ tau

    def accel(q, qd, tau, fstar):
        """qdd and the measured hand force, the hand attached rigidly (J-dot qd neglected: qd = 0 at the op)."""
        x, J, P = kin(q)
        fk = fstar - BH * (J @ qd) - KH * (x - x0)
        rc, a0 = c.forward_dynamics(q, qd, to_plant(q, tau), np.zeros(nx), theta=theta)
        # (I + P M_H J) qdd = a0 + P fk
        qdd = np.linalg.solve(np.eye(nq) + P @ (MH[:, None] * J), a0 + P @ fk)
        fh = fk - MH * (J @ qdd)
        return qdd, fh, x, J

    q0, tau0, f0 = op["q"], op["tau"], op["fstar"]
    amp = effects.amplifier_tau > 0
    nxp = 2 * nq + (nq if amp else 0)
    Ac, Bc, Ec = np.zeros((nxp, nxp)), np.zeros((nxp, nq)), np.zeros((nxp, nx))
    Cf, Df, Ff = np.zeros((nx, nxp)), np.zeros((nx, nq)), np.zeros((nx, nx))
    Ac[:nq, nq:2 * nq] = np.eye(nq)
    hq = 1e-7
    for j in range(nq):                       # d/dq and d/dqd
        for col, off in ((j, 0), (nq + j, 1)):
            e = np.zeros(nq)
            e[j] = hq
            if off == 0:
                ap, fp, _, _ = accel(q0 + e, np.zeros(nq), tau0, f0)
                am, fm, _, _ = accel(q0 - e, np.zeros(nq), tau0, f0)
            else:
                ap, fp, _, _ = accel(q0, e, tau0, f0)
                am, fm, _, _ = accel(q0, -e, tau0, f0)
            Ac[nq:2 * nq, col] = (ap - am) / (2 * hq)
            Cf[:, col] = (fp - fm) / (2 * hq)
    G = np.zeros((nq, nq))
    for j in range(nq):                       # d/dtau
        e = np.zeros(nq)
        e[j] = 1e-4
        ap, fp, _, _ = accel(q0, np.zeros(nq), tau0 + e, f0)
        am, fm, _, _ = accel(q0, np.zeros(nq), tau0 - e, f0)
        G[:, j] = (ap - am) / 2e-4
        Df[:, j] = (fp - fm) / 2e-4
    for a in range(nx):                       # d/df*
        e = np.zeros(nx)
        e[a] = 1e-4
        ap, fp, _, _ = accel(q0, np.zeros(nq), tau0, f0 + e)
        am, fm, _, _ = accel(q0, np.zeros(nq), tau0, f0 - e)
        Ec[nq:2 * nq, a] = (ap - am) / 2e-4
        Ff[:, a] = (fp - fm) / 2e-4
    if amp:   # the torque reaches the joints through tau_a' = (u - tau_a) / tau_amp
        ta = slice(2 * nq, 3 * nq)
        Ac[nq:2 * nq, ta] = G
        Ac[ta, ta] = -np.eye(nq) / effects.amplifier_tau
        Bc[ta, :] = np.eye(nq) / effects.amplifier_tau
        Cf_t, Df = Df.copy(), np.zeros((nx, nq))
        Cf[:, ta] = Cf_t
    else:
        Bc[nq:2 * nq, :] = G
    _, J, _ = kin(q0)
    Cq = np.hstack([np.eye(nq), np.zeros((nq, nxp - nq))])
    Cv = np.hstack([np.zeros((nq, nq)), np.eye(nq), np.zeros((nq, nxp - 2 * nq))])
    Cx, Cxd = J @ Cq, J @ Cv
    return Ac, Bc, Ec, Cq, Cv, Cf, Df, Ff, Cx, Cxd

