"""Provenance of a result: what command, on what input, with which options and versions.

Every JSON output carries ``provenance`` so a result can be traced to its command and re-run:
the command line, the input (its name or path and the sha256 of the file, or of a built-in
object's mesh: vertices as float64 then faces as int64, little-endian), seed, points, noise,
scale, epsilon mode, hand, scenario, and the versions of topo-drake, drake, numpy, scipy,
ompl and open3d (from the installed distributions' metadata, without importing them).
"""

from __future__ import annotations

import hashlib
import shlex
import sys
from importlib import metadata
from pathlib import Path

import numpy as np

from topo_drake import __version__
from topo_drake.io import DEFAULT_NOISE, DEFAULT_POINTS

DISTRIBUTIONS = {
    "drake": ("drake",),
    "numpy": ("numpy",),
    "scipy": ("scipy",),
    "ompl": ("ompl",),
    "open3d": ("open3d", "open3d-cpu"),
}


def versions() -> dict:
    """{"topo_drake": v, "drake": v, ...}; None for a package that is not installed."""
    out = {"topo_drake": __version__}
    for key, names in DISTRIBUTIONS.items():
        out[key] = None
        for name in names:
            try:
                out[key] = metadata.version(name)
                break
            except metadata.PackageNotFoundError:
                continue
    return out


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def mesh_sha256(mesh) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype="<i8").tobytes())
    return h.hexdigest()


def describe_input(source, mesh=None, scale: float = 1.0) -> dict:
    """{"name" or "path", "kind": "file" | "builtin", "sha256"} of an input."""
    path = Path(str(source))
    if path.is_file() and (path.suffix or path.parent != Path(".")):
        return {"path": str(path), "kind": "file", "sha256": file_sha256(path)}
    entry = {"name": str(source), "kind": "builtin", "sha256": None}
    if mesh is not None:  # the loaded mesh is scaled; hash the object as built (scale recorded apart)
        unscaled = mesh.copy()
        unscaled.apply_scale(1.0 / scale)
        entry["sha256"] = mesh_sha256(unscaled)
    return entry


def provenance(args, cloud=None, argv=None, **extra) -> dict:
    """The provenance record of a CLI run (``args`` from the parser, ``cloud`` the PointCloud):
    points and noise as the run used them (for a cloud, points None means all of them)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    mesh = getattr(cloud, "mesh", None) is not None
    points, noise = getattr(args, "points", None), getattr(args, "noise", None)
    if mesh:  # the defaults the run used: a mesh is sampled, a cloud kept whole and noise-free
        points, noise = points or DEFAULT_POINTS, DEFAULT_NOISE if noise is None else noise
    elif noise is None:
        noise = 0.0
    record = {
        "command": "topo-drake " + shlex.join(argv),
        "input": (
            describe_input(args.input, getattr(cloud, "mesh", None), getattr(args, "scale", 1.0))
            if hasattr(args, "input")
            else None
        ),
        "seed": getattr(args, "seed", 0),
        "points": points,
        "points_used": None if cloud is None else len(cloud.points),
        "noise": noise,
        "scale": getattr(args, "scale", 1.0),
        "epsilon_mode": "auto" if getattr(args, "epsilon", "auto") == "auto" else "fixed",
        "epsilon": getattr(args, "epsilon", "auto"),
        "hand": getattr(args, "hand", "barrett"),
        "scenario": getattr(args, "scenario", None) or getattr(args, "hand", None) or "barrett",
        "downsample": not getattr(args, "no_downsample", False),
        "versions": versions(),
    }
    record.update(extra)
    return record
