"""Pictures of a device (``hapticgen show``, ``hapticgen verify --plots``): the mechanism and maps over its workspace.

:func:`figures` returns the PNG files as bytes (file name -> bytes); the command line writes them.

- ``mechanism.png``: the mechanism at its assembly configuration (:mod:`hapticgen.show.mechanism`);
- ``maps.png``: ``m1``, ``m2`` of ``M_x`` (or ``M``), ``cond J``, the pointwise ``eta`` and the gravity force
  over the declared workspace (:mod:`hapticgen.show.maps`);
- ``branch.png`` (closed chains): the assembly branch of the loops (:mod:`hapticgen.show.reach`).

The figures have a fixed size and resolution and no time stamp or software version in their metadata, so the
same device gives the same bytes.  No disk I/O here.
"""

from __future__ import annotations

import io
from typing import TYPE_CHECKING

from .maps import QUANTITIES, Maps, Setup, compute_maps, eta_at, quantities, setup
from .mechanism import Scene, mechanism_figure
from .plots import branch_figure, maps_figure
from .reach import Reach, reach

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..model.dynamics import Dynamics

#: Default points per axis of a 2-D map (a 1-DOF device's curve has 4 times as many).
GRID = 21


def png(fig: Figure) -> bytes:
    """A figure as PNG bytes: its own size and resolution, no metadata that changes from run to run."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


def figures(dyn: Dynamics, axes: tuple | None = None, grid: int = GRID) -> dict:
    """The pictures of a derived device.

    Parameters
    ----------
    dyn : Dynamics
    axes : tuple of str, optional
        The maps' one or two coordinates: task axes (``("x", "y")``) or independent joints (``("q1", "q3")``);
        default: the task axes (the first two), or the first two joints ``M`` or ``G`` depend on.
    grid : int
        Points per map axis (the closed chain's branch map has ``sqrt(2) grid`` per axis).

    Returns
    -------
    dict
        File name -> PNG bytes: ``mechanism.png``, ``maps.png`` and, for a closed chain, ``branch.png``.

    Raises
    ------
    ValueError
        ``axes`` names no coordinates of the device (the message lists the valid ones).
    """
    s = setup(dyn)
    maps = compute_maps(s, axes, grid)
    r = reach(s, points=2 * grid * grid)
    sc = Scene(s, r, maps)
    out = {"mechanism.png": png(mechanism_figure(sc)), "maps.png": png(maps_figure(s, maps))}
    if dyn.kinematics.dependent:
        out["branch.png"] = png(branch_figure(s, r, sc))
    return out


__all__ = ["figures", "png", "GRID", "QUANTITIES", "Maps", "Setup", "Reach", "Scene", "setup", "compute_maps",
           "quantities", "eta_at", "reach", "mechanism_figure", "maps_figure", "branch_figure"]
