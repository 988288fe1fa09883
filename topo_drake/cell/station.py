"""The cell as Drake systems: the models of a scenario on a MultibodyPlant + SceneGraph.

Two plants are built from the same model directives:

- the *station* (``build_station``): the discrete plant of ``scenario.plant_config`` (SAP
  contact) with the object as a free body (its true mesh, V-HACD convex pieces, a mass and
  friction), PD-controlled actuators on the iiwa and hand joints, the cameras
  (``ApplyCameraConfig``: ``RgbdSensor`` with ``RenderEngineVtk``) and optionally Meshcat;
  it renders the depth images and executes the pick;
- the *planning model* (``topo_drake.cell.reach.PlanningModel``) sees only what the camera
  saw: the robot, the table and the perceived object surface welded to the world.

The object rests on the table in a seeded stable pose (``place_object``): one of trimesh's
stable resting poses (drawn by its probability), a random turn about the vertical and a
random position in the scenario's placement region.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import (
    AddContactMaterial,
    Convex,
    InMemoryMesh,
    Mesh,
    ProximityProperties,
    Role,
    RoleAssign,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import ModelDirectives, Parser, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction
from pydrake.multibody.tree import (
    JointActuatorIndex,
    PdControllerGains,
    PrismaticJoint,
    RotationalInertia,
    SpatialInertia,
)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import ApplyCameraConfig

from topo_drake.errors import InputError
from topo_drake.hands import get_hand
from topo_drake.packages import configure_package_map
from topo_drake.verify.settings import PhysicsSettings as VerifySettings
from topo_drake.verify.settings import object_inertia

log = logging.getLogger(__name__)
OBJECT = "object"


#: Squeeze (rad) of the closing coordinates past the auto-grasp configuration in the cell.
SQUEEZE = 0.3
#: The same for a closing coordinate that is a length (a gripper's opening, m): the set-point
#: lies this far past the grasp's opening, past the finger's stop on a bar thinner than that
#: (``execute.set_points`` keeps it there), so that each finger presses with the PD force
#: (2000 N/m x the remaining travel, 25 mm or more per finger) capped by the actuator's effort
#: limit (80 N for the WSG 50), whatever the width it closed on.
SQUEEZE_LENGTH = 0.05

#: Light closing effort (N m) of a revolute finger joint during the close (``execute``): a
#: finger that meets the object presses with at most this much until the squeeze. 0.05 N m
#: at 2.5 cm or more from the joint is 2 N or less, under the 2.1 N of table friction that holds
#: the 0.42 kg cup (friction 0.5), so the first finger to touch does not shove it.
CLOSE_EFFORT = 0.05
#: The same for a prismatic finger joint (N).
CLOSE_FORCE = 1.0


@dataclass
class CellPhysics:
    """Physics of the pick: the verification's contact and hand settings, plus the arm's.

    contact: ``topo_drake.verify.settings.PhysicsSettings`` (time step, SAP point contact
    stiffness and dissipation, friction, the hand's PD gains and squeeze, the object's density
    rule) with one change: the squeeze is ``SQUEEZE`` rad (``SQUEEZE_LENGTH`` m for a
    gripper's opening), not the hold test's 0.05 rad (with
    0.05 rad, 1 N m per proximal joint, the 0.42 kg cup slips out of the hand while the arm
    lifts it: seed 0 of ``topo-drake pick cup``; 0.3 rad holds it). iiwa_kp (7,) N m/rad and
    iiwa_kd (7,) N m s/rad of the arm's joint PD (implicit in SAP); object_hulls: V-HACD pieces
    of the object's collision geometry in physics (fewer than the hand pipeline's 64: contact
    cost grows with them, and 32 keep the holes open). The robot's own weight is compensated
    (gravity off for the iiwa and hand instances: an ideal gravity feed-forward); the object's
    weight is not. close_effort (N m) and close_force (N): the light effort of a revolute and
    of a prismatic finger joint while the hand closes (``execute``: each finger closes until it
    meets something, then waits for the squeeze); close_effort None: the unlimited close
    (set-points ramped to the auto-grasp configuration, then squeezed).
    """

    contact: VerifySettings = field(
        default_factory=lambda: dataclasses.replace(
            VerifySettings(), squeeze=SQUEEZE, squeeze_length=SQUEEZE_LENGTH
        )
    )
    iiwa_kp: list[float] = field(
        default_factory=lambda: [2000.0, 2000.0, 1500.0, 1500.0, 800.0, 600.0, 400.0]
    )
    iiwa_kd: list[float] = field(default_factory=lambda: [120.0, 120.0, 80.0, 80.0, 30.0, 20.0, 12.0])
    object_hulls: int = 32
    close_effort: float | None = CLOSE_EFFORT
    close_force: float = CLOSE_FORCE

    def to_dict(self) -> dict:
        return {
            "contact": self.contact.to_dict(),
            "iiwa_kp": list(self.iiwa_kp),
            "iiwa_kd": list(self.iiwa_kd),
            "object_hulls": self.object_hulls,
            "close_effort": self.close_effort,
            "close_force": self.close_force,
        }


def contact_properties(settings: VerifySettings) -> ProximityProperties:
    """The verification's contact material: point stiffness, SAP relaxation time and the
    grasp friction on both sides of every contact (Drake's 2ab/(a+b) then gives it back)."""
    props = ProximityProperties()
    AddContactMaterial(
        dissipation=None,
        point_stiffness=settings.point_stiffness,
        friction=CoulombFriction(settings.friction, settings.friction),
        properties=props,
    )
    props.AddProperty("material", "relaxation_time", settings.dissipation)
    return props


def add_cell_models(plant, scenario, scene_graph=None) -> dict:
    """Process the scenario's model directives and hand mount on ``plant``, and add the hand's
    fixed frames; {role: ModelInstanceIndex} for robot, hand and table. InputError when Drake
    cannot load a model."""
    parser = Parser(plant, scene_graph) if scene_graph is not None else Parser(plant)
    configure_package_map(parser.package_map())
    try:
        directives = list(scenario.directives) + list(scenario.hand_mount)
        ProcessModelDirectives(ModelDirectives(directives=directives), plant, parser)
    except RuntimeError as exc:
        raise InputError(
            f"cell scenario {scenario.name!r}: Drake could not load the models "
            f"({str(exc).strip().splitlines()[0]})"
        ) from None
    out = {}
    for role, name in (
        ("robot", scenario.robot),
        ("hand", scenario.hand_instance),
        ("table", scenario.table),
    ):
        if not plant.HasModelInstanceNamed(name):
            raise InputError(f"cell scenario {scenario.name!r} has no model instance {name!r}")
        out[role] = plant.GetModelInstanceByName(name)
    get_hand(scenario.hand).add_fixed_frames(plant, out["hand"])
    return out


def _obj_text(mesh) -> str:
    """Wavefront OBJ text of a trimesh with per-vertex normals (the renderer needs them)."""
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in np.asarray(mesh.vertices)]
    lines += [f"vn {x:.6g} {y:.6g} {z:.6g}" for x, y, z in np.asarray(mesh.vertex_normals)]
    lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in np.asarray(mesh.faces) + 1]
    return "\n".join(lines) + "\n"


def add_object_body(plant, mesh, pieces, settings: VerifySettings) -> object:
    """The object as a free rigid body (model instance "object"): convex pieces (list of (n,3)
    vertex arrays in the mesh frame) as collision geometry, the mesh as its visual, the
    verification's mass rule (``object_inertia``)."""
    instance = plant.AddModelInstance(OBJECT)
    m = object_inertia(mesh, pieces, settings)
    I = m.inertia
    inertia = SpatialInertia.MakeFromCentralInertia(
        m.mass, m.com, RotationalInertia(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
    )
    body = plant.AddRigidBody(OBJECT, instance, inertia)
    props = contact_properties(settings)
    for i, piece in enumerate(pieces):
        plant.RegisterCollisionGeometry(
            body,
            RigidTransform(),
            Convex(np.ascontiguousarray(piece.T), f"object_piece_{i}"),
            f"object_piece_{i}",
            props,
        )
    mem = InMemoryMesh()
    mem.mesh_file = MemoryFile(_obj_text(mesh), ".obj", "object.obj")
    plant.RegisterVisualGeometry(
        body, RigidTransform(), Mesh(mem), "object_visual", np.array([0.85, 0.55, 0.25, 1.0])
    )
    return body


def place_object(mesh, seed: int, placement) -> RigidTransform:
    """X_WO of a seeded stable resting pose of ``mesh`` on the table top (z = 0).

    A stable pose of trimesh's quasi-static analysis is drawn with its probability, turned by
    a random angle about z and moved so that the centre of mass lies at a random point of the
    placement region; the lowest vertex then sits ``placement.clearance`` above z = 0.
    """
    rng = np.random.default_rng(int(seed))
    transforms, probs = mesh.compute_stable_poses(n_samples=1, threshold=0.0)
    probs = np.asarray(probs, float)
    k = int(rng.choice(len(probs), p=probs / probs.sum()))
    T = np.asarray(transforms[k], float)
    yaw = rng.uniform(-np.pi, np.pi)
    Rz = RotationMatrix.MakeZRotation(yaw).matrix()
    R = Rz @ T[:3, :3]
    v = np.asarray(mesh.vertices) @ R.T
    com = (mesh.center_mass if mesh.is_watertight else mesh.convex_hull.center_mass) @ R.T
    xy = rng.uniform(placement.region_lo, placement.region_hi)
    p = np.array([xy[0] - com[0], xy[1] - com[1], placement.clearance - v[:, 2].min()])
    return RigidTransform(RotationMatrix(R), p)


@dataclass
class Station:
    """The built station: diagram, plant, scene graph, model instances, object body, cameras."""

    diagram: object
    plant: object
    scene_graph: object
    instances: dict
    object_body: object
    cameras: list
    meshcat_visualizer: object = None
    command: object = None


def _pd_gains(plant, instances, physics: CellPhysics) -> None:
    """PD gains on every iiwa and hand actuator (plant-internal PD: implicit in SAP). Called
    before Finalize, when actuators are listed by index only."""
    for k in range(plant.num_actuators()):
        act = plant.get_mutable_joint_actuator(JointActuatorIndex(k))
        if act.model_instance() == instances["robot"]:
            j = int(act.name().rsplit("_", 1)[-1]) - 1  # iiwa_motor_1 .. iiwa_motor_7
            act.set_controller_gains(PdControllerGains(p=physics.iiwa_kp[j], d=physics.iiwa_kd[j]))
        elif act.model_instance() == instances["hand"]:
            c = physics.contact
            if isinstance(act.joint(), PrismaticJoint):  # a gripper's finger slide (N/m, N s/m)
                act.set_controller_gains(PdControllerGains(p=c.kp_prismatic, d=c.kd_prismatic))
            else:
                act.set_controller_gains(PdControllerGains(p=c.kp, d=c.kd))


def _contact_material(plant, scene_graph, instances, settings: VerifySettings) -> None:
    """The hand's and the table's collision geometries get the verification's contact material."""
    inspector = scene_graph.model_inspector()
    sid = plant.get_source_id()
    for role in ("hand", "table"):
        for body_index in plant.GetBodyIndices(instances[role]):
            for gid in plant.GetCollisionGeometriesForBody(plant.get_body(body_index)):
                props = ProximityProperties(inspector.GetProximityProperties(gid))
                fresh = contact_properties(settings)
                for group, name in (
                    ("material", "coulomb_friction"),
                    ("material", "point_contact_stiffness"),
                    ("material", "relaxation_time"),
                ):
                    value = fresh.GetProperty(group, name)
                    if props.HasProperty(group, name):
                        props.UpdateProperty(group, name, value)
                    else:
                        props.AddProperty(group, name, value)
                scene_graph.AssignRole(sid, gid, props, RoleAssign.kReplace)


def build_station(
    scenario,
    object_mesh,
    pieces,
    X_WO,
    physics: CellPhysics | None = None,
    *,
    cameras: int = 0,
    meshcat=None,
    command=None,
) -> Station:
    """The station diagram.

    Args:
        scenario: CellScenario. object_mesh: trimesh of the object in its own frame (m);
        pieces: its convex pieces (list of (n,3)); X_WO: its initial pose.
        physics: CellPhysics (its contact settings' time step replaces the scenario's).
        cameras: how many of the scenario's cameras to add.
        meshcat: a Meshcat to visualise (and record) in, or None.
        command: a LeafSystem with output ports "iiwa_state" and "hand_state" (desired
            positions and velocities of each instance) connected to the plant's PD controllers.
    """
    physics = physics or CellPhysics()
    builder = DiagramBuilder()
    config = copy.copy(scenario.plant_config)
    config.time_step = physics.contact.time_step
    config.discrete_contact_approximation = physics.contact.approximation
    plant, scene_graph = AddMultibodyPlant(config, builder)
    instances = add_cell_models(plant, scenario, scene_graph)
    body = add_object_body(plant, object_mesh, pieces, physics.contact)
    _pd_gains(plant, instances, physics)
    plant.set_gravity_enabled(instances["robot"], False)
    plant.set_gravity_enabled(instances["hand"], False)
    plant.Finalize()
    _contact_material(plant, scene_graph, instances, physics.contact)
    plant.SetDefaultFloatingBaseBodyPose(body, X_WO)
    q_home = np.asarray(scenario.home, float)
    plant.SetDefaultPositions(instances["robot"], q_home)
    cams = []
    for config in scenario.cameras[:cameras]:
        ApplyCameraConfig(config=config, builder=builder, plant=plant, scene_graph=scene_graph)
        cams.append(config)
    vis = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

        params = MeshcatVisualizerParams()
        params.publish_period = 1.0 / 32
        vis = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
    if command is not None:
        builder.AddSystem(command)
        builder.Connect(
            command.GetOutputPort("iiwa_state"), plant.get_desired_state_input_port(instances["robot"])
        )
        builder.Connect(
            command.GetOutputPort("hand_state"), plant.get_desired_state_input_port(instances["hand"])
        )
        if command.HasInputPort("hand_measured"):
            builder.Connect(
                plant.get_state_output_port(instances["hand"]), command.GetInputPort("hand_measured")
            )
    diagram = builder.Build()
    return Station(
        diagram, plant, scene_graph, {**instances, "object": body.model_instance()}, body, cams, vis, command
    )


def role_count(scene_graph, role=Role.kProximity) -> int:
    """Number of geometries with a role (a check that the models loaded)."""
    return scene_graph.model_inspector().NumGeometriesWithRole(role)
