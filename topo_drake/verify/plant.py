"""The hand welded in place and the object as a free body on a discrete (SAP) MultibodyPlant.

`build_hold_plant` parses the scenario's hand, welds its palm to the world at the identity
(so the world frame IS the hand frame P), PD-holds every finger joint and adds the object as
a free body whose collision geometry is its convex pieces (centre of mass at the body origin).

The PD law is the one Drake's PD actuators give in SAP, implicit in the positions:
tau = kp (q_target - q_n - dt v_n+1) - kd v_n+1 = kp (q_target - q_n) - (kd + dt kp) v_n+1,
with q_n the step's start, v_n+1 its end and dt the time step. Here it is split where each
term is cheapest for SAP: the velocity term is the joints' damping ``kd + dt kp``, which SAP
integrates implicitly at no extra cost; the position term kp (q_target - q_n), from a
``MatrixGain`` on the plant's state and an ``Adder`` holding kp q_target, clipped to the
actuator's effort limit by a ``Saturation``, enters the plant's actuation input. (Drake's PD
actuators clip the whole torque; this clips the position term.) The actuators' PD gains would
make the law one SAP constraint per joint, which on the Barrett hand costs 2.5 times the
step of the rest of the plant (0.24 against 0.09 ms).

Gravity is switched off in the plant: the hold test applies gravity and shaking as a force
m a on the object (see ``hold``), from a ``TrajectorySource`` (a zero-order hold of the
force, replaced per test) through a ``MatrixGain`` into the plant's generalized-force input
(the free body's translational generalized forces are the force at its origin, the centre of
mass, in the world frame). A ``VectorLogSink`` records the object's centroid every
``force_period``: the whole protocol runs in C++, with no Python call per step. The scene is
built once and reused: friction is changed in the context, not the model.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from topo_drake.verify.settings import MassProperties, PhysicsSettings, contact_properties, object_inertia

log = logging.getLogger(__name__)


@dataclass
class HoldScene:
    """The built diagram and the handles the hold test needs.

    diagram, context, plant, plant_context, scene_graph, simulator; object_body; hand_instance;
    controller: the P term's adder (input 0: kp times the set-points, in the order of
    ``actuated_joints``, the hand's joint names in actuation-input order), controller_context;
    kp (nj,) the joints' stiffness in that order;
    joint_q (nj,) plant position indices of the hand's joints (hand.joint_names order);
    hand_geometry, object_geometry: proximity geometry ids; mass: MassProperties;
    object_radius (m): largest distance of a mesh vertex from the centre of mass;
    settings: PhysicsSettings.
    """

    diagram: object
    context: object
    plant: object
    plant_context: object
    scene_graph: object
    simulator: object
    object_body: object
    hand: object
    hand_instance: object
    joint_q: np.ndarray
    hand_geometry: list
    object_geometry: list
    mass: MassProperties
    object_radius: float
    settings: PhysicsSettings
    controller: object = None
    controller_context: object = None
    actuated_joints: tuple = ()
    kp: np.ndarray = None
    meshcat: object = None
    visualizer: object = None
    force_source: object = None
    logger: object = None

    def set_targets(self, targets) -> None:
        """The finger joints' set-points (nj,) (rad or m, ``hand.joint_names`` order)."""
        by_joint = dict(zip(self.hand.joint_names, np.asarray(targets, dtype=np.float64)))
        q = np.array([by_joint[n] for n in self.actuated_joints])
        self.controller.get_input_port(0).FixValue(self.controller_context, self.kp * q)

    def set_friction(self, friction: float) -> None:
        """Coulomb friction (static = dynamic) of every hand and object geometry, in the context."""
        from pydrake.geometry import RoleAssign

        sg_ctx = self.scene_graph.GetMyMutableContextFromRoot(self.context)
        props = contact_properties(friction, self.settings)
        src = self.plant.get_source_id()
        for gid in self.hand_geometry + self.object_geometry:
            self.scene_graph.AssignRole(sg_ctx, src, gid, props, RoleAssign.kReplace)


def build_hold_plant(
    object_mesh, pieces, scenario="barrett", settings: PhysicsSettings | None = None, meshcat=None
) -> HoldScene:
    """The hold-test diagram, built once.

    Args:
        object_mesh: trimesh.Trimesh or (vertices (N,3), faces (F,3)) in the object frame (m).
        pieces: convex pieces, list of (n_i,3) vertex arrays in the object frame (m).
        scenario: scenario name or path (the hand's model directives).
        settings: PhysicsSettings (default: the documented defaults).
        meshcat: a pydrake Meshcat to record into (for an HTML replay), or None.
    """
    from pydrake.geometry import (
        CollisionFilterDeclaration,
        Convex,
        GeometrySet,
        MeshcatVisualizer,
        MeshcatVisualizerParams,
        Role,
    )
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import (
        Parser,
        ProcessModelDirectives,
    )
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.multibody.tree import RotationalInertia, SpatialInertia
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import (
        Adder,
        LogVectorOutput,
        MatrixGain,
        Saturation,
        TrajectorySource,
    )
    from pydrake.trajectories import PiecewisePolynomial

    from topo_drake.hands import get_hand
    from topo_drake.packages import configure_package_map
    from topo_drake.scenario import load_scenario

    s = settings or PhysicsSettings()
    sc = load_scenario(scenario)
    hand = get_hand(sc.hand)
    builder = DiagramBuilder()
    # unsampled output ports: the hold test reads poses from the context, nothing needs the
    # plant's outputs stored in its state each step (8 % of a step's cost)
    config = MultibodyPlantConfig(
        time_step=s.time_step,
        discrete_contact_approximation=s.approximation,
        contact_model="point",
        use_sampled_output_ports=False,
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    parser = Parser(plant, scene_graph)
    configure_package_map(parser.package_map())
    ProcessModelDirectives(sc.model_directives(), plant, parser)
    hand_instance = plant.GetModelInstanceByName(sc.hand_model_instance)
    palm = plant.GetBodyByName(hand.palm_body, hand_instance)
    plant.WeldFrames(plant.world_frame(), palm.body_frame(), RigidTransform())

    mass = object_inertia(object_mesh, pieces, s)
    obj_instance = plant.AddModelInstance("object")
    M = SpatialInertia.MakeFromCentralInertia(mass.mass, np.zeros(3), RotationalInertia(*_inertia_args(mass)))
    body = plant.AddRigidBody("object", obj_instance, M)
    props = contact_properties(s.friction, s)
    object_geometry = []
    for i, piece in enumerate(pieces):
        local = np.ascontiguousarray((np.asarray(piece, float) - mass.com).T)
        object_geometry.append(
            plant.RegisterCollisionGeometry(
                body, RigidTransform(), Convex(local, f"object_piece_{i}"), f"object_piece_{i}", props
            )
        )
    if meshcat is not None:
        from pydrake.common import MemoryFile
        from pydrake.geometry import InMemoryMesh, Mesh

        v, f = mesh_arrays(object_mesh)
        text = "".join("v {:.9g} {:.9g} {:.9g}\n".format(*p) for p in v - mass.com)
        text += "".join("f {} {} {}\n".format(*(t + 1)) for t in f)
        mem = InMemoryMesh()
        mem.mesh_file = MemoryFile(text, ".obj", "object.obj")
        plant.RegisterVisualGeometry(
            body, RigidTransform(), Mesh(mem), "object_visual", np.array([0.8, 0.6, 0.3, 1.0])
        )
    plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
    # The finger joints keep the model's position limits (SAP limit constraints, the hand's
    # mechanical stops): a load beyond the PD's effort limit back-drives a finger, but not
    # past its stop. A 2.8 kg object levered on a finger pushes it up to 1 rad past a stop
    # without them; they add about 10 % to a hold test's CPU time.
    # every hand joint PD-held: the velocity term as the joint's damping, the position term below
    for name in hand.joint_names:
        _actuator_of(plant, plant.GetJointByName(name, hand_instance))
    actuated = _actuated_joints(plant, hand_instance)
    extra = sorted({j.name() for j in actuated} - set(hand.joint_names))
    if extra:
        from topo_drake.errors import InputError

        raise InputError(f"the hand model actuates joints the hand does not name: {', '.join(extra)}")
    for joint in actuated:
        prismatic = joint.type_name() == "prismatic"
        kp, kd = (s.kp_prismatic, s.kd_prismatic) if prismatic else (s.kp, s.kd)
        joint.set_default_damping(kd + s.time_step * kp)
    plant.Finalize()

    hand_geometry = []
    for name in hand.links:
        hand_geometry += list(plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name, hand_instance)))
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(GeometrySet(hand_geometry))
    )
    src = plant.get_source_id()
    from pydrake.geometry import RoleAssign

    for gid in hand_geometry:
        scene_graph.AssignRole(src, gid, props, RoleAssign.kReplace)
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder,
            scene_graph,
            meshcat,
            MeshcatVisualizerParams(role=Role.kIllustration, publish_period=1 / 32),
        )
    # P term, stateless: tau = clip(kp q_target - kp q, -effort limit, +effort limit); the
    # set-point input (kp q_target, actuation order) is fixed per test (``set_targets``)
    kp = np.array([s.kp_prismatic if j.type_name() == "prismatic" else s.kp for j in actuated])
    select_q = plant.MakeStateSelectorMatrix([j.index() for j in actuated])[: len(actuated)]
    stiffness = builder.AddNamedSystem("finger_stiffness", MatrixGain(-kp[:, None] * select_q))
    controller = builder.AddNamedSystem("finger_set_points", Adder(2, len(actuated)))
    limit = np.array([_actuator_of(plant, j).effort_limit() for j in actuated])
    saturation = builder.AddNamedSystem("effort_limits", Saturation(-limit, limit))
    builder.Connect(plant.get_state_output_port(), stiffness.get_input_port())
    builder.Connect(stiffness.get_output_port(), controller.get_input_port(1))
    builder.Connect(controller.get_output_port(), saturation.get_input_port())
    builder.Connect(saturation.get_output_port(), plant.get_actuation_input_port(hand_instance))
    # the force on the object: (3,) N in the world (hand) frame -> its translational velocities
    v0 = body.floating_velocities_start_in_v()
    to_generalized = np.zeros((plant.num_velocities(), 3))
    to_generalized[v0 + 3 : v0 + 6] = np.eye(3)
    force_source = builder.AddNamedSystem(
        "object_force", TrajectorySource(PiecewisePolynomial.ZeroOrderHold([0.0, 1.0], np.zeros((3, 2))))
    )
    force_gain = builder.AddNamedSystem("object_force_to_generalized", MatrixGain(to_generalized))
    builder.Connect(force_source.get_output_port(), force_gain.get_input_port())
    builder.Connect(force_gain.get_output_port(), plant.get_applied_generalized_force_input_port())
    # the centroid (the free body's origin) from the state: q = [qw qx qy qz x y z] of the body
    q0 = body.floating_positions_start()
    select_p = np.zeros((3, plant.num_multibody_states()))
    select_p[:, q0 + 4 : q0 + 7] = np.eye(3)
    centroid = builder.AddNamedSystem("object_centroid", MatrixGain(select_p))
    builder.Connect(plant.get_state_output_port(), centroid.get_input_port())
    logger = LogVectorOutput(centroid.get_output_port(), builder, s.force_period)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    controller_context = controller.GetMyMutableContextFromRoot(context)
    simulator = Simulator(diagram, context)
    joint_q = np.array([plant.GetJointByName(n, hand_instance).position_start() for n in hand.joint_names])
    v, _ = mesh_arrays(object_mesh)
    radius = float(np.linalg.norm(v - mass.com, axis=1).max())
    return HoldScene(
        diagram,
        context,
        plant,
        plant_context,
        scene_graph,
        simulator,
        body,
        hand,
        hand_instance,
        joint_q,
        hand_geometry,
        object_geometry,
        mass,
        radius,
        s,
        controller,
        controller_context,
        tuple(j.name() for j in actuated),
        kp,
        meshcat,
        visualizer,
        force_source,
        logger,
    )


def _inertia_args(mass: MassProperties):
    I = mass.inertia
    return I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]


def _actuated_joints(plant, hand_instance) -> list:
    """The hand's actuated joints in the order of its actuation input (actuator index)."""
    from pydrake.multibody.tree import JointActuatorIndex

    out = []
    for i in range(plant.num_actuators()):
        a = plant.get_joint_actuator(JointActuatorIndex(i))
        if a.model_instance() == hand_instance:
            out.append(a.joint())
    return out


def _actuator_of(plant, joint):
    from pydrake.multibody.tree import JointActuatorIndex

    for i in range(plant.num_actuators()):
        a = plant.get_joint_actuator(JointActuatorIndex(i))
        if a.joint().index() == joint.index():
            return a
    from topo_drake.errors import InputError

    raise InputError(
        f"hand joint {joint.name()!r} has no actuator in the model (the hold test PD-controls it)"
    )


def mesh_arrays(mesh) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (N,3) float, faces (F,3) int) of a trimesh or a (vertices, faces) pair."""
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    v, f = mesh
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)
