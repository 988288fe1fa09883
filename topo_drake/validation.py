"""Validation of a cloud for the topology stage: finite float64 (N, 3) points in metres,
N >= 10, no duplicates, a non-degenerate spread and a size that is not in the wrong unit."""

from __future__ import annotations

import numpy as np

from topo_drake.errors import PointCloudError

MIN_POINTS = 10
MAX_NONFINITE_FRACTION = 0.01
MAX_DIAGONAL = 5.0  # m; a larger bounding box is almost surely in centimetres or millimetres
MAX_COORDINATE = 1e6  # m; larger coordinates are corrupt data, not units
MM_DIAGONAL = 60.0  # m; above this a hand-sized object is in millimetres rather than centimetres
FLATNESS_TOLERANCE = 1e-3  # relative singular value below which the cloud is degenerate
DUPLICATE_TOLERANCE = 1e-9  # m; points closer than this (on a grid) are merged


def drop_nonfinite(points: np.ndarray, name: str | None = None) -> tuple[np.ndarray, list[str]]:
    """Drop rows with NaN or inf when under 1 % of the cloud (depth sensors mark missing
    returns so); else raise PointCloudError (naming ``name``, the input, when given)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    finite = np.all(np.isfinite(points), axis=1)
    bad = int((~finite).sum())
    if bad == 0:
        return points, []
    if len(points) == 0 or bad / len(points) >= MAX_NONFINITE_FRACTION:
        where = f" of {name}" if name else ""
        raise PointCloudError(
            f"{bad} of {len(points)} points{where} have NaN or infinite coordinates "
            f"({100 * bad / max(len(points), 1):.1f} %, at most 1 % can be dropped)"
        )
    where = f" of {name}" if name else ""
    return points[finite], [f"dropped {bad} points{where} with NaN or infinite coordinates"]


def validate_points(points: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Check a cloud is usable by the topology stage.

    Args:
        points: (N, 3) array-like, metres.

    Returns:
        (points (M, 3) float64 with NaN rows dropped and duplicates merged, notes).

    Raises:
        PointCloudError: empty, too many non-finite values, fewer than 10 points, (nearly)
            coplanar or collinear, or a bounding box that looks like millimetres.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.size == 0:
        raise PointCloudError("the point cloud is empty")
    if points.ndim != 2 or points.shape[1] != 3:
        raise PointCloudError(f"points must have shape (N, 3), got {points.shape}")
    points, notes = drop_nonfinite(points)
    keys = np.round(points / DUPLICATE_TOLERANCE).astype(np.int64) if len(points) else points
    _, first = np.unique(keys, axis=0, return_index=True)
    if len(first) < len(points):
        notes.append(f"merged {len(points) - len(first)} duplicate points")
        points = points[np.sort(first)]
    if len(points) < MIN_POINTS:
        raise PointCloudError(f"only {len(points)} distinct points; at least {MIN_POINTS} are needed")
    biggest = float(np.abs(points).max())
    if biggest > MAX_COORDINATE:
        raise PointCloudError(f"the coordinates reach {biggest:.3g} m, beyond any object (a corrupt file?)")
    with np.errstate(all="ignore"):
        diagonal = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    if not diagonal <= MAX_DIAGONAL:
        unit, factor = ("millimetres", "0.001") if not diagonal <= MM_DIAGONAL else ("centimetres", "0.01")
        raise PointCloudError(
            f"the bounding box diagonal is {diagonal:.3g} m, which looks like {unit}; try --scale {factor}"
        )
    sv = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    if sv[0] <= 0 or sv[1] <= FLATNESS_TOLERANCE * sv[0]:
        raise PointCloudError("the points are (nearly) collinear: no solid to find loops in")
    if sv[2] <= FLATNESS_TOLERANCE * sv[0]:
        raise PointCloudError("the points are (nearly) coplanar: no solid to find loops in")
    return points, notes
