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


@_jit("boolean[::1](int64, int64[::1], int64[::1], int64[::1])")
def kruskal(n_nodes, u, v, order):
    """(M,) bool: the edges (u[i], v[i]) (M,) of the spanning forest that Kruskal's algorithm
    builds on ``n_nodes`` nodes when it takes the edges in ``order`` (a permutation of 0..M-1,
    smallest weight first): the minimum spanning forest for any weights that ``order`` sorts
    strictly, which is unique."""
    parent = np.arange(n_nodes)
    size = np.ones(n_nodes, dtype=np.int64)
    tree = np.zeros(len(u), dtype=np.bool_)
    joined = 0
    for i in order:
        a = _find(parent, u[i])
        b = _find(parent, v[i])
        if a == b:
            continue
        if size[a] < size[b]:
            a, b = b, a
        parent[b] = a
        size[a] += size[b]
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


@_jit("Tuple((int64[::1], int64[::1], int64[::1]))(int64[::1], int64[:, ::1], int64[::1])")
def reduce_columns(rest, ent, owner):
    """Standard column reduction (Z/2) of the columns ``rest`` (K,) (in order) of the matrix
    whose column j holds the rows ``ent[j]`` (C,3) (-1 = none). ``owner`` (R,) gives the column
    that holds pivot row r (-1: none yet; the apparent pairs are prefilled) and is updated.

    A column is added to the one being reduced while their pivots agree; the working column is
    a parity mark per row plus a max-heap of its rows (stale entries dropped when on top), so
    an addition costs the added column's size only. Returns (pivot (K,) of every column of
    ``rest``, -1 when it reduces to zero; ``start`` (C,): where the reduced column of each
    column of ``rest`` with a pivot lies in ``pool``, -1 for the others; ``pool``: for each
    such column its row count followed by its rows, ascending)."""
    n_rows = len(owner)
    mark = np.zeros(n_rows, dtype=np.bool_)
    heap = np.empty(64, dtype=np.int64)
    start = np.empty(ent.shape[0], dtype=np.int64)
    for j in range(len(start)):
        start[j] = -1
    pool = np.empty(max(16, 4 * len(rest)), dtype=np.int64)
    used = 0
    pivots = np.empty(len(rest), dtype=np.int64)
    for k in range(len(rest)):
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
            pivots[k] = -1
            continue
        # the column keeps a pivot: store its marked rows ascending (the heap gives them
        # descending) and clear the marks
        top = heap[0]
        owner[top] = j
        pivots[k] = top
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
