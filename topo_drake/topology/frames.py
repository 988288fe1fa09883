"""Per-segment frames of a loop (paper Sec. III-C) and the hand-size filter.

A loop's segment i runs X_i -> X_{i+1 mod s}; its frame is the midpoint M_i, the unit
tangent T_i (the normal of the plane Pi_i through M_i), V_i1 towards the loop's centre and
V_i2 = T_i x V_i1. The hand-size filter marks loops whose inner diameter is too small for
the hand's fingers as not graspable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topo_drake.errors import GeometryError, ParameterError
from topo_drake.topology.basis import Loop


@dataclass
class SegmentFrames:
    """Per-segment frames of a loop (paper Sec. III-C); segment i runs X_i -> X_{i+1 mod s}.

    M (s,3) midpoints (X_i + X_{i+1}) / 2; T (s,3) unit tangents; V1 (s,3) unit, orthogonal
    to T_i, towards the loop centre; V2 = T x V1; centre (3,) L = mean of the vertices.
    The plane Pi_i passes through M_i with normal T_i. ``fallback`` (s,) marks segments whose
    centre lies on the tangent line (V1 then from the loop's best-fit plane, see
    ``segment_frames``).
    """

    M: np.ndarray
    T: np.ndarray
    V1: np.ndarray
    V2: np.ndarray
    centre: np.ndarray
    fallback: np.ndarray

    def to_dict(self) -> dict:
        return {k: getattr(self, k).tolist() for k in ("M", "T", "V1", "V2", "centre", "fallback")}


def segment_frames(vertices) -> SegmentFrames:
    """Frames (M_i, T_i, V_i1, V_i2) of every segment of a closed polygon ``vertices`` (s,3).

    V_i1 is the component of (L - M_i) orthogonal to T_i, normalised. Degenerate case (the
    centre L on the tangent line, |component| < 1e-9 x loop size): V_i1 = n x T_i normalised,
    with n the normal of the loop's best-fit plane (least singular vector), oriented like the
    nearest non-degenerate neighbour segment's V1 when one exists; if n is parallel to T_i
    too, the coordinate axis least aligned with T_i is made orthogonal to T_i.
    Raises GeometryError for fewer than 3 vertices or a zero-length segment.
    """
    X = np.asarray(vertices, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != 3 or len(X) < 3:
        raise GeometryError(f"a loop needs at least 3 vertices of shape (s, 3), got {X.shape}")
    Xn = np.roll(X, -1, axis=0)
    seg = Xn - X
    seg_len = np.linalg.norm(seg, axis=1)
    size = float(np.ptp(X, axis=0).max())
    if np.any(seg_len <= 1e-12 * max(size, 1e-300)):
        raise GeometryError("a loop has a zero-length segment (repeated vertex)")
    T = seg / seg_len[:, None]
    M = 0.5 * (X + Xn)
    centre = X.mean(axis=0)
    w = centre - M
    perp = w - np.einsum("ij,ij->i", w, T)[:, None] * T
    pn = np.linalg.norm(perp, axis=1)
    bad = pn <= 1e-9 * max(size, 1e-300)
    V1 = np.zeros_like(T)
    V1[~bad] = perp[~bad] / pn[~bad, None]
    if bad.any():
        _, _, vt = np.linalg.svd(X - centre)
        n = vt[-1]
        for i in np.flatnonzero(bad):
            c = np.cross(n, T[i])
            if np.linalg.norm(c) < 1e-9:
                axis = np.eye(3)[np.argmin(np.abs(T[i]))]
                c = axis - axis.dot(T[i]) * T[i]
            c = c / np.linalg.norm(c)
            good = np.flatnonzero(~bad)
            if len(good):
                j = good[np.argmin(np.abs(good - i))]
                if c.dot(V1[j]) < 0:
                    c = -c
            V1[i] = c
    V2 = np.cross(T, V1)
    return SegmentFrames(M=M, T=T, V1=V1, V2=V2, centre=centre, fallback=bad)


def min_inner_diameter(vertices) -> float:
    """2 x the distance (m) from the vertex centroid of a closed polygon (s,3) to its nearest
    segment: the diameter of the largest ball around the centre that the loop leaves free."""
    X = np.asarray(vertices, dtype=np.float64)
    Xn = np.roll(X, -1, axis=0)
    c = X.mean(axis=0)
    d = Xn - X
    t = np.clip(np.einsum("ij,ij->i", c - X, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0.0, 1.0)
    q = X + t[:, None] * d
    return float(2.0 * np.min(np.linalg.norm(q - c, axis=1)))


def check_hand_min_diameter(value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(
            f"hand_min_diameter must be a non-negative number in metres, got {value!r}"
        ) from None
    if not np.isfinite(v) or v < 0:
        raise ParameterError(f"hand_min_diameter must be a non-negative number in metres, got {value!r}")
    return v


def graspable_filter(loops: list[Loop], hand_min_diameter: float) -> list[Loop]:
    """Mark loops whose inner diameter is below ``hand_min_diameter`` (m; a hand's
    ``Hand.min_loop_diameter``) as not graspable (with the reason); loops are kept, never dropped."""
    hmin = check_hand_min_diameter(hand_min_diameter)
    for lp in loops:
        lp.min_inner_diameter = min_inner_diameter(lp.vertices)
        if lp.min_inner_diameter < hmin:
            lp.graspable = False
            lp.reason = (
                f"inner diameter {lp.min_inner_diameter * 1000:.0f} mm < hand minimum {hmin * 1000:.0f} mm"
            )
        else:
            lp.graspable = True
            lp.reason = ""
    return loops
