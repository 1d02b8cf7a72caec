"""Figures and tables of simulated runs and Z-width maps (matplotlib figures and numpy arrays; no disk I/O).

The CLI writes them (``hapticgen simulate``, ``hapticgen zwidth``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from numpy.typing import ArrayLike

    from .certificate import Certificate
    from .experiments import Scenario
    from .simulate import SimResult, Simulator

#: The signals of a run written to its CSV table, in column order (after ``t``; then ``rc``).
RUN_SIGNALS = ("x", "xd", "xe", "fh", "f_ff", "f_fb", "tau", "theta_hat")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def run_table(res: SimResult) -> tuple:
    """``(header, data)`` of a :class:`~hapticgen.sim.simulate.SimResult`: ``t``, :data:`RUN_SIGNALS`, ``rc``.

    Returns
    -------
    header : str
        Comma-separated column names (``x_0``, ``x_1``, ...).
    data : numpy.ndarray, shape (samples, columns)
    """
    cols, names = [res.t[:, None]], ["t"]
    for key in RUN_SIGNALS:
        a = getattr(res, key)
        cols.append(a)
        names += [f"{key}_{i}" for i in range(a.shape[1])]
    cols.append(res.rc[:, None])
    names.append("rc")
    return ",".join(names), np.hstack(cols)


def zwidth_table(ks: ArrayLike, bs: ArrayLike, rho: np.ndarray) -> tuple:
    """``(header, data)`` of a Z-width map: one row per grid point ``k_wall, b_wall, spectral_radius, stable``."""
    K, B = np.meshgrid(ks, bs)
    data = np.column_stack([K.ravel(), B.ravel(), rho.ravel(), (rho < 1.0).ravel()])
    return "k_wall,b_wall,spectral_radius,stable", data


def run_figure(res: SimResult, sim: Simulator, sc: Scenario) -> Figure:
    """Position against the wall, forces, feedforward/feedback parts and theta_hat (Figs. 5-11 style)."""
    plt = _pyplot()
    c = sim.controller
    n = c.get(c.params, "wall_normal")
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    ax[0].plot(res.t, 1e3 * (res.x @ n), label="device x . n")
    ax[0].plot(res.t, 1e3 * (res.xe @ n), "--", label="tool x_e . n")
    ax[0].axhline(1e3 * c.params.wall_offset, color="k", lw=0.8, label="wall")
    ax[0].set_ylabel("mm")
    ax[0].legend(loc="best")
    ax[1].plot(res.t, res.fh @ n, label="measured hand force . n")
    ax[1].set_ylabel("N")
    ax[1].legend(loc="best")
    ax[2].plot(res.t, res.f_ff @ n, label="feedforward Y theta_hat . n")
    ax[2].plot(res.t, res.f_fb @ n, label="feedback -K_d s . n")
    ax[2].set_ylabel("N")
    ax[2].legend(loc="best")
    lo = c.get(c.params, "theta_min")
    hi = c.get(c.params, "theta_max")
    ax[3].plot(res.t, (res.theta_hat - lo) / np.maximum(hi - lo, 1e-300))
    ax[3].set_ylabel("theta_hat in its bounds")
    ax[3].set_ylim(-0.05, 1.05)
    ax[3].set_xlabel("t [s]")
    fig.suptitle(f"{sc.name}: {sc.description}", fontsize=9)
    fig.tight_layout()
    return fig


def zwidth_figure(ks: ArrayLike, bs: ArrayLike, rho: np.ndarray, title: str) -> Figure:
    """The stable region (green) of a Z-width map and its boundary ``rho = 1``, log stiffness axis."""
    plt = _pyplot()
    K, B = np.meshgrid(ks, bs)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    ax.contourf(K, B, (rho < 1.0).astype(float), levels=[-0.5, 0.5, 1.5], colors=["#f4c7c3", "#c9e7c9"])
    ax.contour(K, B, rho, levels=[1.0], colors="k", linewidths=1.2)
    ax.set_xscale("log")
    ax.set_xlabel("wall stiffness k [N/m]")
    ax.set_ylabel("wall damping b [N s/m]")
    ax.set_title(title)
    fig.tight_layout()
    return fig


def certificate_figure(cert: Certificate, title: str) -> Figure:
    """Spectral radius of every certificate point against the hand mass, one colour per wall stiffness, and
    the boundary rho = 1 (points without an operating point drawn at the top)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    finite = [p.rho for p in cert.points if np.isfinite(p.rho)]
    top = max(finite + [1.0]) * 1.001
    for k in sorted({p.k_wall for p in cert.points}):
        pts = [p for p in cert.points if p.k_wall == k]
        ax.scatter([p.hand_mass for p in pts], [p.rho if np.isfinite(p.rho) else top for p in pts], s=14,
                   label=f"k = {k:g} N/m")
    ax.axhline(1.0, color="k", lw=1.0)
    ax.set_xlabel("hand mass [kg per axis]")
    ax.set_ylabel("spectral radius (stable below 1)")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig
