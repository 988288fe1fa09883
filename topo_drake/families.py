"""Procedural object families: many watertight meshes of known genus to batch over.

A family draws the dimensions of each member from a seeded generator and builds it from the
same primitives as the built-in objects (manifold3d booleans, ``topo_drake.objects``):

- ``mugs``: a cylindrical mug with a D-shaped handle (genus 1): radius 4-5.5 cm, height
  9-13 cm, wall 7-10 mm, handle bar 9-11 mm with a free opening 4.5-7 cm high and 4-6 cm
  deep (every opening admits the Barrett fingers, 25 mm wide);
- ``tori``: a solid torus (genus 1), ring radius 5-9 cm, tube radius 1.2-2 cm, tilted by a
  random rotation.

Member ``i`` of family F with seed K depends on (K, i) only, so ``--count 5`` writes the
first five members of ``--count 50``. ``write_family`` writes ``<family>_<i>.obj`` for each
member and ``manifest.json``::

    {"family": "mugs", "seed": 0, "count": 2, "version": "0.1.0",
     "objects": [{"id": "mugs-s0-0000", "file": "mugs_0000.obj", "genus": 1,
                  "params": {...}, "sha256": "...", "faces": 4200, "extents": [x, y, z]}, ...]}

Every mesh is checked before it is written: watertight, one connected piece, and genus
(2 - Euler characteristic) / 2 equal to the family's genus.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from topo_drake.errors import GeometryError, InputError, ParameterError
from topo_drake.objects.primitives import torus
from topo_drake.objects.shapes import mug

MANIFEST = "manifest.json"


@dataclass(frozen=True)
class FamilyMember:
    """One member of a family: id, family, index, seed, genus and its dimensions (m, rad)."""

    id: str
    family: str
    index: int
    seed: int
    genus: int
    params: dict


def _mug_params(rng: np.random.Generator) -> dict:
    radius = rng.uniform(0.040, 0.055)
    height = rng.uniform(0.090, 0.130)
    bar = rng.uniform(0.009, 0.011)
    # the handle (the opening and two arms of 0.9 bar radius) ends 5 mm inside the body's height
    free_height = min(rng.uniform(0.045, 0.070), height - 4 * 0.9 * bar - 0.01)
    return {
        "radius": radius,
        "height": height,
        "wall": rng.uniform(0.007, 0.010),
        "bottom": 0.010,
        "handle_bar": bar,
        "handle_free_height": free_height,
        "handle_free_depth": rng.uniform(0.040, 0.060),
        "yaw": rng.uniform(0, 2 * math.pi),
    }


def make_mug(yaw: float = 0.0, **dims: float) -> trimesh.Trimesh:
    """A mug of ``objects.shapes.mug`` (``dims``: its lengths in metres) at the family's
    resolution, standing on z = 0, base centred at the origin, handle turned ``yaw`` rad
    from +x. Genus 1."""
    out = mug(**dims, sections=64, capsule_count=(12, 12))
    out.apply_transform(trimesh.transformations.rotation_matrix(yaw, [0, 0, 1]))
    return out


def _torus_params(rng: np.random.Generator) -> dict:
    axis = rng.normal(size=3)
    return {
        "major": rng.uniform(0.05, 0.09),
        "minor": rng.uniform(0.012, 0.020),
        "axis": (axis / np.linalg.norm(axis)).tolist(),
        "angle": rng.uniform(0, math.pi),
    }


def make_family_torus(
    major: float, minor: float, axis=(0.0, 0.0, 1.0), angle: float = 0.0
) -> trimesh.Trimesh:
    """A solid torus (ring radius ``major``, tube ``minor``, m) at the origin, turned by
    ``angle`` rad about the unit ``axis`` (3,). Genus 1."""
    mesh = torus(major, minor, sections=(64, 24))
    mesh.apply_transform(trimesh.transformations.rotation_matrix(angle, axis))
    return mesh


#: family name -> (genus, parameter sampler, builder)
FAMILIES = {
    "mugs": (1, _mug_params, make_mug),
    "tori": (1, _torus_params, make_family_torus),
}


def family_names() -> list[str]:
    return list(FAMILIES)


def _family(name: str):
    try:
        return FAMILIES[name]
    except KeyError:
        raise ParameterError(f"unknown family '{name}' (valid: {', '.join(FAMILIES)})") from None


def family_members(family: str, count: int, seed: int = 0) -> list[FamilyMember]:
    """The first ``count`` members of ``family`` for ``seed`` (member i from the generator
    seeded with (seed, i))."""
    genus, sample, _ = _family(family)
    if not (isinstance(count, int) and count > 0):
        raise ParameterError(f"the family count must be a positive whole number, got {count!r}")
    if not (isinstance(seed, int) and seed >= 0):
        raise ParameterError(f"the family seed must be a whole number >= 0, got {seed!r}")
    out = []
    for i in range(count):
        params = sample(np.random.default_rng([seed, i]))
        out.append(
            FamilyMember(
                id=f"{family}-s{seed}-{i:04d}",
                family=family,
                index=i,
                seed=seed,
                genus=genus,
                params={k: _plain(v) for k, v in params.items()},
            )
        )
    return out


def _plain(v):
    return [float(x) for x in v] if isinstance(v, (list, tuple, np.ndarray)) else float(v)


def mesh_genus(mesh: trimesh.Trimesh) -> int:
    """Genus of a watertight, connected mesh from its Euler characteristic (2 - 2g)."""
    if not mesh.is_watertight:
        raise GeometryError("the mesh is not watertight")
    if len(mesh.split(only_watertight=False)) != 1:
        raise GeometryError("the mesh has more than one connected piece")
    return (2 - int(mesh.euler_number)) // 2


def build_member(member: FamilyMember) -> trimesh.Trimesh:
    """The mesh of ``member``, checked: watertight, connected, of the family's genus."""
    _, _, build = _family(member.family)
    mesh = build(**member.params)
    genus = mesh_genus(mesh)
    if genus != member.genus:
        raise GeometryError(f"{member.id}: built a mesh of genus {genus}, the family's is {member.genus}")
    return mesh


def write_family(family: str, count: int, seed: int, out_dir: str | Path) -> Path:
    """Write the members' meshes ``<family>_<i>.obj`` and ``manifest.json`` into ``out_dir``
    (atomically, file by file); returns the manifest's path."""
    from topo_drake import __version__
    from topo_drake.report import atomic_path, ensure_dir, write_json

    out_dir = ensure_dir(out_dir)
    entries = []
    for m in family_members(family, count, seed):
        mesh = build_member(m)
        name = f"{family}_{m.index:04d}.obj"
        with atomic_path(out_dir / name) as tmp:
            mesh.export(
                tmp, file_type="obj", include_normals=False, include_texture=False, digits=9, header=None
            )
            digest = hashlib.sha256(tmp.read_bytes()).hexdigest()
        entries.append(
            {
                "id": m.id,
                "file": name,
                "genus": m.genus,
                "params": m.params,
                "sha256": digest,
                "faces": int(len(mesh.faces)),
                "extents": [float(e) for e in mesh.extents],
            }
        )
    return write_json(
        out_dir / MANIFEST,
        {"family": family, "seed": seed, "count": count, "version": __version__, "objects": entries},
    )


def read_manifest(path: str | Path) -> dict:
    """A family manifest with each entry's ``path`` resolved beside it.

    Raises:
        InputError: unreadable, not a manifest, or an entry without id, file and genus.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        entries = data["objects"]
        for e in entries:
            e["path"] = str(path.parent / e["file"])
            e["id"], e["genus"] = str(e["id"]), int(e["genus"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path} is not an object manifest ({type(exc).__name__}: {exc})") from None
    return data
