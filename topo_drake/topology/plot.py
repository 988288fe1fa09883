"""Figures for loops (matplotlib, Agg backend, imported lazily); each function returns the
matplotlib figure, which the caller saves (``topo_drake.report.save_figure``) or shows.

``plot_loops``: a picture like the paper's Fig. 5 (points on the left; the filtered Delaunay
complex's boundary surface with the loops in colour on the right), units metres.
``plot_persistence``: the H1 persistence diagram of the edge-length filtration with the
chosen edge limit and its b1 plateau, next to the Betti curve b1(L).
"""

from __future__ import annotations

import numpy as np

_COLOURS = ["#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _equal_axes(ax, pts: np.ndarray) -> None:
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c, r = (lo + hi) / 2, (hi - lo).max() / 2 or 1.0
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


def _finish(fig, title: str | None):
    """Title and layout of a finished figure."""
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_loops(result, *, title: str | None = None, max_faces: int = 20000):
    """A figure of the points, the complex and the loops of a ``LoopsResult`` (at most
    ``max_faces`` boundary triangles drawn)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    plt = _pyplot()
    cx = result.complex
    pts = cx.points
    fig = plt.figure(figsize=(12, 6))
    ax1 = fig.add_subplot(1, 2, 1, projection="3d")
    ax1.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=1.5, c="0.3", depthshade=False)
    ax1.set_title(f"point cloud ({len(pts)} points)")
    _equal_axes(ax1, pts)
    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    faces = cx.boundary_triangles()
    if len(faces) > max_faces:
        faces = faces[np.random.default_rng(0).choice(len(faces), max_faces, replace=False)]
    if len(faces):
        poly = Poly3DCollection(
            pts[faces], facecolor=(0.75, 0.78, 0.85, 0.35), edgecolor=(0.4, 0.4, 0.5, 0.15), linewidths=0.2
        )
        ax2.add_collection3d(poly)
    for i, lp in enumerate(result.loops):
        v = np.vstack([lp.vertices, lp.vertices[:1]])
        ls = "-" if lp.graspable else "--"
        ax2.plot(
            v[:, 0],
            v[:, 1],
            v[:, 2],
            ls,
            color=_COLOURS[i % len(_COLOURS)],
            linewidth=2.5,
            label=f"loop {i}: {lp.length * 100:.1f} cm" + ("" if lp.graspable else " (too small)"),
        )
    b0, b1, b2 = result.betti
    ax2.set_title(f"filtered Delaunay, edge limit {result.epsilon * 100:.2f} cm, b = ({b0}, {b1}, {b2})")
    if result.loops:
        ax2.legend(loc="upper left", fontsize=8)
    _equal_axes(ax2, pts)
    return _finish(fig, title)


def plot_persistence(result, *, title: str | None = None):
    """A figure of the H1 persistence diagram (births vs deaths, cm) and the b1 curve."""
    from topo_drake.topology.homology import betti_curve

    plt = _pyplot()
    pers = result.persistence()
    f = result.filtration
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5.5))
    b, d = pers.births * 100, pers.deaths * 100
    top = float(max(d.max() if len(d) else 1.0, result.epsilon * 100) * 1.1)
    ax1.scatter(b, d, s=8, c="#1f77b4", alpha=0.6, label=f"H1 pairs ({len(b)})")
    ax1.plot([0, top], [0, top], "k-", linewidth=0.8)
    e = result.epsilon * 100
    ax1.axhline(e, color="#d62728", linestyle="--", linewidth=1, label=f"edge limit {e:.2f} cm")
    ax1.axvline(e, color="#d62728", linestyle="--", linewidth=1)
    alive = (b <= e) & (d > e)
    ax1.scatter(
        b[alive],
        d[alive],
        s=40,
        facecolors="none",
        edgecolors="#d62728",
        label=f"alive at limit ({alive.sum()})",
    )
    ax1.set_xlim(0, top)
    ax1.set_ylim(0, top)
    ax1.set_xlabel("birth: edge length (cm)")
    ax1.set_ylabel("death: edge length (cm)")
    ax1.set_title("H1 persistence diagram")
    ax1.legend(loc="lower right", fontsize=8)
    lengths = np.unique(f.edge_length)
    grid = np.geomspace(lengths[0], lengths[-1], 400)
    bc = betti_curve(f, grid)
    ax2.step(grid * 100, bc.b1, where="post", color="#1f77b4")
    ax2.set_xscale("log")
    ax2.set_yscale("symlog")
    ax2.set_ylim(bottom=0)
    ax2.axvline(e, color="#d62728", linestyle="--", linewidth=1, label=f"edge limit {e:.2f} cm")
    if result.scale is not None:
        lo, hi = result.scale.plateau
        ax2.axvspan(
            lo * 100, hi * 100, color="#d62728", alpha=0.12, label=f"chosen plateau b1 = {result.scale.b1}"
        )
        ax2.axvline(result.scale.peak * 100, color="0.5", linestyle=":", label="sampling-noise peak")
    ax2.set_xlabel("edge limit L (cm)")
    ax2.set_ylabel("b1(L)")
    ax2.set_title("Betti curve of the edge-length filtration")
    ax2.legend(loc="upper right", fontsize=8)
    return _finish(fig, title)
