"""H1 persistence pairs of the Delaunay edge-length filtration (Z/2 coefficients).

Column reduction of the boundary matrix projected onto the positive edges (the non-tree
edges of the primal minimum spanning tree, ``topo_drake.topology.homology.forests``): a
negative triangle's boundary, written in the fundamental-cycle basis, keeps at most 3
entries. Most columns are apparent pairs; the rest are reduced as sets or bit sets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topo_drake.topology.complex import DelaunayFiltration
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


def _reduce(rest: np.ndarray, ent: np.ndarray, owner: np.ndarray, n_rows: int) -> list[int]:
    """Reduce the non-apparent columns ``rest`` (in order) of the projected matrix ``ent``
    (C,3) with ``owner[r]`` = the column holding pivot r (apparent columns prefilled).
    Returns the pivot row of every column in ``rest`` (-1 if it reduces to zero)."""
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
        return out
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
    return out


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
    if n_cols:
        pivot = ent.max(axis=1)
        first = _first_column(ent, n_rows)
        apparent = (pivot >= 0) & (first[np.maximum(pivot, 0)] == np.arange(n_cols))
        col_pivot[apparent] = pivot[apparent]
        owner = np.full(n_rows, -1, dtype=np.int64)
        owner[pivot[apparent]] = np.flatnonzero(apparent)
        rest = np.flatnonzero(~apparent)
        if len(rest):
            col_pivot[rest] = _reduce(rest, ent, owner, n_rows)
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
    return out
