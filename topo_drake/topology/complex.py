"""The filtered Delaunay complex of a point cloud (paper Sec. III-A).

The Delaunay tetrahedralization of the points (scipy / qhull) triangulates their convex
hull. Every simplex gets the filtration value "length of its longest edge"; the filtered
complex at an edge limit ``max_edge`` keeps exactly the simplices whose every edge is
<= ``max_edge`` (the paper removes everything with an edge longer than 4 cm). All vertices
are always kept. A kept triangle or edge may be a face of no kept tetrahedron.

The edges and triangles come from compiled loops over qhull's tetrahedra
(``kernels.tetrahedra_edges``: each edge found among those of its smaller vertex;
``kernels.tetrahedra_faces``: qhull's neighbour table, a face listed once, by the tetrahedron
with the smaller index, or by its only tetrahedron on the hull).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from topo_drake.errors import ParameterError, PointCloudError
from topo_drake.topology.kernels import tetrahedra_edges, tetrahedra_faces

#: From this many points on, the points are spatially sorted before qhull.
SPATIAL_SORT_MIN = 10000


def _as_points(points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise PointCloudError(f"points must have shape (N, 3), got {p.shape}")
    if len(p) < 5:
        raise PointCloudError(f"a Delaunay tetrahedralization needs at least 5 points, got {len(p)}")
    if not np.all(np.isfinite(p)):
        raise PointCloudError("points contain NaN or infinite coordinates")
    return p


def check_max_edge(max_edge) -> float:
    """Validate an edge limit (metres): a finite positive number."""
    try:
        value = float(max_edge)
    except (TypeError, ValueError):
        raise ParameterError(f"edge limit must be a positive number in metres, got {max_edge!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise ParameterError(f"edge limit must be a positive number in metres, got {max_edge!r}")
    return value


def sort_keys(keys: np.ndarray, bound: int) -> tuple[np.ndarray, np.ndarray]:
    """(sorted keys, the permutation that sorts them) of non-negative int64 ``keys`` <
    ``bound``. When key and position fit in 63 bits together they are packed into one int64
    and sorted by value (numpy's vectorized sort is several times faster than an argsort);
    else a stable argsort."""
    shift = int(len(keys)).bit_length()
    if int(bound - 1).bit_length() + shift <= 63:
        packed = np.sort((keys << shift) | np.arange(len(keys), dtype=np.int64))
        return packed >> shift, packed & ((1 << shift) - 1)
    order = np.argsort(keys, kind="stable")
    return keys[order], order


def _row_max(values: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(R,) max of ``values[ids]`` over each row of ``ids`` (R,k), column by column."""
    out = values[ids[:, 0]]
    for k in range(1, ids.shape[1]):
        np.maximum(out, values[ids[:, k]], out=out)
    return out


class DelaunayFiltration:
    """The full Delaunay tetrahedralization with every simplex's filtration value.

    Attributes (all vertex ids sorted within each simplex):
        points (N,3) float64, metres.
        tetrahedra (T,4), edges (E,2), triangles (F,3) int64.
        edge_length (E,), triangle_value (F,), tetrahedron_value (T,): longest edge, metres.
        triangle_edges (F,3): edge ids of (a,b), (a,c), (b,c).
        triangle_tets (F,2): the two tetrahedra of each triangle; -1 = outside the hull.
    Edges are sorted by the key ``a * N + b`` (so ``edge_id`` can binary-search them).
    """

    def __init__(self, points):
        from scipy.spatial import Delaunay, QhullError

        self.points = _as_points(points)
        n = len(self.points)
        # qhull is faster on spatially coherent input (~15 % at 30k points): feed it the
        # points sorted along their widest axis and map the vertex ids back
        perm = (
            np.argsort(self.points[:, int(np.argmax(np.ptp(self.points, axis=0)))], kind="stable")
            if n >= SPATIAL_SORT_MIN
            else None
        )
        try:
            dt = Delaunay(self.points if perm is None else self.points[perm])
        except QhullError as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else "qhull error"
            raise PointCloudError(
                f"Delaunay tetrahedralization failed (points flat or degenerate?): {first}"
            ) from None
        simp = np.ascontiguousarray(dt.simplices, dtype=np.int64)
        if perm is not None:
            simp = perm[simp]
        nbr = np.ascontiguousarray(dt.neighbors, dtype=np.int64)
        # sorts each tetrahedron's vertices (and its neighbours alike) in place
        self.edges, self.edge_keys, tet_edges = tetrahedra_edges(simp, nbr, n)
        self.tetrahedra = simp
        d = self.points[self.edges[:, 1]] - self.points[self.edges[:, 0]]
        self.edge_length = np.sqrt(np.einsum("ij,ij->i", d, d))
        self.tetrahedron_value = _row_max(self.edge_length, tet_edges)
        self.triangles, self.triangle_edges, self.triangle_tets = tetrahedra_faces(simp, nbr, tet_edges)
        self.triangle_value = _row_max(self.edge_length, self.triangle_edges)

    @property
    def n_points(self) -> int:
        return len(self.points)

    def edge_id(self, a, b) -> np.ndarray:
        """Edge ids of vertex pairs (a, b) (arrays, any order); -1 where not a Delaunay edge."""
        a = np.asarray(a, dtype=np.int64)
        b = np.asarray(b, dtype=np.int64)
        key = np.minimum(a, b) * self.n_points + np.maximum(a, b)
        idx = np.searchsorted(self.edge_keys, key)
        idx = np.minimum(idx, len(self.edge_keys) - 1)
        return np.where(self.edge_keys[idx] == key, idx, -1)

    def complex(self, max_edge: float) -> FilteredComplex:
        """The sub-complex of all simplices whose every edge is <= ``max_edge`` (metres)."""
        lim = check_max_edge(max_edge)
        em = self.edge_length <= lim
        fm = self.triangle_value <= lim
        tm = self.tetrahedron_value <= lim
        return FilteredComplex(
            points=self.points,
            edges=self.edges[em],
            triangles=self.triangles[fm],
            tetrahedra=self.tetrahedra[tm],
            max_edge=lim,
            filtration=self,
            edge_mask=em,
            triangle_mask=fm,
            tetrahedron_mask=tm,
        )


@dataclass
class FilteredComplex:
    """A filtered Delaunay complex: all points plus the kept edges, triangles, tetrahedra.

    points (N,3) float64 metres; edges (E,2), triangles (F,3), tetrahedra (T,4) int64 with
    sorted vertex ids per row; ``max_edge`` the edge limit (metres). The masks select the
    kept simplices among the ``filtration``'s (full Delaunay) arrays.
    """

    points: np.ndarray
    edges: np.ndarray
    triangles: np.ndarray
    tetrahedra: np.ndarray
    max_edge: float
    filtration: DelaunayFiltration = field(repr=False)
    edge_mask: np.ndarray = field(repr=False)
    triangle_mask: np.ndarray = field(repr=False)
    tetrahedron_mask: np.ndarray = field(repr=False)

    @property
    def edge_ids(self) -> np.ndarray:
        """(E,) ids of the kept edges in the filtration's edge arrays (sorted)."""
        return np.flatnonzero(self.edge_mask)

    @property
    def edge_length(self) -> np.ndarray:
        """(E,) Euclidean length of every kept edge, metres."""
        return self.filtration.edge_length[self.edge_mask]

    def boundary_triangles(self) -> np.ndarray:
        """(B,3) triangles of exactly one kept tetrahedron (oriented outwards) plus kept
        triangles in no kept tetrahedron (orientation arbitrary)."""
        f = self.filtration
        tt = f.triangle_tets
        kept_tet = np.zeros(len(f.tetrahedra) + 1, dtype=bool)  # last slot: outside
        kept_tet[:-1] = self.tetrahedron_mask
        k0 = kept_tet[tt[:, 0]]
        k1 = kept_tet[tt[:, 1]]  # -1 indexes the outside slot (False)
        fm = self.triangle_mask
        one = fm & (k0 ^ k1)
        none = fm & ~k0 & ~k1
        tris = f.triangles[one].copy()
        inner = np.where(k0[one], tt[one, 0], tt[one, 1])
        # orient each boundary triangle so that its normal points away from its tetrahedron
        p = f.points
        a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
        centroid = p[f.tetrahedra[inner]].mean(axis=1)
        normal = np.cross(b - a, c - a)
        flip = np.einsum("ij,ij->i", normal, a - centroid) < 0
        tris[flip] = tris[flip][:, [0, 2, 1]]
        return np.concatenate([tris, f.triangles[none]], axis=0)

    def boundary_surface(self):
        """The complex's boundary as a ``trimesh.Trimesh`` (for plots and collision geometry)."""
        import trimesh

        return trimesh.Trimesh(vertices=self.points, faces=self.boundary_triangles(), process=False)

    def to_dict(self) -> dict:
        return {
            "max_edge": self.max_edge,
            "vertices": int(len(self.points)),
            "edges": int(len(self.edges)),
            "triangles": int(len(self.triangles)),
            "tetrahedra": int(len(self.tetrahedra)),
        }


def filtered_delaunay(points, max_edge: float) -> FilteredComplex:
    """Filtered Delaunay complex of ``points`` (N,3) metres at edge limit ``max_edge`` metres.

    Keeps exactly the Delaunay simplices whose every edge is <= ``max_edge``.
    """
    lim = check_max_edge(max_edge)
    return DelaunayFiltration(points).complex(lim)
