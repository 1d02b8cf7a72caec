r"""The parameterization stage: the Slotine–Li regressor ``Y_r`` and a minimal parameter set.

Property III of the paper (eq. 6):

.. math::

    M(x)\ddot x_r + C(x, \dot x)\dot x_r + F_d \dot x_r + G(x) - f_h^* = Y_r(x, \dot x, \dot x_r, \ddot x_r)\,\theta .

:func:`parameterize` runs the stages of :mod:`hapticgen.identification`, after the shape of
SymPyBotics' ``dyn_parm_dep``: physical columns (:mod:`.columns`) -> independent set from the
sampled regressor (:mod:`.independent`) -> exact regrouping of the dependent columns
(:mod:`.regroup`) -> base parameters, bounds over the geometry and gains (:mod:`.bounds`) ->
verification (:mod:`.verify`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ..model.dynamics import INERTIAL_NAMES, Dynamics
from ..timing import StageTimer
from .bounds import base_parameters, rendered_mass_bounds, with_scaled_gamma
from .columns import HAND_BOUNDS, LUMPED_GAMMA, MODELS, Column, physical_columns
from .independent import independent_columns, sample_states, stack
from .regressor import Parameterization, RegressorNumeric, symbolic_regressor
from .regroup import regroup
from .verify import format_property_iii, property_iii_residual, verify_grouping

__all__ = ["parameterize", "Parameterization", "RegressorNumeric", "Column", "INERTIAL_NAMES",
           "symbolic_regressor", "property_iii_residual", "format_property_iii", "verify_grouping"]


def _check_arguments(dyn: Dynamics, space, hand, model: str, hand_mass_max) -> tuple:
    """Validated ``(space, hand, hand_mass_max)`` with the defaults of :func:`parameterize` applied."""
    if model not in MODELS:
        raise ValueError(f"model must be 'full', 'device' or 'lumped', found {model!r}")
    if space is None:
        space = "task" if dyn.J is not None else "joint"
    if space not in ("task", "joint"):
        raise ValueError(f"space must be 'task' or 'joint', found {space!r}")
    if space == "task" and dyn.J is None:
        raise ValueError(f"{dyn.device.source}: no task space declared (use space='joint')")
    if hand is None:
        hand = dyn.device.hand is not None and model == "full"
    if model == "device":
        hand = False
    if hand_mass_max is None:
        nominal_hand = max(dyn.device.hand.mass) if dyn.device.hand is not None else 0.0
        hand_mass_max = max(HAND_BOUNDS["MH"][1], 1.5 * nominal_hand)
    if not hand_mass_max >= 0:
        raise ValueError(f"hand_mass_max must be >= 0, found {hand_mass_max!r}")
    return space, hand, float(hand_mass_max)


def parameterize(dyn: Dynamics, space: str | None = None, hand: bool | None = None, friction: bool = True,
                 coulomb: bool = False, model: str = "full", uncertainty: float = 0.2, seed: int = 0,
                 base: bool = True, hand_mass_max: float | None = None,
                 gamma_mass: float = LUMPED_GAMMA[0], gamma_damping: float = LUMPED_GAMMA[1],
                 progress: Callable[[str, float], None] | None = None) -> Parameterization:
    """Build the linear parameterization of a derived device.

    Parameters
    ----------
    dyn : Dynamics
    space : {"task", "joint"}, optional
        Default: the device's task space if it declares one, else joint space.
    hand : bool, optional
        Include the hand's M_H, F_dH, K_H and the exogenous force f_h* (default: True
        if the device declares a hand).
    friction : bool
        Include joint viscous friction columns.
    coulomb : bool
        Include Coulomb friction columns ``sign(qd_j)`` (serial chains).
    model : {"full", "device", "lumped"}
        ``full``: device base parameters (+ hand: M_H, F_dH, K_H and f_h*); ``device``:
        device base parameters only; ``lumped``: per task axis ``[M, B, f_h*]`` with regressor row
        ``[xdd_r, xd_r, -1]`` (the paper's experiments).
    uncertainty : float
        Relative half-width of the default bounds of rigid-body parameters.
    seed : int
        Seed of the random samples (results are reproducible).
    base : bool
        Reduce to base parameters (otherwise every non-zero column is kept).
    hand_mass_max : float, optional
        Upper bound [kg] of the adapted hand mass per axis, and the margin the lumped mass bounds
        allow above the device's own workspace maximum of ``M_aa``: lumped ``M_a`` is bounded by
        ``[0.8 m1_a, m2_a + hand_mass_max]``.  Default ``max(0.2, 1.5 * nominal hand mass)``.
    gamma_mass, gamma_damping : float
        Adaptation gains of the paper's lumped mass and damping (Table 1: 200, 1400).  The full
        model's rigid-body and friction parameters get gains of the same effect: parameter ``k``
        with task-space inertia sensitivity ``mu_k`` (RMS over the workspace of
        ``||Y_k(q, 0, 0, e_a)||`` over the unit accelerations ``e_a``) gets
        ``Gamma_k = gamma_mass / (N mu_k^2)``, ``N`` the number of such parameters, so that the
        rendered mass they adapt together moves as fast as the lumped mass does; friction
        parameters likewise with ``Y_k(q, 0, e_a, 0)`` and ``gamma_damping``.
    progress : callable, optional
        ``progress(stage: str, seconds: float)`` called after each stage (:class:`hapticgen.progress.Progress`).

    Returns
    -------
    Parameterization
    """
    space, hand, hand_mass_max = _check_arguments(dyn, space, hand, model, hand_mass_max)
    tick = StageTimer(progress).tick
    rng = np.random.default_rng(seed)
    cols = physical_columns(dyn, space, model, hand, friction, coulomb, uncertainty, hand_mass_max)
    tick("physical columns")
    P = len(cols)
    shell = Parameterization(dyn=dyn, space=space, model=model, columns=tuple(cols), base=tuple(range(P)),
                             beta={}, theta=(), theta_nominal=np.zeros(0), theta_min=np.zeros(0),
                             theta_max=np.zeros(0), gamma=np.zeros(0), base_expressions={}, verification="")
    nominal_values = dyn.device.parameter_values()
    n_states = max(30, 2 * P // max(dyn.n, 1) + 10)

    def W_at(values, count=n_states):
        """Full regressor stacked at random states sampled for this geometry."""
        rn = RegressorNumeric(shell, values)
        return stack(rn, sample_states(dyn, rn.jn, rng, count, space))

    # structure at a generic geometry (symbolic lengths perturbed; closed chains only close near the
    # nominal geometry: perturb less)
    spread = 0.05 if dyn.kinematics.dependent else 0.3
    generic = ({s: v * rng.uniform(1 - spread, 1 + spread) for s, v in nominal_values.items()}
               if dyn.ring.parameters else nominal_values)
    exogenous = [j for j, c in enumerate(cols) if c.kind == "exogenous"]
    keep, zero, dependent, rank = independent_columns(W_at(generic), base, first=exogenous)
    tick("independent columns")
    lift_cache: dict = {}   # products of hand tables with powers of det(Phi_p), shared by the exact checks
    W_nom = W_at(nominal_values) if dependent else None
    beta, exact_cols, numeric_cols, how_beta = regroup(dyn, cols, keep, dependent, W_nom, nominal_values, lift_cache)
    tick("regrouping")
    b = base_parameters(dyn, cols, keep, dependent, beta)
    tick("base parameters")
    par = Parameterization(
        dyn=dyn, space=space, model=model, columns=tuple(cols), base=tuple(keep), beta=beta, theta=b["theta"],
        theta_nominal=b["nominal"], theta_min=b["lower"], theta_max=b["upper"], gamma=b["gamma"],
        base_expressions=b["expressions"], verification="",
        info={"rank": rank, "zero_columns": [cols[j].symbol for j in zero], "samples": n_states,
              "dependent": [cols[j].symbol for j in dependent], "beta_method": how_beta,
              "exact_columns": [cols[j].symbol for j in exact_cols],
              "numeric_columns": [cols[j].symbol for j in numeric_cols]},
    )
    if model != "lumped":   # the lumped model keeps the paper's mass and damping gains (Table 1, Fig. 7)
        par = with_scaled_gamma(par, gamma_mass, gamma_damping)
    tick("adaptation gains")
    par = dataclasses.replace(par, mass_bounds=rendered_mass_bounds(par))
    tick("rendered mass bounds")
    par = dataclasses.replace(par, verification=verify_grouping(par, rng, lift_cache))
    tick("grouping check")
    return par
