"""Shortest loops: brute-force optimality of exact mode, simple cycles, H1 independence,
rigid-motion invariance, segment frames, graspable filter, result schema and errors."""

import json

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from topo_drake.errors import GeometryError, ParameterError
from topo_drake.topology import (
    DelaunayFiltration,
    Loop,
    betti_numbers,
    filtered_delaunay,
    find_loops,
    graspable_filter,
    min_inner_diameter,
    segment_frames,
    shortest_loops,
)
from topo_drake.topology.edge_limit import INSTANT_RATIO, _free_window, class_plateaus, tangency


# ----------------------------------------------------------------------------- helpers
def _rank2(rows: list[int]) -> int:
    """Rank over Z/2 of integer bit-set rows (independent of the code under test)."""
    pivots = {}
    for r in rows:
        while r:
            top = r.bit_length() - 1
            if top not in pivots:
                pivots[top] = r
                break
            r ^= pivots[top]
    return len(pivots)


def _edge_index(cx):
    return {tuple(e): i for i, e in enumerate(cx.edges.tolist())}


def _chain(cycle_vertices, eidx) -> int:
    c = 0
    for a, b in zip(cycle_vertices, np.roll(cycle_vertices, -1)):
        c ^= 1 << eidx[(min(a, b), max(a, b))]
    return c


def _boundaries(cx, eidx) -> list[int]:
    out = []
    for a, b, c in cx.triangles.tolist():
        out.append((1 << eidx[(a, b)]) ^ (1 << eidx[(a, c)]) ^ (1 << eidx[(b, c)]))
    return out


def _h1_rank(cycles: list[int], bnd: list[int], rb: int) -> int:
    return _rank2(bnd + cycles) - rb


def _all_simple_cycles(cx):
    """Every simple cycle (as a vertex list) of the complex's graph, by DFS from its
    smallest vertex (tiny graphs only)."""
    n = len(cx.points)
    adj = [[] for _ in range(n)]
    for a, b in cx.edges.tolist():
        adj[a].append(b)
        adj[b].append(a)
    cycles = []
    for s in range(n):
        stack = [(s, [s])]
        while stack:
            v, path = stack.pop()
            for w in adj[v]:
                if w == s and len(path) >= 3 and path[1] < path[-1]:
                    cycles.append(path[:])
                elif w > s and w not in path:
                    stack.append((w, path + [w]))
    return cycles


def _length(points, cyc):
    v = points[cyc]
    return float(np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1).sum())


def _tiny_complexes():
    out = []
    for seed in range(60):
        rng = np.random.default_rng(seed)
        t = np.sort(rng.uniform(0, 2 * np.pi, 13))
        p = np.c_[np.cos(t), np.sin(t), rng.normal(0, 0.15, 13)] * 0.05
        p += rng.normal(0, 0.008, p.shape)
        f = DelaunayFiltration(p)
        for q in (0.35, 0.45, 0.55):
            cx = f.complex(float(np.quantile(f.edge_length, q)))
            b1 = betti_numbers(cx)[1]
            if 1 <= b1 and len(cx.edges) <= 30:
                out.append(cx)
                break
        if len(out) >= 6:
            break
    return out


TINY = _tiny_complexes()


def _torus_cloud(n=900, seed=0):
    mesh = trimesh.creation.torus(0.1, 0.03)
    p, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return p + np.random.default_rng(seed).normal(0, 0.003, p.shape)


def _two_ring_cloud(n=1200, seed=0):
    a = trimesh.creation.torus(0.06, 0.015)
    b = trimesh.creation.torus(0.05, 0.015)
    b.apply_translation([0.16, 0, 0])
    mesh = trimesh.util.concatenate([a, b])
    p, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return p + np.random.default_rng(seed).normal(0, 0.002, p.shape)


# ----------------------------------------------------------------------------- optimality
def test_tiny_complexes_were_found():
    assert len(TINY) >= 4


@pytest.mark.parametrize("k", range(6))
def test_exact_equals_brute_force_shortest_basis(k):
    if k >= len(TINY):
        pytest.skip("fewer tiny complexes")
    cx = TINY[k]
    eidx = _edge_index(cx)
    bnd = _boundaries(cx, eidx)
    rb = _rank2(bnd)
    b1 = betti_numbers(cx)[1]
    # brute force: matroid greedy over every simple cycle, shortest first
    cycles = sorted(_all_simple_cycles(cx), key=lambda c: _length(cx.points, c))
    chosen, best = [], []
    for c in cycles:
        ch = _chain(c, eidx)
        if _h1_rank(chosen + [ch], bnd, rb) == len(chosen) + 1:
            chosen.append(ch)
            best.append(_length(cx.points, c))
        if len(chosen) == b1:
            break
    loops = shortest_loops(cx, exact=True)
    assert len(loops) == b1
    assert np.allclose(sorted(lp.length for lp in loops), best, rtol=1e-9)


# ----------------------------------------------------------------------------- structure
@pytest.mark.parametrize("cloud,L", [(_torus_cloud(), 0.05), (_two_ring_cloud(), 0.03)])
@pytest.mark.parametrize("exact", [False, True])
def test_loops_are_independent_simple_cycles_of_complex_edges(cloud, L, exact):
    cx = filtered_delaunay(cloud, L)
    b1 = betti_numbers(cx)[1]
    loops = shortest_loops(cx, exact=exact)
    assert len(loops) == b1 >= 1
    eidx = _edge_index(cx)
    for lp in loops:
        idx = lp.indices.tolist()
        assert len(set(idx)) == len(idx) >= 3  # simple
        for a, b in zip(idx, idx[1:] + idx[:1]):
            assert (min(a, b), max(a, b)) in eidx  # edges of the complex
        assert np.allclose(lp.vertices, cx.points[lp.indices])
        assert np.isclose(lp.length, _length(cx.points, idx))
    bnd = _boundaries(cx, eidx)
    assert _h1_rank([_chain(lp.indices.tolist(), eidx) for lp in loops], bnd, _rank2(bnd)) == b1


def test_fast_mode_is_close_to_exact_and_check_exact_reports_it():
    res = find_loops(_two_ring_cloud(), epsilon=0.03, check_exact=True)
    ce = res.check_exact
    assert ce["ratio"] >= 1 - 1e-12
    assert ce["ratio"] < 1.05
    assert np.isclose(ce["fast_total"], sum(lp.length for lp in res.loops))


def test_rigid_motion_invariance_of_lengths():
    p = _two_ring_cloud(seed=2)
    R = Rotation.random(random_state=7).as_matrix()
    q = p @ R.T + np.array([0.3, -1.2, 0.7])
    a = find_loops(p, epsilon=0.03, exact=True)
    b = find_loops(q, epsilon=0.03, exact=True)
    assert a.betti == b.betti
    assert np.allclose([lp.length for lp in a.loops], [lp.length for lp in b.loops], rtol=1e-9)
    c = find_loops(p, epsilon="auto")
    d = find_loops(q, epsilon="auto")
    assert np.isclose(c.epsilon, d.epsilon) and len(c.loops) == len(d.loops) == 2


# ----------------------------------------------------------------------------- frames
def test_segment_frames_are_orthonormal_and_point_inwards():
    t = np.linspace(0, 2 * np.pi, 17)[:-1]
    X = np.c_[0.05 * np.cos(t), 0.03 * np.sin(t), 0.01 * np.sin(2 * t)]
    fr = segment_frames(X)
    Xn = np.roll(X, -1, axis=0)
    assert np.allclose(fr.M, (X + Xn) / 2)
    assert np.allclose(fr.centre, X.mean(axis=0))
    assert np.allclose(fr.T, (Xn - X) / np.linalg.norm(Xn - X, axis=1, keepdims=True))
    B = np.stack([fr.T, fr.V1, fr.V2], axis=2)
    assert np.allclose(np.einsum("sji,sjk->sik", B, B), np.eye(3))  # orthonormal frames
    assert np.allclose(np.linalg.det(B), 1.0)  # right-handed: V2 = T x V1
    assert np.all(np.einsum("ij,ij->i", fr.V1, fr.centre - fr.M) > 0)  # towards the centre
    assert not fr.fallback.any()


def test_segment_frames_degenerate_centre_on_tangent_line():
    X = np.array([[-1.0, 0, 0], [1.0, 0, 0], [0.6, 1, 0], [-0.2, -1, 0]]) * 0.05
    fr = segment_frames(X)  # centre (0,0,0) lies on segment 0's line
    assert fr.fallback[0] and not fr.fallback[1:].any()
    assert np.isclose(np.linalg.norm(fr.V1[0]), 1) and abs(fr.V1[0] @ fr.T[0]) < 1e-12
    assert np.allclose(fr.V2, np.cross(fr.T, fr.V1))


def test_segment_frames_errors():
    with pytest.raises(GeometryError, match="at least 3 vertices"):
        segment_frames(np.zeros((2, 3)))
    with pytest.raises(GeometryError, match="zero-length segment"):
        segment_frames(np.array([[0, 0, 0], [0, 0, 0], [1.0, 0, 0]]))


# ----------------------------------------------------------------------------- graspable
def test_min_inner_diameter_of_a_circle_and_the_filter():
    t = np.linspace(0, 2 * np.pi, 65)[:-1]
    for r in (0.01, 0.05):
        X = np.c_[r * np.cos(t), r * np.sin(t), np.zeros_like(t)]
        assert np.isclose(min_inner_diameter(X), 2 * r * np.cos(np.pi / 64))
    small = Loop(
        vertices=np.c_[0.01 * np.cos(t), 0.01 * np.sin(t), 0 * t], indices=np.arange(64), length=0.063
    )
    big = Loop(vertices=np.c_[0.05 * np.cos(t), 0.05 * np.sin(t), 0 * t], indices=np.arange(64), length=0.31)
    out = graspable_filter([small, big], hand_min_diameter=0.03)
    assert len(out) == 2  # reported, not dropped
    assert not small.graspable and small.reason == "inner diameter 20 mm < hand minimum 30 mm"
    assert big.graspable and big.reason == ""
    with pytest.raises(ParameterError, match="hand_min_diameter must be a non-negative number"):
        graspable_filter([small], hand_min_diameter=-1)


# ----------------------------------------------------------------------------- result
def test_result_schema_and_summary():
    res = find_loops(_torus_cloud(), epsilon=0.05, hand_min_diameter=0.05)
    d = json.loads(json.dumps(res.to_dict()))
    assert d["points"] == 900 and d["epsilon"] == 0.05 and d["epsilon_mode"] == "fixed"
    assert d["betti"][:2] == [1, 1] and d["betti"] == list(res.betti)
    assert set(d["seconds"]) >= {"complex", "homology", "loops", "total"}
    (lp,) = d["loops"]
    assert {
        "length",
        "vertices",
        "graspable",
        "reason",
        "vertex_count",
        "indices",
        "min_inner_diameter",
    } <= set(lp)
    assert len(lp["vertices"]) == lp["vertex_count"] and len(lp["vertices"][0]) == 3
    lines = res.summary_lines()
    assert lines[0] == "points: 900"
    assert lines[1].startswith("edge limit: 5.00 cm (fixed)")
    assert lines[2] == f"betti: b0=1 b1=1 b2={res.betti[2]}, regime: {res.regime}"
    assert d["regime"] == res.regime in ("solid", "surface") and d["b2"] == res.betti[2]
    assert lines[3].startswith("loop 0: length") and "vertices, graspable" in lines[3]
    assert lines[-1].startswith("seconds: complex")


def test_no_loops_gives_an_empty_list_and_a_message():
    s = trimesh.creation.icosphere(3, 0.06)
    p, _ = trimesh.sample.sample_surface(s, 800, seed=0)
    res = find_loops(p + np.random.default_rng(0).normal(0, 0.002, p.shape))
    assert res.loops == [] and res.to_dict()["loops"] == []
    assert "no loops found" in res.summary_lines()


@pytest.mark.parametrize("eps", ["abc", -0.01, 0, float("nan"), "-1"])
def test_bad_epsilon(eps):
    with pytest.raises(ParameterError, match="must be|edge limit must be a positive number"):
        find_loops(_torus_cloud(200), epsilon=eps)


def test_bad_parameters():
    p = _torus_cloud(200)
    with pytest.raises(ParameterError, match="hand_min_diameter must be a non-negative number in metres"):
        find_loops(p, epsilon=0.05, hand_min_diameter="wide")
    with pytest.raises(ParameterError, match="n_roots must be a positive integer"):
        shortest_loops(filtered_delaunay(p, 0.05), n_roots=0)
    with pytest.raises(ParameterError, match="epsilon must be 'auto' or a positive edge limit in metres"):
        find_loops(p, epsilon="abc")


def test_paper_epsilon_and_persistence_data():
    res = find_loops(_torus_cloud(), epsilon="paper")
    assert res.epsilon == 0.04
    pers = res.persistence()
    assert len(pers.births) == len(pers.deaths) > 0 and np.all(pers.deaths > pers.births)
    # classes alive at the edge limit = b1
    alive = (pers.births <= res.epsilon) & (pers.deaths > res.epsilon)
    assert alive.sum() == res.betti[1]


def test_plots_write_pngs(tmp_path):
    from topo_drake.report import save_figure
    from topo_drake.topology.plot import plot_loops, plot_persistence

    res = find_loops(_torus_cloud(600), epsilon="auto")
    a = save_figure(plot_loops(res), tmp_path / "loops.png")
    b = save_figure(plot_persistence(res), tmp_path / "pers.png")
    for f in (a, b):
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 10000


# ----------------------------------------------------------------------------- auto scale
def test_free_window_avoids_instantaneous_classes():
    ib, idd = np.array([0.012, 0.0135, 0.03]), np.array([0.0125, 0.016, 0.031])
    lo, hi = _free_window(0.010, 0.020, ib, idd)  # free: [10, 12), [12.5, 13.5), [16, 20)
    assert (lo, hi) == (0.016, 0.020)
    assert _free_window(0.010, 0.020, np.zeros(0), np.zeros(0)) == (0.010, 0.020)
    assert _free_window(0.014, 0.015, ib, idd) is None  # inside [13.5, 16)


def test_plateau_counts_plus_set_aside_classes_equal_betti_curve():
    f = DelaunayFiltration(_torus_cloud())
    pl = class_plateaus(f)
    peak = pl.lo[pl.peak]
    # set aside: instantaneous, or born late (well above the noise peak)
    late = pl.instant_deaths >= INSTANT_RATIO * pl.instant_births
    assert np.all(pl.instant_births[late] > peak)
    mid = np.sqrt(pl.lo * pl.hi)

    def alive(b, d):
        return ((b[None, :] <= mid[:, None]) & (d[None, :] > mid[:, None])).sum(axis=1)

    aside = alive(pl.instant_births, pl.instant_deaths) + alive(pl.surface_births, pl.surface_deaths)
    b1 = np.array([betti_numbers(f.complex(L))[1] for L in mid])
    assert np.array_equal(pl.count + aside, b1)
    assert np.all(pl.hi[:-1] == pl.lo[1:]) and pl.count[-1] == 0


def test_auto_limit_is_inside_the_chosen_window_with_b1_equal_to_its_count():
    res = find_loops(_torus_cloud())
    s = res.scale
    assert s.tier == "stable" and s.b1 == 1 == len(res.loops) and s.regime == "solid" == res.regime
    assert s.plateau[0] <= s.window[0] < res.epsilon < s.window[1] <= s.plateau[1]
    assert s.plateau[1] / s.plateau[0] >= 1.5
    assert set(s.to_dict()) >= {"limit", "plateau", "window", "b1", "rule", "tier", "regime", "noise_peak"}


def test_tangency_separates_a_tunnel_from_a_gap():
    rng = np.random.default_rng(0)
    # a plane z = 0 sampled densely: a loop lying in it is tangent (value near 1)
    plane = np.c_[rng.uniform(-0.1, 0.1, (3000, 2)), rng.normal(0, 0.001, 3000)]
    t = np.linspace(0, 2 * np.pi, 9)[:-1]
    ring = np.c_[0.02 * np.cos(t), 0.02 * np.sin(t), np.zeros_like(t)]
    assert tangency(plane, ring) > 0.9
    # a cylinder around the z axis: the loop around its hole has the normals in its plane
    a, z = rng.uniform(0, 2 * np.pi, 3000), rng.uniform(-0.05, 0.05, 3000)
    cyl = np.c_[0.02 * np.cos(a), 0.02 * np.sin(a), z]
    assert tangency(cyl, ring) < 0.1
