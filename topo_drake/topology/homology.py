"""Z/2 homology of filtered Delaunay complexes: spanning forests and Betti numbers.

Two spanning forests carry almost all of the work (both built by Kruskal's algorithm,
``kernels.kruskal``, once per point cloud for every edge limit at once):

* the *primal* minimum spanning tree of the Delaunay edges (weights = lengths). At an edge
  limit L its edges <= L span every component of the complex, so b0(L) = N - #tree edges <= L.
  The non-tree ("positive") edges are the births of H1 classes; the fundamental cycle of a
  positive edge e only uses edges <= |e|, so these cycles are a basis of the 1-cycles of
  every sub-complex that is compatible with the filtration.
* the *dual* maximum spanning forest of the graph whose nodes are the tetrahedra plus one
  node for the outside of the convex hull and whose edges are the triangles (weight = the
  triangle's filtration value). By Alexander duality, b2(L) is the number of components of
  the complement R^3 minus the complex, minus one; the complement at L is the dual graph of
  the simplices with value > L, so b2(L) = #tets > L - #dual-forest triangles > L. A triangle
  in the dual forest creates a void when it enters (a "positive" triangle); every other
  triangle kills an H1 class (a "negative" triangle).

Then b1 = b0 + b2 - chi with chi = V - E + F - T, for every L at once.

H1 persistence of the same filtration and the H1 annotation of a complex:
``topo_drake.topology.persistence``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topo_drake.topology.complex import DelaunayFiltration, FilteredComplex, sort_keys
from topo_drake.topology.kernels import kruskal


# ----------------------------------------------------------------------------- forests
@dataclass
class Forests:
    """Primal MST edges and dual maximum spanning forest triangles of a Delaunay filtration."""

    primal_tree: np.ndarray  # (E,) bool: edge in the minimum spanning tree ("negative" edge)
    dual_tree: np.ndarray  # (F,) bool: triangle in the dual forest ("positive" triangle)


def forests(filtration: DelaunayFiltration) -> Forests:
    """Both spanning forests of ``filtration`` (cached on it)."""
    cached = getattr(filtration, "_forests", None)
    if cached is not None:
        return cached
    f = filtration
    e = f.edges
    order_e = np.argsort(f.edge_length, kind="stable")
    prim = np.zeros(len(e), dtype=bool)
    prim[order_e[kruskal(f.n_points, e[order_e, 0], e[order_e, 1])]] = True

    t = len(f.tetrahedra)
    tt = f.triangle_tets
    u = tt[:, 0]
    v = np.where(tt[:, 1] < 0, t, tt[:, 1])
    val = f.triangle_value
    # a tetrahedron with several hull faces: keep only its highest one towards the outside
    hull = np.flatnonzero(v == t)
    hull = hull[np.lexsort((-val[hull], u[hull]))]
    first = np.ones(len(hull), dtype=bool)
    first[1:] = u[hull][1:] != u[hull][:-1]
    usable = np.ones(len(u), dtype=bool)
    usable[hull[~first]] = False
    # triangles in filtration order: by the rank of their longest edge (the same order as
    # by value, ties broken by that edge; stable), a radix sort when the ranks fit in 16 bits
    rank_e = np.empty(len(e), dtype=np.int64)
    rank_e[order_e] = np.arange(len(e))
    te = f.triangle_edges
    key = np.maximum(np.maximum(rank_e[te[:, 0]], rank_e[te[:, 1]]), rank_e[te[:, 2]])
    if len(e) <= 1 << 16:
        order_f = np.argsort(key.astype(np.uint16), kind="stable")
    else:
        order_f = sort_keys(key, len(e))[1]
    idx = order_f[::-1][usable[order_f[::-1]]]  # largest value first: a maximum forest
    dual = np.zeros(len(u), dtype=bool)
    dual[idx[kruskal(t + 1, u[idx], v[idx])]] = True
    out = Forests(primal_tree=prim, dual_tree=dual)
    filtration._forests = out
    filtration._orders = (order_e, order_f)
    se, sf = f.edge_length[order_e], val[order_f]  # both ascending
    filtration._sorted_values = (se, sf, np.sort(f.tetrahedron_value), se[prim[order_e]], sf[dual[order_f]])
    return out


# ----------------------------------------------------------------------------- Betti
@dataclass
class BettiCurve:
    """Betti numbers of the filtered complex at every edge limit in ``limits`` (metres)."""

    limits: np.ndarray  # (K,)
    b0: np.ndarray  # (K,)
    b1: np.ndarray
    b2: np.ndarray


def betti_curve(filtration: DelaunayFiltration, limits=None) -> BettiCurve:
    """(b0, b1, b2) at each edge limit in ``limits`` (default: every distinct edge length)."""
    f = filtration
    fo = forests(f)
    if limits is None:
        limits = np.unique(f.edge_length)
    L = np.asarray(limits, dtype=np.float64)
    cache = getattr(f, "_sorted_values", None)
    if cache is None:
        cache = (
            np.sort(f.edge_length),
            np.sort(f.triangle_value),
            np.sort(f.tetrahedron_value),
            np.sort(f.edge_length[fo.primal_tree]),
            np.sort(f.triangle_value[fo.dual_tree]),
        )
        f._sorted_values = cache
    se, sf, st, sp, sd = cache
    n_e = np.searchsorted(se, L, side="right")
    n_f = np.searchsorted(sf, L, side="right")
    n_t = np.searchsorted(st, L, side="right")
    n_p = np.searchsorted(sp, L, side="right")
    n_d_above = len(sd) - np.searchsorted(sd, L, side="right")
    b0 = f.n_points - n_p
    b2 = (len(st) - n_t) - n_d_above
    chi = f.n_points - n_e + n_f - n_t
    b1 = b0 + b2 - chi
    return BettiCurve(limits=L, b0=b0, b1=b1, b2=b2)


def betti_numbers(cx: FilteredComplex) -> tuple[int, int, int]:
    """Z/2 Betti numbers (b0, b1, b2) of a filtered Delaunay complex."""
    c = betti_curve(cx.filtration, [cx.max_edge])
    return int(c.b0[0]), int(c.b1[0]), int(c.b2[0])


# ----------------------------------------------------------------------------- Z/2 bit sets
def z2_insert(pivots: dict[int, int], x: int) -> bool:
    """Reduce the Z/2 vector ``x`` (a Python int as a bit set) by ``pivots`` {highest bit:
    vector}; add it and return True when it is independent of them."""
    while x:
        top = x.bit_length() - 1
        other = pivots.get(top)
        if other is None:
            pivots[top] = x
            return True
        x ^= other
    return False


def words_to_int(words: np.ndarray) -> int:
    """A (W,) uint64 vector as one Python integer bit set."""
    out = 0
    for k, w in enumerate(words.tolist()):
        out |= int(w) << (64 * k)
    return out
