"""Gauss linking integrals of polylines (paper Sec. II-B), with the analytic gradient.

Used to score grasps: the linking of the finger curves with the loop.

Lk = 1/(4 pi) int int <(a(s) - b(t)) / |a(s) - b(t)|^3, a'(s) x b'(t)> ds dt, with
gamma_1 = curve_a, gamma_2 = curve_b. With this sign a right-handed (positive) Hopf link has
Lk = +1: if curve_a is the unit circle in the xy-plane run counter-clockwise about +z and
curve_b passes through the disk bounded by curve_a in the +z direction, Lk = +1; the mirror
image gives -1. The integral is symmetric in (a, b) and changes sign if either curve is
reversed. The (2, 2n) torus link whose components wind once along the torus and n times
around its tube, both in the positive parameter direction, has Lk = -n (its mirror +n).
Each segment pair is evaluated exactly (``topo_drake.invariants.linking_kernel``).

Degenerate input: curves that touch or intersect raise
:class:`topo_drake.errors.GeometryError`; zero-length segments contribute exactly 0; bad
shapes or non-finite values raise :class:`topo_drake.errors.ParameterError`. Small inputs
take a fast path with the same arithmetic (bit-identical values).
"""

from __future__ import annotations

import math

import numpy as np

from topo_drake.errors import ParameterError
from topo_drake.invariants.checks import TWO_PI, as_float, as_points, close_curve, finite_small
from topo_drake.invariants.linking_kernel import (
    BLOCK,
    SMALL_PAIRS,
    block_pairs,
    blocks,
    check_touching,
    linking_rows,
    normalize,
)


def _cross0(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross(a, b, axis=0)`` of (3, R, C) arrays: the same operations and the same memory
    layout of the result (a (3, R, C) view of (R, C, 3) storage, which fixes the summation
    order of later reductions), without np.cross's per-call overhead."""
    out = np.empty(a.shape[1:] + (3,))
    np.multiply(a[1], b[2], out=out[..., 0])
    out[..., 0] -= a[2] * b[1]
    np.multiply(a[2], b[0], out=out[..., 1])
    out[..., 1] -= a[0] * b[2]
    np.multiply(a[0], b[1], out=out[..., 2])
    out[..., 2] -= a[1] * b[0]
    return out.transpose(2, 0, 1)


def _tri_grad(a, b, c, la, lb, lc, N, D):
    """Gradient of atan2(a.(b x c), D) w.r.t. a, b, c; vectors (3, R, C), scalars (R, C).

    D = la lb lc + (a.b) lc + (a.c) lb + (b.c) la (Van Oosterom-Strackee denominator).
    """
    ab = np.add.reduce(a * b, axis=0)  # = a0 b0 + a1 b1 + a2 b2, summed in that order
    ac = np.add.reduce(a * c, axis=0)
    bc = np.add.reduce(b * c, axis=0)
    q = D * D + N * N
    fn = D / q  # d theta / dN
    fd = -N / q  # d theta / dD
    ga = fn * _cross0(b, c) + fd * (a * ((lb * lc + bc) / la) + b * lc + c * lb)
    gb = fn * _cross0(c, a) + fd * (b * ((la * lc + ac) / lb) + a * lc + c * la)
    gc = fn * _cross0(a, b) + fd * (c * ((la * lb + ab) / lc) + a * lb + b * la)
    return ga, gb, gc


def _linking_rows_grad(P, Q):
    """Row sums (na-1,) as :func:`linking_rows` and d(sum_i S_i)/dP, (na, 3)."""
    s = P[1:] - P[:-1]
    t = Q[1:] - Q[:-1]
    rows = np.zeros(len(s))
    grad = np.zeros_like(P)
    with np.errstate(divide="ignore", invalid="ignore"):
        for r0, r1, c0, c1 in blocks(len(s), len(t)):
            R, L, N, D1, D2 = block_pairs(P, Q, s, t, r0, r1, c0, c1)
            check_touching(P, Q, s, t, r0, r1, c0, c1, N)
            rows[r0:r1] += (np.arctan2(N, D1) + np.arctan2(N, D2)).sum(axis=1)
            A, B, C, D = R[:, :-1, :-1], R[:, 1:, :-1], R[:, 1:, 1:], R[:, :-1, 1:]
            LA, LB, LC, LD = L[:-1, :-1], L[1:, :-1], L[1:, 1:], L[:-1, 1:]
            gA1, gB, gC1 = _tri_grad(A, B, C, LA, LB, LC, N, D1)
            gA2, gC2, gD = _tri_grad(A, C, D, LA, LC, LD, N, D2)
            grad[r0:r1] += (gA1 + gA2 + gD).sum(axis=2).T  # P_i moves A and D
            grad[r0 + 1 : r1 + 1] += (gB + gC1 + gC2).sum(axis=2).T  # P_{i+1} moves B, C
    return rows, grad


# ---------------------------------------------------------------- Gauss linking: public API
def _normalized_small(curves, closes, limit: int = SMALL_PAIRS):
    """Fast validation + :func:`normalize` of small polylines, or None (general path).

    ``curves``: float64 arrays (n, 3), each closed (first point appended) if its ``closes``
    entry says so; applies if every curve has >= 2 points and the product of the segment
    counts is at most ``limit``. Non-finite (or huge) values and all points coinciding defer
    to the general path (which raises). Returns
    ([normalized curves], scale), bit-identical to ``normalize(*closed curves)``.
    """
    parts, sizes, pairs = [], [], 1
    for c, closed in zip(curves, closes):
        if c is None or c.ndim != 2 or c.shape[1] != 3 or len(c) < 2:
            return None
        parts.append(c)
        if closed:
            parts.append(c[:1])
        sizes.append(len(c) + bool(closed))
        pairs *= sizes[-1] - 1
    if pairs > limit:
        return None
    allp = np.concatenate(parts)
    if not finite_small(allp):
        return None
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    d = hi - lo
    scale = math.sqrt(d.dot(d))  # as np.linalg.norm
    if not 0.0 < scale < math.inf:
        return None
    allp = (allp - 0.5 * (lo + hi)) / scale
    out, k = [], 0
    for m in sizes:
        out.append(allp[k : k + m])
        k += m
    return out, scale


def gauss_linking(curve_a, curve_b, closed_a: bool = False, closed_b: bool = True) -> float:
    """Gauss linking integral of two polylines, exact per straight segment pair.

    Args:
        curve_a: (na, 3) points of the first curve (metres), na >= 2.
        curve_b: (nb, 3) points of the second curve, nb >= 2.
        closed_a, closed_b: add the closing segment of that curve.

    Returns:
        float: the linking number (an integer up to rounding) if both curves are closed
        and disjoint, else the real-valued amount of linking (paper Sec. II-B). Sign
        convention: module docstring (right-handed Hopf link = +1).

    Raises:
        GeometryError: the curves touch or intersect.
        ParameterError: bad shape or non-finite values.
    """
    fast = _normalized_small((as_float(curve_a), as_float(curve_b)), (closed_a, closed_b))
    if fast is not None:
        (a, b), _ = fast
    else:
        a = close_curve(as_points(curve_a, "curve_a", 3, batched=False), closed_a)
        b = close_curve(as_points(curve_b, "curve_b", 3, batched=False), closed_b)
        (a, b), _ = normalize(a, b)
    return float(-linking_rows(a, b).sum() / TWO_PI)


def gauss_linking_gradient(curve_a, curve_b, closed_a: bool = False, closed_b: bool = True):
    """Gauss linking integral and its analytic gradient w.r.t. the points of ``curve_a``.

    Obtained by differentiating the two Van Oosterom-Strackee triangle solid angles of every
    segment pair in closed form.

    Returns:
        (value float, grad (na, 3)) with grad in 1/metre.
    """
    fast = _normalized_small((as_float(curve_a), as_float(curve_b)), (closed_a, closed_b), limit=BLOCK)
    if fast is not None:
        (a, b), scale = fast
    else:
        a0 = as_points(curve_a, "curve_a", 3, batched=False)
        b = close_curve(as_points(curve_b, "curve_b", 3, batched=False), closed_b)
        a = close_curve(a0, closed_a)
        (a, b), scale = normalize(a, b)
    rows, g = _linking_rows_grad(a, b)
    g = -g / (TWO_PI * scale)
    if closed_a:
        g[0] += g[-1]
        g = g[:-1]
    return float(-rows.sum() / TWO_PI), g


def gauss_linking_many(curves, loop, closed_a: bool = False, closed_b: bool = True) -> np.ndarray:
    """Gauss linking integral of each of k curves with one loop, in one vectorized pass.

    Args:
        curves: (k, n, 3) points of k curves with the same number of points (metres).
        loop: (m, 3) points of the loop.
        closed_a: close each of the curves; closed_b: close the loop.

    Returns:
        (k,) float64, entry c equal to ``gauss_linking(curves[c], loop, closed_a, closed_b)``.
    """
    x = as_float(curves)
    fast = None
    if x is not None and x.ndim == 3 and x.shape[2] == 3 and len(x) and x.shape[1] >= 2:
        x = close_curve(x, closed_a)
        fast = _normalized_small((x.reshape(-1, 3), as_float(loop)), (False, closed_b))
    if fast is not None:
        (flat, b), _ = fast
        k, n = x.shape[:2]
    else:
        x = as_points(curves, "curves", 3)
        if x.ndim != 3:
            raise ParameterError(f"curves must have shape (k, n, 3), got {x.shape}")
        b = close_curve(as_points(loop, "loop", 3, batched=False), closed_b)
        x = close_curve(x, closed_a)
        k, n = x.shape[:2]
        if k == 0:
            return np.zeros(0)
        (flat, b), _ = normalize(x.reshape(-1, 3), b)
    valid = np.ones(k * n - 1, dtype=bool)
    valid[n - 1 :: n] = False  # rows c n + n - 1 bridge curve c to curve c + 1
    rows = linking_rows(flat, b, valid)
    rows = np.append(rows, 0.0).reshape(k, n)[:, : n - 1]
    return -rows.sum(axis=1) / TWO_PI
