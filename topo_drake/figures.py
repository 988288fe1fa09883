"""Figures of the grasp results (paper Fig. 7, 8, 9), drawn headless with matplotlib (Agg).

Each function returns a matplotlib Figure; ``report.save_figure`` writes it atomically.
"""

from __future__ import annotations

import numpy as np

from topo_drake.constants import GLI_THRESHOLDS
from topo_drake.hands import get_hand
from topo_drake.poses import rotate

#: length (m) of the arrows drawn along the approach axis at each start position
APPROACH_ARROW = 0.08


def _axes3d(fig, pos=111, title=""):
    ax = fig.add_subplot(pos, projection="3d")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.set_zlabel("z (m)", fontsize=7)
    ax.tick_params(labelsize=6)
    return ax


def _equal(ax, pts: np.ndarray) -> None:
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c, r = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)


def _object(ax, points: np.ndarray, loops) -> None:
    ax.scatter(*points.T, s=1, c="0.6", alpha=0.35, depthshade=False)
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink"]
    for k, lp in enumerate(loops):
        v = np.vstack([lp.vertices, lp.vertices[:1]])
        ax.plot(
            *v.T,
            color=colours[k % len(colours)],
            lw=2.0 if lp.graspable else 0.8,
            ls="-" if lp.graspable else ":",
        )


def _new_figure(size=(6.0, 5.0)):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt.figure(figsize=size)


def plot_start_poses(result, points: np.ndarray):
    """Accepted (green) and rejected (red) start positions with their approach directions (Fig. 8 top)."""
    fig = _new_figure()
    ax = _axes3d(
        fig, title=f"start poses: {len(result.hypotheses)} accepted, {len(result.rejected)} rejected"
    )
    _object(ax, points, result.loops.loops)
    allp = [points]
    a_P = get_hand(result.hand).approach_axis_P
    for hyps, colour in ((result.hypotheses, "tab:green"), (result.rejected, "tab:red")):
        if not hyps:
            continue
        x = np.array([h.start_pose[:3] for h in hyps])
        ax.scatter(*x.T, s=12, c=colour, depthshade=False)
        for h in hyps:
            x0 = np.asarray(h.start_pose[:3])
            ax.plot(
                *np.stack([x0, x0 + APPROACH_ARROW * rotate(h.start_pose[3:7], a_P)]).T, color=colour, lw=0.8
            )
        allp.append(x)
    _equal(ax, np.vstack(allp))
    return fig


def plot_grasps(result, points: np.ndarray, min_gli: float | None = None):
    """Final control curves of every hypothesis (Fig. 8 middle), or of those with max GLI >= min_gli
    (bottom)."""
    hyps = [h for h in result.hypotheses if min_gli is None or h.max_gauss_linking >= min_gli]
    title = "final grasps" if min_gli is None else f"final grasps with max GLI >= {min_gli}"
    fig = _new_figure()
    ax = _axes3d(fig, title=f"{title} ({len(hyps)})")
    _object(ax, points, result.loops.loops)
    cmap = __import__("matplotlib").colormaps["viridis"]
    for h in hyps:
        colour = cmap(min(max(h.max_gauss_linking, 0.0), 1.5) / 1.5)
        for c in h.control_curves:
            ax.plot(*np.asarray(c).T, color=colour, lw=1.0)
    _equal(ax, points)
    return fig


def plot_gli_boxplot(groups: dict[str, list[float]], title: str = "max Gauss linking per hypothesis"):
    """Box plot of the max GLI per group (Fig. 7 bottom, Fig. 9 bottom); whiskers 5-95 %, box 25-75 %."""
    fig = _new_figure((max(3.0, 1.1 * len(groups) + 2.0), 3.5))
    ax = fig.add_subplot(111)
    labels = list(groups)
    data = [np.asarray(groups[k], dtype=float) for k in labels]
    ax.boxplot([d if len(d) else [np.nan] for d in data], whis=(5, 95))
    ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=8)
    for t in GLI_THRESHOLDS:
        ax.axhline(t, color="0.7", lw=0.8, ls="--")
    ax.set_ylabel("max Gauss linking")
    ax.set_title(title, fontsize=9)
    return fig
