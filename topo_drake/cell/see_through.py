"""Which loops a camera sees through: a hole of the object, or the rim of a cavity.

A loop found in what the cameras saw is a hole of the solid object only if something can pass
through it. From one view that is not implied by the points: the rim of a cup seen from above
is a persistent loop of the seen surface (the tube of its wall, open where the bottom is not
seen), though the cup's bottom closes it. A depth image decides it: a pixel whose ray crosses
the loop's spanning disc shows what lies behind the disc. Where it shows the table or nothing,
the camera sees through the loop; where it shows the object itself (the cup's inner wall or
bottom), the disc is blocked.

The test, per loop (vertices (s,3), world frame) and per depth view:
- disc samples: the fan of triangles (centroid, v_i, v_i+1), sampled at barycentric points
  whose weight on the loop's edge is at most ``DISC_FILL`` (the samples stay clear of the
  loop's own surface);
- each sample s is projected into the image; the pixel's depth d is compared with the
  sample's depth z along the optical axis:
  d < z - ``DEPTH_TOLERANCE``: something in front of the disc hides it (unknown);
  no return (d not finite): seen through;
  otherwise the pixel's world point q lies on or behind the disc: blocked when q is within
  ``OBJECT_RADIUS`` of an object point (the segmented cloud), seen through when it is not
  (the table or the room behind);
- the view's share seen through is through / (through + blocked), over at least
  ``MIN_KNOWN`` known samples (fewer: the view cannot judge the loop, it is edge-on or hidden).

A loop is kept when some view judges it and sees through at least ``MIN_THROUGH`` of its
disc, or when no view judges it (no evidence against it). It is set aside, with the reason,
when every view that judges it sees through less: a rim, a cavity's mouth.

Failure modes: a hole whose background is the object's own body in every view (a handle seen
only along the body's axis) is set aside; a thin object's hole seen at a grazing angle may
have too few known samples and is kept on no evidence.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

#: Largest barycentric weight of the loop's edge in the disc samples (the rest on the centroid).
DISC_FILL = 0.8
#: Depth (m) by which a surface must lie in front of a disc sample to hide it.
DEPTH_TOLERANCE = 0.004
#: A pixel's point within this distance (m) of an object point shows the object.
OBJECT_RADIUS = 0.006
#: Known samples a view needs to judge a loop.
MIN_KNOWN = 12
#: Share of a judged disc a view must see through for the loop to be a hole.
MIN_THROUGH = 0.3


@dataclass
class DepthView:
    """One camera's depth image and where it was taken.

    name; depth (H,W) metres along the optical axis (inf or 0 where nothing returned);
    fx, fy, cx, cy: the intrinsics in pixels; X_WC (4,4): the camera pose (z forward, x
    right, y down: Drake's camera frame).
    """

    name: str
    depth: np.ndarray
    fx: float
    fy: float
    cx: float
    cy: float
    X_WC: np.ndarray


def disc_samples(vertices, steps: int = 4) -> np.ndarray:
    """Points (m, 3) of the fan disc spanned by the closed polygon ``vertices`` (s,3): per
    triangle (centroid, v_i, v_i+1) the barycentric points with edge weight a + b in
    (0, DISC_FILL] on a ``steps`` grid."""
    v = np.asarray(vertices, float)
    c = v.mean(axis=0)
    w = []
    for i in range(1, steps + 1):
        t = DISC_FILL * i / steps  # the weight on the loop's edge
        for j in range(i + 1):
            a = t * (j + 0.5) / (i + 1)
            w.append((a, t - a))
    w = np.array(w)  # (k, 2)
    a, b = v - c, np.roll(v, -1, axis=0) - c  # (s,3) each
    return (c + w[:, None, 0, None] * a[None] + w[:, None, 1, None] * b[None]).reshape(-1, 3)


def view_counts(samples, view: DepthView, object_tree) -> tuple[int, int]:
    """(through, blocked) counts of the disc samples (n,3) in one depth view; ``object_tree``
    a scipy cKDTree of the object's points (world, m)."""
    X_CW = np.linalg.inv(view.X_WC)
    p = samples @ X_CW[:3, :3].T + X_CW[:3, 3]
    z = p[:, 2]
    ok = z > 1e-6
    u = np.full(len(p), -1)
    r = np.full(len(p), -1)
    u[ok] = np.round(view.fx * p[ok, 0] / z[ok] + view.cx).astype(int)
    r[ok] = np.round(view.fy * p[ok, 1] / z[ok] + view.cy).astype(int)
    h, w = view.depth.shape
    ok &= (u >= 0) & (u < w) & (r >= 0) & (r < h)
    if not ok.any():
        return 0, 0
    d = view.depth[r[ok], u[ok]].astype(float)
    zs = z[ok]
    none = ~np.isfinite(d) | (d <= 0)
    hidden = ~none & (d < zs - DEPTH_TOLERANCE)
    behind = ~none & ~hidden
    through = int(none.sum())
    if behind.any():
        q_C = p[ok][behind] * (d[behind] / zs[behind])[:, None]  # the pixel's point on the same ray
        q_W = q_C @ view.X_WC[:3, :3].T + view.X_WC[:3, 3]
        dist, _ = object_tree.query(q_W, distance_upper_bound=OBJECT_RADIUS)
        on_object = np.isfinite(dist)
        return through + int((~on_object).sum()), int(on_object.sum())
    return through, 0


def see_through(vertices, views, object_tree) -> dict:
    """The test of one loop (vertices (s,3), world m) in every view: per view its name, the
    through and blocked counts and the share seen through (None when the view cannot judge
    it); ``hole`` True, False, or None when no view judges it."""
    samples = disc_samples(vertices)
    per, judged = [], []
    for view in views:
        t, b = view_counts(samples, view, object_tree)
        share = t / (t + b) if t + b >= MIN_KNOWN else None
        per.append({"view": view.name, "through": t, "blocked": b, "share": share})
        if share is not None:
            judged.append(share)
    hole = None if not judged else bool(max(judged) >= MIN_THROUGH)
    return {"hole": hole, "views": per}


def mark_seen_through(loops, views, object_points):
    """``loops`` (a ``LoopsResult``) with every loop that no view sees through marked not
    graspable (reason given), and the per-loop tests (list of ``see_through`` dicts)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(np.asarray(object_points, float))
    tests, out = [], []
    for loop in loops.loops:
        test = see_through(loop.vertices, views, tree)
        tests.append(test)
        if test["hole"] is False and loop.graspable:
            best = max(v["share"] for v in test["views"] if v["share"] is not None)
            loop = dataclasses.replace(
                loop,
                graspable=False,
                reason=(
                    f"no camera sees through it (at most {best:.0%} of its disc, "
                    f"{MIN_THROUGH:.0%} needed): the rim of a cavity, not a hole"
                ),
            )
        out.append(loop)
    return dataclasses.replace(loops, loops=out), tests
