"""Filtered Delaunay complex: exact filtering rule, faces, boundary surface, errors."""

import itertools

import numpy as np
import pytest
from scipy.spatial import Delaunay

from topo_drake.errors import ParameterError, PointCloudError
from topo_drake.topology import DelaunayFiltration, filtered_delaunay


def _cloud(n=300, seed=0):
    return np.random.default_rng(seed).normal(size=(n, 3)) * 0.05


def _brute(points, L):
    """Simplices of the Delaunay triangulation whose every edge is <= L, by enumeration."""
    tets = np.sort(Delaunay(points).simplices, axis=1)

    def ok(s):
        return all(np.linalg.norm(points[a] - points[b]) <= L for a, b in itertools.combinations(s, 2))

    faces = {k: set() for k in (2, 3, 4)}
    for t in tets.tolist():
        for k in (2, 3, 4):
            for s in itertools.combinations(t, k):
                faces[k].add(s)
    return {k: {s for s in v if ok(s)} for k, v in faces.items()}


@pytest.mark.parametrize("L", [0.02, 0.04, 0.08])
def test_keeps_exactly_the_short_simplices(L):
    p = _cloud()
    cx = filtered_delaunay(p, L)
    ref = _brute(p, L)
    assert set(map(tuple, cx.edges.tolist())) == ref[2]
    assert set(map(tuple, cx.triangles.tolist())) == ref[3]
    assert set(map(tuple, cx.tetrahedra.tolist())) == ref[4]
    for arr in (cx.edges, cx.triangles, cx.tetrahedra):
        assert np.all(np.diff(arr, axis=1) > 0)  # sorted vertex ids per simplex


def test_dangling_triangles_and_edges_exist():
    # kept triangles / edges may be faces of no kept tetrahedron
    cx = filtered_delaunay(_cloud(), 0.03)
    in_tet = {s for t in cx.tetrahedra.tolist() for s in itertools.combinations(t, 3)}
    assert any(tuple(t) not in in_tet for t in cx.triangles.tolist())


def test_filtration_values_and_edge_lookup():
    p = _cloud()
    f = DelaunayFiltration(p)
    e = f.edges
    assert np.allclose(f.edge_length, np.linalg.norm(p[e[:, 0]] - p[e[:, 1]], axis=1))
    tv = np.max(
        [
            np.linalg.norm(p[f.triangles[:, i]] - p[f.triangles[:, j]], axis=1)
            for i, j in [(0, 1), (0, 2), (1, 2)]
        ],
        axis=0,
    )
    assert np.allclose(f.triangle_value, tv)
    assert np.array_equal(f.edge_id(e[:, 1], e[:, 0]), np.arange(len(e)))
    # every interior triangle has two tetrahedra, each hull triangle one
    hull = np.sort(Delaunay(p).convex_hull, axis=1)
    assert (f.triangle_tets[:, 1] < 0).sum() == len(hull)


def test_triangle_edges_and_tetrahedra_are_the_triangles_own():
    """Each triangle's edge ids name its pairs (a,b), (a,c), (b,c); its tetrahedra contain it;
    each tetrahedron's value is its longest edge, by direct enumeration."""
    p = _cloud(400, seed=3)
    f = DelaunayFiltration(p)
    t = f.triangles
    for k, (i, j) in enumerate([(0, 1), (0, 2), (1, 2)]):
        assert np.array_equal(f.edges[f.triangle_edges[:, k]], t[:, [i, j]])
    for side in (0, 1):
        inside = f.triangle_tets[:, side] >= 0
        tets = f.tetrahedra[f.triangle_tets[inside, side]]
        assert all(set(a) <= set(b) for a, b in zip(t[inside].tolist(), tets.tolist()))
    longest = np.max(
        [
            np.linalg.norm(p[f.tetrahedra[:, i]] - p[f.tetrahedra[:, j]], axis=1)
            for i, j in itertools.combinations(range(4), 2)
        ],
        axis=0,
    )
    assert np.allclose(f.tetrahedron_value, longest)


def test_boundary_surface_of_a_solid_ball_is_closed():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(400, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    p *= rng.uniform(0, 1, (400, 1)) ** (1 / 3) * 0.05
    cx = filtered_delaunay(p, 1.0)  # every simplex: the convex hull
    surf = cx.boundary_surface()
    hull = np.sort(Delaunay(p).convex_hull, axis=1)
    assert set(map(tuple, np.sort(surf.faces, axis=1).tolist())) == set(map(tuple, hull.tolist()))
    assert surf.is_watertight
    assert surf.volume > 0  # outward orientation


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "x", None])
def test_bad_edge_limit(bad):
    with pytest.raises(ParameterError, match="edge limit must be a positive number"):
        filtered_delaunay(_cloud(50), bad)


def test_bad_points():
    with pytest.raises(PointCloudError, match=r"shape \(N, 3\)"):
        filtered_delaunay(np.zeros((10, 2)), 0.1)
    with pytest.raises(PointCloudError, match="at least 5 points"):
        filtered_delaunay(np.zeros((4, 3)), 0.1)
    with pytest.raises(PointCloudError, match="NaN or infinite"):
        filtered_delaunay(np.full((10, 3), np.nan), 0.1)
    flat = np.c_[np.random.default_rng(0).normal(size=(20, 2)), np.zeros(20)]
    with pytest.raises(PointCloudError, match="Delaunay tetrahedralization failed"):
        filtered_delaunay(flat, 0.1)


def test_spatially_sorted_qhull_input_gives_the_same_triangulation():
    from topo_drake.topology.complex import SPATIAL_SORT_MIN

    p = np.random.default_rng(5).normal(size=(SPATIAL_SORT_MIN + 500, 3))
    f = DelaunayFiltration(p)  # sorted before qhull, vertex ids mapped back
    ref = np.sort(Delaunay(p).simplices, axis=1)
    assert set(map(tuple, f.tetrahedra.tolist())) == set(map(tuple, ref.tolist()))
    assert np.allclose(f.edge_length, np.linalg.norm(p[f.edges[:, 0]] - p[f.edges[:, 1]], axis=1))


@pytest.mark.parametrize("bound", [50, 1 << 20, 1 << 62])
def test_sort_keys_is_a_stable_argsort(bound):
    """Packed (key, position) sort and its argsort fallback (keys too wide to pack) give the
    stable order, ties by position."""
    from topo_drake.topology.complex import sort_keys

    keys = np.random.default_rng(3).integers(0, min(bound, 1 << 40), 20000)
    keys[::7] = keys[0]  # many ties
    sk, order = sort_keys(keys, bound)
    assert np.array_equal(order, np.argsort(keys, kind="stable"))
    assert np.array_equal(sk, np.sort(keys))
