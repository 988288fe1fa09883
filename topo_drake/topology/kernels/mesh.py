"""The edges and triangles of a tetrahedralization, from qhull's tetrahedra and neighbour table."""

from __future__ import annotations

import numpy as np

from topo_drake.topology.kernels.jit import grown, njit_cached


@njit_cached("Tuple((int64[:, ::1], int64[::1], int64[:, ::1]))(int64[:, ::1], int64[:, ::1], int64)")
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
    lo = (0, 0, 0, 1, 1, 2)
    hi = (1, 2, 3, 2, 3, 3)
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
    return edges, grown(keys, m, m), flat.reshape((t, 6))


@njit_cached(
    "Tuple((int64[:, ::1], int64[:, ::1], int64[:, ::1]))(int64[:, ::1], int64[:, ::1], int64[:, ::1])"
)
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
