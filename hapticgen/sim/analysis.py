r"""Analysis stage: the sampled closed loop linearized, Z-width maps, rendered impedance.

The paper proves stability in continuous time and leaves the discrete-time bound open.  This module
linearizes the loop *as it runs*: the generated controller step (the compiled C, differentiated by
central differences, with the physical estimates frozen where a run with the same sensors left
them and the exogenous-force estimates f_h* still adapting: they are a fast integrator of s, part
of the loop's dynamics, not a slowly varying parameter), the device with the hand of eq. (2)
attached (the generated forward dynamics and kinematics, differentiated likewise), optional
first-order amplifier lag, the zero-order hold (exact discretization by the matrix exponential),
the generated velocity estimator (backward difference and first-order low-pass), and a
computation delay of ``d`` whole samples.  Per sample ``k`` (the order of the simulator,
``templates/sim.c.j2``):

.. math::

    q_k &= C_q x_k, \quad f_{h,k} = C_f x_k + D_f u_{k-1} \\
    v_k &= (1 - g) v_{k-1} + (g / T)(q_k - q_{k-1}), \quad g = 1 - e^{-\omega_v T} \\
    z_{k+1} &= A_z z_k + B_z [q_k; v_k; f_{h,k}], \quad
    \tau_k = C_z z_k + D_z [q_k; v_k; f_{h,k}] \\
    u_k &= \tau_{k-d}, \quad x_{k+1} = A_d x_k + B_d u_k

with ``x`` the plant state (independent joint positions and velocities, amplifier torques) and
``z`` the controller's real-valued state (VE tool, filters, the f_h* estimates; not the frozen
physical estimates, not the Newton warm start).  The linearization point is the end of a
simulated run with ideal sensing (a constant push held against the wall, or rest in free
motion), so contact modes and the frozen estimates are those the controller actually reaches.
Encoder quantization, saturation and friction's nonlinearity are outside the linear model by
construction.

At a fixed operating point the loop is affine in the wall's damping (the wall force is
``k pen + b v`` in contact, and ``v = 0`` at rest), so a Z-width map linearizes twice per stiffness
(one operating point each: the penetration is push / k) and then only computes eigenvalues,
``A(b) = A_0 + (b - b_0) A_b``.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, field

import numpy as np

from .simulate import Hand, PlantEffects, Sensors

DEFAULT_SENSORS = Sensors()
NO_EFFECTS = PlantEffects()

#: Controller state fields that are not dynamics of the loop: frozen estimates and Newton warm starts.
_NOT_STATE = ("theta_hat", "qp", "qpd")


def spectral_radius(A: np.ndarray) -> float:
    """Largest ``|lambda|`` of ``A`` over the eigenvalues not within 1e-6 of ``z = 1``.

    Eigenvalues at exactly 1 are the rigid-body modes of a device free to drift along an axis with
    no hand stiffness and no wall (position integrators): marginal, not a growing oscillation.
    """
    ev = np.linalg.eigvals(A) if A.size else np.zeros(0)
    ev = ev[np.abs(ev - 1.0) >= 1e-6]
    return float(np.max(np.abs(ev))) if ev.size else 0.0


@dataclass(frozen=True)
class LinearLoop:
    """The sampled closed loop linearized at an operating point.

    Attributes
    ----------
    A : ndarray, shape (N, N)
        State matrix of the sample-to-sample map (deviations from the operating point).
    B : ndarray, shape (N, NX)
        Input: the exogenous hand force ``f_h*`` (held over the sample).
    C : ndarray, shape (3 NX, N)
        Outputs at the sampling instant: task position ``x``, velocity ``xd`` and the measured hand
        force ``f_h`` (rows ``[x; xd; f_h]``).
    D : ndarray, shape (3 NX, NX)
    dt : float
        Sample period T.
    names : tuple of str
        One name per state.
    info : dict
        The operating point and the linearization settings.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    names: tuple
    info: dict = field(default_factory=dict, compare=False)

    @property
    def spectral_radius(self) -> float:
        """Largest eigenvalue magnitude of ``A`` (stable below 1), not counting eigenvalues at z = 1
        (see :func:`spectral_radius`)."""
        return spectral_radius(self.A)

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0 - 1e-9

    def ss(self):
        """The loop as a discrete-time ``control.StateSpace`` (input f_h*, outputs [x; xd; f_h])."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, self.dt)


@dataclass(frozen=True)
class _Parts:
    """The pieces of the loop, each linear: plant (continuous), controller (discrete), sensors."""

    Ac: np.ndarray      # continuous plant: xdot = Ac x + Bc u + Ec f*
    Bc: np.ndarray
    Ec: np.ndarray
    Cq: np.ndarray      # q = Cq x
    Cv: np.ndarray      # qd = Cv x (exact velocity)
    Cf: np.ndarray      # f_h = Cf x + Df u_held + Ff f*
    Df: np.ndarray
    Ff: np.ndarray
    Cx: np.ndarray      # task x = Cx x, xd = Cxd x
    Cxd: np.ndarray
    Az: np.ndarray      # controller: z' = Az z + Bz y, tau = Cz z + Dz y, y = [q; v; f]
    Bz: np.ndarray
    Cz: np.ndarray
    Dz: np.ndarray
    znames: tuple


def operating_point(sim, scenario, overrides: dict | None = None, hand: Hand | None = None,
                    duration: float = 3.0, plant_theta=None, sensors: Sensors | None = None,
                    effects: PlantEffects | None = None):
    """Simulate ``scenario`` with ideal sensing and return the state at its end.

    The estimates theta_hat are frozen there.  With ``sensors`` (and ``effects``) given, they are
    first taken from a run with those sensors (quantized encoders drive the mass estimates onto
    their bounds, and the loop's stability depends on where they sit); the ideal-sensing run then
    settles with theta_hat fixed at those values.

    Returns a dict with the plant's ``q``, ``qd``, the applied torque ``tau``, the measured
    force ``fh``, the constant exogenous force ``fstar``, the controller state (bytes of the
    struct) and the hand.
    """
    from . import experiments as ex

    sc = ex.SCENARIOS[scenario] if isinstance(scenario, str) else scenario
    ideal = Sensors(counts_per_rev=0, exact_velocity=True, delay=0)
    overrides = dict(overrides or {})
    c = sim.controller
    # a push against a wall in reach must end in contact
    contact = (sc.force == "push" and sc.amplitude > 0 and sc.params.get("ve_mode", 1) != 0
               and sc.params.get("wall_offset", 0.0) < 1.0)
    if sensors is not None and c.np:
        try:
            res, _ = ex.run(sc, sim, overrides=overrides, hand=hand, sensors=sensors, duration=duration,
                            plant_theta=plant_theta, effects=effects)
            th = res.theta_hat[-1]
        except RuntimeError:   # the sensed run left the assembly: keep the estimates of the ideal run
            th = None
        if th is not None and np.all(np.isfinite(th)):
            # physical estimates frozen where the sensed run left them; f_h* still adapts to the push
            arr = type(c.params.Gamma)
            c.default_params()
            gamma = [g if k == "exogenous" else 0.0 for g, k in zip(c.params.Gamma, sim.ctx["theta_kinds"])]
            overrides = {**overrides, "theta0": arr(*th), "Gamma": arr(*gamma)}
    # the equilibrium does not depend on the wall's damping (at rest it exerts no force): if the run
    # does not settle, settle it with more damping, then restore the requested value
    b_req = overrides.get("b_wall")
    for b_run in ([None] if b_req is None else [b_req, 4.0 * b_req + 50.0, 16.0 * b_req + 400.0]):
        run_over = overrides if b_run is None else {**overrides, "b_wall": b_run}
        try:
            res, m = ex.run(sc, sim, overrides=run_over, hand=hand, sensors=ideal, duration=duration,
                            plant_theta=plant_theta)
        except RuntimeError:
            continue
        # near rest at the end (a soft wall behind 300 N s/m may still creep: that is close enough),
        # and a push must end in contact with the wall
        pen = float(np.dot(c.get(c.params, "wall_normal"), res.x[-1]) - c.params.wall_offset)
        settled = (not res.rc.any() and m["saturated_fraction"] < 0.01 and np.max(np.abs(res.qd[-1])) < 0.02
                   and (not contact or pen > 0.0))
        if settled:
            break
    else:
        raise RuntimeError(f"operating point of {sc.name!r}: no settled run (with ideal sensing, even with more "
                           "wall damping)")
    if b_req is not None:
        c.params.b_wall = b_req
    T = float(c.params.T)
    t = np.arange(len(res.t)) * T
    from .experiments import force_profile

    fstar = force_profile(sc.force, sc.amplitude, t, sim.ctx["nx"])[-1]
    return {"q": res.q[-1].copy(), "qd": res.qd[-1].copy(), "tau": res.tau[-1].copy(), "fh": res.fh[-1].copy(),
            "fstar": fstar, "state": bytes(c.state), "params": bytes(c.params), "hand": hand or sc.hand,
            "x": res.x[-1].copy(), "metrics": m, "scenario": sc.name}


def _real_fields(struct):
    """(name, length) of the real-valued fields of a ctypes struct that are loop states."""
    out = []
    for name, ctype in struct._fields_:
        array = issubclass(ctype, ctypes.Array)
        if name not in _NOT_STATE and (ctype._type_ if array else ctype) in (ctypes.c_double, ctypes.c_float):
            out.append((name, ctype._length_ if array else 1))
    return out


def _controller_jacobians(c, op, overrides: dict, reduce: bool = True, kinds=()):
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
    for k, v in overrides.items():
        setattr(params, k, v)
    gamma = [g if (j < len(kinds) and kinds[j] == "exogenous") else 0.0 for j, g in enumerate(params.Gamma)]
    params.Gamma = (type(params.Gamma))(*gamma)
    saved = bytes(c.params)
    ctypes.memmove(ctypes.addressof(c.params), ctypes.addressof(params), ctypes.sizeof(params))

    def read_z(st):
        return np.array([getattr(st, n) if i is None else getattr(st, n)[i] for n, i in elems], dtype=float)

    def write_z(st, z):
        for (n, i), v in zip(elems, z):
            if i is None:
                setattr(st, n, v)
            else:
                getattr(st, n)[i] = v

    def step(z, y):
        ctypes.memmove(ctypes.addressof(c.state), base_state, len(base_state))
        write_z(c.state, z)
        rc, tau = c.step(y[:nq], y[nq:2 * nq], y[2 * nq:])
        if rc:
            raise RuntimeError(f"linearization: the controller step faulted (rc {rc}) near the operating point")
        return read_z(c.state), tau

    try:
        st0 = type(c.state).from_buffer_copy(base_state)
        z0 = read_z(st0)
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


def _plant_jacobians(sim, op, effects: PlantEffects, plant_theta=None):
    """Continuous plant with the hand attached, linearized at (q, qd = 0, tau_op)."""
    c = sim.controller
    nq, nx = c.nq, c.nx
    theta = sim.nominal_theta if plant_theta is None else np.asarray(plant_theta, dtype=float)
    hand = op["hand"]
    MH, BH, KH = (np.asarray(v, dtype=float) for v in (hand.mass, hand.damping, hand.stiffness))
    _, x_start, _ = c.kinematics(np.asarray(sim.ctx["start"], dtype=float))
    x0 = x_start  # the hand's rest position: the run's start (as in the simulator)

    def kin(q):
        rc, x, J = c.kinematics(q)
        if rc:
            raise RuntimeError("linearization: the plant left its assembly near the operating point")
        return x, J

    def accel(q, qd, tau, fstar):
        """qdd and the measured hand force, the hand attached rigidly (J-dot qd neglected: qd = 0 at the op)."""
        x, J = kin(q)
        fk = fstar - BH * (J @ qd) - KH * (x - x0)
        rc, a0 = c.forward_dynamics(q, qd, tau, np.zeros(nx), theta=theta)
        P = np.zeros((nq, nx))
        for a in range(nx):
            e = np.zeros(nx)
            e[a] = 1.0
            _, ae = c.forward_dynamics(q, qd, tau, e, theta=theta)
            P[:, a] = ae - a0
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
    _, J = kin(q0)
    Cq = np.hstack([np.eye(nq), np.zeros((nq, nxp - nq))])
    Cv = np.hstack([np.zeros((nq, nq)), np.eye(nq), np.zeros((nq, nxp - 2 * nq))])
    Cx, Cxd = J @ Cq, J @ Cv
    return Ac, Bc, Ec, Cq, Cv, Cf, Df, Ff, Cx, Cxd


def _zoh(Ac, Bc, T):
    from scipy.linalg import expm

    n, m = Bc.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = Ac, Bc
    E = expm(M * T)
    return E[:n, :n], E[:n, n:]


def _assemble(parts: _Parts, T: float, sensors: Sensors):
    """The sample-to-sample map of the loop (see the module docstring) as (A, B, C, D, names)."""
    p = parts
    nxp, nq = p.Ac.shape[0], p.Cq.shape[0]
    nx = p.Cx.shape[0]
    nz = p.Az.shape[0]
    d = int(sensors.delay)
    Ad, Bd = _zoh(p.Ac, p.Bc, T)
    _, Ed = _zoh(p.Ac, p.Ec, T)
    # state: [x_p, u_held, q_prev, v, z, buffer tau_{k-1} .. tau_{k-d}]
    sizes = [("x", nxp), ("u", nq), ("qprev", nq), ("v", nq), ("z", nz), ("buf", d * nq)]
    idx, k = {}, 0
    for name, n in sizes:
        idx[name] = slice(k, k + n)
        k += n
    N = k
    g = 1.0 - np.exp(-sensors.velocity_bandwidth * T)

    def update(X, fstar):
        xp, uh, qp, v, z = (X[idx[n]] for n in ("x", "u", "qprev", "v", "z"))
        buf = X[idx["buf"]].reshape(d, nq) if d else np.zeros((0, nq))
        q = p.Cq @ xp
        f = p.Cf @ xp + p.Df @ uh + p.Ff @ fstar
        vk = p.Cv @ xp if sensors.exact_velocity else (1 - g) * v + (g / T) * (q - qp)
        y = np.concatenate([q, vk, f])
        z1 = p.Az @ z + p.Bz @ y
        tau = p.Cz @ z + p.Dz @ y
        u = buf[d - 1] if d else tau
        newbuf = np.vstack([tau[None, :], buf[:-1]]) if d else buf
        x1 = Ad @ xp + Bd @ u + Ed @ fstar
        out = np.concatenate([x1, u, q, vk, z1, newbuf.ravel()])
        yo = np.concatenate([p.Cx @ xp, p.Cxd @ xp, f])
        return out, yo

    A, C = np.zeros((N, N)), np.zeros((3 * nx, N))
    for j in range(N):
        e = np.zeros(N)
        e[j] = 1.0
        A[:, j], C[:, j] = update(e, np.zeros(nx))
    B, D = np.zeros((N, nx)), np.zeros((3 * nx, nx))
    for a in range(nx):
        e = np.zeros(nx)
        e[a] = 1.0
        B[:, a], D[:, a] = update(np.zeros(N), e)
    names = ([f"plant[{i}]" for i in range(nxp)] + [f"u_held[{i}]" for i in range(nq)]
             + [f"q_prev[{i}]" for i in range(nq)] + [f"v_est[{i}]" for i in range(nq)] + list(p.znames)
             + [f"tau_delay[{j}][{i}]" for j in range(d) for i in range(nq)])
    return A, B, C, D, tuple(names)


def linearize(sim, scenario="wall", overrides: dict | None = None, hand: Hand | None = None,
              sensors: Sensors = DEFAULT_SENSORS, effects: PlantEffects = NO_EFFECTS, op: dict | None = None,
              duration: float = 3.0, reduce: bool = True) -> LinearLoop:
    """Linearize the sampled closed loop of ``sim`` (a :class:`hapticgen.simulate.Simulator`).

    Parameters
    ----------
    sim : Simulator
    scenario : str or Scenario
        Where to linearize: the state at the end of this scenario's run with ideal sensing
        (``wall``: the 5 N push held against the wall).
    overrides : dict
        Controller parameters (e.g. ``k_wall``, ``b_wall``, ``m_tool``), for the run and the loop.
    hand : Hand
        Default: the scenario's hand.
    sensors : Sensors
        Velocity estimate (``exact_velocity``, ``velocity_bandwidth``) and ``delay`` of the loop;
        quantization and noise are not part of a linear model.
    effects : PlantEffects
        ``amplifier_tau`` (first-order lag); the compliant handle is not modelled here.
    op : dict
        A precomputed :func:`operating_point` (the run is then skipped).
    reduce : bool
        Keep only the controller states that reach the torque (default); otherwise every real field
        of the state struct but theta_hat and the Newton warm start (the same states at any
        parameter values, as :func:`zwidth_map` needs).

    Returns
    -------
    LinearLoop
    """
    overrides = dict(overrides or {})
    if op is None:
        op = operating_point(sim, scenario, overrides, hand, duration, sensors=sensors, effects=effects)
    Ac, Bc, Ec, Cq, Cv, Cf, Df, Ff, Cx, Cxd = _plant_jacobians(sim, op, effects)
    Az, Bz, Cz, Dz, zn = _controller_jacobians(sim.controller, op, overrides, reduce, sim.ctx["theta_kinds"])
    parts = _Parts(Ac, Bc, Ec, Cq, Cv, Cf, Df, Ff, Cx, Cxd, Az, Bz, Cz, Dz, zn)
    T = float(sim.controller.params.T)
    A, B, C, D, names = _assemble(parts, T, sensors)
    return LinearLoop(A, B, C, D, T, names, {"op": op, "sensors": sensors, "effects": effects,
                                              "overrides": overrides})


def zwidth_map(sim, ks, bs, scenario="wall", b0: float | None = None, **kwargs):
    """Spectral radius of the linearized loop over a grid of wall stiffness ``ks`` and damping ``bs``.

    Per stiffness, one operating point (the push held against that wall) and two linearizations,
    at ``b0`` and ``b0 + db``: at a fixed operating point (at rest, so the wall's damping force is
    zero) the loop is affine in ``b``, ``A(b) = A_0 + (b - b_0) A_b``, so each grid point costs
    one eigenvalue computation.  Returns ``rho`` of shape ``(len(bs), len(ks))`` (stable where < 1;
    see :func:`spectral_radius`; ``inf`` where no run settled at that wall, so there is no operating
    point) and the loops at ``b0`` (None there).
    """
    from . import experiments as ex

    sc = ex.for_controller(ex.SCENARIOS[scenario] if isinstance(scenario, str) else scenario, sim.ctx["controller"])
    c = sim.controller
    c.default_params()
    b0 = float(c.params.b_wall if b0 is None else b0)
    db = 0.1 * max(b0, 1.0)
    over = dict(kwargs.pop("overrides", {}) or {})
    rho = np.zeros((len(bs), len(ks)))
    loops = []
    for j, k in enumerate(ks):
        base = {**over, "k_wall": float(k), "b_wall": b0}
        try:
            L0 = linearize(sim, sc, overrides=base, reduce=False, **kwargs)
        except RuntimeError:      # no settled operating point at this wall: reported as unstable
            rho[:, j] = np.inf
            loops.append(None)
            continue
        Lb = linearize(sim, sc, overrides={**base, "b_wall": b0 + db}, op=L0.info["op"], reduce=False, **kwargs)
        Ab = (Lb.A - L0.A) / db
        for i, b in enumerate(bs):
            rho[i, j] = spectral_radius(L0.A + (b - b0) * Ab)
        loops.append(L0)
    return rho, loops


def largest_stable_stiffness(sim, b_wall: float, k_lo: float = 500.0, k_hi: float = 200000.0,
                             iterations: int = 12, scenario="wall", **kwargs) -> float:
    """The linear model's largest stable wall stiffness at damping ``b_wall``: bisection in log k
    on ``[k_lo, k_hi]`` (one stability boundary assumed, as
    :func:`hapticgen.experiments.largest_stable_stiffness`); ``k_lo`` if even that is unstable,
    ``k_hi`` if that is stable."""

    def stable(k):
        try:
            rho, _ = zwidth_map(sim, [k], [b_wall], scenario=scenario, b0=b_wall, **kwargs)
        except RuntimeError:       # the operating-point run faulted or left the assembly
            return False
        return rho[0, 0] < 1.0 - 1e-9

    if not stable(k_lo):
        return float(k_lo)
    if stable(k_hi):
        return float(k_hi)
    lo, hi = np.log(k_lo), np.log(k_hi)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(np.exp(mid)) else (lo, mid)
    return float(np.exp(lo))


def rendered_impedance(loop: LinearLoop, freqs, axis: int = 0) -> np.ndarray:
    """The impedance the hand feels along ``axis``, ``Z = f_h / xd`` at ``e^{j w T}``, for ``freqs`` in Hz.

    The device and its controller are a one-port between the hand's force and the handle's motion,
    whatever drives it: Z is the ratio of the two responses to the exogenous force f_h*.
    """
    nx = loop.B.shape[1]
    z = np.exp(1j * 2 * np.pi * np.asarray(freqs, dtype=float) * loop.dt)
    N = loop.A.shape[0]
    out = np.zeros(len(z), dtype=complex)
    for i, zi in enumerate(z):
        X = np.linalg.solve(zi * np.eye(N) - loop.A, loop.B[:, axis])
        v = loop.C[nx + axis] @ X + loop.D[nx + axis, axis]
        f = loop.C[2 * nx + axis] @ X + loop.D[2 * nx + axis, axis]
        out[i] = f / v
    return out


def _rest_scenario(controller: str):
    """At rest in free space, held by a compliant hand (the operating point of free-motion analysis)."""
    from . import experiments as ex

    params = {"ve_mode": 0} if controller == "admittance" else {"wall_offset": 10.0}
    return ex.Scenario("rest", controller, "at rest in free space", 1.0, "push", 0.0, params,
                       Hand((0.1, 0.1), (2.0, 2.0), (100.0, 100.0)))


def min_stable_tool_mass(sim, T: float | None = None, hand: Hand | None = None, sensors: Sensors = DEFAULT_SENSORS,
                         effects: PlantEffects = NO_EFFECTS, m_lo: float = 1e-3, m_hi: float = 2.0,
                         iterations: int = 16, overrides: dict | None = None) -> float:
    r"""The smallest virtual tool mass the linearized free-motion loop renders stably, at sample period ``T``.

    Admittance: ``m_tool``; impedance: ``(A C)^{-1}``, varied through ``A`` at the default ``C``
    (and ``beta``).  The bound the paper leaves to future work.  Bisection in log m on
    ``[m_lo, m_hi]`` assuming one boundary (stable above it); ``m_hi`` if even that is unstable.
    ``overrides``: other controller parameters (e.g. ``Kd``, ``Lambda`` as ctypes arrays).
    """
    controller = sim.ctx["controller"]
    if controller not in ("admittance", "impedance"):
        raise ValueError(f"min_stable_tool_mass: needs the admittance or impedance controller, found {controller}")
    sc = _rest_scenario(controller)
    if hand is not None:
        sc = type(sc)(sc.name, sc.controller, sc.description, sc.duration, sc.force, sc.amplitude, sc.params, hand)
    c = sim.controller
    c.default_params()
    C = float(c.params.C)
    base = {**(overrides or {}), **({} if T is None else {"T": float(T)})}
    op = operating_point(sim, sc, base, None, 1.0)

    def stable(m):
        over = {**base, "m_tool": m} if controller == "admittance" else {**base, "A": 1.0 / (m * C)}
        L = linearize(sim, sc, overrides=over, sensors=sensors, effects=effects, op=op, reduce=False)
        return L.spectral_radius < 1.0 - 1e-9

    if not stable(m_hi):
        return float(m_hi)
    if stable(m_lo):
        return float(m_lo)
    lo, hi = np.log(m_lo), np.log(m_hi)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if stable(np.exp(mid)) else (mid, hi)
    return float(np.exp(hi))


def passive(Z: np.ndarray, rel_tol: float = 1e-3) -> bool:
    """Passivity of a rendered one-port on the frequencies it was evaluated at: ``Re Z(e^{jwT}) >= 0``
    (to ``rel_tol |Z|``: a pure mass has ``Re Z = 0``)."""
    return bool(np.all(np.real(Z) >= -rel_tol * np.abs(Z)))


def passivity_limit(loop: LinearLoop, freqs, axis: int = 0, rel_tol: float = 1e-3) -> float:
    """The lowest of ``freqs`` [Hz] at which the rendered impedance is not passive
    (``Re Z < -rel_tol |Z|``); ``inf`` if it is passive at all of them."""
    freqs = np.asarray(freqs, dtype=float)
    Z = rendered_impedance(loop, freqs, axis)
    bad = np.real(Z) < -rel_tol * np.abs(Z)
    return float(freqs[np.argmax(bad)]) if bad.any() else float("inf")
