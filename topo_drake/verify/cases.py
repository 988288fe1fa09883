"""Constructed cases with answers known by construction (the checkers' validation, the
benchmark). Hand frame = world frame (palm at the identity), Barrett hand.

The closed Barrett hand (every flexion at its 140 degree limit) curls each finger down to the
palm, so the space between the palm and the curled fingers is a tunnel along the palm x axis,
closed all round: a ring whose tube runs through that tunnel and around the outside of the
hand is linked with the hand (caged). The flat hand (u = 0) stretches the fingers out: an
object resting on its palm is held against -z gravity only; one resting on the thumb's (F3's)
proximal link presses it onto its stop at 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CLOSED = np.array([0.0, math.radians(140), math.radians(140), math.radians(140)])
FLAT = np.zeros(4)
OPEN = np.array([0.0, 0.5, 0.5, 0.5])  # the Barrett's open pre-shape
PALM_TOP = 0.086  # m, top of the palm's collision geometry (the f3 knuckle box)
F3_PROXIMAL_TOP = 0.093  # m, top of the flat hand's F3 proximal box (y from 0.05 to 0.12 m)
RING = {"major": 0.07, "minor": 0.005, "bottom": 0.094}  # m


@dataclass
class ConvexPieces:
    """Convex pieces known by construction (stands in for a ConvexDecomposition)."""

    pieces: list


def ring_mesh(major=RING["major"], minor=RING["minor"], bottom=RING["bottom"]):
    """A ring in the palm's x-z plane whose lowest tube section (centre at z = bottom, m) runs
    through the closed hand's finger tunnel (trimesh, watertight)."""
    import trimesh

    ring = trimesh.creation.torus(major, minor, major_sections=64, minor_sections=16)
    ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    ring.apply_translation([0, 0, bottom + major])
    return ring


def ring_pieces(major=RING["major"], minor=RING["minor"], bottom=RING["bottom"], n=32, m=12) -> ConvexPieces:
    """The ring's convex pieces: n tube segments, each the hull of two m-gon cross-sections
    circumscribing the tube (so the pieces contain the ring)."""
    out = []
    s = 1.0 / np.cos(np.pi / m)
    for k in range(n):
        pts = []
        for a in (2 * np.pi * k / n, 2 * np.pi * (k + 1) / n):
            for b in np.linspace(0, 2 * np.pi, m, endpoint=False):
                r = major / np.cos(np.pi / n) + minor * s * np.cos(b)
                pts.append([r * np.cos(a), minor * s * np.sin(b), bottom + major + r * np.sin(a)])
        out.append(np.array(pts))
    return ConvexPieces(out)


def block_on_palm(size: float = 0.04, gap: float = 1e-4):
    """(mesh, pieces): a cube of side ``size`` (m) resting ``gap`` above the flat palm."""
    import trimesh

    mesh = trimesh.creation.box([size, size, size])
    mesh.apply_translation([0, 0, PALM_TOP + size / 2 + gap])
    return mesh, ConvexPieces([mesh.vertices])


def ball_beside_palm(radius: float = 0.03):
    """(mesh, pieces): a ball of ``radius`` (m) 1.5 cm beside the palm's rim (radius 4.5 cm)."""
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    mesh.apply_translation([0, 0.045 + 0.015 + radius, 0.04])
    return mesh, ConvexPieces([mesh.vertices])


def block_on_thumb(gap: float = 1e-4):
    """(mesh, pieces): a 4 x 5 x 3 cm box (x, y, z) resting ``gap`` (m) above the flat hand's
    F3 proximal link, centred 3.3 cm out from the joint (at y = 0.05 m)."""
    import trimesh

    mesh = trimesh.creation.box([0.04, 0.05, 0.03])
    mesh.apply_translation([0, 0.083, F3_PROXIMAL_TOP + 0.015 + gap])
    return mesh, ConvexPieces([mesh.vertices])
