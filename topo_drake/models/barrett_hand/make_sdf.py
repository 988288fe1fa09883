"""Write barrett_hand.sdf from the BH8-280/282 D-H table (Craig's modified convention).

Run: python models/barrett_hand/make_sdf.py   (rewrites barrett_hand.sdf next to this file)

Every link frame IS the D-H frame {i} of its joint (origin on joint axis z_i), so the link
origins are the joint-frame origins the control curves run through. Joint i turns link i about
its own z axis (SDF joint frame = child link frame). The fingertip frame {4} is an SDF <frame>.
Geometry: boxes/cylinders sized like the real hand (fingers 25 mm wide), masses ~1.24 kg total.
"""

from __future__ import annotations

import math
from pathlib import Path

from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

# D-H table, BH8-280 user manual Sec. "Kinematics" (Table "D-H Link Parameters for Fingers"), metres/radians.
AW, A1, A2, A3 = 0.025, 0.050, 0.070, 0.050
DW, D3 = 0.084, 0.0095
PHI2, PHI3 = 0.0, math.radians(42.0)
R = {1: -1, 2: 1, 3: 0}
J = {1: 1, 2: 1, 3: -1}

FINGER_WIDTH = 0.025
PROX_THICK = 0.018
DIST_LOW, DIST_HIGH = -0.008, D3  # distal box extent along y3 (inner side +y3 holds the tip frame)
PALM_RADIUS, PALM_HEIGHT = 0.045, DW - 0.010
KNUCKLE_H = 0.012
MASS = {"palm": 0.80, "knuckle": 0.04, "proximal": 0.08, "distal": 0.04}
LIMITS = {
    "spread": (0.0, math.pi),
    "proximal": (0.0, math.radians(140.0)),
    "distal": (0.0, math.radians(48.0)),
}
VEL = {"spread": 1.0, "proximal": 1.0, "distal": 0.35}
EFFORT = {"spread": 2.0, "proximal": 5.0, "distal": 2.0}


def dh(a: float, alpha: float, d: float, theta_offset: float) -> RigidTransform:
    """X_{i-1,i} at zero joint angle: RotX(alpha) TransX(a) RotZ(theta_offset) TransZ(d)."""
    return (
        RigidTransform(RotationMatrix.MakeXRotation(alpha))
        @ RigidTransform([a, 0.0, 0.0])
        @ RigidTransform(RotationMatrix.MakeZRotation(theta_offset))
        @ RigidTransform([0.0, 0.0, d])
    )


def pose_str(X: RigidTransform, relative_to: str | None = None) -> str:
    p = X.translation()
    rpy = RollPitchYaw(X.rotation()).vector()
    vals = " ".join(f"{v:.12g}" for v in (*p, *rpy))
    attr = f' relative_to="{relative_to}"' if relative_to else ""
    return f"<pose{attr}>{vals}</pose>"


def box_inertia(m: float, size) -> tuple[float, float, float]:
    x, y, z = size
    return m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12


def link_xml(
    name: str,
    X_parent: RigidTransform,
    parent: str,
    mass: float,
    com,
    inertia,
    shapes: list[tuple[str, str, RigidTransform]],
) -> str:
    ixx, iyy, izz = inertia
    geo = []
    for gname, shape, X in shapes:
        for kind in ("collision", "visual"):
            extra = (
                "\n        <material><diffuse>0.55 0.55 0.6 1</diffuse></material>"
                if kind == "visual"
                else ""
            )
            geo.append(f"""      <{kind} name="{gname}_{kind}">
        {pose_str(X)}
        <geometry>{shape}</geometry>{extra}
      </{kind}>""")
    geo_s = "\n".join(geo)
    return f"""    <link name="{name}">
      {pose_str(X_parent, parent)}
      <inertial>
        <pose>{com[0]:.6g} {com[1]:.6g} {com[2]:.6g} 0 0 0</pose>
        <mass>{mass}</mass>
        <inertia><ixx>{ixx:.6g}</ixx><iyy>{iyy:.6g}</iyy><izz>{izz:.6g}</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
{geo_s}
    </link>"""


def joint_xml(name: str, parent: str, child: str, axis_sign: float, kind: str) -> str:
    lo, hi = LIMITS[kind]
    return f"""    <joint name="{name}" type="revolute">
      <parent>{parent}</parent>
      <child>{child}</child>
      <axis>
        <xyz>0 0 {axis_sign:g}</xyz>
        <limit><lower>{lo:.12g}</lower><upper>{hi:.12g}</upper><effort>{EFFORT[kind]}</effort><velocity>{VEL[kind]}</velocity></limit>
      </axis>
    </joint>"""


def box(size) -> str:
    return f"<box><size>{size[0]:.6g} {size[1]:.6g} {size[2]:.6g}</size></box>"


def build() -> str:
    parts = []
    # Palm (wrist frame W at the base of the hand; z_W = approach axis, towards the fingers).
    h = PALM_HEIGHT
    m = MASS["palm"]
    ixx = m * (3 * PALM_RADIUS**2 + h * h) / 12
    izz = m * PALM_RADIUS**2 / 2
    f3k_size = (A1 + 0.01, FINGER_WIDTH, KNUCKLE_H)
    X_W1_f3 = dh(R[3] * AW, 0.0, DW, -(math.pi / 2) * J[3])
    parts.append(
        link_xml(
            "palm",
            RigidTransform(),
            "__model__",
            m,
            (0, 0, h / 2),
            (ixx, ixx, izz),
            [
                (
                    "palm_body",
                    f"<cylinder><radius>{PALM_RADIUS}</radius><length>{h:.6g}</length></cylinder>",
                    RigidTransform([0, 0, h / 2]),
                ),
                ("f3_knuckle", box(f3k_size), X_W1_f3 @ RigidTransform([A1 / 2, 0, -KNUCKLE_H / 2 + 0.002])),
            ],
        )
    )
    frames = [
        f"""    <frame name="f3_base" attached_to="palm">{pose_str(X_W1_f3)}</frame>""",
        """    <frame name="palm_centre" attached_to="palm"><pose>0 0 %.6g 0 0 0</pose></frame>""" % DW,
    ]
    joints = []
    for k in (1, 2, 3):
        f = f"f{k}"
        prox_parent = f"{f}_base" if k == 3 else f"{f}_knuckle"
        if k != 3:
            X1 = dh(R[k] * AW, 0.0, DW, -(math.pi / 2) * J[k])
            size = (A1 + 0.01, FINGER_WIDTH, KNUCKLE_H)
            mk = MASS["knuckle"]
            parts.append(
                link_xml(
                    f"{f}_knuckle",
                    X1,
                    "palm",
                    mk,
                    (A1 / 2, 0, -0.004),
                    box_inertia(mk, size),
                    [(f"{f}_knuckle", box(size), RigidTransform([A1 / 2, 0, -KNUCKLE_H / 2 + 0.002]))],
                )
            )
            joints.append(joint_xml(f"{f}_spread_joint", "palm", f"{f}_knuckle", R[k], "spread"))
        X2 = dh(A1, math.pi / 2, 0.0, PHI2)
        size = (A2, PROX_THICK, FINGER_WIDTH)
        mp = MASS["proximal"]
        parts.append(
            link_xml(
                f"{f}_proximal",
                X2,
                prox_parent,
                mp,
                (A2 / 2, 0, 0),
                box_inertia(mp, size),
                [(f"{f}_proximal", box(size), RigidTransform([A2 / 2, 0, 0]))],
            )
        )
        joints.append(
            joint_xml(
                f"{f}_proximal_joint", "palm" if k == 3 else f"{f}_knuckle", f"{f}_proximal", 1, "proximal"
            )
        )
        X3 = dh(A2, 0.0, 0.0, PHI3)
        size = (A3, DIST_HIGH - DIST_LOW, FINGER_WIDTH)
        md = MASS["distal"]
        cy = (DIST_HIGH + DIST_LOW) / 2
        parts.append(
            link_xml(
                f"{f}_distal",
                X3,
                f"{f}_proximal",
                md,
                (A3 / 2, cy, 0),
                box_inertia(md, size),
                [(f"{f}_distal", box(size), RigidTransform([A3 / 2, cy, 0]))],
            )
        )
        joints.append(joint_xml(f"{f}_distal_joint", f"{f}_proximal", f"{f}_distal", 1, "distal"))
        frames.append(
            f"""    <frame name="{f}_tip" attached_to="{f}_distal">{pose_str(dh(A3, -math.pi / 2, D3, 0.0))}</frame>"""
        )
    body = "\n".join(parts + frames + joints)
    return f"""<?xml version="1.0"?>
<!-- GENERATED by make_sdf.py from the BH8-280/282 D-H table; edit the script, not this file. -->
<sdf version="1.9">
  <model name="barrett_hand">
{body}
  </model>
</sdf>
"""


if __name__ == "__main__":
    out = Path(__file__).with_name("barrett_hand.sdf")
    out.write_text(build())
    print(f"wrote {out}")
