"""The paper's straight-line obstruction test of a start pose (Sec. IV), and the bar a
parallel gripper straddles.

The start is rejected (``--approach straight``) when the line from the hand position to M_i
meets the filtered Delaunay mesh beyond the bar the loop runs around
(``straight_line_obstruction``), or, for a hand whose fingers straddle the bar, when a
finger's own line meets it (``approach_obstructions``: which lines, and where). The bar's
thickness and the hole beside it (``bar_section``) centre such a hand on the bar and fit its
pre-shape (``fitted_target``). The paper's text says "farther than 30 cm from M_i"
(``OBSTRUCTION_DISTANCE``), which with the hand 50 cm away cannot produce the rejections the
paper reports on its cups; that reading stays available as ``min_distance``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topo_drake.errors import GeometryError

OBSTRUCTION_DISTANCE = 0.3  # m (paper Sec. IV, literal wording; see straight_line_obstruction)
OWN_SURFACE = 0.01  # m, hits this close to M_i are the surface the loop runs on
OWN_GAP = 0.005  # m, shorter free stretches inside the bar are cracks of the noisy surface


def straight_line_obstruction(mesh, start_point, M, min_distance: float | None = None):
    """The paper's obstruction test of the line from the hand position to M_i.

    The line is blocked when it meets the object away from the segment itself. Which hits are
    "the segment itself" (``min_distance``):

    * ``None`` (default): the bar the loop runs around. A ray from M_i along -V_i1 starts on
      that bar's surface, usually heading into it; the hits up to its first exit from the
      solid (``mesh`` triangles facing outwards, as ``boundary_surface`` orients them) belong
      to the bar, every later hit is another part of the object. This is what reproduces the
      paper's own counts: on its 10-17 cm cups "between 6 and 8 initial poses are rejected
      because of obstruction by the cup's body" (Sec. IV, Fig. 7), which a 30 cm rule can
      never do with the hand 50 cm away.
    * a number (m): the paper's literal wording, hits farther than this from M_i
      (``OBSTRUCTION_DISTANCE`` = 30 cm).

    Args:
        mesh: trimesh.Trimesh, the filtered Delaunay boundary surface (or the object mesh).
        start_point: (3,) hand position (m). M: (3,) segment midpoint (m).
        min_distance: None, or the distance (m) from M_i within which hits are ignored.

    Returns:
        None when the approach is free, else the distance (m) from M_i of the farthest hit.
    """
    start_point, M = np.asarray(start_point, float), np.asarray(M, float)
    direction = start_point - M
    length = float(np.linalg.norm(direction))
    if length <= 0:
        raise GeometryError("the hand position coincides with the segment midpoint")
    direction /= length
    hits, _, faces = mesh.ray.intersects_location(M[None], direction[None], multiple_hits=True)
    hits, faces = np.asarray(hits, float).reshape(-1, 3), np.asarray(faces, int).reshape(-1)
    dist = (hits - M) @ direction
    inside = dist <= length
    dist, faces = dist[inside], faces[inside]
    order = np.argsort(dist)
    dist, faces = dist[order], faces[order]
    if min_distance is not None:
        blocked = dist[dist > min_distance]
    else:
        blocked = _beyond_own_bar(dist, mesh.face_normals[faces] @ direction > 0)
    return float(blocked.max()) if len(blocked) else None


#: The name of the paper's line (from the hand position to M_i) in an ``Obstruction``.
PALM_LINE = "palm"
#: The names of a straddling finger's line by the side of the bar it passes: towards the
#: loop's centre (+V_i1, through the hole) or away from it (-V_i1, outside the loop).
FINGER_LINES = ("finger in the hole", "finger outside the loop")


@dataclass(frozen=True)
class Obstruction:
    """A straight line of the approach that meets the object.

    line: ``PALM_LINE`` (the paper's line from M_i to the hand position) or one of
    ``FINGER_LINES``. distance: the farthest hit (m) from the line's end at the grasp target
    (M_i for the palm's line, the finger's place beside the bar for a finger's)."""

    line: str
    distance: float

    def reason(self) -> str:
        """One phrase for a rejection reason, naming the line and where it is blocked."""
        if self.line == PALM_LINE:
            return f"the palm's straight line to M_i blocked {self.distance:.3f} m from M_i"
        return f"the straight line of the {self.line} blocked {self.distance:.3f} m from its place beside the bar"


def blocked_reason(obstructions) -> str:
    """The rejection reason of a start whose ``obstructions`` (Obstruction, non-empty) block it:
    each blocked line's phrase, joined by '; '."""
    return "; ".join(o.reason() for o in obstructions)


def approach_obstructions(mesh, start_point, target, hand, min_distance: float | None = None):
    """The straight-line test of ``hand``'s approach to ``target`` from ``start_point`` (3,) m.

    The paper's line from the hand position to M_i (``straight_line_obstruction``) and, for a
    hand whose fingers straddle the bar (``Hand.straddle_offsets``: a parallel gripper), the
    line each finger travels: from its place beside the bar, M_i plus its offset along V_i1
    at the target's pre-shape (``start.start_u``), parallel to the hand's line back to the
    start. A finger passes beside the bar, not through it, so every hit on its line is an
    obstruction (one finger inside the body the loop runs round, behind a wall, cannot get
    there along the approach axis).

    Returns:
        tuple of ``Obstruction``, one per blocked line (the palm's first, then the fingers' in
        ``straddle_offsets`` order); empty when every line is free.
    """
    from topo_drake.planning.start import start_u

    start_point, M = np.asarray(start_point, float), np.asarray(target.M, float)
    found = [(PALM_LINE, straight_line_obstruction(mesh, start_point, M, min_distance))]
    for offset in hand.straddle_offsets(start_u(hand, target)):
        shift = offset * np.asarray(target.V1, float)
        line = FINGER_LINES[0 if offset > 0 else 1]
        found.append((line, _line_hit(mesh, M + shift, start_point + shift)))
    return tuple(Obstruction(line, d) for line, d in found if d is not None)


def approach_obstruction(mesh, start_point, target, hand, min_distance: float | None = None):
    """``approach_obstructions`` as one number: None when every line is free, else the largest
    distance (m) of a hit from the start of its line."""
    found = approach_obstructions(mesh, start_point, target, hand, min_distance)
    return max(o.distance for o in found) if found else None


def _line_hit(mesh, a, b):
    """The farthest distance (m) from ``a`` (3,) of a hit of the segment a-b with ``mesh``, or None."""
    length = float(np.linalg.norm(b - a))
    dist, _ = _first_hits(mesh, a, (b - a) / length)
    dist = dist[(dist >= 0.0) & (dist <= length)]
    return float(dist.max()) if len(dist) else None


def _beyond_own_bar(dist: np.ndarray, exits: np.ndarray) -> np.ndarray:
    """The hits (sorted distances (k,) m along the ray from M_i, ``exits`` (k,) bool: leaving
    the solid) that lie beyond the loop's own bar.

    The bar ends at the first of: an exit followed by at least ``OWN_GAP`` of free line (the
    ray leaves the solid), or an entry farther than ``OWN_SURFACE`` from M_i that does not
    close a crack (the ray was outside already: it only grazed the bar at M_i, where the
    noisy surface may report the entry without the exit).
    """
    gaps = np.diff(dist)
    leaving = exits & (np.append(gaps, np.inf) >= OWN_GAP)
    crack_end = ~exits & np.insert(exits[:-1] & (gaps < OWN_GAP), 0, False)
    entering = ~exits & (dist > OWN_SURFACE) & ~crack_end
    ends = np.flatnonzero(leaving | entering)
    if not len(ends):
        return dist[:0]
    k = ends[0]
    return dist[k + 1 :] if leaving[k] else dist[k:]


#: The farthest (m) a bar's thickness or its hole's width is looked for across the bar.
MAX_BAR_THICKNESS = 0.04
MAX_HOLE_WIDTH = 0.1


def _first_hits(mesh, origin, d):
    """Hits of the ray origin + s d (s > 0) with ``mesh``: (distances (k,) sorted, exits (k,)
    bool: leaving the solid, as ``boundary_surface`` orients the triangles)."""
    hits, _, faces = mesh.ray.intersects_location(origin[None], d[None], multiple_hits=True)
    hits, faces = np.asarray(hits, float).reshape(-1, 3), np.asarray(faces, int).reshape(-1)
    dist = (hits - origin) @ d
    exits = mesh.face_normals[faces] @ d > 0
    order = np.argsort(dist)
    return dist[order], exits[order]


def bar_section(target, mesh, max_thickness: float = MAX_BAR_THICKNESS, max_hole: float = MAX_HOLE_WIDTH):
    """The bar the loop runs round and the hole beside it, across the bar at M_i along V_i1.

    The shortest loop runs on the hole's surface, so M_i lies on the bar's inner face (the side
    towards the loop's centre, +V_i1). From a point ``OWN_GAP`` inside the hole, a ray along
    -V_i1 crosses the bar: its first exit from the solid (``mesh`` triangles facing outwards)
    beyond M_i is the bar's far face; a ray along +V_i1 crosses the hole: its first entry is
    the hole's far side (a hole narrower than ``OWN_GAP``, where the ray starts inside the
    solid, measures 0).

    Returns:
        (thickness, hole width) in metres, each None when not found within ``max_thickness``
        resp. ``max_hole``.
    """
    M, V1 = np.asarray(target.M, float), np.asarray(target.V1, float)
    origin = M + OWN_GAP * V1
    dist, exits = _first_hits(mesh, origin, -V1)
    thick = dist[exits & (dist - OWN_GAP > 0.0005) & (dist - OWN_GAP <= max_thickness)] - OWN_GAP
    dist, exits = _first_hits(mesh, origin, V1)
    ahead = dist > 0.0
    hole = None
    if ahead.any():
        first = int(np.flatnonzero(ahead)[0])
        width = 0.0 if exits[first] else float(dist[first]) + OWN_GAP
        hole = width if width <= max_hole else None
    return (float(thick.min()) if len(thick) else None), hole


def bar_centred(target, mesh, max_thickness: float = MAX_BAR_THICKNESS):
    """The segment frame ``target`` with M_i moved to the middle of the bar the loop runs round
    (``bar_section``'s thickness: half of it along -V_i1). A hand whose fingers straddle the bar
    (``Hand.centre_on_bar``) is then centred on it. No bar within ``max_thickness`` (m):
    ``target`` unchanged."""
    thickness, _ = bar_section(target, mesh, max_thickness)
    return _centred(target, thickness)


def _centred(target, thickness):
    """``target`` with M_i moved half the bar's ``thickness`` (m) along -V_i1; unchanged for None."""
    from dataclasses import replace

    if thickness is None:
        return target
    return replace(target, M=np.asarray(target.M, float) - 0.5 * thickness * np.asarray(target.V1, float))


def fitted_target(target, mesh, hand):
    """The grasp target ``target`` as ``hand`` takes it: M_i centred on the bar for a hand with
    ``centre_on_bar`` (``bar_centred``) and its ``pre_shape`` fitted to the bar's thickness and
    the hole's width (``bar_section``; ``Hand.pre_shape``), measured on ``mesh`` before
    centring. A hand with neither keeps ``target`` as it is."""
    from dataclasses import replace

    if not (hand.centre_on_bar or hand.fitted_pre_shape):
        return target
    thickness, hole = bar_section(target, mesh)
    out = _centred(target, thickness) if hand.centre_on_bar else target
    if hand.fitted_pre_shape:
        out = replace(out, pre_shape=hand.pre_shape(thickness, hole))
    return out
