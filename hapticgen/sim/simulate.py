r"""Simulation stage: the generated controller in closed loop with a separately parameterized plant.

The loop runs in C (``templates/sim.c.j2`` compiled with the generated controller): per sample the
sensors read the plant (encoder quantization, backward-difference velocity with a first-order
low-pass, force-sensor noise and resolution), ``<prefix>_step`` computes the torque, which is held
(zero-order hold, optionally one sample late) while fixed-step RK4 integrates

.. math::

    (M + J^T M_H J)\,\ddot q = \tau - C\dot q - F\dot q - G
        + J^T\,(f_h^* - M_H \dot J\dot q - F_{dH}\dot x - K_H (x - x_{H0})),

the device with the hand of eq. (2) attached to the handle (rigidly; or through a compliant handle,
a structural mode, and with first-order amplifier dynamics: :class:`PlantEffects`).  The plant's physical parameters are
separate from the controller's nominal ones (``plant_theta``).  The measured hand force is the force
between hand and device, ``f_h = f_h^* - M_H \ddot x - F_{dH}\dot x - K_H (x - x_{H0})``.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..build import build
from ..codegen.render import render_sim

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


def _per_axis(name: str, value: float | Sequence[float], n_axes: int) -> tuple:
    """``value`` as one float per axis: a number on every axis; a sequence gives the axes in order, its last
    entry repeated along the further axes (entries beyond ``n_axes`` are not used)."""
    if np.ndim(value) == 0:
        return (float(value),) * n_axes
    vals = [float(v) for v in np.ravel(value)]
    if not vals:
        raise ValueError(f"hand.{name}: expected a number or one number per task axis, found an empty sequence")
    return tuple(vals[min(i, len(vals) - 1)] for i in range(n_axes))


@dataclass(frozen=True)
class Hand:
    """Hand model of eq. (2), diagonal per task axis: mass [kg], damping [N s/m], stiffness [N/m].

    Each is a number (the same on every axis, whatever the device's number of task axes) or a sequence with
    one value per axis.  A sequence shorter than the device's axes repeats its last entry along the further
    axes, so that ``stiffness=(0.0, 100.0)`` is 0 along the first axis (the default wall normal's) and
    100 N/m along every other one on a device of any dimension; entries beyond the axes are not used
    (a 1-axis device takes the first).  :meth:`per_axis` resolves them.
    """

    mass: float | tuple = 0.1
    damping: float | tuple = 2.0
    stiffness: float | tuple = 0.0

    def per_axis(self, n_axes: int) -> Hand:
        """The same hand with one value per axis of an ``n_axes``-axis task space, as tuples of floats.

        Parameters
        ----------
        n_axes : int
            The task axes (``ctx["nx"]``: the task dimension, or the joints of a joint-space device).

        Returns
        -------
        Hand
        """
        return Hand(*(_per_axis(k, getattr(self, k), n_axes) for k in ("mass", "damping", "stiffness")))


@dataclass(frozen=True)
class Sensors:
    """Sensing and implementation effects.

    Attributes
    ----------
    counts_per_rev : float
        Encoder resolution of revolute joints (<= 0: none).
    velocity_bandwidth : float
        Low-pass bandwidth of the velocity estimate [rad/s].
    exact_velocity : bool
        Give the controller the plant's exact qd instead of the estimate.
    force_noise, force_resolution : float
        Force-sensor noise (standard deviation) and resolution [N].
    delay : int
        Computation delay in whole samples (0 to 8): the torque computed at sample k is applied
        from sample k + delay on.
    seed : int
        Noise seed (results are reproducible).
    motor_encoders : bool
        The encoders turn with the motors where drives declare a ratio (or a transmission couples the joints):
        the joint reads ``E^-1 round(E q)`` with ``E`` the motors' map, so a capstan of ratio 13.3 gives the
        joint 13.3 times the counts (``counts_per_rev`` is per turn of the encoder's shaft); False: every
        encoder on its joint.
    """

    counts_per_rev: float = 20000.0
    velocity_bandwidth: float = 2 * np.pi * 100.0
    exact_velocity: bool = False
    force_noise: float = 0.0
    force_resolution: float = 0.0
    delay: int = 1
    seed: int = 1
    motor_encoders: bool = True


@dataclass(frozen=True)
class PlantEffects:
    """Effects the rigid plant lacks (all off by default).

    Attributes
    ----------
    amplifier_tau : float
        First-order amplifier time constant [s] between commanded and applied torque (0: ideal).
    handle_mass, handle_stiffness, handle_damping : float
        A compliant handle (structural mode): a mass [kg] on a spring-damper [N/m, N s/m] between
        the device tip and the hand; the force sensor measures the spring-damper force
        (``handle_stiffness = 0``: the hand holds the device tip rigidly).
    """

    amplifier_tau: float = 0.0
    handle_mass: float = 0.02
    handle_stiffness: float = 0.0
    handle_damping: float = 0.0


@dataclass(frozen=True)
class SimResult:
    """Logged signals, one row per sample (task coordinates unless noted; ``theta_hat`` and ``s`` after
    the sample's controller step, the rest at the sampling instant; ``q``, ``qd`` the plant's joints, ``qm``
    the positions the step read: quantized, and the motors' where the motors are other joints)."""

    t: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xe: np.ndarray
    fh: np.ndarray
    tau: np.ndarray
    f_ff: np.ndarray
    f_fb: np.ndarray
    theta_hat: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    s: np.ndarray
    rc: np.ndarray
    qm: np.ndarray
    info: dict = field(default_factory=dict, compare=False)


def _config_type(ctx: dict):
    nq, nx, nd = ctx["nq"], ctx["nx"], max(ctx["nd"], 1)
    d = ctypes.c_double
    return type("SimConfig", (ctypes.Structure,), {"_fields_": [
        ("n_samples", ctypes.c_int), ("substeps", ctypes.c_int), ("delay", ctypes.c_int),
        ("exact_velocity", ctypes.c_int), ("motor_encoders", ctypes.c_int), ("counts_per_rev", d), ("vel_wc", d),
        ("force_noise", d),
        ("force_resolution", d), ("seed", ctypes.c_ulonglong), ("hand_M", d * nx), ("hand_B", d * nx),
        ("hand_K", d * nx), ("hand_x0", d * nx), ("fstar", ctypes.POINTER(d)), ("theta", ctypes.POINTER(d)),
        ("q0", d * nq), ("qd0", d * nq), ("qp0", d * nd), ("amp_tau", d), ("handle_mass", d), ("handle_k", d),
        ("handle_b", d)]})


def _log_type():
    p = ctypes.POINTER(ctypes.c_double)
    return type("SimLog", (ctypes.Structure,), {"_fields_": [
        ("x", p), ("xd", p), ("xe", p), ("fh", p), ("tau", p), ("f_ff", p), ("f_fb", p), ("theta_hat", p),
        ("q", p), ("qd", p), ("s", p), ("rc", ctypes.POINTER(ctypes.c_int)), ("qm", p)]})


def _literals(values) -> np.ndarray:
    """The numbers of C literals printed into the generated code (``"0.5"``, ``"0.5f"``; nested lists too)."""
    if isinstance(values, str):
        return np.array(float(values.rstrip("f")))
    return np.array([_literals(v) for v in values], dtype=float)


class Simulator:
    """A compiled controller with its simulator driver.

    Parameters
    ----------
    files, ctx : dict
        Output of :func:`hapticgen.pipeline.generate` (the controller).
    """

    def __init__(self, files: dict, ctx: dict) -> None:
        self.ctx = ctx
        #: how to rebuild this simulator in another process (set by :func:`~hapticgen.sim.experiments.simulator`)
        self.spec = None
        sim_files = render_sim(ctx)
        self.controller = build({**files, **sim_files}, ctx, extra_sources=list(sim_files))
        self._run = getattr(self.controller.lib, f"{ctx['prefix']}_simulate")
        self._run.restype = ctypes.c_int
        self.Config = _config_type(ctx)
        self.Log = _log_type()
        #: nominal physical parameters of the plant (NTHETA), as printed in the generated code
        self.nominal_theta = _literals(ctx["plant_theta_nominal"])
        tr = ctx.get("transmission")
        #: a declared transmission's maps (None without one): the step's outputs -> the plant's joint torques
        #: (``A^T``) and back (``A^-T``), as printed in the generated code
        self.from_motor = _literals(tr["from_motor"]) if tr else None
        self.to_motor = _literals(tr["to_motor"]) if tr else None

    def run(self, fstar: np.ndarray, q0: ArrayLike, plant_theta: ArrayLike | None = None, hand: Hand = Hand(),
            sensors: Sensors = Sensors(), substeps: int = 4, qd0: ArrayLike | None = None,
            effects: PlantEffects = PlantEffects()) -> SimResult:
        """Simulate ``len(fstar)`` samples from rest at ``q0`` (controller state as it is now).

        ``fstar``: (n, NX) exogenous hand force per sample; ``plant_theta``: physical parameters
        of the plant (default: the nominal ones, ``ctx['plant_theta_nominal']``); ``hand``: resolved on the
        NX task axes by :meth:`Hand.per_axis` (``info["hand"]`` of the result).
        """
        ctx, c = self.ctx, self.controller
        nq, nx, npar = ctx["nq"], ctx["nx"], ctx["np"]
        fstar = np.ascontiguousarray(np.asarray(fstar, dtype=float).reshape(-1, nx))
        n = fstar.shape[0]
        theta = np.ascontiguousarray(self.nominal_theta if plant_theta is None
                                     else np.asarray(plant_theta, dtype=float))
        if theta.shape != (ctx["nth"],):
            raise ValueError(f"plant_theta: expected {ctx['nth']} physical parameters, found {theta.shape}")
        cfg = self.Config()
        cfg.n_samples, cfg.substeps, cfg.delay = n, int(substeps), int(sensors.delay)
        cfg.exact_velocity, cfg.motor_encoders = int(sensors.exact_velocity), int(sensors.motor_encoders)
        cfg.counts_per_rev, cfg.vel_wc = sensors.counts_per_rev, sensors.velocity_bandwidth
        cfg.force_noise, cfg.force_resolution, cfg.seed = sensors.force_noise, sensors.force_resolution, sensors.seed
        cfg.amp_tau, cfg.handle_mass = effects.amplifier_tau, effects.handle_mass
        cfg.handle_k, cfg.handle_b = effects.handle_stiffness, effects.handle_damping
        if not (isinstance(sensors.delay, (int, np.integer)) and 0 <= sensors.delay <= 8):
            raise ValueError(f"sensors.delay: expected a whole number of samples 0 to 8, found {sensors.delay!r}")
        hand = hand.per_axis(nx)
        if effects.handle_stiffness > 0 and effects.handle_mass + min(hand.mass) <= 0:
            raise ValueError("a compliant handle needs handle_mass + hand mass > 0")
        q0 = np.asarray(q0, dtype=float)
        rc, x0, _ = c.kinematics(q0)
        if rc:
            raise ValueError(f"q0 = {q0}: outside the device's assembly (kinematics returned {rc})")
        for a in range(nx):
            cfg.hand_M[a], cfg.hand_B[a], cfg.hand_K[a] = hand.mass[a], hand.damping[a], hand.stiffness[a]
            cfg.hand_x0[a] = x0[a]
        for i in range(nq):
            cfg.q0[i] = q0[i]
            cfg.qd0[i] = 0.0 if qd0 is None else float(qd0[i])
        for i in range(max(ctx["nd"], 1)):
            cfg.qp0[i] = c._qp[i]
        cfg.fstar = fstar.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        cfg.theta = theta.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        out = {k: np.zeros((n, w)) for k, w in (("x", nx), ("xd", nx), ("xe", nx), ("fh", nx), ("tau", nq),
                                                ("f_ff", nx), ("f_fb", nx), ("theta_hat", npar), ("q", nq), ("qd", nq),
                                                ("s", nx), ("qm", nq))}
        rcs = np.zeros(n, dtype=np.int32)
        log = self.Log(**{k: v.ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for k, v in out.items()},
                       rc=rcs.ctypes.data_as(ctypes.POINTER(ctypes.c_int)))
        status = self._run(ctypes.byref(cfg), ctypes.byref(c.params), ctypes.byref(c.state), ctypes.byref(log))
        if status:
            raise RuntimeError("simulation stopped: the plant could not be evaluated (left the assembly?)")
        if self.to_motor is not None:   # the driver logs the plant's joint torques: back to the step's outputs
            out["tau"] = out["tau"] @ self.to_motor.T
        T = float(c.params.T)
        return SimResult(t=np.arange(n) * T, rc=rcs, info={"substeps": substeps, "sensors": sensors, "hand": hand,
                                                           "effects": effects},
                         **out)
