"""Z/2 homology: Betti numbers against gudhi, annotation validity, persistence against gudhi."""

import gudhi
import numpy as np
import pytest
import trimesh

from topo_drake.topology import DelaunayFiltration, annotation, betti_curve, betti_numbers, h1_persistence


def _gudhi_tree(cx):
    st = gudhi.SimplexTree()
    for v in range(len(cx.points)):
        st.insert([v])
    for arr in (cx.edges, cx.triangles, cx.tetrahedra):
        for s in arr.tolist():
            st.insert(s)
    return st


def _gudhi_betti(cx):
    st = _gudhi_tree(cx)
    st.compute_persistence(homology_coeff_field=2, persistence_dim_max=True)
    b = st.betti_numbers() + [0, 0, 0]
    return tuple(b[:3])


def _clouds():
    """Random clouds of several kinds: noisy tori, spheres, uniform blobs, two blobs."""
    torus = trimesh.creation.torus(0.1, 0.03)
    sphere = trimesh.creation.icosphere(3, 0.06)
    out = []
    for seed in range(24):
        rng = np.random.default_rng(seed)
        kind = seed % 4
        n = int(rng.integers(150, 400))
        if kind == 0:
            p, _ = trimesh.sample.sample_surface(torus, n, seed=seed)
        elif kind == 1:
            p, _ = trimesh.sample.sample_surface(sphere, n, seed=seed)
        elif kind == 2:
            p = rng.uniform(-0.05, 0.05, (n, 3))
        else:
            p = np.r_[rng.normal(0, 0.02, (n // 2, 3)), rng.normal(0.15, 0.02, (n - n // 2, 3))]
        out.append(p + rng.normal(0, 0.003, p.shape))
    return out


CLOUDS = _clouds()


@pytest.mark.parametrize("i", range(len(CLOUDS)))
def test_betti_numbers_equal_gudhi(i):
    p = CLOUDS[i]
    f = DelaunayFiltration(p)
    q = np.quantile(f.edge_length, [0.05, 0.2, 0.4, 0.7])
    for L in q:
        cx = f.complex(L)
        assert betti_numbers(cx) == _gudhi_betti(cx), L


@pytest.mark.parametrize("i", range(0, len(CLOUDS), 3))
def test_annotation_kills_boundaries_and_has_rank_b1(i):
    f = DelaunayFiltration(CLOUDS[i])
    for L in np.quantile(f.edge_length, [0.2, 0.5]):
        cx = f.complex(L)
        a = annotation(cx)
        b1 = betti_numbers(cx)[1]
        assert a.b1 == b1
        # every triangle boundary is null-homologous: XOR of its edges' vectors is zero
        tri = a.words[f.triangle_edges[cx.triangle_mask]]
        assert not np.bitwise_xor.reduce(tri, axis=1).any()
        # non-kept edges carry nothing
        assert not a.words[~cx.edge_mask].any()
        # the annotation is onto (Z/2)^b1: each basis bit is used by some edge
        if b1:
            bits = np.unpackbits(np.bitwise_or.reduce(a.words, axis=0).view(np.uint8), bitorder="little")
            assert bits[:b1].all() and not bits[b1:].any()


def test_betti_curve_matches_pointwise():
    f = DelaunayFiltration(CLOUDS[0])
    Ls = np.quantile(f.edge_length, np.linspace(0.01, 0.99, 12))
    bc = betti_curve(f, Ls)
    for L, b0, b1, b2 in zip(Ls, bc.b0, bc.b1, bc.b2):
        assert (b0, b1, b2) == _gudhi_betti(f.complex(L))


def _gudhi_h1(f) -> np.ndarray:
    """gudhi's Z/2 H1 intervals (k, 2) of the same filtration (births < deaths), sorted."""
    st = gudhi.SimplexTree()
    for v in range(f.n_points):
        st.insert([v], 0.0)
    for arr, val in (
        (f.edges, f.edge_length),
        (f.triangles, f.triangle_value),
        (f.tetrahedra, f.tetrahedron_value),
    ):
        for s, x in zip(arr.tolist(), val.tolist()):
            st.insert(s, x)
    st.make_filtration_non_decreasing()
    st.compute_persistence(homology_coeff_field=2)
    return np.array(sorted((b, d) for b, d in st.persistence_intervals_in_dimension(1) if d > b))


@pytest.mark.parametrize("i", [0, 1, 2, 3, 4, 5, 8, 13])
def test_h1_persistence_equals_gudhi(i):
    f = DelaunayFiltration(CLOUDS[i])
    ref = _gudhi_h1(f)
    P = h1_persistence(f)
    ours = np.array(sorted(zip(P.births, P.deaths)))
    assert ours.shape == ref.shape
    assert np.allclose(ours, ref)
    # the recorded birth edge / death triangle carry the birth / death values
    assert np.array_equal(f.edge_length[P.birth_edges], P.births)
    assert np.array_equal(f.triangle_value[P.death_triangles], P.deaths)


def test_persistence_alive_counts_equal_betti_curve():
    f = DelaunayFiltration(CLOUDS[0])
    P = h1_persistence(f)
    Ls = np.quantile(f.edge_length, np.linspace(0.01, 0.99, 40))
    bc = betti_curve(f, Ls)
    assert [int(P.alive(L).sum()) for L in Ls] == bc.b1.tolist()


def test_h1_persistence_of_a_uniform_blob_equals_gudhi():
    """A uniform blob: many classes, long reductions (most columns are not apparent pairs)."""
    f = DelaunayFiltration(np.random.default_rng(7).uniform(-0.05, 0.05, (600, 3)))
    ref = _gudhi_h1(f)
    P = h1_persistence(f)
    assert len(ref) > 50
    assert np.allclose(np.array(sorted(zip(P.births, P.deaths))), ref)
    assert np.count_nonzero(f._reduction.start >= 0) > 50  # many columns were reduced


def _check_annotation(cx):
    a = annotation(cx)
    b1 = betti_numbers(cx)[1]
    assert a.b1 == b1
    f = cx.filtration
    assert not np.bitwise_xor.reduce(a.words[f.triangle_edges[cx.triangle_mask]], axis=1).any()
    assert not a.words[~cx.edge_mask].any()
    if b1:
        bits = np.unpackbits(np.bitwise_or.reduce(a.words, axis=0).view(np.uint8), bitorder="little")
        assert bits[:b1].all() and not bits[b1:].any()
    return a


def test_annotation_of_many_classes():
    """More than 64 classes (several words per edge) give a valid annotation."""
    f = DelaunayFiltration(np.random.default_rng(7).uniform(-0.05, 0.05, (1500, 3)))
    bc = betti_curve(f)
    widest = bc.limits[int(np.argmax(bc.b1))]
    assert bc.b1.max() > 64
    for L in [widest, *np.quantile(f.edge_length, [0.1, 0.5, 0.8])]:
        _check_annotation(f.complex(L))
    assert _check_annotation(f.complex(widest)).n_words > 1
