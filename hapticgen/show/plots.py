"""The figures of the maps (:mod:`hapticgen.show.maps`) and of a closed chain's assembly branch (matplotlib; no
disk I/O)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .maps import QUANTITIES
from .views import WORKSPACE_COLOUR

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .maps import Maps, Setup
    from .mechanism import Scene
    from .reach import Reach

_OUTSIDE = "0.88"


def labels(space: str) -> dict:
    """Quantity -> panel title with its unit, in task or joint space."""
    if space == "task":
        return {"m1": "m1: smallest eigenvalue of M_x [kg]", "m2": "m2: largest eigenvalue of M_x [kg]",
                "cond": "cond J (task Jacobian)", "eta": "eta: max ||C_x(q, v)||, |v| = 1 [kg/m]",
                "gravity": "gravity force ||G_x|| [N]"}
    return {"m1": "m1: smallest eigenvalue of M [kg m^2]", "m2": "m2: largest eigenvalue of M [kg m^2]",
            "cond": "cond J", "eta": "eta: max ||C(q, v)||, |v| = 1 [kg m^2]", "gravity": "gravity ||G|| [N m]"}


def map_coordinates(s: Setup, maps: Maps, q: np.ndarray) -> np.ndarray:
    """The map coordinates of the configuration ``q`` (its task point's, or its joints')."""
    if maps.over == "task":
        x, names = s.f.x(q), [("xyz"[a]) for a in s.dyn.device.task.axes]
    else:
        x, names = q, list(s.names)
    return np.array([x[names.index(nm)] for nm in maps.names])


def _panel_2d(fig, ax, maps: Maps, name: str, title: str, marks: dict) -> None:
    """One 2-D map: the quantity coloured (grey outside), contour lines, the start configuration."""
    from matplotlib.colors import LogNorm

    v = np.ma.masked_invalid(maps.values[name])
    X, Y = maps.axes
    ax.set_facecolor(_OUTSIDE)
    norm = None
    if v.count() and name == "cond" and v.min() > 0 and v.max() / v.min() > 10:
        norm = LogNorm(vmin=float(v.min()), vmax=float(v.max()))
    mesh = ax.pcolormesh(X, Y, v.T, shading="nearest", cmap="viridis", norm=norm)
    fig.colorbar(mesh, ax=ax)
    if v.count() > 4 and float(v.max() - v.min()) > 1e-9 * max(abs(float(v.max())), 1e-300):
        cs = ax.contour(X, Y, v.T, levels=5, colors="k", linewidths=0.5, norm=norm)
        ax.clabel(cs, fontsize=6, fmt="%.3g")
    elif v.count():
        ax.text(0.5, 0.5, f"constant: {float(v.mean()):.4g}", transform=ax.transAxes, ha="center", va="center",
                fontsize=9, bbox={"facecolor": "white", "alpha": 0.8})
    for label, (p, style) in marks.items():
        ax.plot(*p, ls="", **style, label=label)
    ax.set_title(title, fontsize=8)
    ax.set_xlabel(_axis_label(maps, 0), fontsize=8)
    ax.set_ylabel(_axis_label(maps, 1), fontsize=8)


def _axis_label(maps: Maps, i: int) -> str:
    nm = maps.names[i]
    return f"{nm} [m]" if maps.over == "task" else f"{nm} (joint)"


def _panel_1d(ax, maps: Maps, name: str, title: str, marks: dict) -> None:
    """One curve over the map's single coordinate."""
    x = maps.axes[0]
    ax.plot(x, maps.values[name], color="tab:blue")
    for label, (p, _) in marks.items():
        ax.axvline(p[0], color="k", ls=":", lw=1, label=label)
    ax.set_title(title, fontsize=8)
    ax.set_xlabel(_axis_label(maps, 0), fontsize=8)
    ax.grid(True, lw=0.3)


def _summary(s: Setup, maps: Maps) -> str:
    """The text panel: what is mapped, the workspace, the fixed coordinates and the extremes on the grid."""
    from ..model.workspace import workspace_text

    v = maps.values
    ok = maps.inside
    lines = [f"device {s.dyn.device.name} (n = {s.dyn.n})", f"workspace: {workspace_text(s.dyn)}",
             f"map over {maps.over} coordinates {', '.join(maps.names)}; quantities in {maps.space} space"]
    if maps.fixed:
        lines.append("held: " + ", ".join(f"{k} = {x:.4g}" for k, x in maps.fixed.items()) + " (start configuration)")
    lines.append(f"grid {' x '.join(str(len(a)) for a in maps.axes)}: {int(ok.sum())} points in the workspace"
                 + ("" if ok.all() else "; grey: outside it or not reached"))
    if ok.any():
        def ext(fn, nm):
            return f"{fn.__name__} {nm} = {fn(v[nm][ok]):.4g}"
        lines += [ext(np.min, "m1") + ", " + ext(np.max, "m2"), ext(np.max, "eta") + ", " + ext(np.max, "gravity")]
        if not np.all(np.isnan(v["cond"][ok])):
            lines.append(ext(np.max, "cond"))
    lines.append("eta(q) = max over unit v of ||C(q, v)||_2 at each point;")
    lines.append("verify prints the largest over its samples")
    return "\n".join(lines)


def maps_figure(s: Setup, maps: Maps) -> Figure:
    """The maps of :data:`~hapticgen.show.maps.QUANTITIES` (``cond`` only with a task space) and a summary."""
    from matplotlib.figure import Figure

    names = [nm for nm in QUANTITIES if nm != "cond" or s.tn is not None]
    titles = labels(maps.space)
    fig = Figure(figsize=(13.0, 8.0), dpi=90, layout="constrained")
    start = {"start configuration": (map_coordinates(s, maps, s.q0),
                                     {"marker": "*", "markersize": 11, "color": "white", "markeredgecolor": "k"})}
    for k, nm in enumerate(names):
        ax = fig.add_subplot(2, 3, k + 1)
        if len(maps.names) == 2:
            _panel_2d(fig, ax, maps, nm, titles[nm], start)
        else:
            _panel_1d(ax, maps, nm, titles[nm], start)
    ax = fig.add_subplot(2, 3, 6)
    ax.axis("off")
    ax.text(0.0, 1.0, _summary(s, maps), va="top", ha="left", fontsize=8, family="monospace", wrap=True,
            transform=ax.transAxes)
    fig.suptitle(f"{s.dyn.device.name}: maps over the declared workspace (white star: the start configuration)",
                 fontsize=10)
    return fig


def branch_figure(s: Setup, r: Reach, sc: Scene) -> Figure:
    """A closed chain's assembly branch: ``det Phi_p / det Phi_p(assembly)`` over two independent joints (grey:
    the loops do not close on this branch), and the task points it reaches, with the declared workspace."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.0, 5.5), dpi=90, layout="constrained")
    ax = fig.add_subplot(1, 2, 1)
    ax.set_facecolor(_OUTSIDE)
    d = np.ma.masked_invalid(r.delta)
    mesh = ax.pcolormesh(r.axes[0], r.axes[1], d.T, shading="nearest", cmap="viridis", vmin=0.0)
    fig.colorbar(mesh, ax=ax, shrink=0.9, label="det Phi_p / det Phi_p(assembly)")
    w = r.workspace_q
    ax.plot(w[:, 0], w[:, 1], ".", ms=2, color=WORKSPACE_COLOUR, label="declared workspace (samples)")
    ax.plot(*s.q_assembly[:2], "*", ms=13, color="gold", markeredgecolor="k", label="assembly configuration")
    ax.plot(*s.q0[:2], "*", ms=11, color="white", markeredgecolor="k", label="start configuration")
    ax.set_xlabel(f"{r.names[0]} [rad]")
    ax.set_ylabel(f"{r.names[1]} [rad]")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("assembly branch in joint space (grey: the loops do not close on it;\n0: its singular boundary, "
                 "det Phi_p = 0)", fontsize=8)
    ax2 = fig.add_subplot(1, 2, 2)
    i, j = (sc.plane or (0, 1, 2))[:2]
    if len(sc.reach):
        pts = ax2.scatter(sc.reach[:, i], sc.reach[:, j], c=r.sample_delta, s=4, cmap="viridis", vmin=0.0)
        fig.colorbar(pts, ax=ax2, shrink=0.9)
    ax2.plot(sc.workspace[:, i], sc.workspace[:, j], ".", ms=2, color=WORKSPACE_COLOUR)
    if sc.box is not None and i in sc.box[0] and j in sc.box[0]:
        lo, hi = sc.box
        ax2.plot([lo[i], hi[i], hi[i], lo[i], lo[i]], [lo[j], lo[j], hi[j], hi[j], lo[j]], color=WORKSPACE_COLOUR,
                 lw=1.8, label="declared task box")
        ax2.legend(fontsize=7, loc="upper right")
    if sc.pose.task is not None:
        ax2.plot(sc.pose.task[i], sc.pose.task[j], "*", ms=13, color="gold", markeredgecolor="k")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel(f"{'xyz'[i]} [m]")
    ax2.set_ylabel(f"{'xyz'[j]} [m]")
    ax2.set_title("task points on the assembly branch (colour: the same ratio)", fontsize=8)
    fig.suptitle(f"{s.dyn.device.name}: the assembly branch of the loop closure", fontsize=10)
    return fig
