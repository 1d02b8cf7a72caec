"""Analysis stage: Z-width maps, largest stable stiffness, minimum tool mass, rendered impedance and passivity.

All of it on the linearized sampled loop of :mod:`hapticgen.sim.linearize` (:func:`linearize`,
:class:`LinearLoop`), which the generated C defines.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from . import experiments as ex
from .bisection import log_bisection
from .executor import run_cases
from .linearize import DEFAULT_SENSORS, NO_EFFECTS, LinearLoop, linearize, operating_point, spectral_radius
from .simulate import Hand, PlantEffects, Sensors, Simulator

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["LinearLoop", "linearize", "spectral_radius", "zwidth_map", "largest_stable_stiffness",
           "rendered_impedance", "min_stable_tool_mass", "passive", "passivity_limit"]


def _zwidth_column(sim: Simulator, sc: ex.Scenario, k: float, bs: Sequence[float], b0: float, db: float,
                   over: dict, kwargs: dict) -> tuple:
    """One stiffness of :func:`zwidth_map`: ``(rho over bs, the loop at b0)``, ``(inf..., None)`` without an
    operating point."""
    base = {**over, "k_wall": float(k), "b_wall": b0}
    try:
        L0 = linearize(sim, sc, overrides=base, reduce=False, **kwargs)
    except RuntimeError:      # no settled operating point at this wall: reported as unstable
        return [np.inf] * len(bs), None
    Lb = linearize(sim, sc, overrides={**base, "b_wall": b0 + db}, op=L0.info["op"], reduce=False, **kwargs)
    Ab = (Lb.A - L0.A) / db
    return [spectral_radius(L0.A + (b - b0) * Ab) for b in bs], L0


def _zwidth_case(case: tuple) -> list:
    """Worker of :func:`zwidth_map`: ``case = (spec, scenario, k, bs, b0, db, overrides, kwargs)``."""
    spec, sc, k, bs, b0, db, over, kwargs = case
    return _zwidth_column(ex.simulator_for(spec), sc, k, bs, b0, db, over, kwargs)[0]


def _portable(overrides: dict) -> dict:
    """Overrides with ctypes arrays as lists, so that they can be sent to worker processes."""
    return {k: list(v) if hasattr(v, "_length_") else v for k, v in overrides.items()}


def zwidth_map(sim: Simulator, ks: Sequence[float] | np.ndarray, bs: Sequence[float] | np.ndarray,
               scenario: ex.Scenario | str = "wall", b0: float | None = None, jobs: int | None = 1,
               scheduler: str | None = None, **kwargs) -> tuple[np.ndarray, list]:
    """Spectral radius of the linearized loop over a grid of wall stiffness ``ks`` and damping ``bs``.

    Per stiffness, one operating point (the push held against that wall) and two linearizations,
    at ``b0`` and ``b0 + db``: at a fixed operating point (at rest, so the wall's damping force is
    zero) the loop is affine in ``b``, ``A(b) = A_0 + (b - b_0) A_b``, so each grid point costs
    one eigenvalue computation.  Returns ``rho`` of shape ``(len(bs), len(ks))`` (stable where < 1;
    see :func:`spectral_radius`; ``inf`` where no run settled at that wall, so there is no operating
    point) and the loops at ``b0`` (None there).

    The stiffnesses are independent cases: with ``jobs`` other than 1 or a Dask ``scheduler`` they run
    through :func:`~hapticgen.sim.executor.run_cases` on simulators rebuilt from ``sim.spec`` (the loops
    are then not returned: a list of None), with the same ``rho`` as the serial run.
    """
    sc = ex.for_controller(ex.SCENARIOS[scenario] if isinstance(scenario, str) else scenario, sim.ctx["controller"])
    c = sim.controller
    c.default_params()
    b0 = float(c.params.b_wall if b0 is None else b0)
    db = 0.1 * max(b0, 1.0)
    over = dict(kwargs.pop("overrides", {}) or {})
    bs = [float(b) for b in bs]
    if jobs == 1 and scheduler is None:
        cols = [_zwidth_column(sim, sc, k, bs, b0, db, over, kwargs) for k in ks]
        return np.array([col for col, _ in cols]).T.reshape(len(bs), len(ks)), [L for _, L in cols]
    if sim.spec is None:
        raise ValueError("zwidth_map: a parallel map needs a simulator built by experiments.simulator from a "
                         "device name or file (sim.spec)")
    cases = [(sim.spec, sc, float(k), bs, b0, db, _portable(over), kwargs) for k in ks]
    cols = run_cases(_zwidth_case, cases, jobs=jobs, scheduler=scheduler)
    return np.array(cols).T.reshape(len(bs), len(ks)), [None] * len(ks)


def largest_stable_stiffness(sim: Simulator, b_wall: float, k_lo: float = 500.0, k_hi: float = 200000.0,
                             iterations: int = 12, scenario: ex.Scenario | str = "wall", **kwargs) -> float:
    """The linear model's largest stable wall stiffness at damping ``b_wall``: bisection in log k
    on ``[k_lo, k_hi]`` (one stability boundary assumed, as
    :func:`hapticgen.sim.experiments.largest_stable_stiffness`); ``k_lo`` if even that is unstable,
    ``k_hi`` if that is stable."""

    def stable(k):
        try:
            rho, _ = zwidth_map(sim, [k], [b_wall], scenario=scenario, b0=b_wall, **kwargs)
        except RuntimeError:       # the operating-point run faulted or left the assembly
            return False
        return rho[0, 0] < 1.0 - 1e-9

    return log_bisection(stable, k_lo, k_hi, iterations)



def rendered_impedance(loop: LinearLoop, freqs: ArrayLike, axis: int = 0) -> np.ndarray:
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
    params = {"ve_mode": 0} if controller == "admittance" else {"wall_offset": 10.0}
    return ex.Scenario("rest", controller, "at rest in free space", 1.0, "push", 0.0, params,
                       Hand(0.1, 2.0, 100.0))



def min_stable_tool_mass(sim: Simulator, T: float | None = None, hand: Hand | None = None,
                         sensors: Sensors = DEFAULT_SENSORS, effects: PlantEffects = NO_EFFECTS, m_lo: float = 1e-3,
                         m_hi: float = 2.0, iterations: int = 16, overrides: dict | None = None) -> float:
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

    return log_bisection(stable, m_lo, m_hi, iterations, stable_below=False)



def passive(Z: np.ndarray, rel_tol: float = 1e-3) -> bool:
    """Passivity of a rendered one-port on the frequencies it was evaluated at: ``Re Z(e^{jwT}) >= 0``
    (to ``rel_tol |Z|``: a pure mass has ``Re Z = 0``)."""
    return bool(np.all(np.real(Z) >= -rel_tol * np.abs(Z)))



def passivity_limit(loop: LinearLoop, freqs: ArrayLike, axis: int = 0, rel_tol: float = 1e-3) -> float:
    """The lowest of ``freqs`` [Hz] at which the rendered impedance is not passive
    (``Re Z < -rel_tol |Z|``); ``inf`` if it is passive at all of them."""
    freqs = np.asarray(freqs, dtype=float)
    Z = rendered_impedance(loop, freqs, axis)
    bad = np.real(Z) < -rel_tol * np.abs(Z)
    return float(freqs[np.argmax(bad)]) if bad.any() else float("inf")

