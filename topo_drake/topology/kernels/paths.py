"""Candidate cycles of shortest-path trees: the class of every tree path and of every edge's
cycle through the root."""

from __future__ import annotations

import numpy as np

from topo_drake.topology.kernels.jit import njit_cached


@njit_cached()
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


@njit_cached(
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
    acc = np.zeros((k, n, nw), dtype=np.uint64)
    done = np.zeros(n, dtype=np.bool_)
    stack = np.empty(n, dtype=np.int64)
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
                if p >= 0:
                    key = p * n + z if p < z else z * n + p
                    e = _edge_index(edge_keys, key)
                    for i in range(nw):
                        acc[t, z, i] = acc[t, p, i] ^ words[e, i]
                done[z] = True
    # two passes over the edges: count the candidates, then fill them in
    count = 0
    for fill in range(2):
        if fill:
            out_r = np.empty(count, dtype=np.int64)
            out_e = np.empty(count, dtype=np.int64)
            out_l = np.empty(count, dtype=np.float64)
            out_w = np.empty((count, nw), dtype=np.uint64)
            count = 0
        for t in range(k):
            for e in range(len(u)):
                a, b = u[e], v[e]
                nonzero = False
                for i in range(nw):
                    if acc[t, a, i] ^ acc[t, b, i] ^ ew[e, i]:
                        nonzero = True
                if not nonzero:
                    continue
                length = dist[t, a] + w[e] + dist[t, b]
                if length == np.inf:
                    continue
                if fill:
                    out_r[count] = t
                    out_e[count] = e
                    out_l[count] = length
                    for i in range(nw):
                        out_w[count, i] = acc[t, a, i] ^ acc[t, b, i] ^ ew[e, i]
                count += 1
    return out_r, out_e, out_l, out_w
