"""Physics settings of the hold test, in one place (the robot cell reuses them).

`PhysicsSettings` holds every number the contact simulation depends on; `object_inertia`
is the mass rule (1000 kg/m^3 for a watertight mesh, else 0.3 kg spread over the convex
pieces); `finger_targets` is the PD set-point rule (the final auto-grasp configuration plus a
closing squeeze).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from topo_drake.errors import GeometryError, ParameterError

GRAVITY = 9.81  # m/s^2


@dataclass(frozen=True)
class PhysicsSettings:
    """Drake contact-simulation settings.

    Attributes:
        time_step: discrete MultibodyPlant step (s); SAP, point contact between the hand's
            primitives and the object's convex pieces.
        point_stiffness: point-contact stiffness (N/m) of every geometry (Drake combines two
            springs in series, so a hand-object contact is half as stiff: 1e6 N/m). A point
            contact's penetration is its force over that stiffness, and a convex piece whose
            penetration passes half its thickness is pushed out through its far side. A 2.8 kg
            object (the chair) hanging on a 1 cm rail levers its 27 N weight into 100-1000 N
            finger contacts: at 1e6 N/m they sink 0.1-1 mm; at 1e4 N/m, 10-100 mm, deep enough
            for a 1 cm rail to pass through a 1.8 cm finger. SAP caps a stiffness its time step
            cannot resolve (near-rigid regime), so a stiff value costs no stability.
        dissipation: SAP relaxation time of the contacts (s).
        friction: Coulomb friction (static = dynamic) of the grasp test; Drake combines two
            coefficients as 2 a b / (a + b), and both sides get this value, so it is the
            contact's coefficient.
        cage_friction: the low friction of the cage test, where geometry, not friction, must
            keep the object.
        kp: PD stiffness of every finger joint (N m/rad), implicit in SAP.
        kd: PD damping of every finger joint (N m s/rad).
        squeeze: closing offset (rad) added to each closing coordinate u_k of the final
            auto-grasp configuration before the coupling (the distal joint gets squeeze/3 on
            the Barrett): with kp = 20 N m/rad and 0.05 rad a proximal joint in contact pushes
            with 1 N m, about 10-14 N at the finger's middle, against the 2.9 N weight of a
            0.3 kg object.
        kp_prismatic, kd_prismatic, squeeze_length: the same for a prismatic finger joint and
            a closing coordinate that is a length (``Hand.u_units`` "m", a gripper's opening):
            N/m, N s/m and m; 2000 N/m and 5 mm press each finger on with 10 N, as the
            Barrett's proximal joints.
        density: object density (kg/m^3) when its mesh is watertight.
        fallback_mass: object mass (kg) when the mesh is not watertight.
        force_period: the applied acceleration (gravity + shaking) is held for this long
            between updates (s): a zero-order hold, 100 samples per 2 Hz period.
    """

    time_step: float = 1e-3
    approximation: str = "sap"
    point_stiffness: float = 2.0e6
    dissipation: float = 0.01
    friction: float = 0.5
    cage_friction: float = 0.05
    kp: float = 20.0
    kd: float = 0.2
    squeeze: float = 0.05
    kp_prismatic: float = 2000.0
    kd_prismatic: float = 10.0
    squeeze_length: float = 0.005
    density: float = 1000.0
    fallback_mass: float = 0.3
    force_period: float = 5e-3

    def __post_init__(self):
        if not (0 < self.time_step <= 1e-3):
            raise ParameterError(f"time step must be in (0, 1 ms], got {self.time_step}")
        for name in (
            "point_stiffness",
            "dissipation",
            "kp",
            "kp_prismatic",
            "density",
            "fallback_mass",
            "force_period",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be positive, got {v}")
        for name in ("friction", "cage_friction", "kd", "squeeze", "kd_prismatic", "squeeze_length"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"{name} must be non-negative, got {v}")

    def to_dict(self) -> dict:
        """JSON-ready copy."""
        return asdict(self)


@dataclass
class MassProperties:
    """mass (kg); com (3,) centre of mass in the object frame (m); inertia (3,3) about the
    centre of mass, object-frame axes (kg m^2); watertight: whether the mesh gave them."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray
    watertight: bool

    def to_dict(self) -> dict:
        return {
            "mass": float(self.mass),
            "com": self.com.tolist(),
            "inertia": self.inertia.tolist(),
            "watertight": self.watertight,
        }


def _pieces_solid(pieces):
    import trimesh

    hulls = [trimesh.convex.convex_hull(np.asarray(p, dtype=np.float64)) for p in pieces]
    return trimesh.util.concatenate(hulls)


def object_inertia(mesh, pieces=None, settings: PhysicsSettings | None = None) -> MassProperties:
    """Mass, centre of mass and inertia of the object.

    Args:
        mesh: trimesh.Trimesh or (vertices (N,3), faces (F,3)), metres.
        pieces: convex pieces (list of (n_i,3) vertex arrays), used when the mesh is not
            watertight: their hulls carry ``fallback_mass`` at a uniform density.
        settings: density and fallback mass (default ``PhysicsSettings()``).
    """
    import trimesh

    s = settings or PhysicsSettings()
    if not isinstance(mesh, trimesh.Trimesh):
        v, f = mesh
        mesh = trimesh.Trimesh(np.asarray(v, float), np.asarray(f, int), process=False)
    watertight = bool(mesh.is_watertight) and abs(float(mesh.volume)) > 1e-12
    if watertight:
        solid = mesh.copy()
        if solid.volume < 0:
            solid.invert()
        solid.density = s.density
    else:
        if not pieces:
            raise GeometryError("a mesh that is not watertight needs its convex pieces for an inertia")
        solid = _pieces_solid(pieces)
        solid.density = s.fallback_mass / float(solid.volume)
    mass = float(solid.mass)
    com = np.asarray(solid.center_mass, dtype=np.float64)
    inertia = np.asarray(solid.moment_inertia, dtype=np.float64)  # about the centre of mass
    if not (np.isfinite(mass) and mass > 0 and np.all(np.isfinite(inertia))):
        raise GeometryError("the object's mass properties are not finite")
    return MassProperties(mass, com, 0.5 * (inertia + inertia.T), watertight)


def finger_targets(hand, u, settings: PhysicsSettings | None = None) -> np.ndarray:
    """PD set-points (nj,) of the hand's joints: coupling @ (u + squeeze on the closing
    coordinates, towards closing: ``hand.closing_signs`` where the hand has them), clipped to
    the joint limits. u: (nu,) final auto-grasp coordinates (the hand's units)."""
    s = settings or PhysicsSettings()
    uu = hand.squeezed(u, s.squeeze, s.squeeze_length, clip=False)  # clipped per joint below
    return np.clip(hand.coupling @ uu, hand.joint_lower, hand.joint_upper)


def contact_properties(friction: float, settings: PhysicsSettings | None = None):
    """Drake ProximityProperties of a hand or object geometry: point stiffness, SAP relaxation
    time and Coulomb friction (static = dynamic = ``friction``; give both sides the same value
    and Drake's combination 2ab/(a+b) is that value)."""
    from pydrake.geometry import AddContactMaterial, ProximityProperties
    from pydrake.multibody.plant import CoulombFriction

    s = settings or PhysicsSettings()
    props = ProximityProperties()
    AddContactMaterial(
        dissipation=None,
        point_stiffness=s.point_stiffness,
        friction=CoulombFriction(friction, friction),
        properties=props,
    )
    props.AddProperty("material", "relaxation_time", s.dissipation)
    return props
