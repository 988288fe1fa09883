"""Checks and conversions shared by the winding and linking modules.

Points are float64 arrays whose last axis holds the coordinates: 2-D (..., n, 2), 3-D (n, 3).
Bad shapes or non-finite values raise :class:`topo_drake.errors.ParameterError`.
"""

from __future__ import annotations

import math

import numpy as np

from topo_drake.errors import ParameterError

#: Relative distance (to the curve extent) below which geometry counts as degenerate.
DEGENERATE_RTOL = 1e-9
TWO_PI = 2.0 * np.pi
TWO_PI_0D = np.array(TWO_PI)  # as a 0-d array: cheaper in ufuncs than a Python float
GROUP = 8  # angles multiplied together (as complex numbers) per arctangent
GROUP_TAN = np.tan(np.pi / (2 * GROUP))  # |angle| < pi/16 each keeps a group in (-pi/2, pi/2)
FAST_BOUND = 1e150  # |coordinates| below which no product in the fast paths can overflow


def as_points(x, name: str, dim: int, min_points: int = 2, batched: bool = True) -> np.ndarray:
    """Return ``x`` as float64 (..., n, dim) (or exactly (n, dim) if not batched), validated."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a numeric array of shape (..., n, {dim})") from None
    if arr.ndim < 2 or arr.shape[-1] != dim or (not batched and arr.ndim != 2):
        want = f"(..., n, {dim})" if batched else f"(n, {dim})"
        raise ParameterError(f"{name} must have shape {want}, got {arr.shape}")
    if arr.shape[-2] < min_points:
        raise ParameterError(f"{name} must hold at least {min_points} points, got {arr.shape[-2]}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} contains non-finite values")
    return arr


def as_vector(x, name: str, dim: int) -> np.ndarray:
    """Return ``x`` as float64 (..., dim), validated."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a numeric vector of length {dim}") from None
    if arr.shape[-1:] != (dim,):
        raise ParameterError(f"{name} must have shape (..., {dim}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} contains non-finite values")
    return arr


def close_curve(points: np.ndarray, closed: bool) -> np.ndarray:
    """Append the first point along axis -2 if ``closed``."""
    if not closed:
        return points
    return np.concatenate([points, points[..., :1, :]], axis=-2)


def as_float(x):
    """``x`` as a float64 ndarray (no copy if it is one), or None if it does not convert."""
    if type(x) is np.ndarray and x.dtype == np.float64:
        return x
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        return None


def finite_small(*arrays: np.ndarray) -> bool:
    """All entries of the arrays (not all empty) finite and below FAST_BOUND in magnitude,
    tested in plain floats so that bad input raises no numpy warning (the general path
    reports it)."""
    v = arrays[0].ravel().tolist()
    for a in arrays[1:]:
        v += a.ravel().tolist()
    return -FAST_BOUND < min(v) and max(v) < FAST_BOUND and math.isfinite(sum(v))
