r"""The stability certificate: the linearized sampled loop over workspace points, hands, delays and walls.

Every grid point is one operating point and one linearization (:func:`hapticgen.sim.linearize.linearize`,
reduced to the controller states that reach the torque); its margin is the spectral radius of the
sample-to-sample map without its drift modes (stable below 1).  A point without a settled operating point
counts as unstable (``inf``, with the reason).  The certificate passes when every point is stable; a sample
of points (the worst passing ones and the failing ones nearest the boundary) is confirmed by the nonlinear
simulation with the same hand, delay and wall and the default encoders.  The points are independent cases of
:func:`~hapticgen.sim.executor.run_cases`.

A point's configuration is where the wall is met (``q_contact`` of :func:`hapticgen.sim.experiments.run`: the
wall through its task point, facing the workspace centre, approached from 0.02 m before it), so that contact
happens inside the declared workspace.  The nonlinear reference is the scenario itself (:data:`SCENARIO`, the
5 N push held against that wall, or less where the drives cannot hold it: :func:`push_forces`) with the default
sensors: ``metrics["stable"]`` judges its last second (no fault, under
1 % saturated, the last half second's oscillation below ``OSC_LIMIT`` or decaying;
:mod:`hapticgen.sim.experiments`).  The operating point (:func:`~hapticgen.sim.jacobians.operating_point`)
and the verdict follow from that criterion and from the physics:

* **The estimates of the judged second.**  A run with the point's sensors, as long as the scenario, and the
  physical estimates frozen at their mean over its last second, the window the criterion judges (quantized
  velocities drive them; where they sit decides marginal points).  Before: the last sample of a 3 s run.
* **Settling in the same loop.**  The equilibrium (at rest: no velocity, the delayed torque equal to the
  current one) does not depend on the sensors, so the sensed run is continued for :data:`CONTINUATION` s in
  its own loop without quantization, frozen estimates, f_h* still adapting; only if that does not come to rest
  the ideal-sensing run from the start (with more wall damping if needed) of
  :func:`~hapticgen.sim.jacobians.operating_point`.  Both end at the same equilibrium (rho within 2e-6);
  the continuation costs a quarter of a run from the start.
* **Drift modes.**  Eigenvalues within ``T / duration`` of ``z = 1`` (a time constant longer than the
  scenario; :data:`DRIFT_GROWTH`) are not judged.  They are the device's rigid-body drift along the wall (a
  hand without stiffness, no wall force along the tangent): measured, their eigenvectors move the tool along
  the tangent only (normal component below 1e-4), with ``|lambda - 1|`` up to 4e-5 of either sign (the
  push's geometry, the finite differences).  A run of the scenario's length cannot resolve them, and the
  criterion does not measure the tangent.  The tolerance was 1e-6, which failed such points.
* **One RK4 step per sample** (:data:`SUBSTEPS`) in the certificate's runs: the plant has no stiff element
  (the wall is in the controller, the hand is attached rigidly), and the nonlinear verdict with one substep
  agrees with the four-substep one on 95.5-100 % of the sampled points, a run twice as long with the 4 s one
  on 91.5-100 %: the criterion's own repeatability.

Not modelled, and what the remaining disagreements are (``python benchmarks/certificate_agreement.py``):

* **Small limit cycles of marginal modes.**  With hands near and beyond the declared hand range the f_h*
  loop's mode at about 10 Hz reaches ``|lambda|`` 1.00001-1.001 with the estimates frozen.  In the nonlinear
  loop the physical adaptation (its dead zone crossed by the velocity noise) holds it to a sustained 10-80 um,
  which the criterion accepts (below ``OSC_LIMIT``); frozen, the same run grows to a limit cycle of several
  mm.  That adaptation is bilinear in the oscillation (the regressor holds its velocity and acceleration), so
  no linearization about rest contains it: the certificate is conservative there.
* **Quantization hunting.**  The f_h* estimate integrates s of a quantized position: the loop hunts across
  encoder counts, with an amplitude proportional to the count (planar2r: 0.28, 0.14, 0.066, 0.025 mm at
  10 000 to 80 000 counts/rev).  On the planar2r one count of q1 moves the tip 0.08-0.17 mm along the normal,
  so the criterion calls the hunting unstable where the linear loop is (rho about 0.998).  A white-noise model
  of the quantization error predicts a fifth of the amplitude, a describing function of one quantizer level
  did not predict it either; neither is used.
* **Limit cycles started by the impact** (contact lost, torque saturated) around a locally stable
  equilibrium, with long delays and stiff walls.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..model.workspace import workspace_samples
from . import experiments as ex
from .executor import run_cases
from .jacobians import operating_point
from .linearize import linearize, spectral_radius
from .simulate import Hand, Sensors

if TYPE_CHECKING:
    from ..model.dynamics import Dynamics
    from .simulate import Simulator

#: The scenario each controller is certified in: a 5 N push held against the wall.
SCENARIO = {"admittance": "wall", "impedance": "impedance", "coupler": "coupler"}
#: At most this share of the force the drives can hold at a point (:func:`push_forces`) is pushed there: the rest
#: is left for the contact transient and the torque noise of the velocity estimate.  Measured on the PHANToM
#: Premium-type arm at its workspace corner q = (0, 0.35, 0.5) (6.05 N held, 0.5 kg hand, 10 000 N/m): the 5 N
#: push holds 83 % of tau_max on q1 on average and saturates 84 % of the judged second; 3 N (this share) holds
#: 50 %, peaks at 94 % and never saturates.
PUSH_SHARE = 0.5
#: ... and only where the scenario's push needs more than this share of it.  Measured on both sides: the
#: planar2r's stretched corners hold 5 N with 54 % of what their drives hold, unsaturated (a push reduced there to
#: 4.2-4.3 N moved which marginal points the certificate confirms, and its quantization hunting at a 0.05 kg hand
#: was judged unstable); the PHANToM Premium-type arm's centre needs 76 %, and its hold saturated 1 % of the
#: judged second with a 0.1 kg hand.
PUSH_LIMIT = 2.0 / 3.0
#: Hand damping [N s/m] per axis at every certificate point (the hand model of the experiments).
HAND_DAMPING = 2.0
#: Where the frozen estimates come from, and how long the sensed run is continued without quantization to
#: settle [s] (see the module docstring and :func:`~hapticgen.sim.jacobians.operating_point`).
ESTIMATES, CONTINUATION = "window", 1.0
#: RK4 steps per sample in the certificate's runs (the plant has no stiff element; the module docstring).
SUBSTEPS = 1
#: Eigenvalues within ``DRIFT_GROWTH T / duration`` of ``z = 1`` grow or decay by less than a factor
#: ``e**DRIFT_GROWTH`` over the scenario (a time constant longer than the run): drifts, not judged.
DRIFT_GROWTH = 1.0


@dataclass(frozen=True)
class Point:
    """One certificate point and its margin."""

    q: tuple
    hand_mass: float
    delay: int
    k_wall: float
    rho: float
    reason: str = ""
    #: the push held at this point [N] (None: the scenario's)
    push: float | None = None

    @property
    def stable(self) -> bool:
        """Spectral radius below 1."""
        return bool(self.rho < 1.0 - 1e-9)


@dataclass(frozen=True)
class Certificate:
    """The verdict over a grid, its worst point and the nonlinear confirmations.

    Attributes
    ----------
    points : tuple of Point
    confirmations : tuple of (Point, bool)
        Points re-run in the nonlinear simulation, with whether that run was stable.
    b_wall : float
        Wall damping of every point [N s/m].
    seconds : float
        Wall time of the grid and the confirmations.
    push : float
        The scenario's push [N]; a point's ``push`` below it was sized to the drives (:func:`push_forces`).
    """

    points: tuple
    confirmations: tuple
    b_wall: float
    seconds: float
    push: float = 5.0

    @property
    def passed(self) -> bool:
        """Every point stable."""
        return all(p.stable for p in self.points)

    @property
    def worst(self) -> Point:
        """The point with the largest spectral radius."""
        return max(self.points, key=lambda p: p.rho)

    @property
    def agreement(self) -> float:
        """Fraction of the confirmed points where the linear verdict equals the nonlinear one."""
        if not self.confirmations:
            return float("nan")
        return float(np.mean([p.stable == ok for p, ok in self.confirmations]))

    def table(self) -> tuple:
        """``(header, data)``: one row per point, ``q_i``, hand mass, delay, k_wall, rho, stable."""
        n = len(self.points[0].q) if self.points else 0
        header = ",".join([f"q{i}" for i in range(n)]
                          + ["hand_mass", "delay", "k_wall", "spectral_radius", "stable", "push"])
        data = np.array([[*p.q, p.hand_mass, p.delay, p.k_wall, p.rho, float(p.stable),
                          self.push if p.push is None else p.push] for p in self.points])
        return header, data

    def format(self) -> str:
        """The report ``hapticgen certify`` prints."""
        w = self.worst
        stable = sum(p.stable for p in self.points)
        lines = [f"{'PASS' if self.passed else 'FAIL'}: {stable} of {len(self.points)} points stable "
                 f"(spectral radius of the linearized sampled loop < 1)",
                 f"worst point: q = {[round(v, 4) for v in w.q]}, hand {w.hand_mass:g} kg, delay {w.delay}, "
                 f"k_wall {w.k_wall:g} N/m (b_wall {self.b_wall:g} N s/m): spectral radius {w.rho:.6f}"
                 + (f" ({w.reason})" if w.reason else "")]
        capped = [p for p in self.points if p.push is not None and p.push < self.push]
        if capped:
            low = min(capped, key=lambda p: p.push)
            lines.append(f"push reduced at {len(capped)} points, where the drives cannot hold the scenario's: down to "
                         f"{low.push:.3g} N at q = {[round(v, 4) for v in low.q]} ({PUSH_SHARE:.0%} of the force "
                         f"they hold there)")
        unsettled = sum(1 for p in self.points if p.reason)
        if unsettled:
            lines.append(f"{unsettled} points without an operating point (counted unstable)")
        for p, ok in self.confirmations:
            lines.append(f"  nonlinear check: hand {p.hand_mass:g} kg, delay {p.delay}, k {p.k_wall:g}: "
                         f"linear {'stable' if p.stable else 'unstable'} (rho {p.rho:.6f}), simulation "
                         f"{'stable' if ok else 'unstable'}{'' if ok == p.stable else '  DISAGREES'}")
        lines.append(f"time {self.seconds:.1f} s")
        return "\n".join(lines)


def workspace_points(dyn: Dynamics, count: int) -> list:
    """``count`` configurations (independent coordinates) spread over the declared workspace, in grid order."""
    # a grid of at least 4 count samples (a 2-DOF grid of count samples has only round(sqrt(count))**2),
    # of which count spread along its serpentine order
    qs = workspace_samples(dyn, dyn.joint.numeric(), np.random.default_rng(0), 4 * max(count, 1))
    idx = np.unique(np.linspace(0, len(qs) - 1, min(count, len(qs))).round().astype(int))
    return [tuple(float(v) for v in qs[i]) for i in idx]


def _hand(mass: float, nx: int) -> Hand:
    """A certificate point's hand: ``mass`` and :data:`HAND_DAMPING` on each of the ``nx`` task axes, no stiffness."""
    return Hand(mass, HAND_DAMPING, 0.0).per_axis(nx)


def drift_tolerance(sim: Simulator, duration: float) -> float:
    """Distance from ``z = 1`` within which an eigenvalue is a drift, not a mode (:data:`DRIFT_GROWTH`)."""
    return DRIFT_GROWTH * float(sim.controller.params.T) / float(duration)


def _scenario(sim: Simulator, push: float | None) -> ex.Scenario:
    """The certificate's scenario for ``sim``'s controller, its push ``push`` [N] (None: the scenario's)."""
    sc = ex.for_controller(ex.SCENARIOS[SCENARIO[sim.ctx["controller"]]], sim.ctx["controller"])
    return sc if push is None else dataclasses.replace(sc, amplitude=float(push))


def push_forces(sim: Simulator, dyn: Dynamics, qs: list) -> list:
    r"""The push held at each of the configurations ``qs``: the scenario's, or :data:`PUSH_SHARE` of the force
    the drives can hold along the wall normal where the scenario's needs more than :data:`PUSH_LIMIT` of it (None
    where the scenario's is kept).

    At rest against a virtual wall the drives hold the device's weight and the wall's reaction to the push
    ``f n``: ``tau = G(q) - J(q)^T n f`` in the coordinates, mapped onto the drives (``A^{-T}`` of a
    transmission, ``J_a^{-T}`` where the motors are other joints).  The force they hold is the largest f with
    ``|tau_G,i| + f |(J^T n)_i| <= tau_max,i`` for every drive (either sign of the normal, which faces the
    workspace centre).

    Parameters
    ----------
    sim : Simulator
    dyn : Dynamics
        The device's derived dynamics (nominal G and J).
    qs : list of tuple
        Configurations (independent coordinates), shape (nq,) each.

    Returns
    -------
    list of float or None
        None where the scenario's push is kept.
    """
    sc = _scenario(sim, None)
    if sc.force != "push" or sc.amplitude <= 0:
        return [None] * len(qs)
    c, jn = sim.controller, dyn.joint.numeric()
    tau_max = np.array(c.params.tau_max[:], dtype=float)
    normal = np.asarray(c.get(c.params, "wall_normal"), dtype=float)   # its sign does not matter: |J^T n|
    out = []
    for q in qs:
        tg, tf = jn.G(q), jn.J(q).T @ normal
        if sim.to_motor is not None:
            tg, tf = sim.to_motor @ tg, sim.to_motor @ tf
        if dyn.device.motors:
            ja = c.motors(q, np.zeros(len(q)))[3]
            tg, tf = np.linalg.solve(ja.T, tg), np.linalg.solve(ja.T, tf)
        with np.errstate(divide="ignore"):
            held = float(np.min(np.where(np.abs(tf) > 0, (tau_max - np.abs(tg)) / np.abs(tf), np.inf)))
        out.append(None if PUSH_LIMIT * held >= sc.amplitude else max(0.0, PUSH_SHARE * held))
    return out


def point_margin(sim: Simulator, q: tuple, mh: float, delay: int, k: float, b: float,
                 push: float | None = None) -> tuple[float, str]:
    """``(rho, reason)`` at one certificate point: the spectral radius of the linearized loop without the drift
    modes, and why it is ``inf`` (no operating point, "" otherwise).  ``push``: the push held [N] (None: the
    scenario's; :func:`push_forces`).  See the module docstring."""
    sc = _scenario(sim, push)
    over = {"k_wall": float(k), "b_wall": float(b)}
    hand, sensors = _hand(mh, sim.ctx["nx"]), Sensors(delay=int(delay))
    try:
        op = operating_point(sim, sc, over, hand, sc.duration, sensors=sensors, q_contact=q, estimates=ESTIMATES,
                             substeps=SUBSTEPS, continuation=CONTINUATION)
        loop = linearize(sim, sc, overrides=over, hand=hand, sensors=sensors, op=op, reduce=True)
    except RuntimeError as exc:   # no settled run, or the step faulted near the operating point
        return float("inf"), str(exc)
    except ValueError as exc:     # the start is outside the assembly
        return float("inf"), str(exc)
    return spectral_radius(loop.A, drift_tolerance(sim, sc.duration)), ""


def point_rho(sim: Simulator, q: tuple, mh: float, delay: int, k: float, b: float,
              push: float | None = None) -> float:
    """Spectral radius of the linearized loop at one certificate point (inf: no settled operating point)."""
    return point_margin(sim, q, mh, delay, k, b, push)[0]


def _point_case(case: tuple) -> tuple[float, str]:
    """Worker: ``case = (spec, q, hand mass, delay, k_wall, b_wall, push)`` -> :func:`point_margin`."""
    spec, *rest = case
    return point_margin(ex.simulator_for(spec), *rest)


def confirm_point(sim: Simulator, p: Point, b_wall: float) -> bool:
    """The nonlinear simulation of a certificate point (default encoders and velocity estimate): stable?"""
    try:
        _, m = ex.run(_scenario(sim, p.push), sim, overrides={"k_wall": p.k_wall, "b_wall": b_wall},
                      hand=_hand(p.hand_mass, sim.ctx["nx"]), sensors=Sensors(delay=p.delay), q_contact=p.q)
    except (RuntimeError, ValueError):
        return False
    return bool(m["stable"])


def _to_confirm(points: list, count: int) -> list:
    """The worst passing points and the failing points nearest the boundary, about half each."""
    passing = sorted((p for p in points if p.stable), key=lambda p: -p.rho)
    failing = sorted((p for p in points if not p.stable), key=lambda p: p.rho)
    half = count // 2
    chosen = failing[:half] + passing[:count - min(half, len(failing))]
    return chosen[:count]


def certify(sim: Simulator, dyn: Dynamics, n_points: int = 10, hand_masses: tuple = (0.05, 0.5),
            n_hands: int = 5, delays: tuple = (1,), stiffnesses: tuple = (10000.0, 16000.0),
            b_wall: float = 300.0, confirm: int = 4, jobs: int | None = 1,
            scheduler: str | None = None) -> Certificate:
    """Certify the compiled controller of ``sim`` over workspace points x hand masses x delays x walls.

    Parameters
    ----------
    sim : Simulator
        Built by :func:`hapticgen.sim.experiments.simulator` from a device name or file (``sim.spec``) when
        ``jobs`` is not 1 or a ``scheduler`` is given.
    dyn : Dynamics
        The device's derived dynamics (for the workspace samples).
    n_points : int
        Workspace points (:func:`workspace_points`).
    hand_masses : (float, float)
        The hand-mass range [kg per axis], sampled at ``n_hands`` geometrically spaced values.
    delays : tuple of int
        Computation delays [samples].
    stiffnesses : tuple of float
        Wall stiffnesses [N/m], at damping ``b_wall``.
    confirm : int
        Points re-run in the nonlinear simulation.
    jobs, scheduler
        See :func:`~hapticgen.sim.executor.run_cases`.

    Returns
    -------
    Certificate
    """
    t0 = time.perf_counter()
    qs = workspace_points(dyn, n_points)
    pushes = dict(zip(qs, push_forces(sim, dyn, qs)))
    lo, hi = float(hand_masses[0]), float(hand_masses[-1])
    hands = [lo] if n_hands <= 1 or hi == lo else [float(v) for v in np.geomspace(lo, hi, n_hands)]
    grid = [(q, mh, int(d), float(k)) for q in qs for mh in hands for d in delays for k in stiffnesses]
    if jobs == 1 and scheduler is None:
        margins = [point_margin(sim, *g, float(b_wall), pushes[g[0]]) for g in grid]
    elif sim.spec is None:
        raise ValueError("certify: a parallel run needs a simulator built from a device name or file (sim.spec)")
    else:
        # forked local workers find this simulator compiled (others build it from sim.spec once each)
        ex._SIMULATORS.setdefault(sim.spec, sim)
        margins = run_cases(_point_case, [(sim.spec, *g, float(b_wall), pushes[g[0]]) for g in grid], jobs=jobs,
                            scheduler=scheduler)
    points = [Point(q, mh, d, k, rho, why, pushes[q]) for (q, mh, d, k), (rho, why) in zip(grid, margins)]
    confirmations = tuple((p, confirm_point(sim, p, b_wall)) for p in _to_confirm(points, confirm))
    return Certificate(tuple(points), confirmations, float(b_wall), time.perf_counter() - t0,
                       float(_scenario(sim, None).amplitude))
