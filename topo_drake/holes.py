"""The holes of the built-in objects as closed threading curves: a geometric oracle for loops.

For every hole of every built-in object with holes (``topo_drake.objects``), ``hole_curves``
gives a closed curve threaded through it: a planar rectangle whose first side runs through
the middle of the opening and whose other three sides close far outside the object, so
that it crosses no other hole. A closed loop (a polygon (s, 3) in the object's frame, metres)
*threads* a hole when its linking number with the hole's curve is +-1. ``linking_numbers``
computes that number twice, by the Gauss linking integral
(``topo_drake.invariants.gauss_linking``) and by an independent signed count of the loop's
crossings of the rectangle's flat spanning disk, and raises when they disagree.

Each rectangle is (4, 3) points p0, p1, p2, p3 (not repeated at the end), p0 -> p1 through
the opening. Positions come from the objects' own dimensions (``objects.shapes.CUP`` etc.) and, for
the two YCB scans, from the centroids of the openings in planar sections of the scan
meshes (the mug's handle at y = 0, the scissors' finger rings at z = 0.0968 m).
"""

from __future__ import annotations

import numpy as np

from topo_drake import objects
from topo_drake.errors import GeometryError, InputError, ParameterError
from topo_drake.invariants import gauss_linking
from topo_drake.objects import shapes

#: How far (m, at scale 1) the rectangles reach beyond the objects.
_FAR = 0.35

#: The thinnest solid part (m) of each object around its holes (for the genus-0 controls,
#: the smallest extent): the cup's handle arms (at scale 1), the chair's 1 cm ladder bars,
#: the scanned mug's handle (8.5 mm across in its section z = 0.0415 m) and the scanned
#: scissors' finger rings (5.4 mm wide in the section z = 0.0968 m).
SMALLEST_BAR = {
    "torus": 0.03,
    "double_torus": 0.03,
    "cup": 0.018,
    "chair": 0.01,
    "scissors": 0.018,
    "toy": 0.034,
    "sphere": 0.12,
    "box": 0.08,
    "ycb_mug": 0.0085,
    "ycb_scissors": 0.0054,
}


def _rectangle(start, end, lift) -> np.ndarray:
    """(4, 3) rectangle start -> end -> end + lift -> start + lift (metres)."""
    s, e, u = (np.asarray(v, dtype=np.float64) for v in (start, end, lift))
    return np.stack([s, e, e + u, s + u])


def _ring_axis(cx: float, cy: float, z: float, outward: float) -> np.ndarray:
    """Through a ring in a plane z = const centred at (cx, cy), closing towards x = outward."""
    return _rectangle([cx, cy, z - 0.15], [cx, cy, z + 0.15], [outward, 0.0, 0.0])


def _torus() -> list[np.ndarray]:
    return [_ring_axis(0.0, 0.0, 0.0, _FAR)]


def _double_torus() -> list[np.ndarray]:
    R, r = shapes.DOUBLE_TORUS["major"], shapes.DOUBLE_TORUS["minor"]
    dx = R - 0.5 * r
    return [_ring_axis(-dx, 0.0, 0.0, -_FAR), _ring_axis(dx, 0.0, 0.0, _FAR)]


def _cup(scale: float = 1.0) -> list[np.ndarray]:
    c = shapes.CUP
    x = c["radius"] + 0.5 * c["handle_free_depth"]  # the opening's middle, in the plane y = 0
    z = 0.5 * c["height"] + shapes.CUP_HANDLE_LIFT
    return [scale * _rectangle([x, -0.2, z], [x, 0.2, z], [0.0, 0.0, 0.3])]


def _chair() -> list[np.ndarray]:
    c = shapes.CHAIR
    zs, sill, win, bh = c["seat_height"], c["sill"], c["window"], c["bar_height"]
    top = 0.7  # above the chair (0.43 m high)
    out = []
    for side in (-1.0, 1.0):  # each window from the seat's middle out through the ladder
        for k in range(3):
            z = zs + sill + k * (win + bh) + 0.5 * win
            out.append(_rectangle([0.0, 0.0, z], [side * _FAR, 0.0, z], [0.0, 0.0, top - z]))
    z1 = zs + c["back_height"] - c["slot_top"]
    z = z1 - 0.5 * c["slot_height"]
    out.append(_rectangle([0.0, 0.0, z], [0.0, -_FAR, z], [0.0, 0.0, top - z]))  # the back's slot
    return out


def _scissors() -> list[np.ndarray]:
    R, r = shapes.SCISSORS["ring_major"], shapes.SCISSORS["ring_minor"]
    dx = R - 0.5 * r
    return [_ring_axis(-dx, -R, 0.0, -_FAR), _ring_axis(dx, -R, 0.0, _FAR)]


def _toy() -> list[np.ndarray]:
    return [_ring_axis(0.0, 0.0, 0.0, _FAR)]


def _ycb_mug() -> list[np.ndarray]:
    x, z = 0.0478, 0.0415  # the handle's opening in the section y = 0
    return [_rectangle([x, -0.2, z], [x, 0.2, z], [0.0, 0.0, 0.3])]


def _ycb_scissors() -> list[np.ndarray]:
    z = 0.0968  # mid-thickness of the scan
    return [_ring_axis(-0.0645, -0.0197, z, -_FAR), _ring_axis(-0.0604, 0.0285, z, -_FAR)]


_CURVES = {
    "torus": _torus,
    "double_torus": _double_torus,
    "cup": _cup,
    "chair": _chair,
    "scissors": _scissors,
    "toy": _toy,
    "sphere": list,
    "box": list,
    "ycb_mug": _ycb_mug,
    "ycb_scissors": _ycb_scissors,
}


def hole_curves(name: str, **params) -> list[np.ndarray]:
    """One closed threading rectangle (4, 3) (metres, the object's frame) per hole of the
    built-in object ``name`` (``params`` as for ``objects.get_mesh``: the cup's ``scale``)."""
    spec = objects.OBJECTS.get(name)
    if spec is None:
        raise InputError(f"unknown object '{name}' (valid: {', '.join(objects.OBJECTS)})")
    unknown = sorted(set(params) - set(spec.params))
    if unknown:
        raise ParameterError(f"object '{name}' has no parameter {', '.join(unknown)}")
    if "scale" in params:
        params = {"scale": objects.check_scale(params["scale"])}
    return _CURVES[name](**params)


def crossing_number(loop, rectangle) -> int:
    """Signed number of times the closed polygon ``loop`` (s, 3) passes through the flat
    rectangle ``rectangle`` (4, 3): +1 per crossing along the rectangle's normal
    (p1 - p0) x (p3 - p0), -1 against it. Raises GeometryError when the loop meets the
    rectangle's boundary or touches its plane inside it (the count is then undefined)."""
    X = np.asarray(loop, dtype=np.float64)
    p0, p1, _, p3 = np.asarray(rectangle, dtype=np.float64)
    e1, e2 = p1 - p0, p3 - p0
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n)
    eps = 1e-9
    tol = eps * float(np.linalg.norm(e1) + np.linalg.norm(e2))

    def coords(x):  # (u, v) in the rectangle's frame: inside for 0 < u, v < 1
        return (x - p0) @ e1 / (e1 @ e1), (x - p0) @ e2 / (e2 @ e2)

    a, b = X, np.roll(X, -1, axis=0)
    da, db = (a - p0) @ n, (b - p0) @ n
    u, v = coords(X)
    if np.any((np.abs(da) <= tol) & (u > -eps) & (u < 1 + eps) & (v > -eps) & (v < 1 + eps)):
        raise GeometryError("a loop vertex lies on the threading rectangle")
    cross = np.sign(da) != np.sign(db)
    t = da[cross] / (da[cross] - db[cross])
    u, v = coords(a[cross] + t[:, None] * (b[cross] - a[cross]))
    inside = (u > eps) & (u < 1 - eps) & (v > eps) & (v < 1 - eps)
    near = (u > -eps) & (u < 1 + eps) & (v > -eps) & (v < 1 + eps)
    if np.any(near & ~inside):
        raise GeometryError("the loop meets the threading rectangle's boundary")
    return int(np.sum(np.sign(db[cross] - da[cross])[inside]))


def linking_numbers(loop, curves) -> list[int]:
    """Linking number of the closed polygon ``loop`` (s, 3) with each threading curve, from
    the Gauss linking integral, checked against ``crossing_number`` (GeometryError if they
    disagree or the integral is not within 0.1 of an integer)."""
    out = []
    for c in curves:
        g = gauss_linking(c, loop, closed_a=True, closed_b=True)
        k = int(round(g))
        if abs(g - k) > 0.1 or k != crossing_number(loop, c):
            raise GeometryError(
                f"Gauss linking {g:.3f} and the crossing count {crossing_number(loop, c)} disagree"
            )
        out.append(k)
    return out


def threaded_holes(loop, curves) -> list[int]:
    """Indices of the holes (``curves``) that the closed polygon ``loop`` (s, 3) threads
    (linking number +-1)."""
    return [i for i, k in enumerate(linking_numbers(loop, curves)) if abs(k) == 1]
