"""A shortest H1 basis of a filtered Delaunay complex: the loops.

Paper Sec. III-A (loops = H1 generators of the filtered Delaunay complex, approximately
shortest via ShortLoop).

Shortest basis (Erickson-Whittlesey 2005; Dey, Sun, Wang 2010): for a root vertex v with
shortest-path tree SPT(v) and a non-tree edge (a, b), the candidate cycle is
path(v, a) + (a, b) + path(b, v), of length dist[a] + |ab| + dist[b]; its class is the XOR of
the annotations along it. Sorting all candidates by length and keeping each one that is
independent of those kept (a Z/2 matroid greedy) gives a basis; with every vertex as a root
(``exact=True``) the basis is a shortest one. Candidates whose two tree paths share a prefix
are closed walks, not simple cycles: the shared part is cut (the symmetric difference of the
two tree paths plus the edge), which keeps the class and only shortens the cycle, so the
greedy over the (over-counted) candidate lengths still returns a shortest basis.

Fast mode (default) uses ``n_roots`` (default 4; measured <= 0.4 % longer than exact on the
built-in objects) roots by farthest-point sampling (first root drawn with
``seed``), one more root in every connected component that carries H1, then a second round
with roots on the loops found (``refine`` evenly spaced vertices of each). ``check_exact``
compares with the exact basis.

Candidate generation per batch of roots: scipy's Dijkstra gives distances and predecessors;
one compiled pass per tree (``kernels.tree_candidates``) gives the annotation of every tree
path and every edge's candidate length and class; per distinct class only the shortest
candidate is kept. Only the kept loops are walked back through the predecessors.
The refine round's Dijkstra stops at half the longest candidate the greedy chose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from topo_drake.errors import ParameterError
from topo_drake.topology.complex import DelaunayFiltration, FilteredComplex
from topo_drake.topology.homology import betti_numbers, words_to_int, z2_insert
from topo_drake.topology.kernels import tree_candidates
from topo_drake.topology.persistence import Annotation, annotation


# ----------------------------------------------------------------------------- results
@dataclass
class Loop:
    """One loop (H1 generator): a simple closed cycle of complex edges.

    vertices (s,3) metres, ordered along the cycle, the first point NOT repeated at the end;
    indices (s,) point ids; length (m) the Euclidean length of the closed polygon;
    min_inner_diameter (m) = 2 x the distance from the vertex centroid to the nearest
    segment; graspable False (with ``reason``) when that is below the hand's minimum.
    """

    vertices: np.ndarray
    indices: np.ndarray
    length: float
    graspable: bool = True
    reason: str = ""
    min_inner_diameter: float = 0.0

    @property
    def vertex_count(self) -> int:
        return len(self.indices)

    def to_dict(self) -> dict:
        return {
            "length": float(self.length),
            "vertices": self.vertices.tolist(),
            "graspable": bool(self.graspable),
            "reason": self.reason,
            "vertex_count": int(self.vertex_count),
            "indices": self.indices.tolist(),
            "min_inner_diameter": float(self.min_inner_diameter),
        }


# ----------------------------------------------------------------------------- candidates
@dataclass
class _Graph:
    n: int
    csr: object  # (V, V) edge lengths, both directions stored: Dijkstra runs it as directed
    words: np.ndarray  # (E_filtration, W) annotation words
    u: np.ndarray  # kept edges (Ek,)
    v: np.ndarray
    w: np.ndarray
    ew: np.ndarray  # (Ek, W) annotation of kept edges
    eid: np.ndarray  # (Ek,) filtration edge ids
    filtration: DelaunayFiltration


def _graph(cx: FilteredComplex, ann: Annotation) -> _Graph:
    from scipy.sparse import csr_matrix

    n = len(cx.points)
    eid = cx.edge_ids
    u, v = np.ascontiguousarray(cx.edges[:, 0]), np.ascontiguousarray(cx.edges[:, 1])
    w = cx.filtration.edge_length[eid]
    g = csr_matrix((np.concatenate([w, w]), (np.concatenate([u, v]), np.concatenate([v, u]))), shape=(n, n))
    return _Graph(
        n=n, csr=g, words=ann.words, u=u, v=v, w=w, ew=ann.words[eid], eid=eid, filtration=cx.filtration
    )


def _candidates(gr: _Graph, roots: np.ndarray, chunk: int = 128, limit: float = np.inf):
    """Shortest candidate per distinct nonzero class over ``roots``.

    ``limit`` (m): only candidates of length <= 2 x limit are needed (Dijkstra stops at
    distance ``limit``). Returns (length (C,), words (C,W), root (C,), edge (C,) kept-edge
    position) and the predecessor rows {root: pred (V,)} when the batch is small (fast mode).
    """
    from scipy.sparse.csgraph import dijkstra

    out_len, out_w, out_r, out_e = [], [], [], []
    preds = {}
    for s in range(0, len(roots), chunk):
        rt = roots[s : s + chunk]
        dist, pred = dijkstra(gr.csr, directed=True, indices=rt, return_predecessors=True, limit=limit)
        pred = pred.astype(np.int64)
        ri, ei, L, Wd = tree_candidates(
            pred, dist, gr.u, gr.v, gr.w, gr.ew, gr.filtration.edge_keys, gr.words
        )
        if len(ri):
            sel = _shortest_per_class(L, Wd)
            out_len.append(L[sel])
            out_w.append(Wd[sel])
            out_r.append(rt[ri[sel]])
            out_e.append(ei[sel])
        if len(roots) <= 4 * chunk:
            for j, r in enumerate(rt.tolist()):
                preds[r] = pred[j]
    if not out_len:
        nw = gr.words.shape[1]
        return (
            np.zeros(0),
            np.zeros((0, nw), np.uint64),
            np.zeros(0, np.int64),
            np.zeros(0, np.int64),
        ), preds
    L = np.concatenate(out_len)
    Wd = np.concatenate(out_w)
    R = np.concatenate(out_r)
    E = np.concatenate(out_e)
    sel = _shortest_per_class(L, Wd)
    return (L[sel], Wd[sel], R[sel], E[sel]), preds


def _shortest_per_class(L: np.ndarray, Wd: np.ndarray) -> np.ndarray:
    """Indices of the shortest entry of every distinct row of ``Wd``, sorted by length."""
    order = np.argsort(L, kind="stable")
    Ws = np.ascontiguousarray(Wd[order])
    if Ws.shape[1] == 1:  # b1 <= 64: the class is one integer
        _, first = np.unique(Ws[:, 0], return_index=True)
    else:
        view = Ws.view(np.dtype((np.void, Ws.dtype.itemsize * Ws.shape[1]))).ravel()
        _, first = np.unique(view, return_index=True)
    sel = order[np.sort(first)]
    return sel


def _greedy(L, Wd, b1: int, span: dict[int, int] | None = None) -> list[int]:
    """Matroid greedy: indices of ``b1`` independent candidates, shortest first; with ``span``
    (a Z/2 pivot basis {highest bit: vector} of a subspace) only candidates whose class lies
    in that subspace."""
    order = np.argsort(L, kind="stable")
    basis: dict[int, int] = {}
    chosen = []
    for i in order.tolist():
        x = words_to_int(Wd[i])
        if span is not None and z2_insert(dict(span), x):
            continue  # independent of the subspace: outside it
        if z2_insert(basis, x):
            chosen.append(i)
        if len(chosen) == b1:
            break
    return chosen


def _walk(pred: np.ndarray, x: int) -> list[int]:
    path = [x]
    while pred[x] >= 0:
        x = int(pred[x])
        path.append(x)
    return path  # x ... root


def _cycle(pred: np.ndarray, a: int, b: int) -> list[int]:
    """Simple cycle lca -> ... -> a -> b -> ... -> lca from the two tree paths and edge (a,b)."""
    pa = _walk(pred, a)
    pb = _walk(pred, b)
    # cut the shared suffix (towards the root), keeping the lowest common ancestor once
    i, j = len(pa) - 1, len(pb) - 1
    while i > 0 and j > 0 and pa[i - 1] == pb[j - 1]:
        i -= 1
        j -= 1
    up_a = pa[: i + 1]  # a ... lca
    up_b = pb[:j]  # b ... (child of lca on b's side)
    return up_a[::-1] + up_b  # lca ... a, b ... ; closes back to lca


def _fps(points: np.ndarray, candidates: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Farthest point sampling of ``k`` ids among ``candidates`` (Euclidean), seeded start."""
    if k >= len(candidates):
        return candidates.copy()
    P = points[candidates]
    chosen = [int(rng.integers(len(candidates)))]
    d = np.linalg.norm(P - P[chosen[0]], axis=1)
    for _ in range(k - 1):
        j = int(np.argmax(d))
        chosen.append(j)
        d = np.minimum(d, np.linalg.norm(P - P[j], axis=1))
    return candidates[np.asarray(chosen)]


def _make_loops(cx: FilteredComplex, gr: _Graph, cands, chosen, preds) -> list[Loop]:
    from scipy.sparse.csgraph import dijkstra

    L, Wd, R, E = cands
    loops = []
    for i in chosen:
        r = int(R[i])
        pred = preds.get(r)
        if pred is None:
            _, pred = dijkstra(gr.csr, directed=True, indices=r, return_predecessors=True)
            preds[r] = pred
        a, b = int(gr.u[E[i]]), int(gr.v[E[i]])
        cyc = np.asarray(_cycle(pred, a, b), dtype=np.int64)
        V = cx.points[cyc]
        length = float(np.linalg.norm(np.roll(V, -1, axis=0) - V, axis=1).sum())
        loops.append(Loop(vertices=V, indices=cyc, length=length))
    loops.sort(key=lambda lp: lp.length)
    return loops


def shortest_loops(
    cx: FilteredComplex,
    exact: bool = False,
    n_roots: int = 4,
    refine: int = 2,
    seed: int = 0,
    ann: Annotation | None = None,
    span_edges=None,
) -> list[Loop]:
    """b1 loops forming an H1 basis of ``cx``, shortest first (see module docstring).

    ``span_edges``: filtration edge ids whose fundamental cycles' classes span a subspace of
    H1 (the birth edges of chosen persistent classes); the loops are then a shortest basis of
    that subspace only (as many loops as its rank, fewer if no candidate cycle reaches some
    of its classes).
    ``exact=True`` roots a shortest-path tree at every vertex (provably shortest basis for
    the edge-length metric); otherwise ``n_roots`` farthest-point roots plus ``refine`` roots
    on each loop found (the first is the cycle's apex, where its two tree paths meet).
    ``ann``: the annotation of ``cx`` when already computed.
    """
    if not isinstance(n_roots, (int, np.integer)) or n_roots < 1:
        raise ParameterError(f"n_roots must be a positive integer, got {n_roots!r}")
    if ann is None:
        ann = annotation(cx)
    if ann.b1 == 0:
        return []
    want, span = ann.b1, None
    if span_edges is not None:
        span = {}
        for e in np.asarray(span_edges, dtype=np.int64).tolist():
            z2_insert(span, words_to_int(ann.words[e]))
        want = len(span)
        if want == 0:
            return []
    gr = _graph(cx, ann)
    # vertices that touch an edge with a nonzero class: only their components carry H1
    hot = np.zeros(gr.n, dtype=bool)
    nz = gr.ew.any(axis=1)
    hot[gr.u[nz]] = True
    hot[gr.v[nz]] = True
    if exact:
        used = np.zeros(gr.n, dtype=bool)
        used[gr.u] = True
        used[gr.v] = True
        roots = np.flatnonzero(used)
        cands, preds = _candidates(gr, roots)
    else:
        from scipy.sparse.csgraph import connected_components

        rng = np.random.default_rng(seed)
        hot_ids = np.flatnonzero(hot)
        roots = _fps(cx.points, hot_ids, n_roots, rng)
        missing = []
        if betti_numbers(cx)[0] > 1:
            _, lab = connected_components(gr.csr, directed=False)
            missing = np.setdiff1d(np.unique(lab[hot_ids]), lab[roots])
        if len(missing):
            first = {int(c): int(i) for i, c in zip(hot_ids[::-1], lab[hot_ids][::-1])}
            roots = np.concatenate([roots, [first[int(c)] for c in missing]])
        cands, preds = _candidates(gr, roots)
        if refine > 0:
            chosen = _greedy(cands[0], cands[1], want, span)
            loops0 = _make_loops(cx, gr, cands, chosen, preds)
            extra = []
            for lp in loops0:
                pick = np.linspace(0, len(lp.indices), refine, endpoint=False).astype(int)
                extra.extend(lp.indices[pick].tolist())
            extra = np.setdiff1d(np.asarray(extra, dtype=np.int64), roots)
            if len(extra) and chosen:
                # the greedy never takes a candidate longer than the longest one it chose
                # already, so its tree paths stay within half that length of the root
                c2, p2 = _candidates(gr, extra, limit=0.5 * float(cands[0][chosen].max()) * (1 + 1e-9))
                preds.update(p2)
                merged = tuple(np.concatenate([x, y]) for x, y in zip(cands, c2))
                sel = _shortest_per_class(merged[0], merged[1])
                cands = tuple(x[sel] for x in merged)
    chosen = _greedy(cands[0], cands[1], want, span)
    if span is None and len(chosen) != ann.b1:  # pragma: no cover - would be a bug in the annotation
        raise RuntimeError(f"found {len(chosen)} independent loops, expected b1 = {ann.b1}")
    return _make_loops(cx, gr, cands, chosen, preds)
