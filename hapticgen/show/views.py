"""Drawing primitives on a 2-D orthographic view or a 3-D projection of the world frame (matplotlib axes).

A :class:`View` maps world points to the axes: ``plane = (i, j, k)`` draws world axes i and j with the normal k
(the viewer looks along ``-(e_i x e_j)``), ``plane = None`` draws on 3-D axes.  A joint axis along the normal is
drawn as ⊙ (towards the viewer) or ⊗ (away) with an arc arrow in the sense of positive rotation (right-hand
rule); any other axis as an arrow.
"""

from __future__ import annotations

import numpy as np

#: Colours of the joints by role, of the frame axes (x, y, z) and of the workspace.
ROLE_COLOURS = {"actuated": "tab:red", "passive": "tab:blue", "mimic": "tab:purple", "fixed": "0.4"}
AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")
WORKSPACE_COLOUR = "tab:orange"


class View:
    """World-frame drawing on matplotlib axes.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        2-D axes, or 3-D axes (``projection="3d"``) when ``plane`` is None.
    plane : tuple of int or None
        ``(i, j, k)``: the drawn world axes and the normal.
    size : float
        The scene's size [m]: arrows and markers scale with it.
    """

    def __init__(self, ax: object, plane: tuple | None, size: float) -> None:
        self.ax, self.plane, self.size = ax, plane, size
        if plane is not None:
            i, j, k = plane
            self.towards = float(np.cross(np.eye(3)[i], np.eye(3)[j])[k])   # +1: e_k points at the viewer

    def xy(self, pts: np.ndarray) -> list:
        """World points (shape (m, 3) or (3,)) as the axes' coordinate arrays."""
        p = np.atleast_2d(np.asarray(pts, dtype=float))
        idx = (0, 1, 2) if self.plane is None else self.plane[:2]
        return [p[:, a] for a in idx]

    def line(self, pts: np.ndarray, **kw) -> None:
        """A polyline through ``pts``."""
        self.ax.plot(*self.xy(pts), **kw)

    def scatter(self, pts: np.ndarray, **kw) -> None:
        """Markers at ``pts``."""
        if len(np.atleast_2d(pts)) and np.size(pts):
            self.ax.scatter(*self.xy(pts), **kw)

    def text(self, p: np.ndarray, s: str, offset: np.ndarray | None = None, **kw) -> None:
        """Text at the world point ``p`` (plus a world ``offset``)."""
        q = np.asarray(p, float) + (0 if offset is None else offset)
        self.ax.text(*[c[0] for c in self.xy(q)], s, **kw)

    def arrow(self, p: np.ndarray, d: np.ndarray, colour: str, width: float = 1.5) -> None:
        """An arrow from ``p`` along the world vector ``d`` (its projection on a 2-D view)."""
        p, d = np.asarray(p, float), np.asarray(d, float)
        if self.plane is None:
            self.ax.quiver(*p, *d, color=colour, linewidth=width, arrow_length_ratio=0.25)
            return
        (x0, y0), (x1, y1) = ([c[0] for c in self.xy(v)] for v in (p, p + d))
        self.ax.annotate("", xy=(x1, y1), xytext=(x0, y0),
                         arrowprops={"arrowstyle": "-|>", "color": colour, "lw": width, "shrinkA": 0, "shrinkB": 0})

    def joint_axis(self, p: np.ndarray, axis: np.ndarray, jtype: str, colour: str, length: float) -> None:
        """A joint's axis at ``p``: ⊙/⊗ and the sense of positive rotation along the normal, else an arrow."""
        axis = np.asarray(axis, float)
        if self.plane is None or np.hypot(axis[self.plane[0]], axis[self.plane[1]]) > 0.3:
            self.arrow(p, length * axis, colour, 2.0 if jtype == "prismatic" else 1.5)
            return
        towards = self.towards * axis[self.plane[2]] > 0
        (x,), (y,) = self.xy(p)
        self.ax.plot([x], [y], marker="o", markersize=11, markerfacecolor="white", markeredgecolor=colour, zorder=6)
        self.ax.plot([x], [y], marker="." if towards else "x", markersize=8 if towards else 6, color=colour, zorder=7)
        if jtype != "revolute":
            return
        from matplotlib.patches import FancyArrowPatch

        r = 0.45 * length
        a1, a2 = (np.radians(-40), np.radians(60)) if towards else (np.radians(60), np.radians(-40))
        arc = FancyArrowPatch((x + r * np.cos(a1), y + r * np.sin(a1)), (x + r * np.cos(a2), y + r * np.sin(a2)),
                              connectionstyle=f"arc3,rad={0.35 if towards else -0.35}", arrowstyle="-|>",
                              mutation_scale=9, color=colour, lw=1.0, zorder=5)
        self.ax.add_patch(arc)

    def frame(self, T: np.ndarray, length: float, label: str = "") -> None:
        """The x, y, z axes of the frame ``T`` (4x4); on a 2-D view only those not along the normal."""
        for a in range(3):
            d = T[:3, a]
            if self.plane is not None and np.hypot(d[self.plane[0]], d[self.plane[1]]) < 0.3:
                continue
            self.arrow(T[:3, 3], length * d, AXIS_COLOURS[a], 1.0)
            if label:
                self.text(T[:3, 3] + 1.15 * length * d, f"{label}{'xyz'[a]}", fontsize=7, color=AXIS_COLOURS[a])

    def box(self, lo: dict, hi: dict, at: np.ndarray, **kw) -> None:
        """The declared task box (world axis index -> bound; axes not bounded are held at ``at``)."""
        axes = sorted(lo)
        if self.plane is not None:
            i, j, _ = self.plane
            if i in lo and j in lo:
                xs = [lo[i], hi[i], hi[i], lo[i], lo[i]]
                ys = [lo[j], lo[j], hi[j], hi[j], lo[j]]
                self.ax.plot(xs, ys, **kw)
            else:
                for a, fn in ((i, self.ax.axvline), (j, self.ax.axhline)):
                    if a in lo:
                        fn(lo[a], **kw)
                        fn(hi[a], **{k: v for k, v in kw.items() if k != "label"})
            return
        if len(axes) < 2:
            return
        corners = []
        for bits in range(2 ** len(axes)):
            c = np.asarray(at, float).copy()
            for t, a in enumerate(axes):
                c[a] = hi[a] if bits >> t & 1 else lo[a]
            corners.append(c)
        first = True
        for u in range(len(corners)):
            for v in range(u + 1, len(corners)):
                if bin(u ^ v).count("1") == 1:
                    self.line(np.array([corners[u], corners[v]]), **(kw if first else
                                                                    {k: w for k, w in kw.items() if k != "label"}))
                    first = False

    def equal(self, pts: np.ndarray, margin: float = 0.08) -> None:
        """Equal scales on every axis, the limits around ``pts`` (shape (m, 3))."""
        p = np.asarray(pts, float)
        lo, hi = p.min(axis=0), p.max(axis=0)
        half = 0.5 * (1 + 2 * margin) * max(float((hi - lo).max()), 1e-3)
        mid = 0.5 * (lo + hi)
        if self.plane is None:
            self.ax.set_xlim(mid[0] - half, mid[0] + half)
            self.ax.set_ylim(mid[1] - half, mid[1] + half)
            self.ax.set_zlim(mid[2] - half, mid[2] + half)
            self.ax.set_box_aspect((1, 1, 1))
            for a, set_label in enumerate((self.ax.set_xlabel, self.ax.set_ylabel, self.ax.set_zlabel)):
                set_label(f"{'xyz'[a]} [m]")
            return
        i, j, _ = self.plane
        hw = [0.5 * (1 + 2 * margin) * max(hi[a] - lo[a], 1e-3) for a in (i, j)]
        self.ax.set_xlim(mid[i] - hw[0], mid[i] + hw[0])
        self.ax.set_ylim(mid[j] - hw[1], mid[j] + hw[1])
        self.ax.set_aspect("equal", adjustable="box")
        self.ax.set_xlabel(f"{'xyz'[i]} [m]")
        self.ax.set_ylabel(f"{'xyz'[j]} [m]")
