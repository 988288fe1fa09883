"""Readers of the input files, by extension, and of the built-in objects.

- point clouds: ``.ply`` (without faces) ``.pcd`` ``.xyz`` ``.txt`` ``.csv`` ``.npy``
- meshes: ``.obj`` ``.stl`` ``.ply`` (with faces) ``.off`` ``.glb``

Files are checked against their own headers first (``topo_drake.formats``); every reader's
own failure becomes one ``InputError`` line naming the file. A mesh that is not watertight
is accepted with a note (sampling its surface is still meaningful).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from topo_drake import interrupts
from topo_drake.errors import InputError, ParameterError, PointCloudError
from topo_drake.formats import check_file

CLOUD_EXTENSIONS = (".pcd", ".xyz", ".txt", ".csv", ".npy")
MESH_EXTENSIONS = (".obj", ".stl", ".off", ".glb")
EITHER_EXTENSIONS = (".ply",)
SUPPORTED_EXTENSIONS = CLOUD_EXTENSIONS + MESH_EXTENSIONS + EITHER_EXTENSIONS


def read_source(source, object_params):
    """Return (mesh, None, notes) or (None, points (N,3), notes) for a path or a built-in name.

    A bare name (no folder, no extension) of a built-in object is the object even when a
    folder of that name exists (a result folder ``cup`` does not shadow the built-in cup)."""
    path = Path(source)
    with interrupts.deferred():  # loads trimesh and its native extensions
        from topo_drake import objects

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
