"""The Z/2 column reduction of the projected boundary matrix (persistence pairs) and the pass
over its pivot rows that gives the H1 annotation."""

from __future__ import annotations

import numpy as np

from topo_drake.topology.kernels.jit import grown, njit_cached


@njit_cached()
def _push(heap, n, x):
    """Push ``x`` on the binary max-heap ``heap[:n]``; returns the heap (grown if full)."""
    if n == len(heap):
        heap = grown(heap, n, 2 * n)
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


@njit_cached()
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


@njit_cached("Tuple((int64[::1], int64[::1], int64[::1]))(int64[:, ::1], int64)")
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
            pool = grown(pool, used, 2 * (used + n + 1))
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
    return pivots, start, grown(pool, used, used)


@njit_cached(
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
