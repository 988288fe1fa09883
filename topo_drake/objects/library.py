"""The library of built-in objects: their specs (``OBJECTS``), meshes (``get_mesh``) and
the committed mesh files (``mesh_path``, ``write_meshes``)."""

from __future__ import annotations

import functools
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import trimesh

from topo_drake.errors import InputError, ParameterError
from topo_drake.objects.shapes import (
    make_box,
    make_chair,
    make_cup,
    make_double_torus,
    make_scissors,
    make_sphere,
    make_torus,
    make_toy,
)

#: models/objects/ of the package (committed meshes and the vendored YCB scans).
MODELS_DIR = Path(str(resources.files("topo_drake") / "models" / "objects"))


@dataclass(frozen=True)
class ObjectSpec:
    """A built-in object.

    Attributes:
        name: the name accepted by :func:`get_mesh` and on the command line.
        description: one line for ``topo-drake objects``.
        expected_b1: first Betti number of the object as a filled solid (graspable holes).
        params: accepted keyword parameters of :func:`get_mesh` and their defaults.
        source: ``"procedural"`` or the mesh file (relative to the repository) it is read from.
    """

    name: str
    description: str
    expected_b1: int
    params: Mapping[str, float] = field(default_factory=lambda: types.MappingProxyType({}))
    source: str = "procedural"

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "expected_b1": self.expected_b1,
            "params": dict(self.params),
            "source": self.source,
        }


OBJECTS: dict[str, ObjectSpec] = {
    s.name: s
    for s in [
        ObjectSpec("torus", "solid torus, ring radius 8 cm, tube radius 1.5 cm", 1),
        ObjectSpec("double_torus", "two fused tori (ring 6 cm, tube 1.5 cm), genus 2", 2),
        ObjectSpec(
            "cup",
            "cup 10 cm x 12 cm, D handle with a 7 x 5.5 cm opening (at scale 1); param scale 0.4..1.4",
            1,
            types.MappingProxyType({"scale": 1.0}),
        ),
        ObjectSpec(
            "chair",
            "armchair 26 x 26 x 43 cm: two ladder sides of 3 windows under armrests (6 holes), "
            "handle slot in the back (1 hole)",
            7,
        ),
        ObjectSpec("scissors", "closed scissors, two finger rings (7.2 cm free diameter), 17 cm blade", 2),
        ObjectSpec(
            "toy", "ring (7 cm, tube 1.7 cm) with knobs, spikes and ridges: one hole, intricate surface", 1
        ),
        ObjectSpec("sphere", "solid ball, radius 6 cm (control, no hole)", 0),
        ObjectSpec("box", "solid box 16 x 10 x 8 cm (control, no hole)", 0),
        ObjectSpec(
            "ycb_mug",
            "YCB 025_mug scan (real size, not watertight); hole: the handle",
            1,
            source="models/objects/ycb/025_mug.obj",
        ),
        ObjectSpec(
            "ycb_scissors",
            "YCB 037_scissors scan (real size, as scanned); holes: the two finger rings",
            2,
            source="models/objects/ycb/037_scissors.obj",
        ),
    ]
}

_BUILDERS: dict[str, Callable[[], trimesh.Trimesh]] = {
    "torus": make_torus,
    "double_torus": make_double_torus,
    "cup": make_cup,
    "chair": make_chair,
    "scissors": make_scissors,
    "toy": make_toy,
    "sphere": make_sphere,
    "box": make_box,
}


def object_names() -> list[str]:
    """Names of the built-in objects, in library order."""
    return list(OBJECTS)


def _spec(name: str) -> ObjectSpec:
    try:
        return OBJECTS[name]
    except (KeyError, TypeError):
        raise InputError(f"unknown object '{name}' (valid: {', '.join(OBJECTS)})") from None


@functools.cache
def _cached(name: str) -> trimesh.Trimesh:
    spec = OBJECTS[name]
    if spec.source == "procedural":
        return _BUILDERS[name]()
    path = MODELS_DIR.parent.parent / spec.source
    if not path.is_file():
        raise InputError(
            f"object '{name}': mesh file {path} is missing (vendored YCB scans belong in models/objects/ycb/)"
        )
    return trimesh.load(path, force="mesh")


def get_mesh(name: str, **params) -> trimesh.Trimesh:
    """The mesh of a built-in object (a fresh copy; metres, z up).

    Args:
        name: one of :func:`object_names`.
        **params: the object's parameters (see ``OBJECTS[name].params``); the cup takes
            ``scale`` in [0.4, 1.4].

    Returns:
        trimesh.Trimesh; watertight for every procedural object (the YCB scans are as scanned).

    Raises:
        InputError: unknown name. ParameterError: unknown parameter or scale out of range.
    """
    spec = _spec(name)
    unknown = sorted(set(params) - set(spec.params))
    if unknown:
        valid = ", ".join(spec.params) or "none"
        raise ParameterError(f"object '{name}' has no parameter {', '.join(unknown)} (valid: {valid})")
    if name == "cup":
        return make_cup(params.get("scale", 1.0))
    return _cached(name).copy()


def mesh_path(name: str) -> Path:
    """The committed mesh file of an object at its default parameters (for Drake, viewers)."""
    spec = _spec(name)
    if spec.source != "procedural":
        return MODELS_DIR.parent.parent / spec.source
    return MODELS_DIR / f"{name}.obj"


def describe_objects() -> list[dict]:
    """One dict per object: name, extents (3,) in m, expected_b1, description (for the CLI)."""
    rows = []
    for name, spec in OBJECTS.items():
        mesh = _cached(name)
        rows.append(
            {
                "name": name,
                "extents": [float(e) for e in mesh.extents],
                "expected_b1": spec.expected_b1,
                "description": spec.description,
            }
        )
    return rows


def write_meshes(directory: str | Path) -> list[Path]:
    """Write every procedural object at its default parameters to ``directory/<name>.obj``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name, spec in OBJECTS.items():
        if spec.source != "procedural":
            continue
        path = directory / f"{name}.obj"
        get_mesh(name).export(
            path, file_type="obj", include_normals=False, include_texture=False, digits=9, header=None
        )
        written.append(path)
    return written
