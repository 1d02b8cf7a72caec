"""The picture of the mechanism: links, frames, joint axes, loops, the task point and the declared workspace.

Drawn at the declared assembly configuration (solid) and at the start configuration, the workspace centre
(dashed), over the points the task point reaches over the joints' full range (grey) and the image of the
declared workspace (orange); the declared task box is outlined, and the points of its grid that cannot be
reached are crossed out.  A planar mechanism is drawn in its plane, a spatial one as a 3-D projection and
three orthographic views.  No disk I/O: :func:`mechanism_figure` returns a matplotlib figure.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .skeleton import Skeleton, plane_of
from .views import ROLE_COLOURS, WORKSPACE_COLOUR, View

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .maps import Maps, Setup
    from .reach import Reach

#: The three orthographic views of a spatial mechanism: top (x-y), front (x-z), side (y-z).
ORTHO = ((0, 1, 2), (0, 2, 1), (1, 2, 0))


class Scene:
    """Everything the mechanism picture shows, in world coordinates.

    Parameters
    ----------
    s : Setup
    r : Reach
    maps : Maps, optional
        A task map over the declared task box: its points not reached are crossed out.
    """

    def __init__(self, s: Setup, r: Reach, maps: Maps | None = None) -> None:
        dev = s.dyn.device
        self.device = dev
        sk = Skeleton(dev)
        self.pose = sk.pose(s.f.tree(s.q_assembly))
        self.start = sk.pose(s.f.tree(s.q0))
        self.q_assembly, self.names = s.q_assembly, s.names
        tip = self._tip(sk)
        self.reach = np.array([tip(t) for t in r.tree]).reshape(-1, 3)
        self.workspace = np.array([tip(t) for t in r.workspace_tree]).reshape(-1, 3)
        self.box = self._box()
        self.missed = self._missed(s, maps)
        pts = [self.pose.points(), self.start.points(), self.workspace, self.missed]
        axes = [j.axis for j in self.pose.joints if j.type != "fixed"]
        self.plane = plane_of(np.vstack(pts + [self.reach]), axes)
        box = self._box_corners()
        self.extent = np.vstack(pts + ([box] if box is not None else []))
        self.size = float(np.ptp(self.extent, axis=0).max()) or 0.1

    def _tip(self, sk: Skeleton):
        """World position of the task point (or of the last body's frame without a task space) at tree coords."""
        if self.device.task is not None:
            return sk.task_point
        last = self.device.joints[-1].child if self.device.joints else self.device.root
        return lambda t: sk.frames(t)[0][last][:3, 3]

    def _box(self) -> tuple | None:
        """``(lo, hi)`` of the declared task box by world axis index, or None."""
        ws = self.device.workspace
        if ws is None or ws.space != "task":
            return None
        return ({"xyz".index(nm): lo for nm, lo, _ in ws.ranges}, {"xyz".index(nm): hi for nm, _, hi in ws.ranges})

    def _box_corners(self) -> np.ndarray | None:
        if self.box is None:
            return None
        lo, hi = self.box
        c = np.tile(self.pose.task, (2, 1))
        for a in lo:
            c[0, a], c[1, a] = lo[a], hi[a]
        return c

    def _missed(self, s: Setup, maps: Maps | None) -> np.ndarray:
        """The task-box grid points the map could not reach, shape (m, 3) in world coordinates."""
        if maps is None or maps.over != "task" or self.box is None:
            return np.zeros((0, 3))
        out = []
        for ij in zip(*np.nonzero(~maps.inside)):
            p = np.asarray(self.start.task, float).copy()
            for nm, g, t in zip(maps.names, maps.axes, ij):
                p["xyz".index(nm)] = g[t]
            out.append(p)
        return np.array(out).reshape(-1, 3)


def _draw_pose(v: View, pose, solid: bool) -> None:
    """Links, joints and their axes, loop points and the task point of one configuration."""
    ls, alpha = ("-", 1.0) if solid else ("--", 0.45)
    for p, q, kind in pose.segments:
        v.line(np.array([p, q]), color="0.25" if kind == "base" else "0.1", lw=4 if kind == "base" else 2.2,
               ls=ls, alpha=alpha, solid_capstyle="round", zorder=3)
    if not solid:
        if pose.task is not None:
            v.scatter(pose.task, marker="*", s=60, color="k", alpha=alpha, zorder=4)
        return
    for j in pose.joints:
        if j.type == "fixed":
            continue
        c = ROLE_COLOURS[j.role]
        v.scatter(j.position, s=30, color=c, zorder=5, edgecolors="k", linewidths=0.5)
        v.joint_axis(j.position, j.axis, j.type, c, 0.12 * v.size)
        v.text(j.position, f" {j.name}", offset=0.02 * v.size * np.ones(3), fontsize=8, color=c, zorder=8)
    for name, a, b in pose.loops:
        v.scatter(np.array([a, b]), marker="D", s=40, facecolors="none", edgecolors="tab:green", lw=1.5, zorder=6)
        v.text(a, f"  loop {name}", offset=np.array([0.0, -0.05, 0.0]) * v.size, fontsize=7, color="tab:green")
    if pose.task is not None:
        v.scatter(pose.task, marker="*", s=160, color="gold", edgecolors="k", zorder=7)


def _draw_view(v: View, sc: Scene) -> None:
    """One view of the scene."""
    v.scatter(sc.reach, s=3, color="0.8", linewidths=0, zorder=1, label="task point over the joints' full range")
    v.scatter(sc.workspace, s=6, color=WORKSPACE_COLOUR, linewidths=0, zorder=2, label="declared workspace (samples)")
    if sc.box is not None:
        v.box(*sc.box, sc.pose.task, color=WORKSPACE_COLOUR, lw=1.8, label="declared task box")
    v.scatter(sc.missed, marker="x", s=25, color="red", zorder=8, label="task box: not reached")
    _draw_pose(v, sc.start, solid=False)
    _draw_pose(v, sc.pose, solid=True)
    v.frame(sc.pose.frames[sc.device.root], 0.15 * sc.size, label="")
    for name, T in sc.pose.frames.items():
        if name != sc.device.root:
            v.frame(T, 0.05 * sc.size)
    g = np.asarray(sc.device.gravity, float)
    if np.linalg.norm(g):
        # from the corner on the side gravity points away from: the arrow stays in the picture
        corner = np.where(g < 0, sc.extent.max(axis=0), sc.extent.min(axis=0))
        v.joint_axis(corner, g / np.linalg.norm(g), "gravity", "tab:brown", 0.12 * sc.size)
        v.text(corner, "  g", fontsize=9, color="tab:brown")
    v.equal(sc.extent)


def _legend(fig, ax) -> None:
    """The legend under the views: the clouds and the box (labelled artists of ``ax``) and the joint roles, the
    start pose and the task point."""
    from matplotlib.lines import Line2D

    handles, labels = ax.get_legend_handles_labels()
    extra = [(Line2D([], [], marker="o", ls="", color=ROLE_COLOURS["actuated"]), "actuated joint (axis: arrow / "
              "⊙ towards you, ⊗ away; arc: positive rotation)"),
             (Line2D([], [], marker="o", ls="", color=ROLE_COLOURS["passive"]), "passive joint"),
             (Line2D([], [], marker="*", ls="", color="gold", markeredgecolor="k", markersize=10), "task point"),
             (Line2D([], [], color="0.1", ls="--", alpha=0.45), "at the start configuration (workspace centre)"),
             (Line2D([], [], color="tab:red"), "frames: x red, y green, z blue; g: gravity")]
    fig.legend(handles + [h for h, _ in extra], labels + [t for _, t in extra], fontsize=7, ncol=2,
               loc="outside lower center", frameon=False)


def mechanism_figure(sc: Scene) -> Figure:
    """The picture of the mechanism (:class:`Scene`): one view in its plane, or a 3-D projection and the three
    orthographic views of :data:`ORTHO`."""
    from matplotlib.figure import Figure

    dev = sc.device
    conf = ", ".join(f"{nm} = {v:.3g}" for nm, v in zip(sc.names, sc.q_assembly))
    title = f"{dev.name}: assembly configuration ({conf})"
    if sc.plane is not None:
        fig = Figure(figsize=(8.0, 8.0), dpi=100, layout="constrained")
        ax = fig.add_subplot(1, 1, 1)
        _draw_view(View(ax, sc.plane, sc.size), sc)
        ax.set_title(f"{title}\nplanar: the {'xyz'[sc.plane[0]]}-{'xyz'[sc.plane[1]]} plane", fontsize=9)
        _legend(fig, ax)
        return fig
    fig = Figure(figsize=(11.0, 11.0), dpi=80, layout="constrained")
    ax = fig.add_subplot(2, 2, 1, projection="3d")
    ax.view_init(elev=25, azim=-60)
    ax.grid(False)
    _draw_view(View(ax, None, sc.size), sc)
    ax.set_title("3-D projection", fontsize=9)
    for k, plane in enumerate(ORTHO):
        a = fig.add_subplot(2, 2, k + 2)
        _draw_view(View(a, plane, sc.size), sc)
        a.set_title(("top", "front", "side")[k] + f" ({'xyz'[plane[0]]}-{'xyz'[plane[1]]})", fontsize=9)
        if k == 0:
            _legend(fig, a)
    fig.suptitle(title, fontsize=10)
    return fig
