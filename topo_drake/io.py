"""Input: point clouds and meshes from files or built-in objects, validated, in metres.

Every downstream stage consumes a :class:`PointCloud` whose ``points`` are a finite float64
array of shape (N, 3) in metres with N >= 10, no duplicates, and a non-degenerate spread
(``topo_drake.validation``). Files are read by ``topo_drake.readers`` (one reader per
format, after ``topo_drake.formats`` checked the file against its own header).

A mesh becomes points by uniform surface sampling (paper Sec. IV): ``points`` samples
(default 2100) with zero-mean Gaussian noise of standard deviation ``noise`` metres (default
0.003) from ``seed`` (default 0). ``view`` keeps only the points visible from a camera
position (open3d's hidden point removal, before the noise is added) to mimic one depth view;
``scale`` scales the input about the origin (the paper scales its real mug by 2.5).

Clouds above ``downsample.DOWNSAMPLE_ABOVE`` points are reduced by a voxel grid unless
``downsample=False``, and ``topo_drake.memory`` refuses sizes the machine cannot hold before
they are allocated. Units: a bounding box above 5 m is an error with the centimetre or
millimetre hint; above 1.5 m it is a note with the centimetre hint.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from topo_drake import interrupts, memory, status
from topo_drake.downsample import DOWNSAMPLE_ABOVE, voxel_downsample, voxel_spacing
from topo_drake.errors import ParameterError, PointCloudError
from topo_drake.hands import HANDS, get_hand
from topo_drake.readers import read_source
from topo_drake.validation import MIN_POINTS, drop_nonfinite, validate_points

log = logging.getLogger(__name__)

DEFAULT_POINTS = 2100
DEFAULT_NOISE = 0.003  # m, Gaussian sigma (paper Sec. IV)
LARGE_DIAGONAL = 1.5  # m; above this the object is larger than a hand grasps (centimetre hint)
MAX_NOISE = 0.05  # m; a larger sigma is almost surely in millimetres
SAMPLE_CHUNK = 1_000_000  # surface samples drawn at a time (bounds the temporaries)


@dataclass
class PointCloud:
    """Validated input points.

    Attributes:
        points: (N, 3) float64, metres.
        mesh: the source surface (trimesh.Trimesh, already scaled) or None for a cloud.
        name: built-in object name or file path.
        notes: human-readable notes on what validation changed (dropped NaNs, merged points).
        noise: the Gaussian noise sigma added to the points (m).
    """

    points: np.ndarray
    mesh: object | None
    name: str
    notes: list[str] = field(default_factory=list)
    noise: float = 0.0


def load_points(
    source: str | Path,
    points: int | None = None,
    noise: float | None = None,
    seed: int = 0,
    view: tuple[float, float, float] | np.ndarray | None = None,
    scale: float = 1.0,
    downsample: bool = True,
    min_loop_diameter: float | None = None,
    **object_params,
) -> PointCloud:
    """Load a file or built-in object as a validated point cloud.

    Args:
        source: a file path or a built-in object name (see ``topo_drake.objects``).
        points: number of surface samples for a mesh (default 2100); for a cloud, a random
            subset of this size is kept when the cloud is larger (default: all points).
        noise: Gaussian noise sigma in metres added to the points (default 0.003 for a mesh,
            0 for a cloud); with a ``view``, to the visible points (``view_noise``).
        seed: seed of every random choice (sampling, noise, subsets).
        view: camera position (3,) in metres; keep only the points visible from it.
        scale: uniform scale factor applied first (about the origin).
        downsample: reduce clouds above DOWNSAMPLE_ABOVE points with a voxel grid (else keep
            them, if memory allows).
        min_loop_diameter: the hand's smallest graspable inner diameter (m), for the voxel edge
            (default: the default hand's ``min_loop_diameter``).
        **object_params: parameters of a built-in object (for example ``scale`` of the cup is
            passed as ``object_scale``).

    Returns:
        PointCloud with points (N, 3) in metres.
    """
    _check_parameters(points, noise, scale, view, seed)
    rng = np.random.default_rng(seed)
    name = str(source)
    if points is not None:
        _require_memory(points, downsample, f"--points {points}")
    mesh, cloud, notes = read_source(source, object_params)
    interrupts.check()
    if mesh is not None:
        mesh = mesh.copy()
        mesh.apply_scale(scale)
        n = DEFAULT_POINTS if points is None else points
        sigma = DEFAULT_NOISE if noise is None else noise
        if n > DOWNSAMPLE_ABOVE:
            status.say(f"sampling {n} points on the surface")
        xyz = sample_surface(mesh, n, rng)
    else:
        _require_memory(len(cloud), downsample, f"the {len(cloud)} points of {name}")
        xyz = np.asarray(cloud, dtype=np.float64) * scale
        sigma = 0.0 if noise is None else noise
        if points is not None and len(xyz) > points:
            xyz = xyz[np.sort(rng.choice(len(xyz), size=points, replace=False))]
    xyz, more = drop_nonfinite(xyz, name)
    notes += more
    if view is not None:  # what the camera sees of the surface, then the sensor's noise
        xyz = view_noise(visible_points(xyz, np.asarray(view, dtype=np.float64)), sigma, seed)
    elif sigma > 0:
        xyz += rng.normal(0.0, sigma, size=xyz.shape)
    if len(xyz) > DOWNSAMPLE_ABOVE and downsample:
        n_full = len(xyz)
        if min_loop_diameter is None:
            min_loop_diameter = get_hand(HANDS.default).min_loop_diameter
        xyz, spacing = voxel_downsample(xyz, voxel_spacing(sigma, min_loop_diameter))
        notes.append(
            f"{n_full} points are more than {DOWNSAMPLE_ABOVE}: reduced to {len(xyz)} by a "
            f"{spacing * 1000:.1f} mm voxel grid (--no-downsample keeps them all)"
        )
    xyz, more = validate_points(xyz)
    diagonal = float(np.linalg.norm(xyz.max(axis=0) - xyz.min(axis=0)))
    if diagonal > LARGE_DIAGONAL:
        more.append(
            f"the object is {diagonal:.1f} m across, more than a hand grasps; if the input is in "
            f"centimetres, use --scale 0.01"
        )
    return PointCloud(points=xyz, mesh=mesh, name=name, notes=notes + more, noise=float(sigma))


def _require_memory(n: int, downsample: bool, what: str) -> None:
    """Refuse point counts whose loading (and, without downsampling, topology) exceeds memory."""
    per_point = memory.LOAD_BYTES_PER_POINT
    if n > DOWNSAMPLE_ABOVE and not downsample:
        per_point += memory.TOPOLOGY_BYTES_PER_POINT
        what += " with --no-downsample"
    memory.require(float(n) * per_point, what)


def _check_parameters(points, noise, scale, view, seed=0) -> None:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**63:
        raise ParameterError(f"--seed must be a whole number from 0 to 2^63 - 1, got {seed}")
    if points is not None and (not float(points).is_integer() or points < MIN_POINTS):
        raise ParameterError(f"--points must be a whole number >= {MIN_POINTS}, got {points}")
    if noise is not None and not (np.isfinite(noise) and noise >= 0):
        raise ParameterError(f"--noise must be a finite sigma >= 0 in metres, got {noise}")
    if noise is not None and noise > MAX_NOISE:
        raise ParameterError(
            f"--noise {noise:g} is a sigma in metres, larger than a hand-sized object; "
            f"for {noise:g} mm use --noise {noise / 1000:g}"
        )
    if not (np.isfinite(scale) and scale > 0):
        raise ParameterError(f"--scale must be a positive finite factor, got {scale}")
    if view is not None:
        v = np.asarray(view, dtype=np.float64)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ParameterError(f"--view must be three finite coordinates X,Y,Z in metres, got {view}")


def sample_surface(mesh, n: int, rng: np.random.Generator) -> np.ndarray:
    """Sample n points uniformly by area on a triangle mesh.

    Args:
        mesh: trimesh.Trimesh.
        n: number of points.
        rng: numpy Generator (the only source of randomness).

    Returns:
        (n, 3) float64 points on the surface.
    """
    tris = np.asarray(mesh.triangles, dtype=np.float64)  # (F, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    if not np.isfinite(area.sum()) or area.sum() <= 0:
        raise PointCloudError("the mesh has zero surface area: nothing to sample")
    out = np.empty((n, 3), dtype=np.float64)
    p = area / area.sum()
    for lo in range(0, n, SAMPLE_CHUNK):  # in chunks: the temporaries stay ~200 MB
        m = min(SAMPLE_CHUNK, n - lo)
        face = rng.choice(len(tris), size=m, p=p)
        r1, r2 = rng.random((2, m))
        s = np.sqrt(r1)
        a, b, c = 1.0 - s, s * (1.0 - r2), s * r2  # uniform barycentric coordinates
        t = tris[face]
        out[lo : lo + m] = a[:, None] * t[:, 0] + b[:, None] * t[:, 1] + c[:, None] * t[:, 2]
    return out


def view_noise(points: np.ndarray, sigma: float, seed: int) -> np.ndarray:
    """The visible points (M, 3) of a one-camera view measured with Gaussian depth noise
    ``sigma`` (m), drawn from the view's own generator (seeded ``seed`` + 1, apart from the
    one that sampled the surface): ``load_points(view=...)`` and the real-mug experiment's
    ``partial_view`` give the same cloud for the same samples, seed and sigma."""
    if not sigma > 0:
        return np.array(points, dtype=np.float64)
    return points + np.random.default_rng(seed + 1).normal(0.0, sigma, size=points.shape)


def visible_points(points: np.ndarray, camera: np.ndarray, radius_factor: float = 100.0) -> np.ndarray:
    """Keep the points visible from a camera position (hidden point removal, Katz et al. 2007).

    Args:
        points: (N, 3) metres.
        camera: (3,) camera position, metres, outside the cloud.
        radius_factor: spherical-flip radius as a multiple of the cloud's extent.

    Returns:
        (M, 3) visible points, M <= N, in their original order.
    """
    import open3d as o3d  # heavy: only for partial views

    centre = points.mean(axis=0)
    extent = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    if np.linalg.norm(camera - centre) <= 0.5 * extent:
        raise ParameterError(f"--view {_xyz(camera)} lies inside the object; put the camera outside it")
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    distance = float(np.linalg.norm(camera - centre))
    _, index = pcd.hidden_point_removal(camera.tolist(), radius_factor * max(distance, extent))
    keep = np.sort(np.asarray(index, dtype=np.int64))
    if len(keep) == 0:
        raise PointCloudError(f"no point is visible from --view {_xyz(camera)}")
    return points[keep]


def _xyz(v) -> str:
    return ",".join(f"{float(x):g}" for x in v)


def parse_view(text: str) -> np.ndarray:
    """Parse 'X,Y,Z' (metres) into a (3,) array; raise ParameterError otherwise."""
    try:
        v = np.array([float(t) for t in text.split(",")], dtype=np.float64)
    except ValueError:
        v = np.zeros(0)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ParameterError(f"--view must be three comma-separated numbers X,Y,Z in metres, got '{text}'")
    return v
