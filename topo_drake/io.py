"""Input: point clouds and meshes from files or built-in objects, validated, in metres.

Every downstream stage consumes a :class:`PointCloud` whose ``points`` are a finite float64
array of shape (N, 3) in metres with N >= 10, no duplicates, and a non-degenerate spread.

Readers, by file extension:

- point clouds: ``.ply`` (without faces) ``.pcd`` ``.xyz`` ``.txt`` ``.csv`` ``.npy``
- meshes: ``.obj`` ``.stl`` ``.ply`` (with faces) ``.off`` ``.glb``

A mesh becomes points by uniform surface sampling (paper Sec. IV): ``points`` samples
(default 2100) with zero-mean Gaussian noise of standard deviation ``noise`` metres (default
0.003) from ``seed`` (default 0). ``view`` keeps only the points visible from a camera
position (open3d's hidden point removal, before the noise is added) to mimic one depth view;
``scale`` scales the input about the origin (the paper scales its real mug by 2.5).

Files are checked against their own headers first (``topo_drake.formats``: truncated data,
header counts that disagree with the data, a mesh without faces, unreadable text). A mesh
that is not watertight is accepted with a note (sampling its surface is still meaningful).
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
from topo_drake.errors import InputError, ParameterError, PointCloudError
from topo_drake.formats import check_file

log = logging.getLogger(__name__)

DEFAULT_POINTS = 2100
DEFAULT_NOISE = 0.003  # m, Gaussian sigma (paper Sec. IV)
MIN_POINTS = 10
MAX_NONFINITE_FRACTION = 0.01
MAX_DIAGONAL = 5.0  # m; a larger bounding box is almost surely in centimetres or millimetres
MAX_COORDINATE = 1e6  # m; larger coordinates are corrupt data, not units
MM_DIAGONAL = 60.0  # m; above this a hand-sized object is in millimetres rather than centimetres
LARGE_DIAGONAL = 1.5  # m; above this the object is larger than a hand grasps (centimetre hint)
MAX_NOISE = 0.05  # m; a larger sigma is almost surely in millimetres
HAND_MIN_LOOP = 0.03  # m; default smallest graspable inner diameter for the voxel spacing
SAMPLE_CHUNK = 1_000_000  # surface samples drawn at a time (bounds the temporaries)
FLATNESS_TOLERANCE = 1e-3  # relative singular value below which the cloud is degenerate
DUPLICATE_TOLERANCE = 1e-9  # m; points closer than this (on a grid) are merged

CLOUD_EXTENSIONS = (".pcd", ".xyz", ".txt", ".csv", ".npy")
MESH_EXTENSIONS = (".obj", ".stl", ".off", ".glb")
EITHER_EXTENSIONS = (".ply",)
SUPPORTED_EXTENSIONS = CLOUD_EXTENSIONS + MESH_EXTENSIONS + EITHER_EXTENSIONS


@dataclass
class PointCloud:
    """Validated input points.

    Attributes:
        points: (N, 3) float64, metres.
        mesh: the source surface (trimesh.Trimesh, already scaled) or None for a cloud.
        name: built-in object name or file path.
        notes: human-readable notes on what validation changed (dropped NaNs, merged points).
    """

    points: np.ndarray
    mesh: object | None
    name: str
    notes: list[str] = field(default_factory=list)


def load_points(
    source: str | Path,
    points: int | None = None,
    noise: float | None = None,
    seed: int = 0,
    view: tuple[float, float, float] | np.ndarray | None = None,
    scale: float = 1.0,
    downsample: bool = True,
    min_loop_diameter: float = HAND_MIN_LOOP,
    **object_params,
) -> PointCloud:
    """Load a file or built-in object as a validated point cloud.

    Args:
        source: a file path or a built-in object name (see ``topo_drake.objects``).
        points: number of surface samples for a mesh (default 2100); for a cloud, a random
            subset of this size is kept when the cloud is larger (default: all points).
        noise: Gaussian noise sigma in metres added to the points (default 0.003 for a mesh,
            0 for a cloud).
        seed: seed of every random choice (sampling, noise, subsets).
        view: camera position (3,) in metres; keep only the points visible from it.
        scale: uniform scale factor applied first (about the origin).
        downsample: reduce clouds above DOWNSAMPLE_ABOVE points with a voxel grid (else keep
            them, if memory allows).
        min_loop_diameter: the hand's smallest graspable inner diameter (m), for the voxel edge.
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
    mesh, cloud, notes = _read_source(source, object_params)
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
        xyz = visible_points(xyz, np.asarray(view, dtype=np.float64))
    if sigma > 0:
        xyz += rng.normal(0.0, sigma, size=xyz.shape)
    if len(xyz) > DOWNSAMPLE_ABOVE and downsample:
        n_full = len(xyz)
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
    return PointCloud(points=xyz, mesh=mesh, name=name, notes=notes + more)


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


def _read_source(source, object_params):
    """Return (mesh, None, notes) or (None, points (N,3), notes) for a path or a built-in name.

    A bare name (no folder, no extension) of a built-in object is the object even when a
    folder of that name exists (a result folder ``cup`` does not shadow the built-in cup)."""
    path = Path(source)
    from topo_drake import objects

    interrupts.check()  # trimesh's import swallows a KeyboardInterrupt (except BaseException)

    if not path.suffix and path.parent == Path(".") and str(source) in objects.OBJECTS:
        return objects.get_mesh(str(source), **object_params), None, []
    if not path.exists():
        if path.suffix or path.parent != Path("."):
            raise InputError(f"no such file: {source}")
        raise InputError(
            f"'{source}' is neither a file nor a built-in object "
            f"(built-in: {', '.join(objects.object_names())})"
        )
    if path.is_dir():
        raise InputError(f"'{source}' is a directory, not a point cloud or mesh file")
    if object_params:
        raise ParameterError(f"object parameters {sorted(object_params)} apply to built-in objects only")
    ext = path.suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        raise InputError(
            f"unknown file extension '{ext or path.name}' of {source} "
            f"(supported: {' '.join(SUPPORTED_EXTENSIONS)})"
        )
    try:
        check_file(path, ext)
        if ext in CLOUD_EXTENSIONS:
            return None, _read_cloud(path, ext), []
        return _read_mesh_or_ply_cloud(path)
    except (InputError, PointCloudError):
        raise
    except UnicodeDecodeError as exc:
        raise InputError(
            f"cannot read {source}: not UTF-8 or ASCII text (byte at offset {exc.start})"
        ) from exc
    except PermissionError as exc:
        raise InputError(f"cannot read {source}: permission denied") from exc
    except MemoryError as exc:
        raise InputError(f"cannot read {source}: its contents do not fit in memory") from exc
    except Exception as exc:  # every reader's own failure becomes one clear line
        raise InputError(f"cannot read {source}: {_one_line(exc)}") from exc


def _one_line(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _read_cloud(path: Path, ext: str) -> np.ndarray:
    """Read an (N,3) array of points from a .npy, .pcd or text file."""
    if ext == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except ValueError:
            raise InputError(f"cannot read {path}: not a NumPy .npy array of numbers") from None
    elif ext == ".pcd":
        arr = _read_pcd(path)
    else:
        arr = _read_text_cloud(path)
    arr = np.asarray(arr)
    if arr.size == 0:
        return np.zeros((0, 3))
    if arr.ndim != 2 or arr.shape[1] < 3 or not np.issubdtype(arr.dtype, np.number):
        raise InputError(
            f"cannot read {path}: expected rows of x y z coordinates, got an array of shape {arr.shape}"
        )
    return arr[:, :3].astype(np.float64)


def _read_text_cloud(path: Path) -> np.ndarray:
    """Rows of numbers separated by commas, semicolons or white space; a header line is skipped."""
    text = path.read_text(errors="strict")
    rows = []
    for line in text.replace(";", " ").replace(",", " ").splitlines():
        fields = line.split()
        if not fields or fields[0].startswith("#"):
            continue
        try:
            rows.append([float(f) for f in fields[:3]])
        except ValueError:
            if rows:  # a non-numeric line after data is corruption, not a header
                raise InputError(f"cannot read {path}: non-numeric line '{line.strip()[:40]}'") from None
            continue
        if len(rows[-1]) < 3:
            raise InputError(f"cannot read {path}: a line has fewer than 3 coordinates")
    return np.array(rows, dtype=np.float64).reshape(-1, 3)


def _read_pcd(path: Path) -> np.ndarray:
    import open3d as o3d  # heavy: only for .pcd files

    with path.open("rb") as f:
        if not f.read(64).lstrip().startswith((b"#", b"VERSION", b"FIELDS")):
            raise InputError(f"cannot read {path}: not a PCD file (no PCD header)")
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        pcd = o3d.io.read_point_cloud(str(path), format="pcd")
    pts = np.asarray(pcd.points, dtype=np.float64)
    if len(pts) == 0:
        raise InputError(f"cannot read {path}: open3d found no points in the PCD data")
    return pts


def _read_mesh_or_ply_cloud(path: Path):
    """Read a mesh file with trimesh; a .ply without faces is a point cloud."""
    import trimesh

    loaded = trimesh.load(str(path), force=None, process=False)
    if isinstance(loaded, trimesh.Scene):
        if not loaded.geometry:
            raise InputError(f"cannot read {path}: the file holds no geometry")
        loaded = loaded.to_geometry() if hasattr(loaded, "to_geometry") else loaded.dump(concatenate=True)
    if isinstance(loaded, trimesh.PointCloud):
        return None, np.asarray(loaded.vertices, dtype=np.float64), []
    if not isinstance(loaded, trimesh.Trimesh):
        raise InputError(f"cannot read {path}: unsupported geometry {type(loaded).__name__}")
    if len(loaded.faces) == 0:
        if path.suffix.lower() != ".ply":
            raise InputError(f"cannot read {path}: the mesh has {len(loaded.vertices)} vertices but no faces")
        return None, np.asarray(loaded.vertices, dtype=np.float64), []
    if not np.all(np.isfinite(loaded.vertices)):
        raise InputError(f"cannot read {path}: the mesh has non-finite vertex coordinates")
    if loaded.faces.min() < 0 or loaded.faces.max() >= len(loaded.vertices):
        raise InputError(f"cannot read {path}: a face refers to a vertex the file does not have")
    with np.errstate(all="ignore"):
        area = float(loaded.area)
    if not area > 0:
        raise PointCloudError(f"the mesh in {path} has zero surface area")
    notes = []
    if not loaded.is_watertight:
        notes.append(
            f"the mesh in {path} is not watertight (it has holes or open edges); its surface "
            f"is sampled as it is"
        )
    return loaded, None, notes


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


def drop_nonfinite(points: np.ndarray, name: str | None = None) -> tuple[np.ndarray, list[str]]:
    """Drop rows with NaN or inf when under 1 % of the cloud (depth sensors mark missing
    returns so); else raise PointCloudError (naming ``name``, the input, when given)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    finite = np.all(np.isfinite(points), axis=1)
    bad = int((~finite).sum())
    if bad == 0:
        return points, []
    if len(points) == 0 or bad / len(points) >= MAX_NONFINITE_FRACTION:
        where = f" of {name}" if name else ""
        raise PointCloudError(
            f"{bad} of {len(points)} points{where} have NaN or infinite coordinates "
            f"({100 * bad / max(len(points), 1):.1f} %, at most 1 % can be dropped)"
        )
    where = f" of {name}" if name else ""
    return points[finite], [f"dropped {bad} points{where} with NaN or infinite coordinates"]


def validate_points(points: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Check a cloud is usable by the topology stage.

    Args:
        points: (N, 3) array-like, metres.

    Returns:
        (points (M, 3) float64 with NaN rows dropped and duplicates merged, notes).

    Raises:
        PointCloudError: empty, too many non-finite values, fewer than 10 points, (nearly)
            coplanar or collinear, or a bounding box that looks like millimetres.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.size == 0:
        raise PointCloudError("the point cloud is empty")
    if points.ndim != 2 or points.shape[1] != 3:
        raise PointCloudError(f"points must have shape (N, 3), got {points.shape}")
    points, notes = drop_nonfinite(points)
    keys = np.round(points / DUPLICATE_TOLERANCE).astype(np.int64) if len(points) else points
    _, first = np.unique(keys, axis=0, return_index=True)
    if len(first) < len(points):
        notes.append(f"merged {len(points) - len(first)} duplicate points")
        points = points[np.sort(first)]
    if len(points) < MIN_POINTS:
        raise PointCloudError(f"only {len(points)} distinct points; at least {MIN_POINTS} are needed")
    biggest = float(np.abs(points).max())
    if biggest > MAX_COORDINATE:
        raise PointCloudError(f"the coordinates reach {biggest:.3g} m, beyond any object (a corrupt file?)")
    with np.errstate(all="ignore"):
        diagonal = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    if not diagonal <= MAX_DIAGONAL:
        unit, factor = ("millimetres", "0.001") if not diagonal <= MM_DIAGONAL else ("centimetres", "0.01")
        raise PointCloudError(
            f"the bounding box diagonal is {diagonal:.3g} m, which looks like {unit}; try --scale {factor}"
        )
    sv = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    if sv[0] <= 0 or sv[1] <= FLATNESS_TOLERANCE * sv[0]:
        raise PointCloudError("the points are (nearly) collinear: no solid to find loops in")
    if sv[2] <= FLATNESS_TOLERANCE * sv[0]:
        raise PointCloudError("the points are (nearly) coplanar: no solid to find loops in")
    return points, notes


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
