"""H1 persistence pairs of the Delaunay edge-length filtration (Z/2 coefficients), and the H1
annotation of a filtered complex read off the same reduction.

Column reduction of the boundary matrix projected onto the positive edges (the non-tree
edges of the primal minimum spanning tree, ``topo_drake.topology.homology.forests``): a
negative triangle's boundary, written in the fundamental-cycle basis, keeps at most 3
entries. Most columns are apparent pairs; the rest are reduced by compiled code
(``topo_drake.topology.kernels``).

Annotation at an edge limit L (each kept edge gets a vector in (Z/2)^b1 such that the class
of any 1-cycle is the XOR of its edges' vectors): the reduced columns of the triangles <= L
span the boundaries of the complex at L and have distinct pivots, so the rows (positive
edges <= L) that are no such pivot are a basis of H1 (each gets one bit), and a pivot row r
of the reduced column R is homologous to the other rows of R, all older than r: its vector
is their XOR, filled in by one pass over the pivot rows in increasing order
(``kernels.annotate``). Tree edges get the zero vector (their fundamental cycle is empty).
No further elimination is needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topo_drake.topology.complex import DelaunayFiltration, FilteredComplex
from topo_drake.topology.homology import forests
from topo_drake.topology.kernels import annotate, reduce_columns


@dataclass
class Persistence:
    """H1 persistence pairs of the Delaunay edge-length filtration (metres).

    ``births[i]`` is the length of the edge that creates class i, ``deaths[i]`` the value of
    the triangle that kills it; ``birth_edges[i]`` / ``death_triangles[i]`` are their ids in
    the filtration's arrays. The full Delaunay complex is contractible, so every class dies.
    Pairs with zero persistence are dropped. Pairs are in the order of their deaths.
    """

    births: np.ndarray
    deaths: np.ndarray
    birth_edges: np.ndarray | None = None
    death_triangles: np.ndarray | None = None

    def alive(self, limit: float) -> np.ndarray:
        """(K,) bool: the classes alive in the complex at edge limit ``limit`` (m)."""
        return (self.births <= limit) & (self.deaths > limit)

    def to_dict(self) -> dict:
        return {"births": self.births.tolist(), "deaths": self.deaths.tolist()}


def h1_persistence(filtration: DelaunayFiltration) -> Persistence:
    """H1 persistence pairs by column reduction on the projected boundary matrix (cached).

    Columns are the negative triangles in filtration order, rows the positive edges in
    length order: a triangle's boundary written in the fundamental-cycle basis of the primal
    MST keeps at most 3 entries (its positive edges). Most columns are *apparent pairs*: the
    column's pivot (youngest row) occurs in no earlier column, so no reduction can change it
    (> 90 % of the columns on sampled surfaces). The other columns are reduced in order
    (``kernels.reduce_columns``), the apparent columns acting as fixed pivots (no earlier
    column can reach an apparent pivot row, so prefilling them is exact).
    """
    cached = getattr(filtration, "_persistence", None)
    if cached is not None:
        return cached
    f = filtration
    fo = forests(f)
    order_e, order_f = f._orders
    pos = order_e[~fo.primal_tree[order_e]]  # positive edges by length (stable)
    rank = np.full(len(f.edges), -1, dtype=np.int64)
    rank[pos] = np.arange(len(pos))
    neg = order_f[~fo.dual_tree[order_f]]  # negative triangles by value (stable)
    ent = rank[f.triangle_edges[neg]]
    col_pivot, start, pool = reduce_columns(ent, len(pos))
    paired = col_pivot >= 0
    b = f.edge_length[pos[col_pivot[paired]]]
    d = f.triangle_value[neg[paired]]
    keep = d > b
    out = Persistence(
        births=b[keep],
        deaths=d[keep],
        birth_edges=pos[col_pivot[paired]][keep],
        death_triangles=neg[paired][keep],
    )
    filtration._persistence = out
    filtration._reduction = _Reduction(pos=pos, neg=neg, ent=ent, col_pivot=col_pivot, start=start, pool=pool)
    return out


@dataclass
class _Reduction:
    """The reduced projected boundary matrix (cached on the filtration for the annotation):
    rows ``pos`` (R,) positive edge ids by length, columns ``neg`` (C,) negative triangle ids by
    value, original entries ``ent`` (C,3) (row ids, -1 = none), ``col_pivot`` (C,) pivot row
    of each reduced column (-1: zero); the reduced columns of the non-apparent columns with a
    pivot are in ``pool`` from ``start`` (C,) (-1: the column is its ``ent`` rows; see
    ``kernels.reduce_columns``)."""

    pos: np.ndarray
    neg: np.ndarray
    ent: np.ndarray
    col_pivot: np.ndarray
    start: np.ndarray
    pool: np.ndarray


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


def annotation(cx: FilteredComplex) -> Annotation:
    """The H1 annotation of ``cx`` (module docstring); ``b1`` equals betti_numbers(cx)[1]."""
    f = cx.filtration
    h1_persistence(f)
    red: _Reduction = f._reduction
    lim = cx.max_edge
    n_e = int(np.searchsorted(f.edge_length[red.pos], lim, side="right"))  # rows <= lim
    n_c = int(np.searchsorted(f.triangle_value[red.neg], lim, side="right"))  # columns <= lim
    piv = red.col_pivot[:n_c]
    cols = np.flatnonzero(piv >= 0)
    rows = piv[cols]
    order = np.argsort(rows, kind="stable")
    rows, cols = rows[order], cols[order]
    dead = np.zeros(n_e, dtype=bool)
    dead[rows] = True
    free = np.flatnonzero(~dead)
    b1 = len(free)
    n_words = max(1, (b1 + 63) // 64)
    words = np.zeros((len(f.edges), n_words), dtype=np.uint64)
    words[red.pos[:n_e]] = annotate(n_e, free, rows, cols, n_words, red.ent, red.start, red.pool)
    return Annotation(b1=b1, words=words)
