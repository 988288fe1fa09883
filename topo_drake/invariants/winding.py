"""Winding numbers of planar polylines around a centre, with analytic gradients.

Paper Sec. II-B, Eq. 1 and 2. Evaluated every control iteration (the task map's w_1, w_2),
so small inputs take a fast path.

* Winding number: w = (1/2 pi) sum_k atan2(a_k x a_{k+1}, a_k . a_{k+1}) with
  a_k = X_k - centre: the sum of signed angles swept by consecutive points, the robust form
  of the paper's Eq. 2 (identical value wherever Eq. 2 is defined). Positive is
  counter-clockwise in the (x, y) plane. Closed curves give integers (up to rounding), open
  ones the swept fraction (a quarter circle gives 0.25). A polyline with points
  X_0..X_{n-1} has the segments X_k -> X_{k+1}; ``closed=True`` adds X_{n-1} -> X_0.
* Degenerate input: a curve passing through its centre (a vertex or a segment within
  ``DEGENERATE_RTOL`` times the curve's extent about the centre, the half-diagonal
  sqrt(max|x - c_x|^2 + max|y - c_y|^2) of its bounding box seen from the centre) raises
  :class:`topo_drake.errors.GeometryError` (the winding number jumps by one there).
  Zero-length segments contribute exactly 0.

Speed: angles are summed exactly but with few arctangents: the complex numbers of up to 8
terms whose angles are each below pi/16 are multiplied before one arctangent (their angle
sum stays in (-pi/2, pi/2)); larger angles get their own arctan2. Small inputs (the
controller's 2 curves x 8 points) take a fast path with the same arithmetic (bit-identical
values) that defers to the general path on anything invalid or near a tolerance.
"""

from __future__ import annotations

import math

import numpy as np

from topo_drake.errors import GeometryError, ParameterError
from topo_drake.invariants.checks import (
    DEGENERATE_RTOL,
    GROUP,
    GROUP_TAN,
    TWO_PI,
    TWO_PI_0D,
    as_float,
    as_points,
    as_vector,
    finite_small,
)

FAST_SEGMENTS = 256  # winding segments (all curves) up to which the small-input fast path runs
_ORIGIN_2D = (0.0, 0.0)  # default winding centre (identity-tested by the fast path)


# ------------------------------------------------------------------------ winding numbers
def _through_centre(what: str) -> GeometryError:
    return GeometryError(f"{what} passes through the winding centre; winding number undefined")


_CHUNK = 16000  # elements per temporary in the winding kernel (stays below malloc's mmap limit)


def _winding_turns(points_2d, center, closed: bool, what: str):
    """Winding numbers (...) of points_2d (..., n, 2) around center; also the validated
    points and centre (for the gradient)."""
    pts = as_points(points_2d, "points_2d", 2)
    c = as_vector(center, "center", 2)
    try:
        shape = np.broadcast_shapes(pts.shape[:-2], c.shape[:-1])
    except ValueError:
        raise ParameterError(
            f"center of shape {c.shape} does not broadcast against points_2d {pts.shape}"
        ) from None
    n = pts.shape[-2]
    P = np.broadcast_to(pts, shape + (n, 2)).reshape(-1, n, 2)
    C = np.broadcast_to(c, shape + (2,)).reshape(-1, 2)
    # extent about the centre: half-diagonal of the bounding box seen from the centre
    ext2 = np.zeros(len(P))
    for k in range(2):  # per coordinate: reductions over (B, n) are fast, over (B, n, 2) not
        xk = P[..., k]
        ext2 += np.maximum(xk.max(axis=1) - C[:, k], C[:, k] - xk.min(axis=1)) ** 2
    if np.any(ext2 == 0.0):
        raise _through_centre(what)
    B = len(P)
    if ext2.min() > 1e-12 and ext2.max() < 1e12:
        scale, tol2 = 1.0, (DEGENERATE_RTOL**2) * ext2
    else:  # rescale each curve to unit extent so that products of 8 angles stay finite
        scale, tol2 = 1.0 / np.sqrt(ext2)[:, None], np.full(B, DEGENERATE_RTOL**2)
    out = np.zeros(B)
    if n <= _CHUNK:
        step = max(1, _CHUNK // n)
        for r0 in range(0, B, step):
            r = slice(r0, r0 + step)
            sc = scale if np.ndim(scale) == 0 else scale[r]
            out[r] = _winding_block(P[r], C[r], closed, tol2[r, None], sc, what)
    else:  # long curves: chunks of points along each curve (loop over curves and chunks)
        for b in range(B):
            sc = scale if np.ndim(scale) == 0 else scale[b : b + 1]
            for k0 in range(0, n - 1, _CHUNK):
                chunk = P[b : b + 1, k0 : k0 + _CHUNK + 1]
                out[b] += _winding_block(chunk, C[b : b + 1], False, tol2[b : b + 1, None], sc, what)[0]
            if closed:
                ends = P[b : b + 1, [n - 1, 0]]
                out[b] += _winding_block(ends, C[b : b + 1], False, tol2[b : b + 1, None], sc, what)[0]
    return (out / TWO_PI).reshape(shape)[()], pts, c


def _winding_block(P, C, closed, tol2, scale, what):
    """Sum of signed angles (b,) of the polylines P (b, m, 2) about centres C (b, 2)."""
    x = P[..., 0] - C[:, 0, None]
    y = P[..., 1] - C[:, 1, None]
    if closed:
        x, y = np.concatenate([x, x[:, :1]], axis=1), np.concatenate([y, y[:, :1]], axis=1)
    if np.ndim(scale) or scale != 1.0:  # keep |X + iY| within range for products of 8
        x *= scale
        y *= scale
    r2 = x * x
    r2 += y * y
    if np.any(r2 <= tol2):
        raise _through_centre(what)
    x0, y0, x1, y1 = x[:, :-1], y[:, :-1], x[:, 1:], y[:, 1:]
    if x0.size <= 256:  # small input: plain arctan2 and exact distances of all segments
        dx, dy = x1 - x0, y1 - y0
        dd = dx * dx + dy * dy
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.clip(np.where(dd > 0, -(x0 * dx + y0 * dy) / dd, 0.0), 0.0, 1.0)
        fx, fy = x0 + tau * dx, y0 + tau * dy
        if np.any(fx * fx + fy * fy <= tol2):
            raise _through_centre(what)
        return np.arctan2(x0 * y1 - y0 * x1, x0 * x1 + y0 * y1).sum(axis=1)
    dot = x0 * x1
    tmp = y0 * y1
    dot += tmp
    cross = np.multiply(x0, y1)
    np.multiply(y0, x1, out=tmp)
    cross -= tmp
    # a segment within tol of the centre has an end point within 20 tol of it, or sweeps an
    # angle near pi (>= pi/16): only those segments get the exact distance test
    np.abs(cross, out=tmp)
    cand = tmp >= GROUP_TAN * dot
    near = r2 <= 400.0 * tol2
    cand_all = (cand | near[:, :-1] | near[:, 1:]) if near.any() else cand
    if cand_all.any():
        i, k = np.nonzero(cand_all)
        p0 = np.stack([x0[i, k], y0[i, k]], axis=1)
        d = np.stack([x1[i, k], y1[i, k]], axis=1) - p0
        dd = np.einsum("ij,ij->i", d, d)
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.clip(np.where(dd > 0, -np.einsum("ij,ij->i", p0, d) / dd, 0.0), 0.0, 1.0)
        foot = p0 + tau[:, None] * d
        if np.any(np.einsum("ij,ij->i", foot, foot) <= tol2[i, 0]):
            raise _through_centre(what)
    return _arg_sum_rows(dot, cross, cand)


def _arg_sum_rows(X, Y, bad=None):
    """sum_k atan2(Y[b, k], X[b, k]) for each row b of (B, m) arrays (overwritten).

    Entries with |angle| < pi/16 are multiplied as complex numbers in groups of 8 before a
    single arctangent (exact: the group angle stays in (-pi/2, pi/2)); the others (``bad``,
    |Y| >= tan(pi/16) X, computed if not given) get their own arctan2. Magnitudes
    |X + iY| must stay within about [1e-30, 1e30] (products of 8 must not under/overflow).
    """
    B, m = X.shape
    out = np.zeros(B)
    if bad is None:
        bad = np.abs(Y) >= GROUP_TAN * X
    if bad.any():
        r, k = np.nonzero(bad)
        out += np.bincount(r, weights=np.arctan2(Y[r, k], X[r, k]), minlength=B)
        X[r, k] = 1.0
        Y[r, k] = 0.0
    mg = (m // GROUP) * GROUP
    if mg < m:
        out += np.arctan2(Y[:, mg:], X[:, mg:]).sum(axis=1)
    if mg:
        Xc, Yc = X[:, :mg], Y[:, :mg]
        S1, S2, S3 = np.empty((B, mg // 2)), np.empty((B, mg // 2)), np.empty((B, mg // 2))
        width = mg
        while width > mg // GROUP:
            h = width // 2
            Xa, Xb, Ya, Yb = Xc[:, :h], Xc[:, h:width], Yc[:, :h], Yc[:, h:width]
            np.multiply(Xa, Xb, out=S1[:, :h])
            np.multiply(Ya, Yb, out=S3[:, :h])
            S1[:, :h] -= S3[:, :h]
            np.multiply(Xa, Yb, out=S2[:, :h])
            Ya *= Xb
            S2[:, :h] += Ya
            Xc, Yc, S1, S2 = S1[:, :h], S2[:, :h], Xc, Yc
            width = h
        np.divide(Yc, Xc, out=Yc)
        out += np.arctan(Yc, out=Yc).sum(axis=1)
    return out


# ------------------------------------------------------------- small-input fast paths
# The controller evaluates a couple of 8-point curves per iteration, where the fixed cost of
# the general path (validation, chunking, exact degeneracy tests) dominates. The fast paths
# below use few numpy calls and the *same arithmetic* as the general path, so they return
# bit-identical values; whenever their cheap sufficient conditions for "valid and clearly
# non-degenerate" fail they return None and the general path decides (value or the same
# error), so results and errors never depend on which path ran.
_FAST_R2_LO, _FAST_R2_HI = 1.001e-12, 4.99e11  # rmax^2 range <=> ext^2 in (1e-12, 1e12)
_FAST_CROSS = 5.7e-9  # |a_k x a_{k+1}| > this rmax^2: every segment > 2 tol from the centre
_END_SIGNS: dict[int, np.ndarray] = {}


def _end_signs(n: int) -> np.ndarray:
    """(n, 2) factors turning (y_k, x_k) into the open-winding gradient numerators (0 inside)."""
    m = _END_SIGNS.get(n)
    if m is None:
        m = np.zeros((n, 2))
        m[0], m[-1] = (1.0, -1.0), (-1.0, 1.0)
        m.flags.writeable = False
        if len(_END_SIGNS) < 64:
            _END_SIGNS[n] = m
    return m


def winding_small(arr: np.ndarray, center, closed: bool, gradient: bool, checked=False):
    """Winding numbers (and gradient) of small inputs, or None to defer to the general path.

    Applies to float64 ``arr`` (..., n, 2), n >= 2, with at most ``FAST_SEGMENTS`` segments
    in all and a (2,) centre (``None``: the origin). It checks, per curve with
    rmax = max_k |a_k|: rmax^2 in (_FAST_R2_LO, _FAST_R2_HI) (so ext^2 in [rmax^2, 2 rmax^2]
    lies where the general path does not rescale) and min_k |a_k x a_{k+1}| > _FAST_CROSS
    rmax^2. As |a_k x a_{k+1}| <= |a_k| |a_{k+1}| and the distance of segment k from the
    centre is >= |a_k x a_{k+1}| / |a_{k+1} - a_k| >= |a_k x a_{k+1}| / (2 rmax), every
    vertex and segment is then > 2 x DEGENERATE_RTOL x ext from the centre, where the general
    path provably does not raise. Non-finite or huge (> FAST_BOUND) input is never computed
    with (no numpy warnings): the general path reports it.
    """
    shape = arr.shape
    if len(shape) < 2 or shape[-1] != 2 or shape[-2] < 2:
        return None
    n = shape[-2]
    B = math.prod(shape[:-2])
    if B == 0 or B * (n - 1 + bool(closed)) > FAST_SEGMENTS:
        return None
    if not (checked or finite_small(arr)):
        return None
    P = arr if len(shape) == 3 else arr.reshape(B, n, 2)
    if center is not None:
        c = as_float(center)
        if c is None or c.shape != (2,) or not finite_small(c):
            return None
        P = P - c
    if closed:
        P = np.concatenate((P, P[:, :1]), axis=1)
    xy = P.transpose(2, 0, 1).copy()  # planar (2, B, n'): contiguous rows, cheap operations
    # the general path's arithmetic, term by term: prod[i, j, b, k] = a_k[i] a_{k+1}[j], so
    # cross = x0 y1 - y0 x1, dot = x0 x1 + y0 y1; r2 = x^2 + y^2
    prod = xy[:, None, :, :-1] * xy[None, :, :, 1:]
    cross = prod[0, 1] - prod[1, 0]
    sums = np.add.reduce(np.arctan2(cross, prod[0, 0] + prod[1, 1]), axis=1)
    prod = xy * xy
    r2 = prod[0] + prod[1]  # (B, n') |a_k|^2
    # per-curve checks in plain floats (cheaper than numpy calls on a few elements)
    for r, c in zip(r2.tolist(), cross.tolist()):
        r = max(r)
        if not (_FAST_R2_LO < r < _FAST_R2_HI and min(map(abs, c)) > _FAST_CROSS * r):
            return None
    w = sums / TWO_PI_0D
    w = w[0] if len(shape) == 2 else (w if len(shape) == 3 else w.reshape(shape[:-2]))
    if not gradient:
        return w
    if closed:
        return w, np.zeros(shape)
    # rows 0 and n-1: (y0, -x0) / (2 pi |a_0|^2) and (-y, x) / (2 pi |a_{n-1}|^2), as the
    # general path's (sgn * (-y), sgn * x) / (2 pi r^2) with sgn = -1, +1; other rows 0
    dw = P[..., ::-1] * _end_signs(n)
    dw /= (TWO_PI_0D * r2)[..., None]
    return w, dw.reshape(shape)


def winding_number(points_2d, center=_ORIGIN_2D, closed: bool = False, *, _what="curve"):
    """Winding number of planar polylines around ``center`` (paper Eq. 1/2).

    Args:
        points_2d: (..., n, 2) control points X_0..X_{n-1} (any length unit), n >= 2.
        center: (2,) or broadcastable (..., 2) point to wind around.
        closed: add the closing segment X_{n-1} -> X_0.

    Returns:
        (...) float64: sum of signed angles / (2 pi); counter-clockwise positive. An integer
        (up to rounding) for closed curves, the swept fraction of a turn for open ones.

    Raises:
        GeometryError: the polyline passes through ``center``.
        ParameterError: bad shape or non-finite values.
    """
    arr = as_float(points_2d)
    if arr is not None:
        fast = winding_small(arr, None if center is _ORIGIN_2D else center, closed, False)
        if fast is not None:
            return fast
        points_2d = arr
    return _winding_turns(points_2d, center, closed, _what)[0]


def winding_number_gradient(points_2d, center=_ORIGIN_2D, closed: bool = False, *, _what="curve"):
    """Winding number and its analytic gradient w.r.t. every control point.

    The open-curve winding equals (unwrapped angle of a_{n-1} - angle of a_0) / (2 pi), so
    locally only the two end points move it: dw/dX_0 = -(-y_0, x_0) / (2 pi |a_0|^2),
    dw/dX_{n-1} = (-y, x) / (2 pi |a_{n-1}|^2) with a = X - center, all interior rows are
    0. For closed curves w is a locally constant integer and dw = 0. The gradient w.r.t.
    ``center`` is ``-dw.sum(-2)``.

    Returns:
        (w (...), dw (..., n, 2)) in turns and turns per length unit.
    """
    arr = as_float(points_2d)
    if arr is not None:
        fast = winding_small(arr, None if center is _ORIGIN_2D else center, closed, True)
        if fast is not None:
            return fast
        points_2d = arr
    w, pts, c = _winding_turns(points_2d, center, closed, _what)
    dw = np.zeros(np.broadcast_shapes(pts.shape, c.shape[:-1] + (1, 2)))
    if not closed:
        for k, sgn in ((0, -1.0), (-1, 1.0)):
            ak = pts[..., k, :] - c
            r2 = np.sum(ak * ak, axis=-1)
            dw[..., k, 0] += sgn * (-ak[..., 1]) / (TWO_PI * r2)
            dw[..., k, 1] += sgn * ak[..., 0] / (TWO_PI * r2)
    return w, dw
