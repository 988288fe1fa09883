"""The shadow of a partial view: the space behind the seen surface that the camera could not
see, treated as possibly occupied.

A camera at c that sees the surface point p sees the free segment from c to p, and nothing
behind p: the object may continue along the ray beyond p. The shadow of a view is the union
of the segments

    S_i = [p_i, p_i + depth_i * r_i],    r_i = (p_i - c) / |p_i - c|,

one per seen point, bounded by a depth (a scan says how far the surface is, not how thick
the object is behind it). The shadow never reaches in front of a seen point, so the free
space the camera did see stays free, and a hole the camera sees through stays open.

Collision geometry: the seen points are triangulated in the camera's image (Delaunay),
dropping triangles with a 3-D edge longer than ``bridge`` (they would span a hole the camera
sees through, a silhouette or a depth step); the shadow of a kept triangle is the prism
between it and its far copy, so the seen surface's shadow has no gaps between the rays of
neighbouring points. The prisms (and each point's own segment) are grouped by a voxel grid
of edge ``patch`` (by the triangle's centroid); each voxel's piece is the convex hull of its
prisms. The pieces are appended to the object's convex decomposition, which the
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

from topo_drake.collision import ConvexDecomposition, convex_decomposition
from topo_drake.errors import GeometryError, ParameterError


@dataclass(frozen=True)
class ShadowParams:
    """depth: how far behind each seen point the shadow reaches along its camera ray (m), or
    None: ``ratio`` times the width of the part of the view the point belongs to, at most the
    cloud's largest extent (``width_depths``); patch: voxel edge grouping the prisms into
    convex pieces (m); bridge: the longest triangle edge of the seen surface (m). patch and
    bridge None: 6 and 5 times the median spacing of the seen points. margin: the shadow
    starts this far in front of each seen point, along its ray and along the axes (m), the
    sensor's noise sigma: a point measured behind the true surface would otherwise leave the
    surface's first millimetres outside the shadow."""

    depth: float | None = None
    ratio: float = 2.0
    patch: float | None = None
    bridge: float | None = None
    margin: float = 0.0

    def check(self) -> ShadowParams:
        for name in ("depth", "ratio", "patch", "bridge", "margin"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"shadow {name} must be >= 0, got {v}")
        if self.patch is not None and self.patch <= 0:
            raise ParameterError(f"shadow patch must be positive, got {self.patch}")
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


def width_depths(points, camera, ratio: float = 2.0, triangles=None) -> np.ndarray:
    """Per seen point (N,3) the shadow depth (N,) (m): ``ratio`` times the width of the part
    of the view it belongs to, at most the seen cloud's largest extent (``cloud_extent``).

    The seen surface's triangles ((T,3) point indices; default ``seen_triangles`` with a
    bridge of 5 times the points' spacing) are drawn into an image of a pixel per twice the
    median image spacing (with the points themselves; cracks up to two pixels wide, where a
    sparse or noisy patch lost its triangles, closed), so the drawn region is solid where the
    surface is and open where the camera sees through a hole;
    a point's width is its pixel's local thickness, the diameter of the largest disc inside
    the region that covers the pixel (on a bar its width, on a body its smaller side), in
    metres at the point's depth. The assumption: no part of the object reaches deeper behind
    its seen surface than ``ratio`` times its seen width, nor deeper than the object's largest
    extent. A round bar is as deep as it is wide; the YCB mug's handle is 1.5 times (13 mm
    deep, 8.5 mm wide).
    """
    from scipy import ndimage
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) < 3:
        return np.zeros(len(p))
    uv, z = image_coordinates(p, camera)
    tri = seen_triangles(p, camera, 5.0 * point_spacing(p)) if triangles is None else triangles
    d, _ = cKDTree(uv).query(uv, k=2)
    pixel = max(2.0 * float(np.median(d[:, 1])), 1e-9)
    lo = uv.min(axis=0) - 4 * pixel
    ij = np.floor((uv - lo) / pixel).astype(np.int64)
    shape = tuple(ij.max(axis=0) + 5)
    mask = np.zeros(shape, dtype=bool)
    mask[ij[:, 0], ij[:, 1]] = True
    if len(tri):  # each triangle drawn through a barycentric lattice finer than a pixel
        size = np.ptp(uv[tri], axis=1).max() / pixel
        k = int(min(64, max(2, np.ceil(2 * size))))
        a, b = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
        keep = a + b <= k
        w = np.column_stack([a[keep], b[keep], k - a[keep] - b[keep]]) / k  # (L,3)
        for chunk in np.array_split(tri, max(1, len(tri) * len(w) // 2_000_000 + 1)):
            q = np.einsum("lc,tcd->tld", w, uv[chunk]).reshape(-1, 2)
            qi = np.floor((q - lo) / pixel).astype(np.int64)
            mask[qi[:, 0], qi[:, 1]] = True
    mask |= ndimage.binary_closing(mask, structure=np.ones((5, 5), bool))  # cracks of 2 pixels
    inner = ndimage.distance_transform_edt(mask)  # pixels to the nearest pixel outside
    thickness = np.zeros(shape)
    for radius in range(1, int(np.ceil(inner.max())) + 1):  # discs of growing radius
        covered = ndimage.distance_transform_edt(inner < radius) < radius
        thickness[covered & mask] = 2.0 * radius
    width = thickness[ij[:, 0], ij[:, 1]] * pixel * z
    return np.minimum(ratio * width, cloud_extent(p))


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


def seen_triangles(points, camera, bridge: float) -> np.ndarray:
    """(T,3) indices of the triangles of the seen surface: the Delaunay triangulation of the
    points' image coordinates, without the triangles with a 3-D edge longer than ``bridge`` m."""
    from scipy.spatial import Delaunay, QhullError

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    uv, _ = image_coordinates(p, camera)
    try:
        tri = Delaunay(uv).simplices
    except (QhullError, ValueError):
        return np.zeros((0, 3), dtype=np.int64)
    edges = np.stack(
        [p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 1]], p[tri[:, 0]] - p[tri[:, 2]]], 1
    )
    return tri[np.linalg.norm(edges, axis=2).max(axis=1) <= bridge]


def shadow_pieces(points, camera, params: ShadowParams | None = None) -> list[np.ndarray]:
    """Convex pieces (list of (n_i,3) vertex arrays, m) covering the shadow of one view.

    Args:
        points: (N,3) seen points (m), the frame of ``camera``.
        camera: (3,) the camera position the points were seen from (m).
        params: ``ShadowParams`` (default: depths from the widths, patch from the spacing).
    Returns:
        One piece per voxel of edge ``patch`` holding a seen point or a triangle's centroid:
        the hull of the segments [p_i - margin r_i, p_i + depth_i r_i] (and of p_i +- margin
        along the axes) of its points and of its triangles' corners. Empty for a depth of 0.
    """
    params = (params or ShadowParams()).check()
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if params.depth == 0 or len(p) == 0:
        return []
    spacing = point_spacing(p)
    h = params.patch if params.patch is not None else max(6.0 * spacing, 1e-6)
    bridge = params.bridge if params.bridge is not None else 5.0 * spacing
    tri = seen_triangles(p, camera, bridge) if len(p) >= 3 else np.zeros((0, 3), dtype=np.int64)
    if params.depth is None:
        depth = width_depths(p, camera, params.ratio, tri)
    else:
        depth = np.full(len(p), float(params.depth))
    rays = view_rays(p, camera)
    far = p + depth[:, None] * rays
    near = p - params.margin * rays
    if params.margin > 0:  # the noise is not along the ray only: the near ends widened by it
        offsets = params.margin * np.vstack([np.eye(3), -np.eye(3)])
        near = np.concatenate([near[:, None, :], p[:, None, :] + offsets[None]], axis=1)  # (N,7,3)
    else:
        near = near[:, None, :]
    # (key, point) pairs: each point in its own voxel, each triangle's corners in its centroid's
    tri_keys = np.floor(p[tri].mean(axis=1) / h).astype(np.int64)
    keys = np.vstack([np.floor(p / h).astype(np.int64), np.repeat(tri_keys, 3, axis=0)])
    index = np.concatenate([np.arange(len(p)), tri.ravel()])
    pairs = np.unique(np.column_stack([keys, index]), axis=0)  # sorted by key, then point
    starts = np.flatnonzero(np.any(np.diff(pairs[:, :3], axis=0) != 0, axis=1)) + 1
    pad = max(1e-4, 0.25 * spacing)
    pieces = []
    for group in np.split(pairs[:, 3], starts):
        pieces.append(_hull_vertices(np.vstack([near[group].reshape(-1, 3), far[group]]), pad))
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
        near = np.flatnonzero(np.all((q >= piece.min(axis=0) - tol) & (q <= piece.max(axis=0) + tol), axis=1))
        if len(near) == 0:
            continue
        eq = ConvexHull(piece).equations  # (f, 4): n . x + b <= 0 inside, n unit
        out[near] |= np.all(q[near] @ eq[:, :3].T + eq[:, 3] <= tol, axis=1)
    return out


def view_decomposition(
    points, surface, camera, vhacd, params: ShadowParams | None = None, shadow: bool = True
):
    """The collision pieces of a one-camera view: V-HACD of ``surface`` (the filtered Delaunay
    boundary of the view's complex, the paper's collision mesh for a cloud) plus, with
    ``shadow``, the view's shadow (``shadow_pieces``).

    Args:
        points: (N,3) the seen points (m). surface: trimesh. camera: (3,) m, the frame of the
            points. vhacd: ``VhacdParams`` of the scenario. params: ``ShadowParams`` (its
            ``margin`` the depth noise sigma of the view).
    Returns:
        ConvexDecomposition.
    """
    pieces = convex_decomposition(surface, vhacd)
    if not shadow:
        return pieces
    return with_shadow(pieces, shadow_pieces(points, camera, params))
