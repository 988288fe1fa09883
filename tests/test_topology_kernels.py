"""The compiled kernels against independent implementations: Kruskal's forest against scipy's
minimum spanning tree, the path minima against a walk up scipy's breadth-first tree."""

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, minimum_spanning_tree

from topo_drake.topology.kernels import kruskal, root_path_minimum


@pytest.mark.parametrize("seed", range(6))
def test_kruskal_equals_scipy_minimum_spanning_forest(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 300))
    m = int(rng.integers(1, 4 * n))
    u = rng.integers(0, n, m)
    v = rng.integers(0, n, m)
    keep = u != v
    key = np.unique(np.minimum(u, v)[keep] * n + np.maximum(u, v)[keep])  # simple graph
    u, v = key // n, key % n
    w = rng.permutation(len(u)) + 1.0  # distinct weights: the forest is unique
    order = np.argsort(w)
    tree = np.zeros(len(u), dtype=bool)
    tree[order[kruskal(n, u[order], v[order])]] = True
    mst = minimum_spanning_tree(coo_matrix((w, (u, v)), shape=(n, n)).tocsr()).tocoo()
    ref = {(int(a), int(b)) for a, b in zip(mst.row, mst.col)}
    assert {(int(a), int(b)) for a, b in zip(u[tree], v[tree])} == ref


@pytest.mark.parametrize("seed", range(4))
def test_root_path_minimum_equals_a_walk_to_the_root(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 200))
    parent = np.array([int(rng.integers(0, x)) for x in range(1, n)])  # node x + 1's parent
    u, v = np.arange(1, n), parent
    flip = rng.random(n - 1) < 0.5  # edge direction does not matter
    u, v = np.where(flip, v, u), np.where(flip, u, v)
    value = rng.random(n - 1)
    root = int(rng.integers(0, n))
    level = root_path_minimum(n, root, u, v, value)
    g = coo_matrix((value + 1.0, (u, v)), shape=(n, n)).tocsr()
    _, pred = breadth_first_order(g, root, directed=False, return_predecessors=True)
    weight = {(min(a, b), max(a, b)): x for a, b, x in zip(u.tolist(), v.tolist(), value.tolist())}
    for x in range(n):
        m, y = np.inf, x
        while y != root:
            m = min(m, weight[(min(y, pred[y]), max(y, pred[y]))])
            y = pred[y]
        assert level[x] == m
