"""Tests of topo_drake.invariants against truths from outside the code under test.

Outside truths used: the paper's arctangent formula (Eq. 2), adaptive quadrature of Eq. 1
and of the Gauss double integral (scipy), linking numbers counted from the signed
crossings of a planar diagram, known linking numbers of Hopf and (2, 2n) torus links,
central finite differences, and invariance under rigid motions / scaling.
"""

from __future__ import annotations

import contextlib
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate
from scipy.spatial.transform import Rotation

from topo_drake.errors import GeometryError, ParameterError
from topo_drake.invariants import (
    gauss_linking,
    gauss_linking_gradient,
    gauss_linking_many,
    plane_basis,
    projected_winding,
    winding_number,
    winding_number_gradient,
)
from topo_drake.invariants import linking as lnk
from topo_drake.invariants import linking_kernel as kern
from topo_drake.invariants import projected as prj
from topo_drake.invariants import winding as wnd

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)
FAST = settings(max_examples=25, deadline=None)


# ----------------------------------------------------------------------------- helpers
def circle2d(n, radius=1.0, centre=(0.0, 0.0), turns=1.0, start=0.0, endpoint=False):
    t = start + np.linspace(0.0, 2 * np.pi * turns, n, endpoint=endpoint)
    return np.stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)], axis=1)


def circle3d(n, centre, e1, e2, radius=1.0):
    """Closed n-gon centre + r (cos t e1 + sin t e2): counter-clockwise about e1 x e2."""
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)[:, None]
    return np.asarray(centre) + radius * (np.cos(t) * np.asarray(e1) + np.sin(t) * np.asarray(e2))


X, Y, Z = np.eye(3)


def hopf(n=64):
    """Right-handed Hopf link: a = unit circle in the xy-plane, counter-clockwise about +z;
    b = unit circle in the xz-plane centred at (1, 0, 0), crossing the disk of a at the
    origin in the +z direction. Gauss linking number +1 (Ampere: b encircles a's current
    in the right-hand sense)."""
    a = circle3d(n, (0, 0, 0), X, Y)
    b = circle3d(n, (1, 0, 0), -X, Z)  # at t = 0 at the origin, moving along +z
    return a, b


def torus_link(n, m=400, R=1.0, r=0.4):
    """The two components of the (2, 2n) torus link, each winding once along the torus and
    n times around its tube (phases 0 and pi). Linking number -n with this orientation."""
    t = np.linspace(0.0, 2 * np.pi, m, endpoint=False)
    out = []
    for phase in (0.0, np.pi):
        u = n * t + phase
        out.append(
            np.stack(
                [(R + r * np.cos(u)) * np.cos(t), (R + r * np.cos(u)) * np.sin(t), r * np.sin(u)], axis=1
            )
        )
    return out


def random_walk(rng, n, step=0.3, offset=(0.0, 0.0, 0.0)):
    return np.cumsum(rng.normal(scale=step, size=(n, 3)), axis=0) + np.asarray(offset)


def segments(p, closed):
    q = np.vstack([p, p[:1]]) if closed else p
    return q[:-1], q[1:]


def quadrature_linking(a, b, closed_a, closed_b):
    """Reference: adaptive quadrature (scipy dblquad) of the Gauss integral per segment pair."""
    a0, a1 = segments(a, closed_a)
    b0, b1 = segments(b, closed_b)
    total = 0.0
    for p0, p1 in zip(a0, a1):
        for q0, q1 in zip(b0, b1):
            s, t = p1 - p0, q1 - q0
            c = np.cross(s, t)

            def f(v, u, p0=p0, q0=q0, s=s, t=t, c=c):
                d = (p0 + u * s) - (q0 + v * t)
                return float(d @ c) / float(np.sqrt(d @ d)) ** 3

            total += integrate.dblquad(f, 0.0, 1.0, 0.0, 1.0, epsabs=1e-11, epsrel=1e-11)[0]
    return total / (4 * np.pi)


def crossing_linking(a, b):
    """Reference: linking number of closed polygons from the signed crossings of their
    projection on the xy-plane; a crossing counts sign(d_over x d_under . z), Lk = sum / 2."""
    a0, a1 = segments(a, True)
    b0, b1 = segments(b, True)
    u = (a1 - a0)[:, None, :]
    v = (b1 - b0)[None, :, :]
    w = b0[None, :, :] - a0[:, None, :]
    den = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):  # parallel in projection: no hit
        lam = (w[..., 0] * v[..., 1] - w[..., 1] * v[..., 0]) / den
        mu = (w[..., 0] * u[..., 1] - w[..., 1] * u[..., 0]) / den
    hit = (lam >= 0) & (lam < 1) & (mu >= 0) & (mu < 1)
    za = (a0[:, None, 2] + lam * u[..., 2])[hit]
    zb = (b0[None, :, 2] + mu * v[..., 2])[hit]
    # a over b counts sign(d_a x d_b . z) = sign(den); b over a counts sign(d_b x d_a . z)
    sign = np.where(za > zb, np.sign(den[hit]), -np.sign(den[hit]))
    return 0.5 * float(sign.sum())


def min_distance(a, b, closed_a, closed_b):
    a0, a1 = segments(a, closed_a)
    b0, b1 = segments(b, closed_b)
    i, j = np.meshgrid(np.arange(len(a0)), np.arange(len(b0)), indexing="ij")
    i, j = i.ravel(), j.ravel()
    return float(kern._segment_distance(a0[i], a1[i], b0[j], b1[j]).min())


def central_fd(f, x, h=1e-6):
    """Central finite differences of scalar-or-vector f at x, gradient shaped like x."""
    x = np.asarray(x, dtype=float)
    f0 = np.asarray(f(x))
    g = np.zeros(f0.shape + x.shape)
    for idx in np.ndindex(x.shape):
        xp, xm = x.copy(), x.copy()
        xp[idx] += h
        xm[idx] -= h
        g[(...,) + idx] = (np.asarray(f(xp)) - np.asarray(f(xm))) / (2 * h)
    return g


def assert_grad_close(g, fd, rtol=1e-6):
    scale = max(np.abs(fd).max(), 1e-300)
    assert np.abs(g - fd).max() <= rtol * scale, (np.abs(g - fd).max(), scale)


# ------------------------------------------------------------------- 2-D winding numbers
@pytest.mark.parametrize("n", [3, 17, 1000])
def test_closed_polygon_around_centre_winds_once(n):
    p = circle2d(n)
    assert winding_number(p, closed=True) == pytest.approx(1.0, abs=1e-12)
    assert winding_number(p[::-1], closed=True) == pytest.approx(-1.0, abs=1e-12)


def test_closed_curve_winding_is_integer_counting_turns():
    assert winding_number(circle2d(301, turns=3.0), closed=True) == pytest.approx(3.0, abs=1e-12)
    assert winding_number(circle2d(64), center=(5.0, 0.0), closed=True) == pytest.approx(0.0, abs=1e-12)
    # a centre inside a non-convex curve: the star polygon {7/3} winds 3 times around its centre
    k = np.arange(7) * 3
    star = np.stack([np.cos(2 * np.pi * k / 7), np.sin(2 * np.pi * k / 7)], axis=1)
    assert winding_number(star, closed=True) == pytest.approx(3.0, abs=1e-12)


def test_quarter_circle_is_a_quarter_turn():
    arc = circle2d(50, turns=0.25, endpoint=True)
    assert winding_number(arc) == pytest.approx(0.25, abs=1e-14)
    assert winding_number(arc[::-1]) == pytest.approx(-0.25, abs=1e-14)
    # open curves: the fraction does not depend on the polygon resolution
    assert winding_number(circle2d(3, turns=0.25, endpoint=True)) == pytest.approx(0.25, abs=1e-14)


@FAST
@given(
    phi=st.floats(0.01, 12.0),
    radius=st.floats(1e-3, 1e3),
    cx=st.floats(-10, 10),
    cy=st.floats(-10, 10),
    start=st.floats(-np.pi, np.pi),
    n=st.integers(8, 200),
)
def test_open_arc_fraction_property(phi, radius, cx, cy, start, n):
    arc = circle2d(n, radius, (cx, cy), turns=phi / (2 * np.pi), start=start, endpoint=True)
    assert winding_number(arc, center=(cx, cy)) == pytest.approx(phi / (2 * np.pi), abs=1e-10)


def paper_eq2(points, closed):
    """The paper's Eq. 2 (arctangent form), centre at the origin."""
    q = np.vstack([points, points[:1]]) if closed else points
    x0, x1 = q[:-1], q[1:]
    d = x0[:, 0] * x1[:, 1] - x0[:, 1] * x1[:, 0]
    t1 = np.arctan(np.einsum("ij,ij->i", x1, x1 - x0) / d)
    t2 = np.arctan(np.einsum("ij,ij->i", x0, x0 - x1) / d)
    return float((t1 + t2).sum() / (2 * np.pi))


@FAST
@given(seed=SEEDS, closed=st.booleans())
def test_agrees_with_paper_eq2(seed, closed):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(int(rng.integers(2, 40)), 2)) * rng.uniform(0.1, 10)
    assert winding_number(p, closed=closed) == pytest.approx(paper_eq2(p, closed), abs=1e-10)


def test_agrees_with_quadrature_of_eq1():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(12, 2))
    c = np.array([0.1, -0.2])
    total = 0.0
    for x0, x1 in zip(p[:-1] - c, p[1:] - c):
        d = x1 - x0

        def f(s, x0=x0, d=d):
            x, y = x0 + s * d
            return (d[1] * x - d[0] * y) / (x * x + y * y)

        total += integrate.quad(f, 0.0, 1.0, epsabs=1e-13, epsrel=1e-13, limit=200)[0]
    assert winding_number(p, center=c) == pytest.approx(total / (2 * np.pi), abs=1e-10)


def test_batched_and_broadcast_centres():
    rng = np.random.default_rng(1)
    p = rng.normal(size=(3, 4, 9, 2))
    c = rng.normal(size=(3, 4, 2)) * 0.1
    w = winding_number(p, center=c, closed=True)
    assert w.shape == (3, 4)
    for i, j in np.ndindex(3, 4):
        assert w[i, j] == pytest.approx(winding_number(p[i, j], c[i, j], closed=True), abs=1e-13)
    w2, g = winding_number_gradient(p, center=(0.3, 0.1))
    assert w2.shape == (3, 4) and g.shape == p.shape
    assert isinstance(winding_number(p[0, 0]), float)


@FAST
@given(seed=SEEDS, scale=st.floats(1e-4, 1e4), angle=st.floats(-np.pi, np.pi), closed=st.booleans())
def test_winding_invariant_under_rotation_scaling_and_flips_on_reversal(seed, scale, angle, closed):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(15, 2))
    c = rng.normal(size=2) * 0.2
    shift = rng.normal(size=2) * 5
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    w = winding_number(p, c, closed)
    moved = winding_number(scale * p @ rot.T + shift, scale * rot @ c + shift, closed)
    assert moved == pytest.approx(w, abs=1e-9)
    assert winding_number(p[::-1], c, closed) == pytest.approx(-w, abs=1e-12)
    mirrored = p * [1, -1]
    assert winding_number(mirrored, c * [1, -1], closed) == pytest.approx(-w, abs=1e-12)


def test_zero_length_segments_contribute_nothing():
    p = circle2d(10, turns=0.6, endpoint=True)
    dup = np.repeat(p, [1, 3, 1, 1, 2, 1, 1, 1, 1, 2], axis=0)
    assert winding_number(dup) == pytest.approx(winding_number(p), abs=1e-15)
    assert winding_number(np.vstack([circle2d(7), circle2d(7)[:1]]), closed=True) == pytest.approx(1.0)


@pytest.mark.parametrize("closed", [False, True])
def test_winding_gradient_matches_central_differences(closed):
    rng = np.random.default_rng(7)
    p = rng.normal(size=(2, 11, 2))
    c = np.array([0.05, -0.1])
    w, g = winding_number_gradient(p, c, closed)
    assert np.allclose(w, winding_number(p, c, closed))
    fd = central_fd(lambda x: winding_number(x, c, closed), p)  # (2, 2, 11, 2)
    fd = np.stack([fd[k, k] for k in range(2)])
    if closed:
        assert np.abs(g).max() == 0.0 and np.abs(fd).max() < 1e-8
    else:
        assert_grad_close(g, fd)
        assert np.abs(g[:, 1:-1]).max() == 0.0  # interior points do not move an open winding


@FAST
@given(seed=SEEDS)
def test_winding_gradient_property(seed):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(int(rng.integers(2, 12)), 2))
    _, g = winding_number_gradient(p)
    assert_grad_close(g, central_fd(winding_number, p))


def test_curve_through_centre_is_a_geometry_error():
    with pytest.raises(GeometryError, match="^curve passes through the winding centre"):
        winding_number([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])  # a vertex on the centre
    with pytest.raises(GeometryError, match="passes through the winding centre"):
        winding_number([[-1.0, 0.0], [1.0, 0.0]])  # a segment through the centre
    with pytest.raises(GeometryError, match="passes through the winding centre"):
        winding_number_gradient([[-1.0, 1e-12], [1.0, -1e-12]])
    # close to but off the segment is fine: half a turn either way
    assert abs(winding_number([[-1.0, 1e-6], [1.0, 1e-6]])) == pytest.approx(0.5, abs=1e-5)


def test_winding_parameter_errors():
    with pytest.raises(ParameterError, match=r"points_2d must have shape \(\.\.\., n, 2\), got \(4, 3\)"):
        winding_number(np.ones((4, 3)))
    with pytest.raises(ParameterError, match="points_2d must hold at least 2 points, got 1"):
        winding_number([[1.0, 2.0]])
    with pytest.raises(ParameterError, match="points_2d contains non-finite values"):
        winding_number([[1.0, 2.0], [np.nan, 1.0]])
    with pytest.raises(ParameterError, match="points_2d must be a numeric array"):
        winding_number([["a", "b"], ["c", "d"]])
    with pytest.raises(ParameterError, match=r"center must have shape \(\.\.\., 2\)"):
        winding_number(np.ones((4, 2)) + [[0, 0], [1, 0], [1, 1], [0, 1]], center=(0, 0, 0))
    with pytest.raises(ParameterError, match="does not broadcast"):
        winding_number(np.ones((3, 4, 2)), center=np.zeros((2, 2)))


# ---------------------------------------------------------------- projected winding (3-D)
def test_projected_circle_winds_counter_clockwise_about_normal():
    n = np.array([1.0, 2.0, 2.0]) / 3.0
    e = plane_basis(n)
    assert np.allclose(np.cross(e[0], e[1]), n)
    origin = np.array([0.3, -0.2, 0.5])
    c = circle3d(40, origin, e[0], e[1], radius=0.05)
    assert projected_winding(c, origin, n, closed=True) == pytest.approx(1.0, abs=1e-12)
    assert projected_winding(c, origin, -n, closed=True) == pytest.approx(-1.0, abs=1e-12)
    # points lifted off the plane along the normal project to the same curve
    lifted = c + np.random.default_rng(0).normal(size=(40, 1)) * n
    assert projected_winding(lifted, origin, 5.0 * n, closed=True) == pytest.approx(1.0, abs=1e-12)
    # the paper's frame: normal T, basis (V1, V2) with V2 = T x V1
    t_vec, v1 = n, e[0]
    v2 = np.cross(t_vec, v1)
    assert projected_winding(c, origin, t_vec, basis=(v1, v2), closed=True) == pytest.approx(1.0)


def test_projected_arc_fraction_and_batch():
    arc = circle3d(200, (0, 0, 0), X, Y)[:51]  # a quarter circle in the xy-plane
    arcs = np.stack([arc, arc[::-1], arc + [0, 0, 3.0]])
    w = projected_winding(arcs, (0, 0, 0), Z)
    assert w.shape == (3,)
    assert np.allclose(w, [0.25, -0.25, 0.25], atol=1e-13)
    assert projected_winding(arc, (0, 0, 0), -Z) == pytest.approx(-0.25, abs=1e-13)


@FAST
@given(seed=SEEDS, scale=st.floats(1e-3, 1e3), closed=st.booleans())
def test_projected_winding_invariant_under_rigid_motion_and_basis_choice(seed, scale, closed):
    rng = np.random.default_rng(seed)
    curves = rng.normal(size=(3, 10, 3))
    origin, normal = rng.normal(size=3) * 0.1, rng.normal(size=3)
    w = projected_winding(curves, origin, normal, closed=closed)
    rot = Rotation.random(random_state=rng).as_matrix()
    shift = rng.normal(size=3)
    w2 = projected_winding(
        scale * curves @ rot.T + shift, scale * rot @ origin + shift, rot @ normal, closed=closed
    )
    assert np.allclose(w2, w, atol=1e-9)
    # any right-handed in-plane basis gives the same value
    e = plane_basis(normal)
    ang = rng.uniform(0, 2 * np.pi)
    basis = np.stack([np.cos(ang) * e[0] + np.sin(ang) * e[1], -np.sin(ang) * e[0] + np.cos(ang) * e[1]])
    assert np.allclose(projected_winding(curves, origin, normal, basis=basis, closed=closed), w, atol=1e-12)


@pytest.mark.parametrize("closed", [False, True])
def test_projected_winding_gradient_matches_central_differences(closed):
    rng = np.random.default_rng(11)
    curves = rng.normal(size=(2, 7, 3))
    origin, normal = np.array([0.1, 0.0, -0.1]), np.array([0.2, -0.5, 1.0])
    w, g = projected_winding(curves, origin, normal, closed=closed, return_gradient=True)
    assert g.shape == (2, 7, 3)
    fd = central_fd(lambda x: projected_winding(x, origin, normal, closed=closed), curves)
    fd = np.stack([fd[k, k] for k in range(2)])
    if closed:
        assert np.abs(g).max() == 0.0 and np.abs(fd).max() < 1e-8
    else:
        assert_grad_close(g, fd)
        # moving a point along the normal does not change the projection
        assert np.allclose(g @ (normal / np.linalg.norm(normal)), 0.0, atol=1e-12)
    w1, g1 = projected_winding(curves[0], origin, normal, closed=closed, return_gradient=True)
    assert isinstance(w1, float) and g1.shape == (7, 3) and np.allclose(g1, g[0])


def test_projected_winding_errors():
    c = circle3d(10, (0, 0, 0), X, Y)
    with pytest.raises(GeometryError, match="^projected curve passes through the winding centre"):
        projected_winding([[0, 0, 1.0], [0, 0, -1.0], [1, 0, 0]], (0, 0, 0), Z)
    with pytest.raises(ParameterError, match="normal must be a non-zero vector"):
        projected_winding(c, (0, 0, 0), (0, 0, 0))
    with pytest.raises(ParameterError, match=r"normal must have shape \(3,\)"):
        projected_winding(c, (0, 0, 0), np.ones((2, 3)))
    with pytest.raises(ParameterError, match=r"origin must have shape \(3,\)"):
        projected_winding(c, np.zeros((2, 3)), Z)
    with pytest.raises(ParameterError, match="basis must be right-handed about normal"):
        projected_winding(c, (0, 0, 0), Z, basis=(Y, X))
    with pytest.raises(ParameterError, match="basis must be two orthonormal vectors orthogonal to normal"):
        projected_winding(c, (0, 0, 0), Z, basis=(X, Z))
    with pytest.raises(ParameterError, match=r"basis must have shape \(2, 3\)"):
        projected_winding(c, (0, 0, 0), Z, basis=(X, Y, Z))
    with pytest.raises(ParameterError, match=r"curves must have shape \(n, 3\) or \(k, n, 3\)"):
        projected_winding(np.ones((2, 2, 4, 3)), (0, 0, 0), Z)
    with pytest.raises(ParameterError, match=r"curves must have shape \(\.\.\., n, 3\)"):
        projected_winding(np.ones((4, 2)), (0, 0, 0), Z)


# ------------------------------------------------------------------ Gauss linking integral
@pytest.mark.parametrize("n", [5, 64, 513])
def test_hopf_link_is_plus_one_and_its_mirror_minus_one(n):
    a, b = hopf(n)
    assert gauss_linking(a, b, True, True) == pytest.approx(1.0, abs=1e-10)
    assert crossing_linking(a, b) == 1.0
    mirror = np.diag([1.0, 1.0, -1.0])
    assert gauss_linking(a @ mirror, b @ mirror, True, True) == pytest.approx(-1.0, abs=1e-10)


def test_unlinked_curves_have_linking_zero():
    a = circle3d(50, (0, 0, 0), X, Y)
    b = circle3d(50, (3, 0, 0), X, Z)  # disjoint disks
    assert gauss_linking(a, b, True, True) == pytest.approx(0.0, abs=1e-12)
    c = circle3d(50, (0.2, 0.1, 0.0), X, Y, radius=0.5)  # coplanar, nested
    assert gauss_linking(a, c, True, True) == pytest.approx(0.0, abs=1e-12)
    d = circle3d(50, (0, 0, 0.5), X, Y, radius=0.3)  # stacked, parallel
    assert gauss_linking(a, d, True, True) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_torus_links_2_2n_link_n_times(n):
    a, b = torus_link(n)
    assert gauss_linking(a, b, True, True) == pytest.approx(-n, abs=1e-9)
    assert crossing_linking(a, b) == -n
    mirror = np.diag([1.0, -1.0, 1.0])
    assert gauss_linking(a @ mirror, b @ mirror, True, True) == pytest.approx(n, abs=1e-9)


@FAST
@given(seed=SEEDS, closed_a=st.booleans(), closed_b=st.booleans())
def test_reversal_flips_sign_and_swap_keeps_value(seed, closed_a, closed_b):
    rng = np.random.default_rng(seed)
    a = random_walk(rng, int(rng.integers(2, 30)))
    b = random_walk(rng, int(rng.integers(2, 30)), offset=(0.2, 0.0, 0.1))
    if min_distance(a, b, closed_a, closed_b) < 1e-6:
        return
    v = gauss_linking(a, b, closed_a, closed_b)
    assert gauss_linking(a[::-1], b, closed_a, closed_b) == pytest.approx(-v, abs=1e-10)
    assert gauss_linking(a, b[::-1], closed_a, closed_b) == pytest.approx(-v, abs=1e-10)
    assert gauss_linking(b, a, closed_b, closed_a) == pytest.approx(v, abs=1e-10)


@FAST
@given(seed=SEEDS, scale=st.floats(1e-6, 1e6), closed=st.booleans())
def test_linking_invariant_under_rigid_motion_and_scaling(seed, scale, closed):
    rng = np.random.default_rng(seed)
    a = random_walk(rng, 20)
    b = random_walk(rng, 25, offset=(0.1, 0.1, 0.0))
    if min_distance(a, b, closed, closed) < 1e-5:
        return
    v = gauss_linking(a, b, closed, closed)
    rot = Rotation.random(random_state=rng).as_matrix()
    shift = rng.normal(size=3) * 100 * scale  # (a fixed shift would round tiny curves)
    moved = gauss_linking(scale * a @ rot.T + shift, scale * b @ rot.T + shift, closed, closed)
    assert moved == pytest.approx(v, abs=1e-8)
    reflected = gauss_linking(a * [-1, 1, 1], b * [-1, 1, 1], closed, closed)
    assert reflected == pytest.approx(-v, abs=1e-9)


@pytest.mark.parametrize(
    "seed,closed_a,closed_b",
    [(0, False, False), (1, False, False), (2, False, True), (7, True, False), (8, True, True)],
)
def test_agrees_with_adaptive_quadrature(seed, closed_a, closed_b):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(4, 3))
    b = rng.normal(size=(4, 3)) + [0.5, 0.0, 0.0]
    assert min_distance(a, b, closed_a, closed_b) > 0.05
    ref = quadrature_linking(a, b, closed_a, closed_b)
    assert gauss_linking(a, b, closed_a, closed_b) == pytest.approx(ref, abs=1e-6, rel=1e-6)
    assert abs(gauss_linking(a, b, closed_a, closed_b) - ref) < 1e-9  # in fact much closer


@settings(max_examples=40, deadline=None)
@given(seed=SEEDS)
def test_closed_random_polygons_link_by_their_crossing_number(seed):
    rng = np.random.default_rng(seed)
    a = random_walk(rng, int(rng.integers(3, 60)))
    b = random_walk(rng, int(rng.integers(3, 60)), offset=rng.normal(size=3) * 0.3)
    if min_distance(a, b, True, True) < 1e-4:
        return
    v = gauss_linking(a, b, True, True)
    assert v == pytest.approx(round(v), abs=1e-9)
    assert v == pytest.approx(crossing_linking(a, b), abs=1e-9)


def test_close_but_disjoint_curves_still_give_an_integer():
    a, _ = hopf(200)
    gap = 1e-6
    # b passes gap inside a's vertex (1, 0, 0), through a's disk along +z: linked
    inside = circle3d(200, (2 - gap, 0, 0), -X, Z)
    assert min_distance(a, inside, True, True) == pytest.approx(gap, rel=1e-3)
    assert gauss_linking(a, inside, True, True) == pytest.approx(1.0, abs=1e-9)
    # b passes gap outside a's vertex: not linked
    outside = circle3d(200, (2 + gap, 0, 0), -X, Z)
    assert gauss_linking(a, outside, True, True) == pytest.approx(0.0, abs=1e-9)
    big = torus_link(3, m=2000)
    assert gauss_linking(*big, True, True) == pytest.approx(-3.0, abs=1e-9)


def test_zero_length_segments_contribute_zero():
    rng = np.random.default_rng(4)
    a = random_walk(rng, 12)
    b = random_walk(rng, 9, offset=(0.3, 0, 0))
    v = gauss_linking(a, b, False, True)
    a_dup = np.repeat(a, [1, 2, 1, 1, 3, 1, 1, 1, 1, 1, 1, 2], axis=0)
    b_dup = np.vstack([b, b[:1]])  # closing point repeated: the extra segment has length 0
    assert gauss_linking(a_dup, b_dup, False, True) == pytest.approx(v, abs=1e-13)


@pytest.mark.parametrize("closed_a,closed_b", [(False, False), (False, True), (True, False)])
def test_linking_gradient_matches_central_differences(closed_a, closed_b):
    rng = np.random.default_rng(8)
    a = random_walk(rng, 9)
    b = random_walk(rng, 11, offset=(0.2, -0.1, 0.0))
    v, g = gauss_linking_gradient(a, b, closed_a, closed_b)
    assert v == pytest.approx(gauss_linking(a, b, closed_a, closed_b), abs=1e-13)
    fd = central_fd(lambda x: gauss_linking(x, b, closed_a, closed_b), a)
    assert g.shape == a.shape
    assert_grad_close(g, fd)


def test_linking_gradient_of_closed_link_vanishes():
    a, b = hopf(30)
    v, g = gauss_linking_gradient(a, b, True, True)
    assert v == pytest.approx(1.0, abs=1e-12)
    assert np.abs(g).max() < 1e-9


@FAST
@given(seed=SEEDS)
def test_linking_gradient_property(seed):
    rng = np.random.default_rng(seed)
    a = random_walk(rng, int(rng.integers(2, 8)))
    b = random_walk(rng, int(rng.integers(3, 8)), offset=(0.3, 0, 0))
    if min_distance(a, b, False, True) < 0.05:
        return
    _, g = gauss_linking_gradient(a, b, False, True)
    assert_grad_close(g, central_fd(lambda x: gauss_linking(x, b, False, True), a), rtol=2e-6)


@pytest.mark.parametrize("closed_a", [False, True])
def test_many_equals_one_by_one(closed_a):
    rng = np.random.default_rng(9)
    loop = circle3d(37, (0, 0, 0), X, Y)
    curves = np.stack([random_walk(rng, 6, offset=rng.normal(size=3)) for _ in range(20)])
    # a segment from one curve's last point to the next curve's first may cross the loop:
    # the batched evaluation must ignore it
    curves[1, -1], curves[2, 0] = [0.5, 0.0, 1.0], [0.5, 0.0, -1.0]
    w = gauss_linking_many(curves, loop, closed_a=closed_a)
    ref = [gauss_linking(c, loop, closed_a, True) for c in curves]
    assert w.shape == (20,)
    assert np.allclose(w, ref, atol=1e-12)


@pytest.mark.parametrize("block", [64, 500, 4096, 40000])
def test_fast_kernel_matches_plain_per_pair_evaluation(block):
    rng = np.random.default_rng(block)
    for _ in range(5):
        a = random_walk(rng, int(rng.integers(2, 400)), step=0.1)
        b = random_walk(rng, int(rng.integers(2, 400)), step=0.1)
        (pa, pb), _ = kern.normalize(a, b)
        fast = kern.linking_rows(pa, pb, block=block)
        plain, _ = lnk._linking_rows_grad(pa, pb)
        assert np.allclose(fast, plain, atol=1e-12)


def test_intersecting_or_touching_curves_are_geometry_errors():
    msg = r"^curves touch or intersect \(two segments closer than 1e-09 x the curves' extent\)"
    a = circle3d(20, (0, 0, 0), X, Y)
    with pytest.raises(GeometryError, match=msg):  # b passes through a vertex of a
        gauss_linking(a, [[1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [2.0, 0.0, 0.0]], True, True)
    with pytest.raises(GeometryError, match=msg):  # crossing segments
        gauss_linking([[-1, 0, 0], [1, 0, 0]], [[0, -1, 0], [0, 1, 0]], False, False)
    with pytest.raises(GeometryError, match=msg):  # an end point on the other segment
        gauss_linking([[0, 0, 0], [0, 0, 1]], [[-1, 0, 0], [1, 0, 0]], False, False)
    with pytest.raises(GeometryError, match=msg):  # identical curves
        gauss_linking(a, a, True, True)
    with pytest.raises(GeometryError, match=msg):
        gauss_linking_gradient([[-1, 0, 0], [1, 0, 0]], [[0, -1, 0], [0, 1, 0]], False, False)
    with pytest.raises(GeometryError, match=msg):
        gauss_linking_many(np.array([[[1.0, 0, -1.0], [1.0, 0.0, 1.0]]]), a)
    with pytest.raises(GeometryError, match="all points coincide"):
        gauss_linking([[1, 1, 1], [1, 1, 1]], [[1, 1, 1], [1, 1, 1]], False, False)
    # disjoint collinear and parallel segments are fine
    assert gauss_linking([[0, 0, 0], [1, 0, 0]], [[2, 0, 0], [3, 0, 0]], False, False) == 0.0
    assert gauss_linking([[0, 0, 0], [1, 0, 0]], [[0, 1e-3, 0], [1, 1e-3, 0]], False, False) == 0.0


def test_linking_parameter_errors():
    a = circle3d(10, (0, 0, 0), X, Y)
    with pytest.raises(ParameterError, match=r"curve_a must have shape \(n, 3\), got \(2, 10, 3\)"):
        gauss_linking(np.stack([a, a]), a)
    with pytest.raises(ParameterError, match=r"curve_b must have shape \(n, 3\), got \(10, 2\)"):
        gauss_linking(a, a[:, :2])
    with pytest.raises(ParameterError, match="curve_a must hold at least 2 points, got 1"):
        gauss_linking(a[:1], a + 5)
    with pytest.raises(ParameterError, match="curve_b contains non-finite values"):
        gauss_linking(a, np.full((3, 3), np.inf))
    with pytest.raises(ParameterError, match=r"curves must have shape \(k, n, 3\), got \(10, 3\)"):
        gauss_linking_many(a, a + 5)
    with pytest.raises(ParameterError, match=r"loop must have shape \(n, 3\)"):
        gauss_linking_many(a[None], np.ones((2, 4, 3)))


@pytest.mark.parametrize("n", [7, 8, 9, 1000, 100_003])
def test_long_curves_match_a_plain_signed_angle_sum(n):
    """The grouped-arctangent evaluation equals the plain sum of atan2 (both branches)."""
    rng = np.random.default_rng(n)
    t = np.linspace(0.0, 6 * np.pi, n)
    p = np.stack([np.cos(t), np.sin(t)], axis=1) * (1 + 0.1 * rng.normal(size=(n, 1)))
    rot = np.array([[np.cos(2.5), -np.sin(2.5)], [np.sin(2.5), np.cos(2.5)]])
    p[::5] = 0.3 * p[::5] @ rot.T  # some large jumps (angles beyond pi/16)
    c = rng.normal(size=2) * 0.01
    a = p - c
    ref = np.arctan2(
        a[:-1, 0] * a[1:, 1] - a[:-1, 1] * a[1:, 0], np.einsum("ij,ij->i", a[:-1], a[1:])
    ).sum() / (2 * np.pi)
    assert winding_number(p, c) == pytest.approx(ref, abs=1e-9)
    batch = np.stack([p, p[::-1], 2.0 * p])
    assert np.allclose(winding_number(batch, c * [[1], [1], [2]]), [ref, -ref, ref], atol=1e-9)


@pytest.mark.parametrize("n", [40, 1000, 40_000])
def test_long_curve_through_centre_is_a_geometry_error(n):
    """The degeneracy test of the grouped (large-input) winding path."""
    p = circle2d(n, turns=0.9, endpoint=True)
    k = n // 3
    through = p.copy()
    through[k], through[k + 1] = [-0.5, -0.25], [0.5, 0.25]  # a segment through the centre
    with pytest.raises(GeometryError, match="^curve passes through the winding centre"):
        winding_number(through)
    vertex = p.copy()
    vertex[k] = 0.0
    with pytest.raises(GeometryError, match="^curve passes through the winding centre"):
        winding_number(vertex, closed=True)
    with pytest.raises(GeometryError, match="^projected curve passes through the winding centre"):
        projected_winding(np.column_stack([through, np.ones(n)]), (0, 0, 0), Z)
    off = through.copy()
    off[k + 1] = [0.5, 0.25 + 1e-6]  # misses the centre by ~4e-7: defined, about half a turn
    assert np.isfinite(winding_number(off))


@pytest.mark.parametrize("unit", [1e-9, 1e-3, 1.0, 1e9])
@pytest.mark.parametrize("n", [30, 3000, 20_000])
def test_winding_at_any_length_scale(unit, n):
    p = circle2d(n, turns=2.25, endpoint=True) * [1.0, 0.5] * unit
    ref = np.array([2.25, -2.25])
    assert np.allclose(winding_number(np.stack([p, p[::-1]])), ref, atol=1e-9)
    assert np.allclose(winding_number(np.stack([p, p[::-1]]), closed=True), [2.0, -2.0], atol=1e-9)
    c3 = np.column_stack([p, np.full(n, unit)])
    assert projected_winding(c3, (0, 0, 0), Z) == pytest.approx(2.25, abs=1e-9)


def test_fast_kernel_falls_back_when_grouped_products_underflow():
    """Un-normalized coordinates of 1e-40 make products of 8 pair terms underflow to 0: the
    kernel must notice and evaluate those pairs one by one (same result)."""
    rng = np.random.default_rng(21)
    a = random_walk(rng, 60, step=0.1)
    b = random_walk(rng, 70, step=0.1, offset=(0.05, 0.0, 0.0))
    (pa, pb), _ = kern.normalize(a, b)
    ref = kern.linking_rows(pa, pb, block=4096)
    tiny = kern.linking_rows(pa * 1e-40, pb * 1e-40, block=4096)
    assert np.allclose(tiny, ref, atol=1e-12)


# ------------------------------------------------------------ small-input fast paths
# The fast paths must be invisible: bit-identical values and the same exceptions (type and
# message) as the general path, which is forced here by switching the fast path off.
def _outcome(f, *args, **kwargs):
    """("ok", value, warnings) or ("error", type, message, warnings) of a call."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            out = ("ok", f(*args, **kwargs))
        except Exception as e:  # noqa: BLE001 - the exception itself is compared
            out = ("error", type(e), str(e))
    return out + (sorted(f"{w.category.__name__}: {w.message}" for w in caught),)


def _assert_same_outcome(fast, general):
    assert fast[0] == general[0], (fast, general)
    assert fast[-1] == general[-1]  # the same warnings (usually none)
    if fast[0] == "error":
        assert fast == general
        return
    a, b = fast[1], general[1]
    for u, v in zip(a, b) if isinstance(a, tuple) else [(a, b)]:
        assert type(u) is type(v) and np.shape(u) == np.shape(v)
        assert np.array_equal(u, v, equal_nan=True), np.abs(np.subtract(u, v)).max()


@contextlib.contextmanager
def _general(monkeypatch, *paths):
    """Context in which the fast paths (module, name) always defer to the general path."""
    with monkeypatch.context() as m:
        for module, name in paths:
            m.setattr(module, name, lambda *a, **k: None)
        yield


def _degenerate_2d(rng, shape):
    """Random (..., n, 2) points at random scales, often degenerate in some way."""
    p = rng.normal(size=shape) * 10.0 ** rng.uniform(-7, 7 if rng.random() < 0.3 else 4)
    n = shape[-2]
    kind = rng.integers(12)
    k = int(rng.integers(n))
    if kind == 0:
        p[..., k, :] = 0.0  # a vertex on the centre
    elif kind == 1 and n > 1:
        k = min(k, n - 2)
        p[..., k + 1, :] = -p[..., k, :] * rng.uniform(0.1, 10.0)  # a segment through it
    elif kind == 2 and p.size:
        p[..., k, :] = 1e-12 * rng.normal(size=2) * np.abs(p).max()  # within the tolerance
    elif kind == 3 and n > 1:
        p[..., 1, :] = p[..., 0, :]  # a zero-length segment
    elif kind == 4 and p.size:
        p.flat[int(rng.integers(p.size))] = [np.nan, np.inf, -np.inf, 1e200][int(rng.integers(4))]
    elif kind == 5:
        p *= 1e-160  # under/overflow territory: the general path rescales
    return p


@pytest.mark.parametrize("seed", range(4))
def test_winding_fast_path_is_bit_identical_to_general_path(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(250):
        n = int(rng.integers(1, 12))
        shape = (n, 2) if rng.random() < 0.3 else (int(rng.integers(0, 4)), n, 2)
        p = _degenerate_2d(rng, shape)
        centre = [(0.0, 0.0), rng.normal(size=2) * 0.1, (np.nan, 0.0), np.zeros((1, 2)), [0.0, 0.0, 0.0]][
            int(rng.integers(5)) if rng.random() < 0.4 else 0
        ]
        cases.append((p, centre, bool(rng.integers(2))))
    fast = [
        [_outcome(f, p, c, closed) for f in (winding_number, winding_number_gradient)]
        for p, c, closed in cases
    ]
    with _general(monkeypatch, (wnd, "winding_small")):
        for (p, c, closed), got in zip(cases, fast):
            for f, out in zip((winding_number, winding_number_gradient), got):
                _assert_same_outcome(out, _outcome(f, p, c, closed))
    n_fast = sum(
        wnd.winding_small(p, None if c == (0.0, 0.0) else c, closed, True) is not None
        for p, c, closed in cases
        if isinstance(c, tuple)
    )
    assert n_fast > 40  # the comparison exercised the fast path


def _random_basis(rng, normal):
    e = plane_basis(normal)
    ang = rng.uniform(0, 2 * np.pi)
    basis = np.stack([np.cos(ang) * e[0] + np.sin(ang) * e[1], -np.sin(ang) * e[0] + np.cos(ang) * e[1]])
    kind = rng.integers(8)
    if kind == 0:
        return basis[::-1]  # left-handed
    if kind == 1:  # |e_k|^2 - 1 = 1.04e-5: just beyond np.allclose's diagonal tolerance 1.001e-5
        return basis * (1 + 0.52e-5)
    if kind == 2:  # |e_k|^2 - 1 = 0.9e-5: just inside it
        return basis * (1 + 0.45e-5)
    if kind == 3:
        return basis + 1.5e-8 * rng.normal(size=(2, 3))  # off-diagonal / normal beyond 1e-8
    if kind == 4:
        return None
    return basis


@pytest.mark.parametrize("seed", range(3))
def test_projected_winding_fast_path_is_bit_identical_to_general_path(seed, monkeypatch):
    rng = np.random.default_rng(100 + seed)
    cases = []
    for _ in range(150):
        n = int(rng.integers(1, 10))
        shape = (n, 3) if rng.random() < 0.3 else (int(rng.integers(0, 4)), n, 3)
        x = rng.normal(size=shape) * 10.0 ** rng.uniform(-6, 6)
        if x.size and rng.random() < 0.1:
            x.flat[int(rng.integers(x.size))] = np.nan
        origin = rng.normal(size=3) * 0.1 * (np.abs(x).max() if x.size else 1.0)
        normal = rng.normal(size=3) * 10.0 ** rng.uniform(-3, 3)
        basis = _random_basis(rng, normal)
        if rng.random() < 0.05:
            normal = np.zeros(3)
        if rng.random() < 0.2 and x.size:  # a curve through the origin's normal line
            x[..., 0, :] = origin + rng.normal() * normal
        cases.append((x, origin, normal, basis, bool(rng.integers(2)), bool(rng.integers(2))))
    fast = [_outcome(projected_winding, x, o, nv, e, closed, g) for x, o, nv, e, closed, g in cases]
    with _general(monkeypatch, (prj, "_projected_small"), (wnd, "winding_small")):
        for case, got in zip(cases, fast):
            _assert_same_outcome(got, _outcome(projected_winding, *case))
    assert sum(prj._projected_small(*c) is not None for c in cases) > 25


def test_small_plane_basis_is_bit_identical():
    rng = np.random.default_rng(5)
    for k in range(500):
        n = rng.normal(size=3) * 10.0 ** rng.uniform(-4, 4)
        if k % 5 == 0:
            n[int(rng.integers(3))] = 0.0
        if k % 7 == 0:
            n[int(rng.integers(3))] = -n[int(rng.integers(3))]  # ties in |n_k|
        unit = n / np.linalg.norm(n)
        assert np.array_equal(prj._plane_basis_small(unit), plane_basis(unit))


def _random_linking_pair(rng):
    a = random_walk(rng, int(rng.integers(1, 10)))
    b = random_walk(rng, int(rng.integers(1, 30)), offset=rng.normal(size=3))
    kind = rng.integers(8)
    if kind == 0 and len(a) > 1 and len(b) > 1:
        b[1] = a[0] + rng.uniform() * (a[1] - a[0])  # touching
    elif kind == 1:
        b = a.copy()  # identical curves
    elif kind == 2:
        a[:] = a[:1]  # all points of a coincide (zero-length segments)
        b[:] = a[0]
    elif kind == 3:
        a[0, 0] = [np.nan, np.inf, 1e200][int(rng.integers(3))]
    elif kind == 4:
        a = a[:, :2]  # bad shape
    return a, b


@pytest.mark.parametrize("seed", range(3))
def test_linking_fast_front_is_bit_identical_to_general_path(seed, monkeypatch):
    rng = np.random.default_rng(200 + seed)
    cases = [(*_random_linking_pair(rng), bool(rng.integers(2)), bool(rng.integers(2))) for _ in range(120)]
    many = []
    for _ in range(60):
        loop = random_walk(rng, int(rng.integers(2, 40)), offset=rng.normal(size=3))
        curves = random_walk(rng, 8 * int(rng.integers(0, 4))).reshape(-1, 8, 3)
        if len(curves) and rng.random() < 0.2:
            curves[0, 3] = loop[0]  # a curve through the loop
        if rng.random() < 0.05:
            curves = curves[..., :2]
        many.append((curves, loop, bool(rng.integers(2)), bool(rng.integers(2))))
    fns = (gauss_linking, gauss_linking_gradient)
    fast = [[_outcome(f, *c) for f in fns] for c in cases]
    fast_many = [_outcome(gauss_linking_many, *c) for c in many]
    with _general(monkeypatch, (lnk, "_normalized_small")):
        for case, got in zip(cases, fast):
            for f, out in zip(fns, got):
                _assert_same_outcome(out, _outcome(f, *case))
        for case, got in zip(many, fast_many):
            _assert_same_outcome(got, _outcome(gauss_linking_many, *case))


def test_small_pair_kernel_is_bit_identical_to_plain_block_pairs():
    """_small_rows (the small-input kernel) = the per-pair _block_pairs evaluation, bit for
    bit, including the touching test and its error."""
    rng = np.random.default_rng(6)
    for k in range(300):
        a = random_walk(rng, int(rng.integers(2, 20)))
        b = random_walk(rng, int(rng.integers(2, 40)), offset=rng.normal(size=3) * 0.5)
        if k % 10 == 0:
            b[1] = 0.5 * (a[0] + a[1])
        (P, Q), _ = kern.normalize(a, b)
        s, t = P[1:] - P[:-1], Q[1:] - Q[:-1]

        def plain(P=P, Q=Q, s=s, t=t):
            _, _, N, D1, D2 = kern.block_pairs(P, Q, s, t, 0, len(s), 0, len(t))
            kern.check_touching(P, Q, s, t, 0, len(s), 0, len(t), N)
            return (np.arctan2(N, D1) + np.arctan2(N, D2)).sum(axis=1)

        _assert_same_outcome(_outcome(kern._small_rows, P, Q, s, t), _outcome(plain))


def test_fast_paths_raise_no_numpy_warnings_on_bad_input():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for bad in ([[np.inf, 0.0], [-np.inf, 1.0]], [[np.nan, 0.0], [1.0, 1.0]]):
            with pytest.raises(ParameterError, match="^points_2d contains non-finite values$"):
                winding_number_gradient(bad)
        with pytest.raises(ParameterError, match="^center contains non-finite values$"):
            winding_number([[1.0, 0.0], [0.0, 1.0]], center=(np.inf, 0.0))
        with pytest.raises(ParameterError, match="^curves contains non-finite values$"):
            projected_winding([[np.inf, 0, 0], [-np.inf, 1, 0]], (0, 0, 0), Z, basis=(X, Y))
        with pytest.raises(ParameterError, match="^curve_a contains non-finite values$"):
            gauss_linking([[np.inf, 0, 0], [-np.inf, 1, 0]], circle3d(5, (0, 0, 0), X, Y))


def test_controller_sized_inputs_take_the_fast_paths():
    """The grasp controller's calls (2 curves x 8 points) must not fall back to the general
    path, else the fast paths would be dead code for their purpose."""
    rng = np.random.default_rng(7)
    curves = rng.normal(size=(2, 8, 3)) * 0.05
    origin, normal = np.array([0.01, 0.0, 0.02]), np.array([0.3, -0.2, 1.0])
    basis = plane_basis(normal)
    uv = (curves - origin) @ basis.T
    assert wnd.winding_small(uv, None, False, True) is not None
    assert prj._projected_small(curves, origin, normal, basis, False, True) is not None
    assert prj._projected_small(curves, origin, normal, None, False, False) is not None
    loop = circle3d(25, (0.3, 0, 0), X, Y, radius=0.1)
    assert lnk._normalized_small((curves.reshape(-1, 3), loop), (False, True)) is not None
    w, g = winding_number_gradient(uv)
    assert_grad_close(g, np.stack([central_fd(winding_number, uv)[k, k] for k in range(2)]))
