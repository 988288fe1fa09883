"""H1 persistence pairs of the Delaunay edge-length filtration (Z/2 coefficients), and the H1
annotation of a filtered complex read off the same reduction.

Column reduction of the boundary matrix projected onto the positive edges (the non-tree
edges of the primal minimum spanning tree, ``topo_drake.topology.homology.forests``): a
negative triangle's boundary, written in the fundamental-cycle basis, keeps at most 3
entries. Most columns are apparent pairs; the rest are reduced as sets or bit sets.

Annotation at an edge limit L (each kept edge gets a vector in (Z/2)^b1 such that the class
of any 1-cycle is the XOR of its edges' vectors): the reduced columns of the triangles <= L
span the boundaries of the complex at L and have distinct pivots, so the rows (positive
edges <= L) that are no such pivot are a basis of H1 (each gets one bit), and a pivot row r
of the reduced column R is homologous to the other rows of R, all older than r: its vector
is their XOR, filled in by one pass over the pivot rows in increasing order. Tree edges get
the zero vector (their fundamental cycle is empty). No further elimination is needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topo_drake.topology.complex import DelaunayFiltration, FilteredComplex
from topo_drake.topology.homology import forests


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


def _first_column(ent: np.ndarray, n_rows: int) -> np.ndarray:
    """(n_rows,) smallest column index whose entries ``ent`` (C,3) (-1 = none) hold each row."""
    first = np.full(n_rows + 1, len(ent), dtype=np.int64)  # last slot: -1 entries
    cols = np.arange(len(ent))
    for k in range(ent.shape[1]):
        np.minimum.at(first, ent[:, k], cols)
    return first[:n_rows]


#: Above this many positive edges the reduction uses sets of row ids instead of Python-int
#: bit sets (an int's size grows with its highest row id).
_BITSET_MAX_ROWS = 1 << 16
#: Set columns larger than this switch to bit sets (large problems).
_SET_TO_BITS = 128


def _reduce(rest: np.ndarray, ent: np.ndarray, owner: np.ndarray, n_rows: int) -> tuple[list[int], dict]:
    """Reduce the non-apparent columns ``rest`` (in order) of the projected matrix ``ent``
    (C,3) with ``owner[r]`` = the column holding pivot r (apparent columns prefilled).
    Returns the pivot row of every column in ``rest`` (-1 if it reduces to zero) and the
    reduced columns {column: rows} of those with a pivot, each a set of row ids or a Python
    int whose bit r is row r."""
    owner_l = owner.tolist()
    out = []
    reduced: dict = {}
    if n_rows <= _BITSET_MAX_ROWS:
        # columns as bit sets; entries shifted by one so that an absent (-1) entry is bit 0
        e1 = (ent + 1).ravel().tolist()
        for j in rest.tolist():
            a, b, c = e1[3 * j], e1[3 * j + 1], e1[3 * j + 2]
            col = ((1 << a) ^ (1 << b) ^ (1 << c)) >> 1
            top = -1
            while col:
                top = col.bit_length() - 1
                o = owner_l[top]
                if o < 0:
                    owner_l[top] = j
                    reduced[j] = col
                    break
                other = reduced.get(o)
                if other is None:
                    a, b, c = e1[3 * o], e1[3 * o + 1], e1[3 * o + 2]
                    other = ((1 << a) ^ (1 << b) ^ (1 << c)) >> 1
                col ^= other
                top = -1
            out.append(top)
        return out, reduced
    # large problems: columns start as sets of row ids; the few that grow past
    # _SET_TO_BITS entries (they kill large classes and carry most of the work) switch to
    # Python-int bit sets, whose XOR and pivot (bit_length) cost no Python loop
    e = ent.ravel().tolist()
    n_bytes = (n_rows + 8) // 8

    def to_bits(s) -> int:
        buf = np.zeros(n_bytes * 8, dtype=np.uint8)
        buf[np.fromiter(s, dtype=np.int64, count=len(s))] = 1
        return int.from_bytes(np.packbits(buf, bitorder="little").tobytes(), "little")

    for j in rest.tolist():
        col = {r for r in e[3 * j : 3 * j + 3] if r >= 0}
        bits = False
        top = -1
        while col:
            top = col.bit_length() - 1 if bits else max(col)
            o = owner_l[top]
            if o < 0:
                owner_l[top] = j
                reduced[j] = col
                break
            other = reduced.get(o)
            if other is None:
                other = {r for r in e[3 * o : 3 * o + 3] if r >= 0}
            if bits:
                if type(other) is int:
                    col ^= other
                elif len(other) <= 8:
                    for r in other:
                        col ^= 1 << r
                else:
                    col ^= to_bits(other)
            elif type(other) is int:
                col = to_bits(col) ^ other
                bits = True
            else:
                col ^= other
                if len(col) > _SET_TO_BITS:
                    col = to_bits(col)
                    bits = True
            top = -1
        out.append(top)
    return out, reduced


def h1_persistence(filtration: DelaunayFiltration) -> Persistence:
    """H1 persistence pairs by column reduction on the projected boundary matrix (cached).

    Columns are the negative triangles in filtration order, rows the positive edges in
    length order: a triangle's boundary written in the fundamental-cycle basis of the primal
    MST keeps at most 3 entries (its positive edges). Most columns are *apparent pairs*: the
    column's pivot (youngest row) occurs in no earlier column, so no reduction can change it
    (found vectorized, > 90 % of the columns on sampled surfaces). The other columns are
    reduced in order as sparse sets of row ids, the apparent columns acting as fixed pivots
    (no earlier column can reach an apparent pivot row, so prefilling them is exact).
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
    n_rows, n_cols = len(pos), len(neg)
    col_pivot = np.full(n_cols, -1, dtype=np.int64)
    reduced: dict = {}
    if n_cols:
        pivot = ent.max(axis=1)
        first = _first_column(ent, n_rows)
        apparent = (pivot >= 0) & (first[np.maximum(pivot, 0)] == np.arange(n_cols))
        col_pivot[apparent] = pivot[apparent]
        owner = np.full(n_rows, -1, dtype=np.int64)
        owner[pivot[apparent]] = np.flatnonzero(apparent)
        rest = np.flatnonzero(~apparent)
        if len(rest):
            piv, reduced = _reduce(rest, ent, owner, n_rows)
            col_pivot[rest] = piv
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
    changed = np.zeros(n_cols, dtype=bool)
    changed[np.fromiter(reduced, dtype=np.int64, count=len(reduced))] = True
    filtration._reduction = _Reduction(
        pos=pos, neg=neg, ent=ent, col_pivot=col_pivot, reduced=reduced, changed=changed
    )
    return out


@dataclass
class _Reduction:
    """The reduced projected boundary matrix (cached on the filtration for the annotation):
    rows ``pos`` (R,) positive edge ids by length, columns ``neg`` (C,) negative triangle ids by
    value, original entries ``ent`` (C,3) (row ids, -1 = none), ``col_pivot`` (C,) pivot row
    of each reduced column (-1: zero), ``reduced`` the reduced columns of the non-apparent
    columns with a pivot (see ``_reduce``; the others are their ``ent`` rows), ``changed``
    (C,) marks them."""

    pos: np.ndarray
    neg: np.ndarray
    ent: np.ndarray
    col_pivot: np.ndarray
    reduced: dict
    changed: np.ndarray  # (C,) bool: the column is a key of ``reduced``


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


_BIT_ROWS = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1, bitorder="little").astype(bool)


def _column_rows(columns: list) -> list[list[int]]:
    """Row ids of reduced columns (each a set of rows, or an int whose bit r is row r); the
    int bit sets are decoded together from their bytes (only the non-zero bytes are expanded)."""
    out: list = [None] * len(columns)
    ints = [k for k, c in enumerate(columns) if type(c) is int]
    for k, c in enumerate(columns):
        if type(c) is not int:
            out[k] = list(c)
    if ints:
        blobs = [columns[k].to_bytes((columns[k].bit_length() + 7) // 8, "little") for k in ints]
        sizes = np.fromiter((len(b) for b in blobs), dtype=np.int64, count=len(blobs))
        start = np.r_[0, np.cumsum(sizes)]
        raw = np.frombuffer(b"".join(blobs), dtype=np.uint8)
        at = np.flatnonzero(raw)
        which = np.searchsorted(start, at, side="right") - 1
        bi, bit = np.nonzero(_BIT_ROWS[raw[at]])
        rows = 8 * (at[bi] - start[which[bi]]) + bit
        cut = np.searchsorted(which[bi], np.arange(len(ints) + 1))
        rl = rows.tolist()
        for m, k in enumerate(ints):
            out[k] = rl[cut[m] : cut[m + 1]]
    return out


#: The pass over the pivot rows converts this many rows at a time to Python lists.
_ANNOTATION_CHUNK = 1 << 20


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
    vec = [0] * (n_e + 1)  # the last slot stands for the absent entry -1: always zero
    for k, r in enumerate(free.tolist()):
        vec[r] = 1 << k
    # the reduced columns that are not the original ones, as lists of rows, aligned with rows
    other = np.flatnonzero(red.changed[cols])
    extra: list = [None] * len(rows)
    for k, col in zip(other.tolist(), _column_rows([red.reduced[c] for c in cols[other].tolist()])):
        extra[k] = col
    # a pivot row's own slot is still zero when it is filled in, so it may stay in the XOR
    for s in range(0, len(rows), _ANNOTATION_CHUNK):
        sl = slice(s, s + _ANNOTATION_CHUNK)
        e = red.ent[cols[sl]].T.tolist()
        for r, a, b, d, col in zip(rows[sl].tolist(), e[0], e[1], e[2], extra[sl]):
            if col is None:
                vec[r] = vec[a] ^ vec[b] ^ vec[d]
            else:
                x = 0
                for q in col:
                    x ^= vec[q]
                vec[r] = x
    n_words = max(1, (b1 + 63) // 64)
    if n_words == 1:
        vals = np.array(vec[:n_e], dtype=np.uint64).reshape(n_e, 1)
    else:
        raw = b"".join(x.to_bytes(8 * n_words, "little") for x in vec[:n_e])
        vals = np.frombuffer(raw, dtype="<u8").reshape(n_e, n_words).astype(np.uint64)
    words = np.zeros((len(f.edges), n_words), dtype=np.uint64)
    words[red.pos[:n_e]] = vals
    return Annotation(b1=b1, words=words)
