"""Compiled inner loops of the topology pipeline (numba, cached on disk).

Each kernel is a sequential loop that no numpy vectorization expresses: union-find for the
spanning forests, the column reduction of the persistence matrix, the pass over its pivot
rows that gives the H1 annotation, and the walk down the dual tree for the outside levels.
The kernels are compiled for fixed argument types when this module is first imported
(``cache=True``: numba keeps the machine code beside this file, or in its user cache
directory / ``NUMBA_CACHE_DIR`` when the package directory is read-only; with no writable
directory at all, each process compiles them again), so no timing of the pipeline includes
a compilation.

Conventions: ids are int64, -1 stands for "none"; rows of a column are kept sorted
ascending, so a column's pivot (its youngest row) is its last entry.
"""

from __future__ import annotations

import numba
import numpy as np


def _jit(signature=None):
    """``numba.njit`` with the machine code cached on disk; compiled in memory for each process
    when no cache directory is writable (numba then refuses ``cache=True``)."""

    def decorate(fn):
        try:
            return numba.njit(signature, nogil=True, cache=True)(fn)
        except RuntimeError as exc:
            if "cannot cache" not in str(exc):
                raise
            return numba.njit(signature, nogil=True)(fn)

    return decorate


@_jit("int64(int64[::1], int64)")
def _find(parent, x):
    """Root of ``x`` in the union-find forest ``parent`` (with path halving)."""
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@_jit("boolean[::1](int64, int64[::1], int64[::1])")
def kruskal(n_nodes, u, v):
    """(M,) bool: the edges (u[i], v[i]) (M,) that Kruskal's algorithm puts in the spanning
    forest on ``n_nodes`` nodes when it takes them in the given order (smallest weight first):
    the minimum spanning forest for any weights that this order sorts strictly, which is
    unique. Union by rank with path halving; the edges come pre-sorted so that they are
    read in memory order."""
    parent = np.arange(n_nodes)
    rank = np.zeros(n_nodes, dtype=np.uint8)
    tree = np.zeros(len(u), dtype=np.bool_)
    joined = 0
    for i in range(len(u)):
        a = _find(parent, u[i])
        b = _find(parent, v[i])
        if a == b:
            continue
        if rank[a] < rank[b]:
            a, b = b, a
        elif rank[a] == rank[b]:
            rank[a] += 1
        parent[b] = a
        tree[i] = True
        joined += 1
        if joined == n_nodes - 1:
            break
    return tree


@_jit()
def _grown(a, n, size):
    """A new array of ``size`` entries that starts with ``a[:n]``."""
    out = np.empty(size, dtype=a.dtype)
    for i in range(n):
        out[i] = a[i]
    return out


@_jit()
def _push(heap, n, x):
    """Push ``x`` on the binary max-heap ``heap[:n]``; returns the heap (grown if full)."""
    if n == len(heap):
        heap = _grown(heap, n, 2 * n)
    i = n
    heap[i] = x
    while i > 0:
        p = (i - 1) >> 1
        if heap[p] >= x:
            break
        heap[i] = heap[p]
        heap[p] = x
        i = p
    return heap


@_jit()
def _pop(heap, n):
    """Remove the top of the max-heap ``heap[:n]`` (n >= 1); the new size is n - 1."""
    n -= 1
    x = heap[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and heap[c + 1] > heap[c]:
            c += 1
        if heap[c] <= x:
            break
        heap[i] = heap[c]
        i = c
    if n > 0:
        heap[i] = x
    return n


@_jit("Tuple((int64[::1], int64[::1], int64[::1]))(int64[:, ::1], int64)")
def reduce_columns(ent, n_rows):
    """Standard column reduction (Z/2), left to right, of the matrix with ``n_rows`` rows whose
    column j holds the rows ``ent[j]`` (C,3) (-1 = none).

    Apparent pairs first: a column whose pivot (largest row) occurs in no earlier column keeps
    it, since no reduction can reach that row; they are fixed pivots for the other columns,
    which are reduced in order: the column owning the current pivot is added while there is
    one. The working column is a parity mark per row plus a max-heap of its rows (stale
    entries dropped when on top), so an addition costs the added column's size only.
    Returns (pivot (C,) of every reduced column, -1 when it is zero; ``start`` (C,): where the
    reduced column of each non-apparent column with a pivot lies in ``pool``, -1 for the
    others, which keep their ``ent`` rows; ``pool``: for each such column its row count
    followed by its rows, ascending)."""
    n_cols = ent.shape[0]
    pivots = np.empty(n_cols, dtype=np.int64)
    first = np.empty(n_rows, dtype=np.int64)  # the first column holding each row
    owner = np.empty(n_rows, dtype=np.int64)  # the column whose pivot each row is
    for r in range(n_rows):
        first[r] = -1
        owner[r] = -1
    for j in range(n_cols):
        top = -1
        for i in range(3):
            r = ent[j, i]
            if r > top:
                top = r
            if r >= 0 and first[r] < 0:
                first[r] = j
        pivots[j] = top
    rest = np.empty(n_cols, dtype=np.int64)
    n_rest = 0
    for j in range(n_cols):
        if pivots[j] >= 0 and first[pivots[j]] == j:
            owner[pivots[j]] = j
        else:
            rest[n_rest] = j
            n_rest += 1
    mark = np.zeros(n_rows, dtype=np.bool_)
    heap = np.empty(64, dtype=np.int64)
    start = np.empty(n_cols, dtype=np.int64)
    for j in range(n_cols):
        start[j] = -1
    pool = np.empty(max(16, 4 * n_rest), dtype=np.int64)
    used = 0
    for k in range(n_rest):
        j = rest[k]
        n = 0
        for i in range(3):
            r = ent[j, i]
            if r >= 0:
                mark[r] = True
                heap = _push(heap, n, r)
                n += 1
        while n > 0:
            top = heap[0]
            if not mark[top]:
                n = _pop(heap, n)
                continue
            o = owner[top]
            if o < 0:
                break
            # add column o: its reduced rows, or its original entries
            s = start[o]
            m = 3 if s < 0 else pool[s]
            for i in range(m):
                q = ent[o, i] if s < 0 else pool[s + 1 + i]
                if q < 0:
                    continue
                if mark[q]:
                    mark[q] = False
                else:
                    mark[q] = True
                    heap = _push(heap, n, q)
                    n += 1
        if n == 0:
            pivots[j] = -1
            continue
        # the column keeps a pivot: store its marked rows ascending (the heap gives them
        # descending) and clear the marks
        top = heap[0]
        owner[top] = j
        pivots[j] = top
        if used + n + 1 > len(pool):
            pool = _grown(pool, used, 2 * (used + n + 1))
        m = 0
        while n > 0:
            q = heap[0]
            n = _pop(heap, n)
            if mark[q]:
                mark[q] = False
                pool[used + 1 + m] = q
                m += 1
        for i in range(m // 2):
            a = pool[used + 1 + i]
            pool[used + 1 + i] = pool[used + m - i]
            pool[used + m - i] = a
        pool[used] = m
        start[j] = used
        used += m + 1
    return pivots, start, _grown(pool, used, used)


@_jit(
    "uint64[:, ::1](int64, int64[::1], int64[::1], int64[::1], int64, int64[:, ::1], int64[::1], int64[::1])"
)
def annotate(n_rows, free, rows, cols, n_words, ent, start, pool):
    """(n_rows, n_words) uint64 H1 annotation of the rows 0..n_rows-1: the free rows ``free``
    (B,) get the unit vectors (bit k of the class vector is bit k % 64 of word k // 64, k =
    position in ``free``); then each pivot row ``rows[i]`` (ascending) of the reduced column
    ``cols[i]`` gets the XOR of the vectors of that column's rows (its reduced rows in
    ``pool`` when ``start[c] >= 0``, else ``ent[c]``; see ``reduce_columns``) other than the
    pivot row itself: they are all older, so one pass in increasing row order suffices."""
    vec = np.zeros((n_rows, n_words), dtype=np.uint64)
    for k in range(len(free)):
        vec[free[k], k >> 6] |= np.uint64(1) << np.uint64(k & 63)
    for i in range(len(rows)):
        r = rows[i]
        c = cols[i]
        if start[c] >= 0:
            s = start[c]
            for i in range(s + 1, s + pool[s]):  # all but the last row, the pivot
                q = pool[i]
                for w in range(n_words):
                    vec[r, w] ^= vec[q, w]
        else:
            for i in range(3):
                q = ent[c, i]
                if q >= 0 and q != r:
                    for w in range(n_words):
                        vec[r, w] ^= vec[q, w]
    return vec


@_jit("float64[::1](int64, int64, int64[::1], int64[::1], float64[::1])")
def root_path_minimum(n, root, u, v, value):
    """(n,) for every node of the forest on ``n`` nodes with edges (u[i], v[i]) of weight
    ``value[i]`` (M,) the minimum edge weight on its path to ``root`` (inf for the root and
    for nodes not connected to it): one breadth-first walk from the root."""
    deg = np.zeros(n + 1, dtype=np.int64)
    for i in range(len(u)):
        deg[u[i] + 1] += 1
        deg[v[i] + 1] += 1
    for x in range(n):
        deg[x + 1] += deg[x]
    ptr = deg
    nbr = np.empty(2 * len(u), dtype=np.int64)
    edge = np.empty(2 * len(u), dtype=np.int64)
    fill = np.empty(n, dtype=np.int64)
    for x in range(n):
        fill[x] = ptr[x]
    for i in range(len(u)):
        nbr[fill[u[i]]] = v[i]
        edge[fill[u[i]]] = i
        fill[u[i]] += 1
        nbr[fill[v[i]]] = u[i]
        edge[fill[v[i]]] = i
        fill[v[i]] += 1
    level = np.empty(n, dtype=np.float64)
    for x in range(n):
        level[x] = np.inf
    seen = np.zeros(n, dtype=np.bool_)
    queue = np.empty(n, dtype=np.int64)
    queue[0] = root
    seen[root] = True
    head, tail = 0, 1
    while head < tail:
        x = queue[head]
        head += 1
        for p in range(ptr[x], ptr[x + 1]):
            y = nbr[p]
            if not seen[y]:
                seen[y] = True
                w = value[edge[p]]
                level[y] = level[x] if level[x] < w else w
                queue[tail] = y
                tail += 1
    return level


@_jit("Tuple((int64[:, ::1], int64[::1], int64[:, ::1]))(int64[:, ::1], int64[:, ::1], int64)")
def tetrahedra_edges(simplices, neighbors, n):
    """Sort the vertices of every tetrahedron (T,4) in place (``neighbors`` (T,4), the
    tetrahedron opposite each vertex, -1 outside the hull, is permuted alike) and list the
    edges: (edges (E,2) sorted by the key a * n + b with a < b, their keys (E,), and
    ``tet_edges`` (T,6) the edge ids of the local edges (0,1), (0,2), (0,3), (1,2), (1,3),
    (2,3) of each sorted tetrahedron). Each edge is found among the edges of its smaller
    vertex (a counting sort of the tetrahedra's edges by that vertex, then each vertex's
    distinct larger neighbours in increasing order)."""
    t = simplices.shape[0]
    for i in range(t):
        for a in range(1, 4):  # insertion sort of 4 entries
            b = a
            while b > 0 and simplices[i, b - 1] > simplices[i, b]:
                x = simplices[i, b - 1]
                simplices[i, b - 1] = simplices[i, b]
                simplices[i, b] = x
                y = neighbors[i, b - 1]
                neighbors[i, b - 1] = neighbors[i, b]
                neighbors[i, b] = y
                b -= 1
    lo = np.array([0, 0, 0, 1, 1, 2])
    hi = np.array([1, 2, 3, 2, 3, 3])
    count = np.zeros(n + 1, dtype=np.int64)
    for i in range(t):
        for k in range(6):
            count[simplices[i, lo[k]] + 1] += 1
    for x in range(n):
        count[x + 1] += count[x]
    fill = np.empty(n, dtype=np.int64)
    for x in range(n):
        fill[x] = count[x]
    other = np.empty(6 * t, dtype=np.int64)  # the larger vertex of each occurrence
    where = np.empty(6 * t, dtype=np.int64)  # the occurrence: 6 * tetrahedron + local edge
    for i in range(t):
        for k in range(6):
            a = simplices[i, lo[k]]
            other[fill[a]] = simplices[i, hi[k]]
            where[fill[a]] = 6 * i + k
            fill[a] += 1
    flat = np.empty(6 * t, dtype=np.int64)  # tet_edges, row by row
    keys = np.empty(6 * t, dtype=np.int64)
    seen = np.empty(n, dtype=np.int64)  # seen[b] == a: b is a neighbour of a found already
    for x in range(n):
        seen[x] = -1
    slot = np.empty(n, dtype=np.int64)  # the edge id of (a, b) while a is processed
    uniq = np.empty(n, dtype=np.int64)
    m = 0
    for a in range(n):
        u = 0
        for p in range(count[a], count[a + 1]):
            b = other[p]
            if seen[b] != a:
                seen[b] = a
                uniq[u] = b
                u += 1
        for p in range(1, u):  # insertion sort of a's larger neighbours
            b = uniq[p]
            q = p
            while q > 0 and uniq[q - 1] > b:
                uniq[q] = uniq[q - 1]
                q -= 1
            uniq[q] = b
        for q in range(u):
            slot[uniq[q]] = m + q
            keys[m + q] = a * n + uniq[q]
        m += u
        for p in range(count[a], count[a + 1]):
            flat[where[p]] = slot[other[p]]
    edges = np.empty((m, 2), dtype=np.int64)
    for i in range(m):
        edges[i, 0] = keys[i] // n
        edges[i, 1] = keys[i] % n
    return edges, _grown(keys, m, m), flat.reshape((t, 6))


@_jit("Tuple((int64[:, ::1], int64[:, ::1], int64[:, ::1]))(int64[:, ::1], int64[:, ::1], int64[:, ::1])")
def tetrahedra_faces(tets, neighbors, tet_edges):
    """The triangles of a tetrahedralization with sorted vertices ``tets`` (T,4): the face
    opposite local vertex j of tetrahedron i is listed by i when its neighbour there
    (``neighbors`` (T,4)) is outside (-1) or has a larger index, in the order of (i, j).
    Returns (triangles (F,3) sorted vertex ids, triangle_edges (F,3) the edge ids of (a,b),
    (a,c), (b,c) from ``tet_edges`` (T,6), triangle_tets (F,2) the listing tetrahedron and
    the other one, -1 outside)."""
    t = tets.shape[0]
    verts = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
    local = np.array([[3, 4, 5], [1, 2, 5], [0, 2, 4], [0, 1, 3]])
    f = 0
    for i in range(t):
        for j in range(4):
            if neighbors[i, j] < 0 or i < neighbors[i, j]:
                f += 1
    tris = np.empty((f, 3), dtype=np.int64)
    tri_edges = np.empty((f, 3), dtype=np.int64)
    tri_tets = np.empty((f, 2), dtype=np.int64)
    f = 0
    for i in range(t):
        for j in range(4):
            o = neighbors[i, j]
            if o < 0 or i < o:
                for k in range(3):
                    tris[f, k] = tets[i, verts[j, k]]
                    tri_edges[f, k] = tet_edges[i, local[j, k]]
                tri_tets[f, 0] = i
                tri_tets[f, 1] = o
                f += 1
    return tris, tri_edges, tri_tets


@_jit()
def _edge_index(keys, key):
    """Position of ``key`` in the ascending ``keys`` (it must be there)."""
    lo, hi = 0, len(keys) - 1
    while lo < hi:
        mid = (lo + hi) >> 1
        if keys[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    return lo


@_jit(
    "Tuple((int64[::1], int64[::1], float64[::1], uint64[:, ::1]))(int64[:, ::1], float64[:, ::1], "
    "int64[::1], int64[::1], float64[::1], uint64[:, ::1], int64[::1], uint64[:, ::1])"
)
def tree_candidates(pred, dist, u, v, w, ew, edge_keys, words):
    """The candidate cycles of shortest-path trees: for each tree (row) of ``pred`` (k,V)
    (the predecessor of each vertex, < 0 at the root and where unreached) with distances
    ``dist`` (k,V) (m), and each kept edge (u, v) (Ek,) of length ``w`` (m) and class ``ew``
    (Ek,W), the cycle root -> u -> v -> root has the class A[u] ^ A[v] ^ ew (A[x]: the XOR of
    the ``words`` (E,W) of the tree edges on the path root -> x, each tree edge (p, x) found
    by its key min * V + max in ``edge_keys`` (E,)) and the length dist[u] + w + dist[v].
    Returns (tree row (C,), edge (C,), length (C,), class (C,W)) of the candidates with a
    nonzero class and a finite length, by tree, then edge."""
    k, n = pred.shape
    nw = ew.shape[1]
    acc = np.zeros((n, nw), dtype=np.uint64)
    done = np.zeros(n, dtype=np.bool_)
    stack = np.empty(n, dtype=np.int64)
    cap = 1024
    out_r = np.empty(cap, dtype=np.int64)
    out_e = np.empty(cap, dtype=np.int64)
    out_l = np.empty(cap, dtype=np.float64)
    out_w = np.empty((cap, nw), dtype=np.uint64)
    c = 0
    cls = np.empty(nw, dtype=np.uint64)
    for t in range(k):
        for x in range(n):
            done[x] = False
        for x in range(n):
            # climb to a vertex whose path class is known, then fill the path back down
            top = 0
            y = x
            while not done[y]:
                stack[top] = y
                top += 1
                if pred[t, y] < 0:
                    break
                y = pred[t, y]
            while top > 0:
                top -= 1
                z = stack[top]
                p = pred[t, z]
                if p < 0:
                    for i in range(nw):
                        acc[z, i] = 0
                else:
                    e = _edge_index(edge_keys, min(p, z) * n + max(p, z))
                    for i in range(nw):
                        acc[z, i] = acc[p, i] ^ words[e, i]
                done[z] = True
        for e in range(len(u)):
            a, b = u[e], v[e]
            nonzero = False
            for i in range(nw):
                cls[i] = acc[a, i] ^ acc[b, i] ^ ew[e, i]
                if cls[i] != 0:
                    nonzero = True
            if not nonzero:
                continue
            length = dist[t, a] + w[e] + dist[t, b]
            if not np.isfinite(length):
                continue
            if c == cap:
                cap *= 2
                out_r = _grown(out_r, c, cap)
                out_e = _grown(out_e, c, cap)
                out_l = _grown(out_l, c, cap)
                grown = np.empty((cap, nw), dtype=np.uint64)
                for j in range(c):
                    for i in range(nw):
                        grown[j, i] = out_w[j, i]
                out_w = grown
            out_r[c] = t
            out_e[c] = e
            out_l[c] = length
            for i in range(nw):
                out_w[c, i] = cls[i]
            c += 1
    words_out = np.empty((c, nw), dtype=np.uint64)
    for j in range(c):
        for i in range(nw):
            words_out[j, i] = out_w[j, i]
    return _grown(out_r, c, c), _grown(out_e, c, c), _grown(out_l, c, c), words_out
