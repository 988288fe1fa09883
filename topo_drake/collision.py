"""Convex decomposition of an object surface for Drake signed-distance queries.

Drake treats a Mesh collision shape as its convex hull, which would fill the very holes we
grasp through. The object's collision geometry is therefore a set of convex pieces from
V-HACD (`vhacdx`), cached on disk by a content hash of the mesh and the parameters
(directory: $TOPO_DRAKE_CACHE, else ~/.cache/topo-drake).
"""

import hashlib
import json
import os
import time
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from topo_drake import status
from topo_drake.errors import GeometryError, ParameterError


@dataclass
class VhacdParams:
    """V-HACD parameters (``vhacdx.compute_vhacd`` keyword names); None leaves vhacdx's own default.

    The defaults keep the holes open and the pieces follow a 0.26 m torus to within ~1.7 mm
    (32 hulls at 100k voxels deviate up to ~6 mm); ~5 s for a torus, ~12 s for the YCB mug, once.
    """

    maxConvexHulls: int = 64
    resolution: int = 400_000
    minimumVolumePercentErrorAllowed: float = 0.5
    maxNumVerticesPerCH: int = 64
    maxRecursionDepth: int | None = None
    shrinkWrap: bool | None = None
    fillMode: str | None = None
    minEdgeLength: int | None = None
    findBestPlane: bool | None = None

    def to_kwargs(self) -> dict:
        """The parameters that are set, as ``compute_vhacd`` keyword arguments."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}


DEFAULT_VHACD = VhacdParams().to_kwargs()
_ALLOWED = {f.name for f in fields(VhacdParams)}
_FORMAT = 2


def cache_dir() -> Path:
    """Cache directory: $TOPO_DRAKE_CACHE, else ~/.cache/topo-drake (created on demand)."""
    env = os.environ.get("TOPO_DRAKE_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "topo-drake"


@dataclass
class ConvexDecomposition:
    """Convex pieces of an object surface.

    Attributes:
        pieces: list of (n_i, 3) float64 vertex arrays (metres, object/world frame); each piece
            is the convex hull of its vertices.
        key: content hash of (mesh, parameters).
        params: the V-HACD parameters used.
        seconds: time V-HACD took when the pieces were computed (kept in the cache entry).
        from_cache: whether the pieces were read from the disk cache.
    """

    pieces: list[np.ndarray]
    key: str
    params: dict
    seconds: float
    from_cache: bool = False
    path: Path | None = field(default=None)

    def to_dict(self) -> dict:
        """JSON-ready summary (no vertex data)."""
        return {
            "pieces": len(self.pieces),
            "vertices": int(sum(len(p) for p in self.pieces)),
            "key": self.key,
            "params": self.params,
            "seconds": self.seconds,
            "from_cache": self.from_cache,
            "path": str(self.path) if self.path else None,
        }


def _check_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4:
        raise GeometryError(f"object mesh needs (N>=4, 3) vertices, got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) < 4:
        raise GeometryError(f"object mesh needs (F>=4, 3) triangle faces, got shape {f.shape}")
    if not np.all(np.isfinite(v)):
        raise GeometryError("object mesh has non-finite vertices")
    if f.min() < 0 or f.max() >= len(v):
        raise GeometryError("object mesh faces index missing vertices")
    return v, f


def decomposition_key(vertices: np.ndarray, faces: np.ndarray, params: dict) -> str:
    """sha256 over the vertex/face bytes, the parameters and the cache format version."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    h.update(json.dumps({"params": params, "format": _FORMAT}, sort_keys=True).encode())
    return h.hexdigest()[:32]


def convex_decomposition(mesh, params: dict | None = None, cache: bool = True) -> ConvexDecomposition:
    """Convex decomposition of a closed surface with V-HACD, cached by content hash.

    Args:
        mesh: a trimesh.Trimesh or a (vertices (N,3), faces (F,3)) pair, metres.
        params: ``VhacdParams``, or a mapping of overrides of its defaults (``DEFAULT_VHACD``).
        cache: read/write the on-disk cache.
    Returns:
        ConvexDecomposition with one (n_i,3) vertex array per convex piece.
    """
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        vertices, faces = mesh.vertices, mesh.faces
    else:
        try:
            vertices, faces = mesh
        except (TypeError, ValueError):
            raise GeometryError("object must be a trimesh.Trimesh or a (vertices, faces) pair") from None
    v, f = _check_mesh(vertices, faces)
    p = dict(DEFAULT_VHACD)
    if isinstance(params, VhacdParams):
        params = params.to_kwargs()
    for k, val in (params or {}).items():
        if k not in _ALLOWED:
            raise ParameterError(f"unknown V-HACD parameter {k!r}; allowed: {', '.join(sorted(_ALLOWED))}")
        p[k] = val
    key = decomposition_key(v, f, p)
    path = cache_dir() / f"vhacd-{key}.npz"
    if cache and path.exists():
        try:
            with np.load(path) as z:
                n = int(z["n"])
                pieces = [z[f"p{i}"] for i in range(n)]
                seconds = float(z["seconds"])
            return ConvexDecomposition(pieces, key, p, seconds, from_cache=True, path=path)
        except (OSError, KeyError, ValueError):
            pass  # unreadable cache entry: recompute and overwrite
    from vhacdx import compute_vhacd

    status.say(f"convex decomposition of the object (V-HACD, {len(f)} faces; once, then cached)")
    t0 = time.perf_counter()
    # vhacdx takes VTK-style polygons: a flat [3, a, b, c, 3, ...] array (an (F,3) array is misread).
    polys = np.column_stack((np.full(len(f), 3, dtype=np.int64), f)).ravel().astype(np.uint32)
    hulls = compute_vhacd(v, polys, **p)
    seconds = time.perf_counter() - t0
    pieces = [np.asarray(hv, dtype=np.float64) for hv, _ in hulls if len(hv) >= 4]
    if not pieces:
        raise GeometryError("convex decomposition produced no pieces (degenerate object mesh?)")
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}.npz")
        np.savez(tmp, n=len(pieces), seconds=seconds, **{f"p{i}": pc for i, pc in enumerate(pieces)})
        os.replace(tmp, path)
    return ConvexDecomposition(pieces, key, p, seconds, from_cache=False, path=path if cache else None)
