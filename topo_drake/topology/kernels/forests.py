"""Spanning forests: Kruskal's algorithm with union-find, and the minimum edge weight on each
node's path to the root of a tree (one breadth-first walk)."""

from __future__ import annotations

import numpy as np

from topo_drake.topology.kernels.jit import njit_cached


@njit_cached("int64(int64[::1], int64)")
def _find(parent, x):
    """Root of ``x`` in the union-find forest ``parent`` (with path halving)."""
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@njit_cached("boolean[::1](int64, int64[::1], int64[::1])")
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


@njit_cached("float64[::1](int64, int64, int64[::1], int64[::1], float64[::1])")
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
