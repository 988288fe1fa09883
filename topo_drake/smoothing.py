"""Smoothed loops: each noisy loop relaxed toward the centre line of the solid around its hole.

A loop of the filtered Delaunay complex of a noisy cloud runs through sample points, around
the hole but near the hole's rim, zig-zagging with the noise (on the built-in cup, seed 0, the
handle's loop lies 1-15 mm off the true surface, on the inner side of the handle). A finger
curve that wraps the handle's bar links the bar's centre line, but often only a fraction of a
turn with that noisy loop. ``smooth_loop`` moves the loop into the middle of the material: the
loop is resampled every ``spacing`` metres, then each of ``iterations`` steps moves every
vertex part of the way (``step``) toward a blend of the centroid of the cloud's points within
``radius`` (a mean shift: a point near a bar's surface moves to the bar's axis, where the
points around it balance) and the mean of its two neighbours (a little curve smoothing, weight
``LAPLACIAN_WEIGHT``, so that the vertices stay spread along the loop).

The result is kept only when it is checked to be the same loop around the same hole:

- its linking number with the loop's own threading curve (``own_threading_curve``: a line
  through the loop's centroid along the normal of its best-fit plane, closed far outside) is
  that of the noisy loop (+-1): the relaxation never crossed the hole;
- with ``inside`` (a function of points (n, 3) -> bool (n,), for example the object mesh's
  containment), every vertex of the smoothed loop lies in the object's material.

Otherwise ``SmoothedLoop.ok`` is False with the reason, and no smoothed score is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topo_drake.errors import GeometryError

SPACING = 0.005  # m between the smoothed loop's vertices
ITERATIONS = 40
STEP = 0.5  # fraction of the way to the blended target per iteration
LAPLACIAN_WEIGHT = 0.2  # of the neighbours' mean in the target (the rest: the points' centroid)
REACH = 3.0  # the threading curve reaches this many loop extents beyond the loop
INSIDE_TOLERANCE = 0.001  # m a smoothed vertex may lie outside the object mesh


@dataclass
class SmoothedLoop:
    """vertices (m, 3) of the smoothed closed loop (m), or None when not ``ok``; ``reason``
    says why not; ``linking``: its linking number with the loop's own threading curve."""

    vertices: np.ndarray | None
    ok: bool
    reason: str = ""
    linking: int = 0


def resample_closed(vertices, spacing: float) -> np.ndarray:
    """The closed polygon ``vertices`` (s, 3) resampled at equal arc-length steps of about
    ``spacing`` (m): (m, 3), m >= 3."""
    v = np.asarray(vertices, dtype=np.float64)
    closed = np.vstack([v, v[:1]])
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))]
    m = max(3, int(np.ceil(arc[-1] / spacing)))
    t = np.linspace(0.0, arc[-1], m, endpoint=False)
    return np.stack([np.interp(t, arc, closed[:, j]) for j in range(3)], axis=1)


def own_threading_curve(loop) -> np.ndarray:
    """A closed rectangle (4, 3) through the loop's own hole: from centroid - L n to centroid + L n
    (n the normal of the loop's best-fit plane), closed ``REACH`` loop extents away along the
    plane's first principal axis, L that distance too (m)."""
    X = np.asarray(loop, dtype=np.float64)
    c = X.mean(axis=0)
    _, _, vt = np.linalg.svd(X - c)
    u, n = vt[0], vt[2]
    far = REACH * float(np.ptp(X, axis=0).max())
    return np.stack([c - far * n, c + far * n, c + far * n + far * u, c - far * n + far * u])


def linking_number(loop, curve) -> int:
    """Linking number of two closed polygons (s, 3) and (4, 3), from the Gauss integral checked
    against a signed crossing count (``holes.linking_numbers``; GeometryError when they disagree)."""
    from topo_drake.holes import linking_numbers

    return linking_numbers(loop, [curve])[0]


def smooth_loop(
    loop,
    points,
    radius: float,
    inside=None,
    spacing: float = SPACING,
    iterations: int = ITERATIONS,
    step: float = STEP,
) -> SmoothedLoop:
    """The loop (s, 3) relaxed toward the centre line of the material around its hole (see
    the module doc); points (N, 3): the object's cloud (m); radius: of the mean shift's ball
    (m; the complex's edge limit suits it); inside: optional containment test."""
    from scipy.spatial import cKDTree

    loop = np.asarray(loop, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    own = own_threading_curve(loop)
    try:
        k0 = linking_number(loop, own)
    except GeometryError as exc:
        return SmoothedLoop(None, False, f"the loop's own threading curve is ambiguous: {exc}")
    if abs(k0) != 1:
        return SmoothedLoop(None, False, f"the loop links its own threading curve {k0} times, not once")
    tree = cKDTree(points)
    X = resample_closed(loop, spacing)
    for _ in range(iterations):
        centroid = X.copy()
        for j, near in enumerate(tree.query_ball_point(X, radius)):
            if near:
                centroid[j] = points[near].mean(axis=0)
        neighbours = 0.5 * (np.roll(X, 1, axis=0) + np.roll(X, -1, axis=0))
        target = (1.0 - LAPLACIAN_WEIGHT) * centroid + LAPLACIAN_WEIGHT * neighbours
        X = X + step * (target - X)
    try:
        k = linking_number(X, own)
    except GeometryError as exc:
        return SmoothedLoop(None, False, f"the smoothed loop touches its threading curve: {exc}")
    if k != k0:
        return SmoothedLoop(None, False, f"smoothing crossed the hole (linking {k0} -> {k})", k)
    if inside is not None:
        out = ~np.asarray(inside(X), dtype=bool)
        if out.any():
            return SmoothedLoop(None, False, f"{int(out.sum())} of {len(X)} smoothed vertices outside", k)
    return SmoothedLoop(X, True, "", k)


def smoothed_loops(loops_result, chosen, points, mesh=None) -> dict:
    """{loop index: SmoothedLoop} for the loops ``chosen`` of ``loops_result``: the mean shift's
    radius is the complex's edge limit; ``mesh`` (trimesh), when watertight, gives the
    containment test: a vertex counts as inside when it lies in the mesh or at most
    ``INSIDE_TOLERANCE`` outside it (a corner of the relaxed loop cut through the noise band)."""
    inside = None
    if mesh is not None and mesh.is_watertight:
        from trimesh.proximity import signed_distance

        inside = lambda X: signed_distance(mesh, X) >= -INSIDE_TOLERANCE  # noqa: E731 (+: inside)
    radius = float(loops_result.epsilon)
    return {k: smooth_loop(loops_result.loops[k].vertices, points, radius, inside) for k in chosen}


def score_smoothed(hypotheses, smoothed: dict, closed: bool = False) -> None:
    """Set each accepted hypothesis's ``gauss_linking_smoothed``: the largest Gauss linking of
    its control curves with the smoothed version of its target loop (signed as
    ``max_gauss_linking``, the smoothed loop keeping the loop's direction; NaN when the loop's
    smoothing was not kept). ``closed``: the hand's ``closed_curves``."""
    from topo_drake.hypotheses import linking_scores

    for h in hypotheses:
        s = smoothed.get(h.loop)
        if h.accepted and s is not None and s.ok:
            curves = [np.asarray(c, dtype=np.float64) for c in h.control_curves]
            h.gauss_linking_smoothed = float(np.max(linking_scores(curves, s.vertices, closed)))
