"""Mesh primitives of the procedural objects (``shapes``) and families
(``topo_drake.families``): boxes, capsules, tori and manifold3d booleans, in metres."""

from __future__ import annotations

import numpy as np
import trimesh


def union(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Boolean union (manifold3d) of watertight meshes; returns one watertight mesh."""
    out = trimesh.boolean.union(meshes, engine="manifold")
    return out


def difference(a: trimesh.Trimesh, b: trimesh.Trimesh) -> trimesh.Trimesh:
    """Boolean difference a - b (manifold3d) of watertight meshes; returns one watertight mesh."""
    out = trimesh.boolean.difference([a, b], engine="manifold")
    return out


def segment_capsule(p0, p1, radius: float, count=(16, 16)) -> trimesh.Trimesh:
    """Capsule of ``radius`` (m) whose sphere centres are the points p0, p1 (3,)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    cap = trimesh.creation.capsule(height=length, radius=radius, count=list(count))
    # trimesh's capsule is centred at the origin along z
    rot = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], axis / length)
    cap.apply_transform(rot)
    cap.apply_translation(0.5 * (p0 + p1))
    return cap


def box(lo, hi) -> trimesh.Trimesh:
    """Axis-aligned box between corners lo (3,) and hi (3,), metres."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(
        extents=hi - lo, transform=trimesh.transformations.translation_matrix(0.5 * (lo + hi))
    )


def torus(major: float, minor: float, centre=(0.0, 0.0, 0.0), sections=(96, 32)) -> trimesh.Trimesh:
    """Torus in a plane z = const around ``centre``: ring radius ``major``, tube radius ``minor``."""
    t = trimesh.creation.torus(major, minor, major_sections=sections[0], minor_sections=sections[1])
    t.apply_translation(centre)
    return t
