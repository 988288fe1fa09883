"""Z/2 homology of filtered Delaunay complexes: spanning forests, Betti numbers, H1 annotation.

Two spanning forests carry almost all of the work (both are scipy Kruskal MSTs, computed
once per point cloud for every edge limit at once):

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

The H1 annotation at a fixed L (each kept edge gets a vector in (Z/2)^b1 such that the class
of any 1-cycle is the XOR of its edges' vectors) solves the quotient
(Z/2)^{positive edges <= L} / span{positive edges of each negative triangle <= L}: each
relation has at most 3 entries. Rows that occur in one relation only are eliminated by
vectorized rounds of "peeling" (free-edge collapses); the small remaining core is reduced
with Python integers as bit sets; back-substitution, round by round in reverse, gives every
edge's vector as numpy uint64 words. No dense edges x triangles matrix is ever formed.
H1 persistence of the same filtration: ``topo_drake.topology.persistence``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topo_drake.topology.complex import DelaunayFiltration, FilteredComplex


# ----------------------------------------------------------------------------- forests
@dataclass
class Forests:
    """Primal MST edges and dual maximum spanning forest triangles of a Delaunay filtration."""

    primal_tree: np.ndarray  # (E,) bool: edge in the minimum spanning tree ("negative" edge)
    dual_tree: np.ndarray  # (F,) bool: triangle in the dual forest ("positive" triangle)


def _minimum_spanning_forest(n_nodes: int, u: np.ndarray, v: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Indices of the edges (u, v) in a minimum spanning forest (scipy Kruskal) for the
    edge order ``order`` (a permutation, smallest first; ties are thus broken by it).

    The weights given to scipy are the ranks 1..m (exact in float64), so the tree's weights
    name its edges directly: no key look-up is needed.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import minimum_spanning_tree

    rank = np.empty(len(order), dtype=np.float64)
    rank[order] = np.arange(1, len(order) + 1, dtype=np.float64)
    g = coo_matrix((rank, (u, v)), shape=(n_nodes, n_nodes)).tocsr()
    mst = minimum_spanning_tree(g)
    return order[mst.data.astype(np.int64) - 1]


def forests(filtration: DelaunayFiltration) -> Forests:
    """Both spanning forests of ``filtration`` (cached on it)."""
    cached = getattr(filtration, "_forests", None)
    if cached is not None:
        return cached
    f = filtration
    e = f.edges
    order_e = np.argsort(f.edge_length, kind="stable")
    prim = np.zeros(len(e), dtype=bool)
    prim[_minimum_spanning_forest(f.n_points, e[:, 0], e[:, 1], order_e)] = True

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
    # by value, ties broken by that edge), a radix sort when the ranks fit in 16 bits
    rank_e = np.empty(len(e), dtype=np.int64)
    rank_e[order_e] = np.arange(len(e))
    key = rank_e[f.triangle_edges].max(axis=1)
    order_f = np.argsort(key.astype(np.uint16) if len(e) <= 1 << 16 else key, kind="stable")
    idx = order_f[::-1][usable[order_f[::-1]]]  # largest value first: a maximum forest
    dual = np.zeros(len(u), dtype=bool)
    sub = _minimum_spanning_forest(t + 1, u[idx], v[idx], np.arange(len(idx)))
    dual[idx[sub]] = True
    out = Forests(primal_tree=prim, dual_tree=dual)
    filtration._forests = out
    filtration._orders = (order_e, order_f)
    filtration._sorted_values = (
        f.edge_length[order_e],
        val[order_f],
        np.sort(f.tetrahedron_value),
        np.sort(f.edge_length[prim]),
        np.sort(val[dual]),
    )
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


# ----------------------------------------------------------------------------- annotation
@dataclass
class Annotation:
    """H1 cohomology annotation of a complex: ``words[e]`` is edge e's vector in (Z/2)^b1.

    ``words`` (E_filtration, W) uint64, indexed by the filtration's edge ids (non-kept edges
    are zero); bit k of the class vector is bit (k % 64) of word k // 64.
    """

    b1: int
    words: np.ndarray

    @property
    def n_words(self) -> int:
        return self.words.shape[1]

    def of_edges(self, edge_ids) -> np.ndarray:
        """(W,) class vector of the 1-chain made of ``edge_ids`` (XOR of their vectors)."""
        ids = np.asarray(edge_ids, dtype=np.int64)
        if len(ids) == 0:
            return np.zeros(self.n_words, dtype=np.uint64)
        return np.bitwise_xor.reduce(self.words[ids], axis=0)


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


def _peel(ent: np.ndarray, n_rows: int, tail_fraction: float = 0.05):
    """Vectorized free-row elimination of a sparse Z/2 system.

    ``ent`` (C,3): row ids per relation, ``n_rows`` = dummy (absent). Each round pivots every
    relation that holds a row occurring nowhere else (a free-edge collapse), or that has a
    single row left (that row's class is then zero and it is removed everywhere). Rounds stop
    when one pivots less than ``tail_fraction`` of the relations left: the slow tail goes to
    the bit-set elimination. Returns the rounds [(pivot rows, relation entries)], the indices
    of the relations left (the core) and the current entries.
    """
    dummy = n_rows
    ent = ent.copy()
    active = np.arange(len(ent))
    rounds = []
    zeroed = np.zeros(n_rows + 1, dtype=bool)
    while len(active):
        ea = ent[active]
        real = ea != dummy
        cnt = real.sum(axis=1)
        deg = np.bincount(ea.ravel(), minlength=n_rows + 1)
        deg[dummy] = 0
        free = (deg[ea] == 1) & real
        has_free = free.any(axis=1)
        single = cnt == 1
        piv_col = has_free | single
        sel = np.flatnonzero(piv_col)
        if len(sel) == 0:
            break
        first_free = np.argmax(free[sel], axis=1)
        first_real = np.argmax(real[sel], axis=1)
        k = np.where(has_free[sel], first_free, first_real)
        prow = ea[sel, k]
        rounds.append((prow, ea[sel]))
        zero_rows = prow[single[sel] & ~has_free[sel]]
        keep = np.ones(len(active), dtype=bool)
        keep[sel] = False
        keep &= cnt > 0  # an empty relation is redundant
        active = active[keep]
        if len(zero_rows):
            zeroed[zero_rows] = True
            sub = ent[active]
            sub[zeroed[sub]] = dummy
            ent[active] = sub
        if len(sel) < tail_fraction * (len(active) + len(sel)):
            break
    return rounds, active, ent


def annotation(cx: FilteredComplex) -> Annotation:
    """The H1 annotation of ``cx`` (see module docstring); ``b1`` equals betti_numbers(cx)[1]."""
    f = cx.filtration
    fo = forests(f)
    pos = cx.edge_mask & ~fo.primal_tree
    rows = np.flatnonzero(pos)
    n_rows = len(rows)
    row_of = np.full(len(f.edges) + 1, n_rows, dtype=np.int64)  # last slot: -1 / absent
    row_of[rows] = np.arange(n_rows)
    neg = cx.triangle_mask & ~fo.dual_tree
    ent = row_of[f.triangle_edges[neg]]

    rounds, core, ent_now = _peel(ent, n_rows)

    pivoted = np.zeros(n_rows + 1, dtype=bool)
    for prow, _ in rounds:
        pivoted[prow] = True

    # core: Gaussian elimination with Python ints as bit sets over the compact core rows
    # (pivot = highest bit), then back-substitution in increasing pivot order
    core_rows = np.zeros(0, dtype=np.int64)
    core_piv: list[tuple[int, int]] = []
    if len(core):
        ce = ent_now[core]
        core_rows = np.unique(ce[ce != n_rows])
        local = np.searchsorted(core_rows, np.where(ce == n_rows, core_rows[0] if len(core_rows) else 0, ce))
        local[ce == n_rows] = -1
        pivots: dict[int, int] = {}
        for rel in local.tolist():
            col = 0
            for r in rel:
                if r >= 0:
                    col ^= 1 << r
            z2_insert(pivots, col)
        core_piv = sorted(pivots.items())
        pivoted[core_rows[[t for t, _ in core_piv]]] = True

    free_rows = np.flatnonzero(~pivoted[:n_rows])
    b1 = len(free_rows)
    n_words = max(1, (b1 + 63) // 64)
    ann = np.zeros((n_rows + 1, n_words), dtype=np.uint64)
    k = np.arange(b1)
    ann[free_rows, k // 64] = np.left_shift(np.uint64(1), (k % 64).astype(np.uint64))
    if core_piv:
        free_bit = {int(r): 1 << i for i, r in enumerate(free_rows.tolist())}
        val = [free_bit.get(int(r), 0) for r in core_rows.tolist()]  # core-local values
        for top, col in core_piv:
            x = 0
            rest = col ^ (1 << top)
            while rest:
                low = rest & -rest
                x ^= val[low.bit_length() - 1]
                rest ^= low
            val[top] = x
        tops = [t for t, _ in core_piv]
        mask = (1 << 64) - 1
        ann[core_rows[tops]] = np.array(
            [[(val[t] >> (64 * w)) & mask for w in range(n_words)] for t in tops], dtype=np.uint64
        )
    for prow, rel in reversed(rounds):
        ann[prow] = ann[rel[:, 0]] ^ ann[rel[:, 1]] ^ ann[rel[:, 2]]
    words = np.zeros((len(f.edges), n_words), dtype=np.uint64)
    words[rows] = ann[:n_rows]
    return Annotation(b1=b1, words=words)
