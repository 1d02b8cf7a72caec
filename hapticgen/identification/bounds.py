"""Identification stage 4: the base parameters, their nominal values, bounds and adaptation gains.

A base parameter is a kept column plus its regrouped dependent columns, ``theta_i = p_i + sum_j beta_ij p_j``.
Its bounds are the interval sum of the regrouped columns' bounds, taken over the nominal geometry and
every corner of the declared geometric parameter ranges.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from ..model.workspace import workspace_samples
from ..properties import task_mass_bounds
from .columns import LUMPED_GAMMA
from .regressor import Parameterization

if TYPE_CHECKING:
    from ..model.dynamics import Dynamics

#: Default adaptation gain per column kind (the paper's Table 1 gains for mass-, damping- and
#: force-like parameters); rigid-body and friction parameters are rescaled by :func:`with_scaled_gamma`.
KIND_GAMMA = {"lumped_mass": LUMPED_GAMMA[0], "lumped_damping": LUMPED_GAMMA[1], "exogenous": LUMPED_GAMMA[2],
              "hand_mass": LUMPED_GAMMA[0], "hand_damping": LUMPED_GAMMA[1], "hand_stiffness": LUMPED_GAMMA[1]}


def geometry_corners(dyn: Dynamics) -> list:
    """The nominal geometry values, then every corner of the declared geometric parameter ranges."""
    nominal_values = dyn.device.parameter_values()
    geo = list(dyn.ring.parameters)
    corners = [nominal_values]
    if geo:
        dev_params = {p.symbol: p for p in dyn.device.parameters}
        corners += [dict(zip(geo, c)) for c in itertools.product(*[(dev_params[s].lower, dev_params[s].upper)
                                                                      for s in geo])]
    return corners


def base_parameters(dyn: Dynamics, cols: list, keep: list, dependent: list, beta: dict) -> dict:
    """Symbols, expressions, nominal values, bounds and default gains of the base parameters.

    Returns
    -------
    dict
        ``theta`` (tuple of sympy.Symbol: a regrouped parameter gets the suffix ``R``),
        ``expressions`` (symbol -> expression in the physical parameters), ``nominal``, ``lower``,
        ``upper``, ``gamma`` (numpy arrays of shape (p,)).
    """
    nominal_values = dyn.device.parameter_values()
    corners = geometry_corners(dyn)
    theta, nom, lo, hi, gamma, exprs = [], [], [], [], [], {}
    for i in keep:
        c = cols[i]
        group = [(j, beta[(i, j)]) for j in dependent if (i, j) in beta]
        expr = c.symbol + sum((b * cols[j].symbol for j, b in group), sp.Integer(0))
        sym = c.symbol if not group else sp.Symbol(c.symbol.name + "R", real=True)
        exprs[sym] = expr
        theta.append(sym)
        nom.append(c.nominal + sum(float(b.subs(nominal_values)) * cols[j].nominal for j, b in group))
        lows, highs = [], []
        for gv in corners:
            l_, h_ = c.lower, c.upper
            for j, b in group:
                bv = float(b.subs(gv))
                l_ += min(bv * cols[j].lower, bv * cols[j].upper)
                h_ += max(bv * cols[j].lower, bv * cols[j].upper)
            lows.append(l_)
            highs.append(h_)
        lo.append(min(lows))
        hi.append(max(highs))
        gamma.append(KIND_GAMMA.get(c.kind, 1.0))
    return {"theta": tuple(theta), "expressions": exprs, "nominal": np.array(nom), "lower": np.array(lo),
            "upper": np.array(hi), "gamma": np.array(gamma)}


@dataclass(frozen=True)
class UnitResponses:
    """The base regressor's responses to unit motions at workspace samples, shared by the gain rules.

    Attributes
    ----------
    accel, veloc : numpy.ndarray, shape (samples, n, n, p)
        ``Y(q, 0, 0, e_a)`` and ``Y(q, 0, e_a, 0)`` per sample and task axis ``a``.
    rest : numpy.ndarray, shape (samples, n, p)
        ``Y(q, 0, 0, 0)`` (gravity and the constant forces).
    """

    accel: np.ndarray
    veloc: np.ndarray
    rest: np.ndarray


def unit_responses(par: Parameterization, samples: int = 25) -> UnitResponses:
    """:class:`UnitResponses` of ``par`` at ``samples`` workspace configurations (a fixed grid).

    A workspace holding singular configurations raises :class:`~hapticgen.errors.SingularWorkspaceError`
    (from :func:`~hapticgen.model.workspace.workspace_samples`), which names them.
    """
    dyn = par.dyn
    rn = par.numeric()
    qs = workspace_samples(dyn, rn.jn, np.random.default_rng(0), samples)
    n = dyn.n
    zero, eye = np.zeros(n), np.eye(n)
    accel = np.array([[rn.Y(q, zero, zero, eye[a]) for a in range(n)] for q in qs])
    veloc = np.array([[rn.Y(q, zero, eye[a], zero) for a in range(n)] for q in qs])
    rest = np.array([rn.Y(q, zero, zero, zero) for q in qs])
    return UnitResponses(accel, veloc, rest)


def with_scaled_gamma(par: Parameterization, gamma_mass: float, gamma_damping: float,
                      responses: UnitResponses | None = None) -> Parameterization:
    """``Gamma_k = gamma / (N mu_k^2)`` for rigid-body and friction parameters.

    See ``gamma_mass`` and ``gamma_damping`` of :func:`~hapticgen.identification.parameterization.parameterize`;
    ``responses``: :func:`unit_responses` of ``par`` (computed if not given).
    """
    r = unit_responses(par) if responses is None else responses
    p = par.p
    mass2 = np.sum(r.accel ** 2, axis=(1, 2)).sum(axis=0) / len(r.accel)
    damp2 = np.sum(r.veloc ** 2, axis=(1, 2)).sum(axis=0) / len(r.veloc)
    kinds = [par.columns[i].kind for i in par.base]
    gamma = np.array(par.gamma, dtype=float)
    for kind, mu2, g in (("rigid", mass2, gamma_mass), ("viscous", damp2, gamma_damping)):
        idx = [k for k in range(p) if kinds[k] == kind and mu2[k] > 1e-12 * max(mu2.max(), 1e-300)]
        for k in idx:
            gamma[k] = float(f"{g / (len(idx) * mu2[k]):.6g}")
    return dataclasses.replace(par, gamma=gamma)


def rendered_mass_bounds(par: Parameterization, samples: int = 200) -> tuple:
    """``(m1, m2)`` [kg]: the device's task-space mass bounds over the declared workspace (empty in joint space).

    :func:`hapticgen.properties.task_mass_bounds` at ``samples`` workspace configurations (a fixed grid,
    the lumped model's): the smallest and largest eigenvalue of ``M_x(q)``, without the hand.  The control
    stage sets the loop gains from them (:mod:`hapticgen.control.gains`).  A workspace holding singular
    configurations (where ``M_x`` does not exist) raises :class:`~hapticgen.errors.SingularWorkspaceError`.
    """
    if par.space != "task":
        return ()
    dyn = par.dyn
    qs = workspace_samples(dyn, dyn.joint.numeric(), np.random.default_rng(0), samples)
    return tuple(float(f"{v:.6g}") for v in task_mass_bounds(dyn, qs))
