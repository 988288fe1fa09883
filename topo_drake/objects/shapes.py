"""The procedural built-in objects: their dimensions (``CUP``, ``CHAIR``, ...) and builders
(``make_cup`` ...), watertight meshes in metres, z up, built from ``primitives``.

The dimensions are chosen for a Barrett hand (fingers ~25 mm wide, ~12-17 cm long) and for
the paper's sampling (2100 points, 3 mm Gaussian noise): every bar is thick enough for the
filtered Delaunay complex to fill it solid, every hole is clearly wider than the bars and the
sample spacing.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import trimesh

from topo_drake.errors import ParameterError
from topo_drake.objects.primitives import box, difference, segment_capsule, torus, union

#: The paper's cup-size sweep (Fig. 6): 40 % to 140 %.
CUP_SCALE_RANGE = (0.4, 1.4)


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
#: height (m, at scale 1) of the cup handle's opening centre above half the cup's height
CUP_HANDLE_LIFT = 0.003


def make_torus() -> trimesh.Trimesh:
    """Solid torus in the xy-plane, centred at the origin (genus 1)."""
    return torus(TORUS["major"], TORUS["minor"])


def make_double_torus() -> trimesh.Trimesh:
    """Two solid tori in the xy-plane fused along x (genus 2), centred at the origin.

    Ring centres are 2R - r apart, so the tubes overlap over a chunky junction without
    enclosing a third hole.
    """
    R, r = DOUBLE_TORUS["major"], DOUBLE_TORUS["minor"]
    dx = R - 0.5 * r
    return union([torus(R, r, (-dx, 0, 0)), torus(R, r, (dx, 0, 0))])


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
    """The scale-1 cup (cached; callers copy)."""
    return mug(**CUP, handle_lift=CUP_HANDLE_LIFT)


def mug(
    radius: float,
    height: float,
    wall: float,
    bottom: float,
    handle_bar: float,
    handle_free_height: float,
    handle_free_depth: float,
    *,
    handle_lift: float = 0.0,
    sections: int = 96,
    capsule_count=(16, 16),
) -> trimesh.Trimesh:
    """A mug standing on z = 0, base centred at the origin, its D handle on +x (genus 1): a
    cylinder minus its cavity, plus three capsules (the built-in cup and the mugs family).

    All lengths in metres: body ``radius`` and ``height``, ``wall`` and ``bottom`` thickness;
    the handle bar's radius ``handle_bar`` and the free opening between handle and body
    (``handle_free_height`` x ``handle_free_depth``), centred ``handle_lift`` above half the
    height. ``sections``: of the cylinders; ``capsule_count``: trimesh's capsule resolution.
    """
    body = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    body.apply_translation([0, 0, height / 2])
    cavity_h = height - bottom + 0.01  # cut through the top
    cavity = trimesh.creation.cylinder(radius=radius - wall, height=cavity_h, sections=sections)
    cavity.apply_translation([0, 0, bottom + cavity_h / 2])
    shell = difference(body, cavity)
    rb = handle_bar  # radius of the vertical bar
    ra = 0.9 * rb  # radius of the two arms: their end spheres lie strictly inside the bar's
    zc = 0.5 * height + handle_lift
    z_lo = zc - 0.5 * handle_free_height - ra  # centre lines of the two arms
    z_hi = zc + 0.5 * handle_free_height + ra
    x_bar = radius + handle_free_depth + rb  # centre line of the vertical bar
    x_root = radius - wall + ra + 0.001  # arm ends inside the wall, clear of the cavity
    parts = [
        segment_capsule([x_root, 0, z_lo], [x_bar, 0, z_lo], ra, capsule_count),
        segment_capsule([x_root, 0, z_hi], [x_bar, 0, z_hi], ra, capsule_count),
        segment_capsule([x_bar, 0, z_lo], [x_bar, 0, z_hi], rb, capsule_count),
    ]
    return union([shell] + parts)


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
    parts = [box([-W / 2, -D / 2, zs - ts], [W / 2, D / 2, zs])]
    for sx in (-1, 1):
        for sy in (-1, 1):
            x, y = sx * (W / 2 - 0.024), sy * (D / 2 - 0.024)
            parts.append(box([x - leg / 2, y - leg / 2, 0.0], [x + leg / 2, y + leg / 2, zs - ts / 2]))
    xa, ya = W / 2 - c["ladder_inset"], D / 2 - c["ladder_end"]
    z_head = zs + sill + 3 * win + 2 * bh
    z_arm = z_head + sill
    for x in (-xa, xa):

        def bar(y0, y1, z0, z1, x=x):
            return box([x - bx / 2, y0, z0], [x + bx / 2, y1, z1])

        parts += [bar(y - bh / 2, y + bh / 2, zs - ts / 2, z_arm + c["arm_thickness"] / 2) for y in (-ya, ya)]
        parts += [bar(-ya, ya, zs - ts / 2, zs + sill), bar(-ya, ya, z_head, z_arm + c["arm_thickness"] / 2)]
        parts += [bar(-ya, ya, z, z + bh) for z in (zs + sill + win, zs + sill + 2 * win + bh)]
        aw = c["arm_width"]
        parts.append(box([x - aw / 2, -D / 2, z_arm], [x + aw / 2, D / 2, z_arm + c["arm_thickness"]]))
    tb, hb = c["back_thickness"], c["back_height"]
    z1 = zs + hb - c["slot_top"]
    slot = box(
        [-c["slot_width"] / 2, -D / 2 - 0.01, z1 - c["slot_height"]],
        [c["slot_width"] / 2, -D / 2 + tb + 0.01, z1],
    )
    parts.append(difference(box([-xa, -D / 2, zs - ts / 2], [xa, -D / 2 + tb, zs + hb]), slot))
    return union(parts)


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
    rings = [torus(R, r, (-dx, -R, 0.0), sections=(72, 24)), torus(R, r, (dx, -R, 0.0), sections=(72, 24))]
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
    return union(rings + [blade, screw])


# Toy: a ring (7 cm, tube 1.7 cm) studded with knobs, spikes and ridges - one hole, but a
# complicated local geometry (the paper's "toy", Fig. 5).
TOY = dict(major=0.07, minor=0.017, knob=0.012, spike_radius=0.008, spike_length=0.028)


def make_toy() -> trimesh.Trimesh:
    """Knobbly ring in the xy-plane centred at the origin (genus 1)."""
    c = TOY
    R, r = c["major"], c["minor"]
    parts = [torus(R, r)]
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
    return union(parts)


SPHERE_RADIUS = 0.06
BOX_EXTENTS = (0.16, 0.10, 0.08)


def make_sphere() -> trimesh.Trimesh:
    """Solid ball of radius 6 cm at the origin (genus 0)."""
    return trimesh.creation.icosphere(subdivisions=4, radius=SPHERE_RADIUS)


def make_box() -> trimesh.Trimesh:
    """Solid box 16 x 10 x 8 cm centred at the origin (genus 0)."""
    return trimesh.creation.box(extents=BOX_EXTENTS)
