"""How deep a hand configuration reaches into a reference solid (e.g. the full object mesh
behind a partial view).

The depth of a point inside a closed surface is its distance to the surface; the
penetration of the hand is the largest depth over the points of its collision geometry.
The hand's primitives (boxes, cylinders, capsules, spheres) are filled with a grid of
``spacing`` plus their surface, so the figure is within ``spacing * sqrt(3) / 2`` of the
exact maximum (depth is 1-Lipschitz). Distances and the inside test come from open3d's
``RaycastingScene`` (exact point-triangle distance; inside by a vote of several rays, robust
to small defects of a scanned mesh).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topo_drake.errors import GeometryError

DEFAULT_SPACING = 0.001  # m, grid step inside the hand's primitives
_RAYS = 5  # rays voting on inside/outside per query point


def solid_part(mesh):
    """The largest watertight component of a trimesh (a scan's loose slivers dropped)."""
    parts = [p for p in mesh.split(only_watertight=False) if p.is_watertight]
    if not parts:
        raise GeometryError("reference mesh has no closed component to measure penetration against")
    return max(parts, key=lambda p: len(p.faces))


class MeshSolid:
    """Signed distance to a closed triangle mesh: (vertices (V,3), faces (F,3)), metres.

    ``signed_distance`` of (N,3) points is (N,) m, negative inside.
    """

    def __init__(self, vertices, faces):
        import open3d as o3d  # heavy: only for the penetration measure

        self._o3d = o3d
        v = np.asarray(vertices, dtype=np.float64)
        self.lo, self.hi = v.min(axis=0), v.max(axis=0)
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor(np.asarray(vertices, dtype=np.float32)),
            o3d.core.Tensor(np.asarray(faces, dtype=np.uint32)),
        )

    @classmethod
    def from_trimesh(cls, mesh) -> MeshSolid:
        part = solid_part(mesh)
        return cls(part.vertices, part.faces)

    def signed_distance(self, points) -> np.ndarray:
        p = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3), dtype=np.float32)
        if len(p) == 0:
            return np.zeros(0)
        t = self._o3d.core.Tensor(p)
        return self.scene.compute_signed_distance(t, nsamples=_RAYS).numpy().astype(np.float64)

    def depth(self, points) -> np.ndarray:
        """(N,) depth of each point inside the solid (m), 0 outside. The same figures as
        ``max(0, -signed_distance)``, faster: the inside test (a ray vote) runs first, the
        distance only for the points inside the mesh's bounding box that are inside."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(p))
        near = np.flatnonzero(np.all((p >= self.lo) & (p <= self.hi), axis=1))
        if len(near) == 0:
            return out
        t = self._o3d.core.Tensor(np.ascontiguousarray(p[near], dtype=np.float32))
        inside = self.scene.compute_occupancy(t, nsamples=_RAYS).numpy() > 0.5
        idx = near[inside]
        if len(idx):
            q = self._o3d.core.Tensor(np.ascontiguousarray(p[idx], dtype=np.float32))
            out[idx] = self.scene.compute_distance(q).numpy()
        return out


def _grid(lo, hi, spacing):
    axes = [np.arange(a, b + 0.5 * spacing, spacing) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def shape_points(shape, spacing: float = DEFAULT_SPACING) -> np.ndarray:
    """Points (n,3) in the geometry frame filling a Drake Box, Cylinder, Capsule or Sphere:
    a grid of ``spacing`` (m) over the shape's bounding box, one step larger on every side,
    with the points outside moved onto the surface (so the interior and the surface)."""
    from pydrake.geometry import Box, Capsule, Cylinder, Sphere

    s = spacing
    if isinstance(shape, Box):
        h = 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
        return np.clip(_grid(-h - s, h + s, s), -h, h)
    if not isinstance(shape, Sphere | Cylinder | Capsule):
        raise GeometryError(f"hand geometry of type {type(shape).__name__} has no penetration samples")
    r = shape.radius()
    half = 0.5 * shape.length() if isinstance(shape, Cylinder | Capsule) else 0.0
    rounded = not isinstance(shape, Cylinder)
    ext = half + (r if rounded else 0.0)
    g = _grid(np.array([-r - s, -r - s, -ext - s]), np.array([r + s, r + s, ext + s]), s)
    if rounded:  # distance to the axis segment at most r
        a = np.zeros_like(g)
        a[:, 2] = np.clip(g[:, 2], -half, half)
        d = g - a
        n = np.linalg.norm(d, axis=1)
        return a + d * np.minimum(1.0, r / np.maximum(n, 1e-12))[:, None]
    g[:, 2] = np.clip(g[:, 2], -half, half)
    rad = np.linalg.norm(g[:, :2], axis=1)
    g[:, :2] *= np.minimum(1.0, r / np.maximum(rad, 1e-12))[:, None]
    return g


@dataclass
class Penetration:
    """depth: the deepest point of the hand inside the solid (m, 0 when none is inside);
    link: the hand link holding that point ("" when none); inside: hand sample points inside;
    point: (3,) that point (world, m; None when none is inside)."""

    depth: float
    link: str
    inside: int
    point: np.ndarray | None = None

    def to_dict(self) -> dict:
        point = None if self.point is None else [float(x) for x in self.point]
        return {"depth": self.depth, "link": self.link, "inside": self.inside, "point": point}


def hand_points(scene, plant_context=None, spacing: float = DEFAULT_SPACING) -> dict:
    """World points filling each hand link's collision geometry {link: (n,3) m} at the
    configuration held in ``plant_context`` (default: the scene's own)."""
    ctx = scene.plant_context if plant_context is None else plant_context
    inspector = scene.scene_graph.model_inspector()
    out: dict[str, list] = {}
    for gid, name in scene.geometry_link.items():
        p_G = shape_points(inspector.GetShape(gid), spacing)
        X = scene.plant.EvalBodyPoseInWorld(ctx, scene._link_bodies[name]) @ scene._geometry_X_BG[gid]
        M = X.GetAsMatrix34()
        out.setdefault(name, []).append(p_G @ M[:, :3].T + M[:, 3])
    return {k: np.vstack(v) for k, v in out.items()}


def hand_penetration(scene, solid: MeshSolid, pose, u, spacing: float = DEFAULT_SPACING) -> Penetration:
    """Deepest penetration of the hand at (pose, u (nu,)) into ``solid``. The scene is a
    hand-only ``HandScene`` of the same hand (its configuration is set)."""
    scene.set_configuration(pose, u)
    best = Penetration(0.0, "", 0)
    for name, pts in hand_points(scene, spacing=spacing).items():
        d = solid.depth(pts)
        best.inside += int(np.count_nonzero(d))
        if len(d) and d.max() > best.depth:
            k = int(np.argmax(d))
            best.depth, best.link, best.point = float(d[k]), name, pts[k].copy()
    return best


def hypotheses_penetration(hypotheses, reference_mesh, hand: str, spacing: float = DEFAULT_SPACING):
    """The ``Penetration`` of every accepted hypothesis's final hand (``pose``, ``u``) into
    ``reference_mesh`` (trimesh, the grasps' world frame)."""
    from topo_drake.poses import as_pose
    from topo_drake.scene import HandScene

    solid = MeshSolid.from_trimesh(reference_mesh)
    scene = HandScene(None, hand=hand)
    return [hand_penetration(scene, solid, as_pose(h.pose), h.u, spacing) for h in hypotheses]
