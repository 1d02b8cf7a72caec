"""The stability certificate: the linearized sampled loop over workspace points, hands, delays and walls.

Every grid point is one operating point (the controller's push held against a wall 0.02 m beyond the
start configuration, :func:`hapticgen.sim.jacobians.operating_point`) and one linearization
(:func:`hapticgen.sim.linearize.linearize`); its margin is the spectral radius of the sample-to-sample
map (stable below 1).  A point without a settled operating point counts as unstable (``inf``).  The
certificate passes when every point is stable; a sample of points (the worst passing ones and the
failing ones nearest the boundary) is confirmed by the nonlinear simulation with the same hand, delay
and wall and the default encoders.  The points are independent cases of
:func:`~hapticgen.sim.executor.run_cases`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..model.workspace import workspace_samples
from . import experiments as ex
from .executor import run_cases
from .linearize import linearize
from .simulate import Hand, Sensors

if TYPE_CHECKING:
    from ..model.dynamics import Dynamics
    from .simulate import Simulator

#: The scenario each controller is certified in: a 5 N push held against the wall.
SCENARIO = {"admittance": "wall", "impedance": "impedance", "coupler": "coupler"}
#: Hand damping [N s/m] per axis at every certificate point (the hand model of the experiments).
HAND_DAMPING = 2.0


@dataclass(frozen=True)
class Point:
    """One certificate point and its margin."""

    q: tuple
    hand_mass: float
    delay: int
    k_wall: float
    rho: float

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
    """

    points: tuple
    confirmations: tuple
    b_wall: float
    seconds: float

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
        header = ",".join([f"q{i}" for i in range(n)] + ["hand_mass", "delay", "k_wall", "spectral_radius", "stable"])
        data = np.array([[*p.q, p.hand_mass, p.delay, p.k_wall, p.rho, float(p.stable)] for p in self.points])
        return header, data

    def format(self) -> str:
        """The report ``hapticgen certify`` prints."""
        w = self.worst
        stable = sum(p.stable for p in self.points)
        lines = [f"{'PASS' if self.passed else 'FAIL'}: {stable} of {len(self.points)} points stable "
                 f"(spectral radius of the linearized sampled loop < 1)",
                 f"worst point: q = {[round(v, 4) for v in w.q]}, hand {w.hand_mass:g} kg, delay {w.delay}, "
                 f"k_wall {w.k_wall:g} N/m (b_wall {self.b_wall:g} N s/m): spectral radius {w.rho:.6f}"]
        for p, ok in self.confirmations:
            lines.append(f"  nonlinear check: hand {p.hand_mass:g} kg, delay {p.delay}, k {p.k_wall:g}: "
                         f"linear {'stable' if p.stable else 'unstable'} (rho {p.rho:.6f}), simulation "
                         f"{'stable' if ok else 'unstable'}{'' if ok == p.stable else '  DISAGREES'}")
        lines.append(f"time {self.seconds:.1f} s")
        return "\n".join(lines)


def workspace_points(dyn: Dynamics, count: int) -> list:
    """``count`` configurations (independent coordinates) spread over the declared workspace, in grid order."""
    qs = workspace_samples(dyn, dyn.joint.numeric(), np.random.default_rng(0), max(count, 1))
    idx = np.unique(np.linspace(0, len(qs) - 1, min(count, len(qs))).round().astype(int))
    return [tuple(float(v) for v in qs[i]) for i in idx]


def _hand(mass: float, nx: int) -> Hand:
    return Hand((mass,) * nx, (HAND_DAMPING,) * nx, (0.0,) * nx)


def point_rho(sim: Simulator, q: tuple, mh: float, delay: int, k: float, b: float) -> float:
    """Spectral radius of the linearized loop at one certificate point (inf: no settled operating point)."""
    try:
        loop = linearize(sim, SCENARIO[sim.ctx["controller"]], overrides={"k_wall": k, "b_wall": b},
                         hand=_hand(mh, sim.ctx["nx"]), sensors=Sensors(delay=delay), q0=q, reduce=False)
    except (RuntimeError, ValueError):   # no settled operating point, or the start left the assembly
        return float("inf")
    return float(loop.spectral_radius)


def _point_case(case: tuple) -> float:
    """Worker: ``case = (spec, q, hand mass, delay, k_wall, b_wall)`` -> :func:`point_rho`."""
    spec, *rest = case
    return point_rho(ex.simulator_for(spec), *rest)


def confirm_point(sim: Simulator, p: Point, b_wall: float) -> bool:
    """The nonlinear simulation of a certificate point (default encoders and velocity estimate): stable?"""
    try:
        _, m = ex.run(SCENARIO[sim.ctx["controller"]], sim, overrides={"k_wall": p.k_wall, "b_wall": b_wall},
                      hand=_hand(p.hand_mass, sim.ctx["nx"]), sensors=Sensors(delay=p.delay), q0=p.q)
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
    lo, hi = float(hand_masses[0]), float(hand_masses[-1])
    hands = [lo] if n_hands <= 1 or hi == lo else [float(v) for v in np.geomspace(lo, hi, n_hands)]
    grid = [(q, mh, int(d), float(k)) for q in qs for mh in hands for d in delays for k in stiffnesses]
    if jobs == 1 and scheduler is None:
        rhos = [point_rho(sim, *g, float(b_wall)) for g in grid]
    elif sim.spec is None:
        raise ValueError("certify: a parallel run needs a simulator built from a device name or file (sim.spec)")
    else:
        rhos = run_cases(_point_case, [(sim.spec, *g, float(b_wall)) for g in grid], jobs=jobs, scheduler=scheduler)
    points = [Point(q, mh, d, k, rho) for (q, mh, d, k), rho in zip(grid, rhos)]
    confirmations = tuple((p, confirm_point(sim, p, b_wall)) for p in _to_confirm(points, confirm))
    return Certificate(tuple(points), confirmations, float(b_wall), time.perf_counter() - t0)
