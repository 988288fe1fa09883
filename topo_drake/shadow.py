"""The shadow of a partial view: the space behind the seen surface that the camera could not
see, treated as possibly occupied.

A camera at c that sees the surface point p sees the free segment from c to p, and nothing
behind p: the object may continue along the ray beyond p. The shadow of a view is the union
of the segments

    S_i = [p_i, p_i + depth_i * r_i],    r_i = (p_i - c) / |p_i - c|,

one per seen point, bounded by a depth (a scan says how far the surface is, not how thick
the object is behind it). The shadow never reaches in front of a seen point, so the free
space the camera did see stays free, and a hole the camera sees through stays open.

Collision geometry: the segments are grouped by a voxel grid of edge ``patch``; each
voxel's piece is the convex hull of the segments of the points within ``overlap`` of the
voxel (so neighbouring pieces overlap and no gap between the rays of neighbouring points is
left open). The pieces are appended to the object's convex decomposition, which the
controller's signed-distance term, the approach planner's and the start's collision checks
use as they are. A hull fills the concavities of its patch: the shadow may cover free space
in front of a concave seen surface by at most the patch's sagitta (about patch^2 / (8 R)
for curvature radius R). Several views: the union of each view's shadow (conservative; a
point one camera sees as free may lie in another's shadow).

The depth: where the object's thickness behind its seen surface is not known, a depth
larger than the object's thickest bar covers the back of every bar; see
``default_depth``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from topo_drake.collision import ConvexDecomposition
from topo_drake.errors import GeometryError, ParameterError


@dataclass(frozen=True)
class ShadowParams:
    """depth: how far behind each seen point the shadow reaches along its camera ray (m), or
    None: ``ratio`` times the width of the part of the view the point belongs to, at most the
    widest part's width (``width_depths``); patch: voxel edge grouping the segments into
    convex pieces (m); overlap: how far a piece reaches into its neighbours' voxels (m), at
    least the seen points' spacing. patch and overlap None: 4 and 1.5 times the median
    spacing of the seen points. margin: the shadow starts this far in front of each seen
    point (m), the sensor's depth noise: a point measured behind the true surface would
    otherwise leave the surface's first millimetres outside the shadow."""

    depth: float | None = None
    ratio: float = 2.0
    patch: float | None = None
    overlap: float | None = None
    margin: float = 0.0

    def check(self) -> ShadowParams:
        for name in ("depth", "ratio", "patch", "overlap", "margin"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"shadow {name} must be >= 0, got {v}")
        if self.patch is not None and self.patch <= 0:
            raise ParameterError(f"shadow patch must be positive, got {self.patch}")
        if self.patch is not None and self.overlap is not None and self.overlap >= 0.5 * self.patch:
            raise ParameterError(f"shadow overlap {self.overlap} must be below half the patch {self.patch}")
        return self


def point_spacing(points) -> float:
    """Median distance (m) from each of the points (N,3) to its nearest neighbour."""
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) < 2:
        return 0.0
    d, _ = cKDTree(p).query(p, k=2)
    return float(np.median(d[:, 1]))


def view_rays(points, camera) -> np.ndarray:
    """Unit directions (N,3) from the camera position (3,) through each point (N,3), metres."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    d = p - np.asarray(camera, dtype=np.float64).reshape(1, 3)
    n = np.linalg.norm(d, axis=1)
    if np.any(n <= 0):
        raise GeometryError("a seen point lies at the camera position")
    return d / n[:, None]


def image_coordinates(points, camera) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole image coordinates (N,2) of the points (N,3) seen from ``camera`` (3,), with the
    optical axis through their mean ray direction (units: metres per metre of depth), and
    each point's depth along that axis (N,) (m)."""
    r = view_rays(points, camera)
    axis = r.mean(axis=0)
    axis /= np.linalg.norm(axis)
    e1 = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    c = r @ axis
    if np.any(c <= 0):
        raise GeometryError("the seen points span more than a half-space around the camera")
    z = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - np.asarray(camera, dtype=np.float64)) @ axis
    return np.column_stack([r @ e1, r @ e2]) / c[:, None], z


def cloud_extent(points) -> float:
    """The largest extent (m) of the points (N,3) along their principal axes."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    q = p - p.mean(axis=0)
    _, _, vt = np.linalg.svd(q, full_matrices=False)
    proj = q @ vt.T
    return float(np.max(proj.max(axis=0) - proj.min(axis=0)))


def width_depths(points, camera, ratio: float = 2.0) -> np.ndarray:
    """Per seen point (N,3) the shadow depth (N,) (m): ``ratio`` times the width of the part
    of the view it belongs to, at most the seen cloud's largest extent (``cloud_extent``).

    The points are drawn into an image (a pixel is twice the median image spacing of the
    points; gaps of up to two pixels are closed, so the drawn region is solid where the
    surface is and open where the camera sees through a hole); a point's width is its
    pixel's local thickness, the diameter of the largest disc inside the region that covers
    the pixel (on a bar its width, on a body its smaller side), in metres at the point's
    depth. The assumption: no part of the object reaches deeper behind its seen surface than
    ``ratio`` times its seen width, nor deeper than the object's largest extent. A round bar
    is as deep as it is wide; the YCB mug's handle is 1.5 times (13 mm deep, 8.5 mm wide).
    """
    from scipy import ndimage
    from scipy.spatial import cKDTree

    uv, z = image_coordinates(points, camera)
    if len(uv) < 2:
        return np.zeros(len(uv))
    d, _ = cKDTree(uv).query(uv, k=2)
    pixel = max(2.0 * float(np.median(d[:, 1])), 1e-9)
    ij = np.floor((uv - uv.min(axis=0)) / pixel).astype(np.int64) + 4
    mask = np.zeros(tuple(ij.max(axis=0) + 5), dtype=bool)
    mask[ij[:, 0], ij[:, 1]] = True
    mask |= ndimage.binary_closing(mask, structure=np.ones((5, 5), bool))
    inner = ndimage.distance_transform_edt(mask)  # pixels to the nearest pixel outside
    thickness = np.zeros(mask.shape)
    for radius in range(1, int(np.ceil(inner.max())) + 1):  # discs of growing radius
        covered = ndimage.distance_transform_edt(inner < radius) < radius
        thickness[covered & mask] = 2.0 * radius
    width = thickness[ij[:, 0], ij[:, 1]] * pixel * z
    return np.minimum(ratio * width, cloud_extent(points))


def _hull_vertices(points: np.ndarray, pad: float) -> np.ndarray:
    """Vertices (k,3) of the convex hull of ``points``; a flat or tiny set is thickened by
    ``pad`` (m) along the axes first (Drake's Convex needs a solid hull)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        if len(points) >= 4:
            hull = ConvexHull(points)
            if hull.volume > pad**3:
                return points[hull.vertices]
    except QhullError:
        pass
    offsets = pad * np.vstack([np.eye(3), -np.eye(3)])
    fat = (points[:, None, :] + offsets[None, :, :]).reshape(-1, 3)
    return fat[ConvexHull(fat).vertices]


def shadow_pieces(points, camera, params: ShadowParams | None = None) -> list[np.ndarray]:
    """Convex pieces (list of (n_i,3) vertex arrays, m) covering the shadow of one view.

    Args:
        points: (N,3) seen points (m), the frame of ``camera``.
        camera: (3,) the camera position the points were seen from (m).
        params: ``ShadowParams`` (default: depths from the widths, patch from the spacing).
    Returns:
        One piece per voxel of edge ``patch`` holding a seen point: the hull of the segments
        [p_i - margin r_i, p_i + depth_i r_i] of the points within ``overlap`` of the voxel.
        Empty for a depth of 0 (no shadow).
    """
    params = (params or ShadowParams()).check()
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if params.depth == 0 or len(p) == 0:
        return []
    if params.depth is None:
        depth = width_depths(p, camera, params.ratio)
    else:
        depth = np.full(len(p), float(params.depth))
    rays = view_rays(p, camera)
    far = p + depth[:, None] * rays
    near = p - params.margin * rays
    spacing = point_spacing(p)
    o = params.overlap if params.overlap is not None else 1.5 * spacing
    h = params.patch if params.patch is not None else max(4.0 * o, 1e-6)
    core = np.floor(p / h).astype(np.int64)
    lo, hi = np.floor((p - o) / h).astype(np.int64), np.floor((p + o) / h).astype(np.int64)
    members: dict[tuple, list[int]] = {tuple(k): [] for k in core}
    for i in range(len(p)):  # each point joins the (up to 8) voxels its overlap box meets
        for a in range(lo[i, 0], hi[i, 0] + 1):
            for b in range(lo[i, 1], hi[i, 1] + 1):
                for c in range(lo[i, 2], hi[i, 2] + 1):
                    m = members.get((a, b, c))
                    if m is not None:
                        m.append(i)
    pad = max(1e-4, 0.5 * o)
    pieces = []
    for k in sorted(members):
        idx = np.asarray(members[k])
        pieces.append(_hull_vertices(np.vstack([near[idx], far[idx]]), pad))
    return pieces


def with_shadow(decomposition: ConvexDecomposition, pieces: list[np.ndarray]) -> ConvexDecomposition:
    """The decomposition with the shadow's pieces appended (a new key over both)."""
    h = hashlib.sha256(decomposition.key.encode())
    for piece in pieces:
        h.update(np.ascontiguousarray(piece, dtype=np.float64).tobytes())
    return ConvexDecomposition(
        pieces=list(decomposition.pieces) + [np.asarray(q, dtype=np.float64) for q in pieces],
        key=h.hexdigest()[:32],
        params={**decomposition.params, "shadow_pieces": len(pieces)},
        seconds=decomposition.seconds,
        from_cache=decomposition.from_cache,
        path=None,
    )


def inside_pieces(pieces: list[np.ndarray], points, tol: float = 0.0) -> np.ndarray:
    """(N,) bool: which points (N,3) lie in at least one piece (within ``tol`` m of it)."""
    from scipy.spatial import ConvexHull

    q = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.zeros(len(q), dtype=bool)
    for piece in pieces:
        eq = ConvexHull(piece).equations  # (f, 4): n . x + b <= 0 inside, n unit
        out |= np.all(q @ eq[:, :3].T + eq[:, 3] <= tol, axis=1)
    return out
