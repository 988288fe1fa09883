"""Hand hypotheses in the cell: the table slab the hand pipeline avoids, the object's mesh, the pre-grasp pose and approach
pre-shape of a hypothesis, and the check of its straight final approach against what the
camera saw."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from topo_drake.errors import InputError, ParameterError

#: The last metres of the straight final approach are not checked against the seen object:
#: the hypothesis' palm pose is the auto-grasp's, in contact.
FREE_END = 0.01


def table_slab(points, plane, margin: float = 0.15, thickness: float = 0.03, raise_by: float = 0.0):
    """Box vertices (8,3) of the table under the points: their x-y extent plus ``margin``,
    from ``raise_by`` above the fitted table plane down by ``thickness`` (m). Raised by the
    arm's minimum distance to the table (plus the controller's penetration tolerance), the
    slab keeps every hand hypothesis as far from the table as the arm's IK requires."""
    lo, hi = points.min(axis=0) - margin, points.max(axis=0) + margin
    centre = points.mean(axis=0)
    top = -(plane[0] * centre[0] + plane[1] * centre[1] + plane[3]) / plane[2] + raise_by
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (top - thickness, top)]
    )


def physics_pieces(mesh, vhacd: dict, hulls: int) -> list:
    """The object's convex pieces (list of (n_i,3) arrays) in the cell's physics: V-HACD of
    ``mesh`` with the hand scenario's parameters ``vhacd`` (``to_kwargs``) but ``hulls``
    hulls (``CellPhysics.object_hulls``)."""
    from topo_drake.collision import convex_decomposition

    return convex_decomposition(mesh, {**vhacd, "maxConvexHulls": hulls}).pieces


def slab_mesh(vertices):
    import trimesh

    return trimesh.Trimesh(vertices, trimesh.convex.convex_hull(vertices).faces)


def load_object_mesh(source: str, scale: float = 1.0):
    """(name, trimesh) of a built-in object or a mesh file, scaled about its origin.

    InputError for an unknown name, a missing file or a file that holds no surface."""
    from pathlib import Path

    import trimesh

    from topo_drake import objects  # loads trimesh

    if not (np.isfinite(scale) and scale > 0):
        raise ParameterError(f"--scale must be a positive finite factor, got {scale}")
    path = Path(source)
    if str(source) in objects.OBJECTS and not path.exists():
        mesh, name = objects.get_mesh(str(source)), str(source)
    elif path.is_file():
        try:
            mesh = trimesh.load(path, force="mesh")
        except Exception as exc:  # every reader's own failure becomes one line
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise InputError(f"cannot read {source}: {first}") from None
        if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
            raise InputError(f"{source} holds no surface (pick needs a mesh: the object is simulated)")
        name = path.stem
    else:
        raise InputError(
            f"'{source}' is neither a mesh file nor a built-in object "
            f"(built-in: {', '.join(objects.object_names())})"
        )
    if scale != 1.0:
        mesh.apply_scale(scale)
    return name, mesh


def pregrasp_pose(X_grasp: RigidTransform, hand, standoff: float) -> RigidTransform:
    """The grasp palm pose moved back ``standoff`` (m) along the palm's approach axis."""
    axis = X_grasp.rotation().matrix() @ hand.approach_axis_P
    return RigidTransform(X_grasp.rotation(), X_grasp.translation() - standoff * axis)


def open_preshape(hand, u_grasp, pre_shape=None) -> np.ndarray:
    """The approach pre-shape (nu,): each closing coordinate opened to the hypothesis's own
    fitted pre-shape ``pre_shape`` (nu,) when it has one (``Hand.pre_shape``, recorded in its
    target), else to ``Hand.approach_open`` (default fully open, ``Hand.open_limit``; Barrett:
    the fingers straight along the approach axis, so that the bar the loop runs around can
    pass between them on a straight approach), or left where the grasp has it when that is
    more open; the others (Barrett: spread) as in the hypothesis."""
    u = np.asarray(u_grasp, float).copy()
    wide = hand.approach_open if pre_shape is None else np.asarray(pre_shape, float)
    for k, sign in zip(hand.closing_u, hand.closing_signs):
        if wide is None:
            u[k] = hand.open_limit(k)
        else:  # the more open of the two: smaller for a +1 closing sign, larger for -1
            u[k] = sign * min(sign * u[k], sign * float(wide[k]))
    return u


def same_grasp(X_a: RigidTransform, X_b: RigidTransform, distance: float, angle: float) -> bool:
    """Whether two palm poses are the same grasp: origins within ``distance`` (m) and
    rotations within ``angle`` (rad, the angle of the relative rotation)."""
    X_a, X_b = RigidTransform(X_a), RigidTransform(X_b)
    d = float(np.linalg.norm(X_a.translation() - X_b.translation()))
    R = X_a.rotation().inverse().multiply(X_b.rotation()).matrix()
    turn = float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))
    return d <= distance and turn <= angle


def approach_blocked(model, waypoints, u, clearance: float, resolution: float, free_end: float):
    """The fraction of the straight approach (joint waypoints (k,7), hand at u) where the
    robot first comes closer than ``clearance`` to the table or the perceived object, or None.
    The last ``free_end`` fraction is not checked (the grasp ends in contact)."""
    W = np.asarray(waypoints, float)
    n = len(W) - 1
    for i in range(n):
        a, b = W[i], W[i + 1]
        m = max(1, int(np.ceil(np.abs(b - a).max() / resolution)))
        for t in np.arange(0, m) / m:
            f = (i + t) / n
            if f > 1.0 - free_end:
                return None
            if model.min_distance(a + (b - a) * t, u, cap=clearance) < clearance:
                return float(f)
    return None
