r"""Control-law stage: loop gains from the device's task-space mass bounds and the declared hand range.

The adaptive admittance loop has three gains whose right values depend on the device's mass.  They are
set from the bounds of Property I over the declared workspace, ``m1 I <= M_x(q) <= m2 I``
(:func:`hapticgen.properties.task_mass_bounds`, the device without the hand), so that they hold
anywhere in it and along any direction:

* the f_h* adaptation gain ``Gamma_f``.  The f_h* estimate integrates ``s`` (its regressor column is
  -1), so with the rendered mass ``M`` (device plus hand) and the feedback ``K_d`` it closes the loop
  ``M s' + K_d s + Gamma_f \int s = disturbance``: per eigen-direction of ``M``, frequency
  ``sqrt(Gamma_f / m)`` and damping ratio ``K_d / (2 sqrt(Gamma_f m))``.  Two bounds keep that loop
  as Table 1 has it on the paper's pantograph: the damping ratio stays above :data:`FORCE_DAMPING_MIN`
  with the heaviest direction and hand, and the frequency below :data:`FORCE_RATE_MAX` with the lightest,

  .. math:: \Gamma_{f,a} = \min\left(\frac{K_{d,a}^2}{4 \zeta_*^2 (m_2 + M_{H,\max})},\;
            \omega_*^2 (m_1 + M_{H,\min})\right)

* ``Lambda``: the feedforward ``M_hat xdd_r`` holds ``-M_hat Lambda xd``, the largest velocity gain
  of the loop; velocity-estimate noise reaches the torque through it.  ``Lambda`` is lowered so that
  ``m2 Lambda`` stays below :data:`FEEDFORWARD_DAMPING_MAX` (Table 1's 100 1/s where the mass allows);
* the hand-inertia compensation ``m_c`` of the VE: the upper end of the declared hand-mass range.
  The sampled loop through the hand behind the force sensor has the gain ``(M_H - m_c)/(m_tool + m_c)``;
  over-compensation (``M_H < m_c``) keeps it negative and small, under-compensation is what buzzes.

The impedance-type VE has no ``Lambda`` (its reference velocity comes from the VE, not from the device's),
and what limits it is transparency, not contact: the f_h* estimate must follow the human's force, or the
device moves by the tracking error ``s`` on top of the VE.  With ``s = j w f / (Gamma_f - M w^2 + j w K_d)``
the device renders the VE's mass ``m_v = (A C)^-1`` less ``(b_v^2 + w^2 m_v^2) / Gamma_f``
(``b_v = beta / A``, the VE's damping).  Its ``Gamma_f`` is the smallest that keeps that loss below
:data:`TRANSPARENCY_LOSS` of ``m_v`` at the human band :data:`HUMAN_BAND` (plus the ``M w^2`` of the
heaviest direction and hand), at most :data:`IMPEDANCE_RATE_MAX` squared times the lightest, and its ``K_d``
the smallest that keeps the damping ratio at :data:`FORCE_DAMPING_MIN`, from the option's ``K_d`` up to that
plus :data:`FEEDFORWARD_DAMPING_MAX` (the velocity-gain budget the admittance loop spends on ``M_hat Lambda``):

.. math:: \Gamma_{f,a} = \min\left(\frac{b_v^2 + \omega_h^2 m_v^2}{\epsilon\, m_v} + (m_2 + M_{H,\max})
          \omega_h^2,\; \omega_{i}^2 (m_1 + M_{H,\min}),\; \frac{K_{d,a}^2}{4 \zeta_*^2 (m_2 + M_{H,\max})}\right)

All of them were chosen by measurement (``python benchmarks/hand_sweep.py``; docs/controllers.md,
"Gains").  An option set explicitly (``Lambda``, ``hand_comp``, ``K_d``) is used as given, and
``Gamma_f`` follows from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..identification.regressor import Parameterization
    from .options import ControllerOptions

#: Smallest damping ratio of the f_h* loop with the heaviest direction and hand (Table 1 gives 0.085 on the
#: pantograph with a 0.5 kg hand, where its 16 000 N/m wall buzzed).
FORCE_DAMPING_MIN = 0.15
#: Largest frequency [rad/s] of the f_h* loop with the lightest direction and hand (Table 1 gives 131 on the
#: pantograph, m1 = 0.18 kg, with a 0.05 kg hand; 122 made the 0.015 kg hapkit buzz with a 0.5 kg hand).
FORCE_RATE_MAX = 100.0
#: Largest ``m2 Lambda`` [N s/m], the feedforward's velocity gain (Table 1 gives 36 on the pantograph).
FEEDFORWARD_DAMPING_MAX = 30.0
#: Lambda where the rendered mass allows it (Table 1).
LAMBDA_DEFAULT = 100.0
#: Impedance VE: largest loss of rendered mass to the f_h* tracking lag, as a fraction of (A C)^-1.  0.05 cost
#: the planar2r its 1000 N/m wall with a 0.05 kg hand (K_d 33: one-count hunting), 0.15 left phantom3 at -13 %.
TRANSPARENCY_LOSS = 0.1
#: Impedance VE: the frequency [Hz] of the human's motion at which that loss is held (the free-motion push).
HUMAN_BAND = 1.0
#: Impedance VE: largest frequency [rad/s] of the f_h* loop with the lightest direction and hand.
IMPEDANCE_RATE_MAX = 200.0
#: K_d of a controller whose option leaves it to the device (Table 1).
KD_DEFAULT = 10.0


@dataclass(frozen=True)
class LoopGains:
    """The device-derived gains of the params struct.

    Attributes
    ----------
    Kd : tuple of float, shape (n,)
    Lambda : tuple of float, shape (n,)
    gamma : tuple of float, shape (p,)
        Adaptation gains: the parameterization's, with ``Gamma_f`` on the f_h* parameters.
    hand_comp : tuple of float, shape (n,)
    mass_bounds : tuple of float, ``(m1, m2)`` or ``()``
        The task-space mass bounds they were derived from (empty in joint space).
    """

    Kd: tuple
    Lambda: tuple
    gamma: tuple
    hand_comp: tuple
    mass_bounds: tuple


def _per_axis(value: object, n: int) -> np.ndarray:
    return np.array(value if isinstance(value, (list, tuple)) else [value] * n, dtype=float)


def _damped(kd: float, heavy: float) -> float:
    """The largest ``Gamma_f`` that keeps the f_h* loop's damping ratio at FORCE_DAMPING_MIN with mass ``heavy``."""
    return kd * kd / (4.0 * FORCE_DAMPING_MIN ** 2 * heavy)


def _rounded(g: float) -> float:
    return float(f"{max(g, 0.0):.6g}")


def force_gain(kd: float, m1: float, m2: float, hand_min: float, hand_max: float) -> float:
    """``Gamma_f`` of one axis (module docstring) for feedback ``kd``, mass bounds and hand range [kg]."""
    return _rounded(min(_damped(kd, m2 + hand_max), FORCE_RATE_MAX ** 2 * (m1 + hand_min)))


def impedance_gains(kd: float | None, m1: float, m2: float, hand_min: float, hand_max: float, A: float, C: float,
                    beta: float) -> tuple:
    """``(K_d, Gamma_f)`` of one axis of the impedance VE (module docstring); ``kd`` None: derived."""
    w = 2.0 * np.pi * HUMAN_BAND
    mv, bv, heavy = 1.0 / (A * C), beta / A, m2 + hand_max
    g = min((bv * bv + (w * mv) ** 2) / (TRANSPARENCY_LOSS * mv) + heavy * w * w,
            IMPEDANCE_RATE_MAX ** 2 * (m1 + hand_min))
    if kd is None:
        kd = min(max(KD_DEFAULT, 2.0 * FORCE_DAMPING_MIN * np.sqrt(g * heavy)), KD_DEFAULT + FEEDFORWARD_DAMPING_MAX)
        kd = float(f"{kd:.4g}")
    return kd, _rounded(min(g, _damped(kd, heavy)))


def loop_gains(par: Parameterization, options: ControllerOptions, hand_range: tuple) -> LoopGains:
    """The gains of ``par`` under ``options`` for the hand range ``(lo, hi)`` (per axis, kg).

    Joint-space parameterizations keep the parameterization's gains, Table 1's Lambda and K_d (or the option's).
    """
    n = par.dyn.n
    lo, hi = (np.asarray(v, dtype=float) for v in hand_range)
    bounds = tuple(par.mass_bounds)
    impedance = options.VE == "impedance"
    kd = _per_axis(KD_DEFAULT if options.Kd is None else options.Kd, n)
    gamma = np.array(par.gamma, dtype=float)
    if options.Lambda is not None:
        lam = _per_axis(options.Lambda, n)
    elif bounds and bounds[1] > 0:
        lam = np.full(n, float(f"{min(LAMBDA_DEFAULT, FEEDFORWARD_DAMPING_MAX / bounds[1]):.4g}"))
    else:
        lam = np.full(n, LAMBDA_DEFAULT)
    if bounds:
        for k, kind in enumerate(par.base_kinds):
            if kind == "exogenous":
                a = par.columns[par.base[k]].axis
                if impedance:
                    kd[a], gamma[k] = impedance_gains(None if options.Kd is None else kd[a], bounds[0], bounds[1],
                                                      lo[a], hi[a], options.A, options.C, options.beta)
                else:
                    gamma[k] = force_gain(kd[a], bounds[0], bounds[1], lo[a], hi[a])
    comp = hi if options.hand_comp is None else _per_axis(options.hand_comp, n)
    return LoopGains(*(tuple(float(v) for v in a) for a in (kd, lam, gamma, comp)), bounds)


#: Table 1's f_h* adaptation gain (the paper's, for the pantograph).
PAPER_FORCE_GAIN = 4000.0


def paper_overrides(kinds: list, gamma: list, nx: int) -> dict:
    """Params overrides that restore the paper's loop on a generated controller: eq. (12) or (14) without
    hand-inertia compensation, Table 1's K_d (10), Lambda (100) and f_h* gain (4000), eq. (19)'s adaptation
    in contact too (``adapt_contact`` 1); ``kinds``: the base parameters' kinds (``ctx["theta_kinds"]``),
    ``gamma``: the controller's current Gamma."""
    g = [PAPER_FORCE_GAIN if k == "exogenous" else float(v) for k, v in zip(kinds, gamma)]
    return {"hand_comp": [0.0] * nx, "Kd": [KD_DEFAULT] * nx, "Lambda": [LAMBDA_DEFAULT] * nx, "Gamma": g,
            "adapt_contact": 1.0}
