"""Winding of the orthogonal projection of 3-D polylines onto a plane (the task map's w_j).

The plane through ``origin`` with unit normal ``n`` is given the in-plane basis (e1, e2)
with e1 x e2 = n, so positive winding is counter-clockwise when looking against the normal
(the normal pointing at the viewer), i.e. the right-hand rule about ``n``. With the paper's
frame (T_i, V_i1, V_i2), V_i2 = T_i x V_i1, pass ``normal=T_i, basis=(V_i1, V_i2)``.
"""

from __future__ import annotations

import math

import numpy as np

from topo_drake.errors import ParameterError
from topo_drake.invariants.checks import as_float, as_points, as_vector, finite_small
from topo_drake.invariants.winding import (
    FAST_SEGMENTS,
    winding_number,
    winding_number_gradient,
    winding_small,
)


def plane_basis(normal) -> np.ndarray:
    """A right-handed orthonormal in-plane basis (2, 3) (e1, e2) with e1 x e2 = unit normal."""
    n = _unit_normal(normal)
    axis = np.zeros(3)
    axis[int(np.argmin(np.abs(n)))] = 1.0
    e1 = axis - np.dot(axis, n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return np.stack([e1, e2])


def _unit_normal(normal) -> np.ndarray:
    n = as_vector(normal, "normal", 3)
    if n.shape != (3,):
        raise ParameterError(f"normal must have shape (3,), got {n.shape}")
    norm = np.linalg.norm(n)
    if norm < 1e-12:
        raise ParameterError("normal must be a non-zero vector")
    return n / norm


def _check_basis(basis, n: np.ndarray) -> np.ndarray:
    e = as_vector(basis, "basis", 3)
    if e.shape != (2, 3):
        raise ParameterError(f"basis must have shape (2, 3), got {e.shape}")
    gram = e @ e.T
    if not np.allclose(gram, np.eye(2), atol=1e-8) or not np.allclose(e @ n, 0.0, atol=1e-8):
        raise ParameterError("basis must be two orthonormal vectors orthogonal to normal")
    if np.dot(np.cross(e[0], e[1]), n) < 0.0:
        raise ParameterError("basis must be right-handed about normal (basis[0] x basis[1] = normal)")
    return e


def _plane_basis_small(n: np.ndarray) -> np.ndarray:
    """``plane_basis(n)`` for a validated (3,) float64 ``n``, with the same IEEE operations
    (norms as sqrt(n.n) like ``np.linalg.norm``; cross product term by term like ``np.cross``)
    in plain floats: bit-identical, a fraction of the numpy calls."""
    n = n / math.sqrt(n.dot(n))
    n0, n1, n2 = n.tolist()
    a0, a1, a2 = abs(n0), abs(n1), abs(n2)
    k = 0 if (a0 <= a1 and a0 <= a2) else (1 if a1 <= a2 else 2)  # np.argmin: first minimum
    nk = (n0, n1, n2)[k]
    e = [0.0 - nk * n0, 0.0 - nk * n1, 0.0 - nk * n2]  # axis - (axis . n) n; axis . n = n_k
    e[k] = 1.0 - nk * nk
    e1 = np.array(e)
    e1 /= math.sqrt(e1.dot(e1))
    e0, e1_, e2 = e1.tolist()
    return np.array([[e0, e1_, e2], [n1 * e2 - n2 * e1_, n2 * e0 - n0 * e2, n0 * e1_ - n1 * e0]])


def _projected_small(curves, origin, normal, basis, closed: bool, gradient: bool):
    """:func:`projected_winding` for small, valid, clearly non-degenerate input, else None.

    Validation of the normal and basis in plain floats with margins inside the general
    path's tolerances (anything near a limit, any NaN, defers to the general path, which
    then accepts or raises exactly as before); the projection and the winding use the
    general path's arithmetic, so the values are bit-identical.
    """
    x, o, nv = as_float(curves), as_float(origin), as_float(normal)
    if x is None or o is None or nv is None or o.shape != (3,) or nv.shape != (3,):
        return None
    shape = x.shape
    if not (2 <= len(shape) <= 3 and shape[-1] == 3 and shape[-2] >= 2):
        return None
    if (shape[0] if len(shape) == 3 else 1) * (shape[-2] - 1 + bool(closed)) > FAST_SEGMENTS:
        return None
    if not (len(x) and finite_small(x, o, nv)):
        return None
    if basis is None:
        norm = math.sqrt(nv.dot(nv))  # as np.linalg.norm (bit-identical unit normal)
        if not 1e-12 <= norm < math.inf:  # the general path raises below 1e-12
            return None
        e = _plane_basis_small(nv / norm)
    else:
        e = as_float(basis)
        if e is None or e.shape != (2, 3):
            return None
        (a0, a1, a2), (b0, b1, b2) = e.tolist()
        u0, u1, u2 = nv.tolist()
        norm = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)  # only for the checks: margins
        if not 1.000001e-12 < norm < 1e300:
            return None
        u0, u1, u2 = u0 / norm, u1 / norm, u2 / norm
        # np.allclose(gram, I, atol=1e-8) allows 1.001e-5 on the diagonal, 1e-8 off it;
        # e @ n within 1e-8 of 0; right-handed: (e1 x e2) . n >= 0 (here ~ +1)
        if not (
            abs(a0 * a0 + a1 * a1 + a2 * a2 - 1.0) <= 1e-5
            and abs(b0 * b0 + b1 * b1 + b2 * b2 - 1.0) <= 1e-5
            and abs(a0 * b0 + a1 * b1 + a2 * b2) <= 0.99e-8
            and abs(a0 * u0 + a1 * u1 + a2 * u2) <= 0.99e-8
            and abs(b0 * u0 + b1 * u1 + b2 * u2) <= 0.99e-8
            and (a1 * b2 - a2 * b1) * u0 + (a2 * b0 - a0 * b2) * u1 + (a0 * b1 - a1 * b0) * u2 > 0.5
        ):
            return None
    uv = (x - o) @ e.T  # (..., n, 2), as the general path; |uv| < 4e150: products finite
    r = winding_small(uv, None, closed, gradient, checked=True)
    if r is None or not gradient:
        return r
    return r[0], r[1] @ e


def projected_winding(
    curves, origin, normal, basis=None, closed: bool = False, return_gradient: bool = False
):
    """Winding of the orthogonal projection of 3-D polylines onto a plane around ``origin``.

    This is w_j(p) of the paper's task map (Eq. 3): the projection pi_i(alpha_j) of control
    curve alpha_j onto the plane Pi_i through M_i (= ``origin``) with normal T_i
    (= ``normal``), winding around M_i.

    Args:
        curves: (n, 3) or (k, n, 3) control points in metres, n >= 2.
        origin: (3,) point of the plane, the winding centre.
        normal: (3,) plane normal (normalized here). Positive winding is counter-clockwise
            looking against the normal (right-hand rule about ``normal``).
        basis: optional (2, 3) orthonormal in-plane basis (e1, e2) with e1 x e2 = normal,
            e.g. (V_i1, V_i2); default :func:`plane_basis`. The value does not depend on the
            choice of a right-handed basis.
        closed: treat each curve as closed.
        return_gradient: also return dw/dX.

    Returns:
        w: float (one curve) or (k,) float64; with ``return_gradient`` also the gradient
        w.r.t. every 3-D control point, (n, 3) or (k, n, 3), in turns per metre.
    """
    fast = _projected_small(curves, origin, normal, basis, closed, return_gradient)
    if fast is not None:
        return fast
    x = as_points(curves, "curves", 3)
    if x.ndim > 3:
        raise ParameterError(f"curves must have shape (n, 3) or (k, n, 3), got {x.shape}")
    o = as_vector(origin, "origin", 3)
    if o.shape != (3,):
        raise ParameterError(f"origin must have shape (3,), got {o.shape}")
    n = _unit_normal(normal)
    e = plane_basis(n) if basis is None else _check_basis(basis, n)
    uv = (x - o) @ e.T  # (..., n, 2) coordinates in the plane
    what = "projected curve"
    if not return_gradient:
        return winding_number(uv, (0.0, 0.0), closed, _what=what)
    w, g2 = winding_number_gradient(uv, (0.0, 0.0), closed, _what=what)
    return w, g2 @ e
