"""The built-in test objects: procedural meshes of objects with holes, in metres, z up.

The paper (Sec. IV, Fig. 5 and 6) evaluates on a chair, scissors, a double torus, a toy and a
cup; this module builds watertight stand-ins of those (plus a torus and the genus-0 controls
``sphere`` and ``box``) from primitives joined by manifold3d booleans, and loads the two real
YCB scans vendored in ``models/objects/ycb/``.

Each object documents its expected first Betti number ``expected_b1`` as a filled solid: the
number of tunnel loops a hand can close around (a watertight genus-g solid has b1 = g).
``topo_drake.holes`` gives a closed curve threaded through each of those holes. The
dimensions are chosen for a Barrett hand (fingers ~25 mm wide, ~12-17 cm long) and for the
paper's sampling (2100 points, 3 mm Gaussian noise): every bar is thick enough for the
filtered Delaunay complex to fill it solid, every hole is clearly wider than the bars and the
sample spacing. ``models/objects/README.md`` lists the measured stable edge-limit ranges.

Usage::

    from topo_drake.objects import get_mesh, OBJECTS, object_names, describe_objects
    mesh = get_mesh("cup", scale=0.6)    # trimesh.Trimesh, watertight, metres

Regenerate the committed meshes (``models/objects/<name>.obj``, exactly what
``get_mesh(name)`` returns)::

    python -m topo_drake.objects --write models/objects

Only trimesh, numpy and manifold3d (through ``trimesh.boolean``) are used here.
"""

from __future__ import annotations

import argparse
import functools
import math
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import trimesh

from topo_drake.errors import InputError, ParameterError

#: models/objects/ of the repository (committed meshes and the vendored YCB scans).
MODELS_DIR = Path(str(resources.files("topo_drake") / "models" / "objects"))

#: The paper's cup-size sweep (Fig. 6): 40 % to 140 %.
CUP_SCALE_RANGE = (0.4, 1.4)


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


# --------------------------------------------------------------------------- primitives


def _union(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Boolean union (manifold3d) of watertight meshes; returns one watertight mesh."""
    out = trimesh.boolean.union(meshes, engine="manifold")
    return out


def _difference(a: trimesh.Trimesh, b: trimesh.Trimesh) -> trimesh.Trimesh:
    out = trimesh.boolean.difference([a, b], engine="manifold")
    return out


def _segment_capsule(p0, p1, radius: float, count=(16, 16)) -> trimesh.Trimesh:
    """Capsule of ``radius`` (m) whose sphere centres are the points p0, p1 (3,)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    cap = trimesh.creation.capsule(height=length, radius=radius, count=list(count))
    # trimesh's capsule is centred at the origin along z
    rot = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], axis / length)
    cap.apply_transform(rot)
    cap.apply_translation(0.5 * (p0 + p1))
    return cap


def _box(lo, hi) -> trimesh.Trimesh:
    """Axis-aligned box between corners lo (3,) and hi (3,), metres."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(
        extents=hi - lo, transform=trimesh.transformations.translation_matrix(0.5 * (lo + hi))
    )


def _torus(major: float, minor: float, centre=(0.0, 0.0, 0.0), sections=(96, 32)) -> trimesh.Trimesh:
    """Torus in a plane z = const around ``centre``: ring radius ``major``, tube radius ``minor``."""
    t = trimesh.creation.torus(major, minor, major_sections=sections[0], minor_sections=sections[1])
    t.apply_translation(centre)
    return t


# --------------------------------------------------------------------------- objects

# Torus: ring radius 8 cm, tube radius 1.5 cm (19 cm across, 12.5 cm hole).
TORUS = dict(major=0.08, minor=0.015)
# Double torus: two rings (6 cm, tube 1.5 cm) fused side by side.
DOUBLE_TORUS = dict(major=0.06, minor=0.015)
# Cup at scale 1.0: outer radius 5 cm, height 12 cm, wall 9 mm, bottom 10 mm; handle bar radius
# 10 mm with a free opening 7 cm high and 5.5 cm deep: it admits the Barrett fingers (25 mm
# wide) down to scale 0.6 (3.3 cm) but not at 0.4 (2.2 cm), as in the paper's Fig. 6 / 7.
CUP = dict(
    radius=0.05,
    height=0.12,
    wall=0.009,
    bottom=0.010,
    handle_bar=0.010,
    handle_free_height=0.07,
    handle_free_depth=0.055,
)


def make_torus() -> trimesh.Trimesh:
    """Solid torus in the xy-plane, centred at the origin (genus 1)."""
    return _torus(TORUS["major"], TORUS["minor"])


def make_double_torus() -> trimesh.Trimesh:
    """Two solid tori in the xy-plane fused along x (genus 2), centred at the origin.

    Ring centres are 2R - r apart, so the tubes overlap over a chunky junction without
    enclosing a third hole.
    """
    R, r = DOUBLE_TORUS["major"], DOUBLE_TORUS["minor"]
    dx = R - 0.5 * r
    return _union([_torus(R, r, (-dx, 0, 0)), _torus(R, r, (dx, 0, 0))])


def make_cup(scale: float = 1.0) -> trimesh.Trimesh:
    """Cylindrical cup with a D-shaped handle on +x; base centre at the origin, z up (genus 1).

    ``scale`` multiplies every length (the paper's 40 %..140 % sweep); the scaled cup is the
    scale-1 mesh scaled about the origin.
    """
    scale = check_scale(scale)
    out = _cup_unit().copy()
    if scale != 1.0:
        out.apply_scale(scale)
    return out


@functools.lru_cache(maxsize=1)
def _cup_unit() -> trimesh.Trimesh:
    """The scale-1 cup (cached; callers copy): a cylinder minus its cavity, plus three capsules."""
    c = CUP
    R, H = c["radius"], c["height"]
    body = trimesh.creation.cylinder(radius=R, height=H, sections=96)
    body.apply_translation([0, 0, H / 2])
    ri = R - c["wall"]
    cavity_h = H - c["bottom"] + 0.01  # cut through the top
    cavity = trimesh.creation.cylinder(radius=ri, height=cavity_h, sections=96)
    cavity.apply_translation([0, 0, c["bottom"] + cavity_h / 2])
    shell = _difference(body, cavity)

    rb = c["handle_bar"]  # radius of the vertical bar
    ra = 0.9 * rb  # radius of the two arms: their end spheres lie strictly inside the bar's
    zc = 0.5 * H + 0.003
    z_lo = zc - 0.5 * c["handle_free_height"] - ra  # centre lines of the two arms
    z_hi = zc + 0.5 * c["handle_free_height"] + ra
    x_bar = R + c["handle_free_depth"] + rb  # centre line of the vertical bar
    x_root = R - c["wall"] + ra + 0.001  # arm ends inside the wall, clear of the cavity
    parts = [
        _segment_capsule([x_root, 0, z_lo], [x_bar, 0, z_lo], ra),
        _segment_capsule([x_root, 0, z_hi], [x_bar, 0, z_hi], ra),
        _segment_capsule([x_bar, 0, z_lo], [x_bar, 0, z_hi], rb),
    ]
    return _union([shell] + parts)


# Chair 26 x 26 x 43 cm, an armchair with ladder sides: seat 1.6 cm thick at 11 cm; per side a
# ladder of 1 cm bars with three 18.6 x 7.4 cm windows under a 7.2 cm armrest; a 9.6 x 6.4 cm
# handle slot in the solid back: genus 7. Stable edge limits 4.4-5.5 cm (models/objects/README.md).
CHAIR = dict(
    width=0.26,
    depth=0.26,
    seat_height=0.11,
    seat_thickness=0.016,
    leg=0.02,
    ladder_inset=0.058,
    ladder_end=0.028,
    bar_thickness=0.01,
    bar_height=0.018,
    window=0.074,
    sill=0.024,
    arm_width=0.072,
    arm_thickness=0.016,
    back_thickness=0.02,
    back_height=0.19,
    slot_width=0.096,
    slot_height=0.064,
    slot_top=0.024,
)


def make_chair() -> trimesh.Trimesh:
    """Armchair with ladder sides, standing on z = 0, seat centred on the z axis, back at -y
    (genus 7).

    A 26 x 26 cm seat on four legs. On each side of the seat, 5.8 cm in from its edge, a
    ladder of 1 cm thick bars (two posts, a sill on the seat, two rails, a head rail) stacks
    three 7.4 cm windows under a 7.2 cm wide armrest board; the solid back has a 9.6 x 6.4 cm
    handle slot. Holes: the six ladder windows and the slot.

    Why this shape: the paper's chair loses "many initial poses ... since the hand's
    path is obstructed by the chair's geometry" (Sec. IV). A window's top and bottom bars face
    the neighbouring windows, so the paper's approach line from 50 cm along -V_i1 runs through
    the ladder into the armrest above or the seat below, both wide enough (and the seat
    reaching past the ladder) to stop lines tilted by the noisy loops.
    """
    c = CHAIR
    W, D, zs, ts, leg = c["width"], c["depth"], c["seat_height"], c["seat_thickness"], c["leg"]
    bx, bh, win, sill = c["bar_thickness"], c["bar_height"], c["window"], c["sill"]
    parts = [_box([-W / 2, -D / 2, zs - ts], [W / 2, D / 2, zs])]
    for sx in (-1, 1):
        for sy in (-1, 1):
            x, y = sx * (W / 2 - 0.024), sy * (D / 2 - 0.024)
            parts.append(_box([x - leg / 2, y - leg / 2, 0.0], [x + leg / 2, y + leg / 2, zs - ts / 2]))
    xa, ya = W / 2 - c["ladder_inset"], D / 2 - c["ladder_end"]
    z_head = zs + sill + 3 * win + 2 * bh
    z_arm = z_head + sill
    for x in (-xa, xa):

        def bar(y0, y1, z0, z1, x=x):
            return _box([x - bx / 2, y0, z0], [x + bx / 2, y1, z1])

        parts += [bar(y - bh / 2, y + bh / 2, zs - ts / 2, z_arm + c["arm_thickness"] / 2) for y in (-ya, ya)]
        parts += [bar(-ya, ya, zs - ts / 2, zs + sill), bar(-ya, ya, z_head, z_arm + c["arm_thickness"] / 2)]
        parts += [bar(-ya, ya, z, z + bh) for z in (zs + sill + win, zs + sill + 2 * win + bh)]
        aw = c["arm_width"]
        parts.append(_box([x - aw / 2, -D / 2, z_arm], [x + aw / 2, D / 2, z_arm + c["arm_thickness"]]))
    tb, hb = c["back_thickness"], c["back_height"]
    z1 = zs + hb - c["slot_top"]
    slot = _box(
        [-c["slot_width"] / 2, -D / 2 - 0.01, z1 - c["slot_height"]],
        [c["slot_width"] / 2, -D / 2 + tb + 0.01, z1],
    )
    parts.append(_difference(_box([-xa, -D / 2, zs - ts / 2], [xa, -D / 2 + tb, zs + hb]), slot))
    return _union(parts)


# Scissors: two finger rings (ring radius 4.5 cm, tube 9 mm; 7.2 cm free diameter) fused side
# by side, a 17 cm tapered blade and a pivot screw.
SCISSORS = dict(
    ring_major=0.045, ring_minor=0.009, blade_length=0.17, blade_width=0.032, blade_thickness=0.014
)


def make_scissors() -> trimesh.Trimesh:
    """Closed scissors lying in the xy-plane: rings at -y, blade along +y (genus 2)."""
    c = SCISSORS
    R, r = c["ring_major"], c["ring_minor"]
    dx = R - 0.5 * r
    rings = [_torus(R, r, (-dx, -R, 0.0), sections=(72, 24)), _torus(R, r, (dx, -R, 0.0), sections=(72, 24))]
    w, t, L = c["blade_width"], c["blade_thickness"], c["blade_length"]
    y0 = -0.25 * R
    pts = np.array(
        [[sx * w / 2, y0, sz * t / 2] for sx in (-1, 1) for sz in (-1, 1)]
        + [[sx * w * 0.35, y0 + 0.6 * L, sz * t * 0.4] for sx in (-1, 1) for sz in (-1, 1)]
        + [[sx * 0.004, y0 + L, sz * 0.003] for sx in (-1, 1) for sz in (-1, 1)]
    )
    blade = trimesh.convex.convex_hull(pts)
    screw = trimesh.creation.cylinder(radius=0.008, height=t + 0.006, sections=32)
    screw.apply_translation([0.0, y0 + 0.12 * L, 0.0])
    return _union(rings + [blade, screw])


# Toy: a ring (7 cm, tube 1.7 cm) studded with knobs, spikes and ridges - one hole, but a
# complicated local geometry (the paper's "toy", Fig. 5).
TOY = dict(major=0.07, minor=0.017, knob=0.012, spike_radius=0.008, spike_length=0.028)


def make_toy() -> trimesh.Trimesh:
    """Knobbly ring in the xy-plane centred at the origin (genus 1)."""
    c = TOY
    R, r = c["major"], c["minor"]
    parts = [_torus(R, r)]
    n = 12
    for k in range(n):
        phi = 2 * math.pi * k / n + 0.013  # phase: off the torus' mesh sections
        radial = np.array([math.cos(phi), math.sin(phi), 0.0])
        centre = R * radial
        # direction around the tube: outward, up, outward-down, ... (never into the hole)
        theta = [0.0, math.pi / 2, -math.pi / 3, math.pi / 3][k % 4]
        d = math.cos(theta) * radial + math.sin(theta) * np.array([0, 0, 1.0])
        if k % 2 == 0:  # knob: sphere sunk into the tube so it has no undercut
            s = trimesh.creation.icosphere(subdivisions=2, radius=c["knob"])
            s.apply_translation(centre + (r - 0.3 * c["knob"]) * d)
        else:  # spike: cone pointing away from the tube
            s = trimesh.creation.cone(radius=c["spike_radius"], height=c["spike_length"], sections=24)
            s.apply_transform(trimesh.geometry.align_vectors([0, 0, 1.0], d))
            s.apply_translation(centre + 0.5 * r * d)
        parts.append(s)
    # two flat ridges across the top of the ring
    for phi in (math.pi / 4 + 0.011, 5 * math.pi / 4 + 0.011):
        ridge = trimesh.creation.box(extents=[2.2 * r, 0.008, 0.6 * r])
        ridge.apply_transform(trimesh.transformations.rotation_matrix(phi, [0, 0, 1]))
        ridge.apply_translation([R * math.cos(phi), R * math.sin(phi), 0.75 * r])
        parts.append(ridge)
    return _union(parts)


SPHERE_RADIUS = 0.06
BOX_EXTENTS = (0.16, 0.10, 0.08)


def make_sphere() -> trimesh.Trimesh:
    """Solid ball of radius 6 cm at the origin (genus 0)."""
    return trimesh.creation.icosphere(subdivisions=4, radius=SPHERE_RADIUS)


def make_box() -> trimesh.Trimesh:
    """Solid box 16 x 10 x 8 cm centred at the origin (genus 0)."""
    return trimesh.creation.box(extents=BOX_EXTENTS)


# --------------------------------------------------------------------------- registry

_NO_PARAMS: Mapping[str, float] = types.MappingProxyType({})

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


def check_scale(scale) -> float:
    """The cup's scale as a float, checked against CUP_SCALE_RANGE (ParameterError)."""
    try:
        s = float(scale)
    except (TypeError, ValueError):
        raise ParameterError(
            f"cup scale must be a number in [{CUP_SCALE_RANGE[0]}, {CUP_SCALE_RANGE[1]}], got {scale!r}"
        ) from None
    lo, hi = CUP_SCALE_RANGE
    if not (math.isfinite(s) and lo - 1e-12 <= s <= hi + 1e-12):
        raise ParameterError(
            f"cup scale must be in [{lo}, {hi}] (the paper's 40%..140% sweep), got {scale!r}"
        )
    return s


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
        scale = check_scale(params.get("scale", 1.0))
        mesh = _cached("cup").copy()
        if scale != 1.0:
            mesh.apply_scale(scale)
        return mesh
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


def main(argv: list[str] | None = None) -> int:
    """``python -m topo_drake.objects [--write DIR]``: list the objects or write their meshes."""
    ap = argparse.ArgumentParser(prog="python -m topo_drake.objects", description=__doc__.splitlines()[0])
    ap.add_argument("--write", metavar="DIR", help="write <name>.obj for every procedural object into DIR")
    args = ap.parse_args(argv)
    if args.write:
        for p in write_meshes(args.write):
            print(p)
        return 0
    for d in describe_objects():
        ext = " x ".join(f"{e:.3f}" for e in d["extents"])
        print(f"{d['name']:14s} {ext:>22s} m  b1={d['expected_b1']}  {d['description']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
