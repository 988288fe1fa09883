"""The hand and the object on a Drake MultibodyPlant + SceneGraph (kinematic, headless).

`HandScene` loads a scenario (``topo_drake.scenario``: Drake model directives for the floating
hand, plus the object's collision settings), welds the object to the world with a convex
decomposition as collision geometry (visual: the mesh itself), keeps hand-hand pairs out of
SceneGraph's pairwise queries (non-adjacent ones are queried pair by pair on request), builds
the diagram ONCE and reuses its contexts.

Reduced coordinates p = (palm pose X_WP in SE(3), u in R^nu). Tangent ordering (6 + nu):
[w_WP (3, world), v_WP (3, palm origin, world), u_dot (nu)] -- Drake's floating-body order.

Where SceneGraph's geometry poses come from:

- a scene of its own (no ``builder``): the plant is in the scene's diagram, and the poses
  come from the plant positions set with ``set_configuration``/``set_positions``;
- a scene added to a user's ``builder``: the plant stays out of the diagram (it has no state
  to integrate) and a ``MultibodyPositionToGeometryPose`` system turns plant positions q
  into the poses. Its input, ``scene.get_positions_input_port()``, is the one source of the
  geometry poses: connect the q you feed to ``TopologyTaskMap``'s ``hand_positions`` to it
  as well (an unconnected port raises when the query object is evaluated).

Every query works on the scene's own contexts by default, or on a plant context /
QueryObject passed in (e.g. by a LeafSystem reading q and the SceneGraph query port).
The kinematic queries (control curves, palm centre, their Jacobians) come from the base
``topo_drake.kinematics.HandKinematics``; signed distances are computed in
``topo_drake.distances``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import (
    CollisionFilterDeclaration,
    Convex,
    GeometrySet,
    InMemoryMesh,
    Mesh,
    ProximityProperties,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from topo_drake.collision import ConvexDecomposition, convex_decomposition
from topo_drake.distances import (
    SignedDistanceResult,
    check_max_distance,
    distance_result,
    hand_meshes,
    object_distance_to_points,
    pick_pairs,
)
from topo_drake.errors import GeometryError, InputError, ParameterError
from topo_drake.hands import Hand, get_hand
from topo_drake.kinematics import HandKinematics
from topo_drake.packages import configure_package_map
from topo_drake.scenario import Scenario, load_scenario, scenario_for


def _as_mesh(obj) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(obj, "vertices") and hasattr(obj, "faces"):
        return np.asarray(obj.vertices, dtype=np.float64), np.asarray(obj.faces, dtype=np.int64)
    if isinstance(obj, tuple) and len(obj) == 2:
        return np.asarray(obj[0], dtype=np.float64), np.asarray(obj[1], dtype=np.int64)
    raise GeometryError(
        "object must be a trimesh.Trimesh or a (vertices, faces) pair; for a point "
        "cloud build its boundary surface first (FilteredComplex.boundary_surface)"
    )


def _obj_text(v: np.ndarray, f: np.ndarray) -> str:
    lines = [f"v {p[0]:.9g} {p[1]:.9g} {p[2]:.9g}" for p in v]
    lines += [f"f {t[0] + 1} {t[1] + 1} {t[2] + 1}" for t in f]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- the scene
class HandScene(HandKinematics):
    """A floating hand and a welded object on MultibodyPlant (time_step 0) + SceneGraph.

    Args:
        object_mesh: trimesh.Trimesh or (vertices (N,3), faces (F,3)) in world coordinates
            (metres), or None for a hand alone.
        scenario: a ``Scenario``, a built-in scenario name or a YAML path (default: the hand's
            scenario, else "barrett").
        hand: override the scenario's hand (registry name or Hand).
        vhacd: V-HACD parameter overrides (a mapping) of the scenario's ``object.vhacd``.
        decomposition: a precomputed ConvexDecomposition (skips V-HACD).
        meshcat: add a MeshcatVisualizer: True starts a Meshcat server, or pass a Meshcat.
        meshcat_params: MeshcatVisualizerParams of that visualizer (default: Drake's).
        builder: add SceneGraph, the plant's geometry and a ``MultibodyPositionToGeometryPose``
            to this DiagramBuilder instead of building a diagram (see the module doc); then
            connect q to ``get_positions_input_port()`` and pass plant contexts / query objects
            to the queries yourself.
    """

    def __init__(
        self,
        object_mesh=None,
        scenario: str | Path | Scenario | None = None,
        *,
        hand: str | Hand | None = None,
        vhacd: dict | None = None,
        decomposition: ConvexDecomposition | None = None,
        meshcat=False,
        meshcat_params=None,
        builder: DiagramBuilder | None = None,
    ):
        self.scenario = load_scenario(scenario_for(hand, scenario))
        self.hand: Hand = get_hand(hand if hand is not None else self.scenario.hand)
        own = builder is None
        builder = DiagramBuilder() if own else builder
        if own:
            plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        else:
            scene_graph = builder.AddSystem(SceneGraph())
            plant = MultibodyPlant(time_step=0.0)  # kept out of the diagram: no state to integrate
            plant.RegisterAsSourceForSceneGraph(scene_graph)
        plant.set_name("plant")
        self.plant, self.scene_graph = plant, scene_graph
        self.parse_log: list[str] = []
        self._add_hand()
        self.decomposition = None
        self.object_geometry_ids: list = []
        if object_mesh is not None:
            self._add_object(object_mesh, vhacd, decomposition)
        plant.Finalize()
        self._index_hand()
        self._filter_adjacent()
        self._to_pose = None
        if not own:
            self._to_pose = builder.AddSystem(MultibodyPositionToGeometryPose(plant))
            self._to_pose.set_name("position_to_geometry_pose")
            builder.Connect(
                self._to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id())
            )
        self.meshcat = None
        if meshcat is not False and meshcat is not None:
            from pydrake.geometry import MeshcatVisualizer, StartMeshcat

            self.meshcat = StartMeshcat() if meshcat is True else meshcat
            MeshcatVisualizer.AddToBuilder(
                builder, scene_graph, self.meshcat, *([meshcat_params] if meshcat_params is not None else [])
            )
        self.diagram = None
        if own:
            self.diagram = builder.Build()
            self.context = self.diagram.CreateDefaultContext()
            self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
            self.sg_context = scene_graph.GetMyContextFromRoot(self.context)
        else:
            self.context = None
            self.plant_context = plant.CreateDefaultContext()
            self.sg_context = None
        self.set_configuration(RigidTransform(), self.hand.open_u)

    def get_positions_input_port(self):
        """With a user's builder: the input port (plant positions q, (nq,)) that SceneGraph's
        geometry poses come from (a ``MultibodyPositionToGeometryPose``'s input)."""
        if self._to_pose is None:
            raise ParameterError("this scene built its own diagram: its poses come from set_positions")
        return self._to_pose.get_input_port()

    # ---------------------------------------------------------------- construction helpers
    def _add_hand(self) -> None:
        parser = Parser(self.plant, self.scene_graph)
        parser.SetStrictParsing()
        configure_package_map(parser.package_map())
        records: list[str] = []

        class _Capture(logging.Handler):
            def emit(self, record):
                records.append(record.getMessage())

        drake_log = logging.getLogger("drake")
        handler = _Capture(level=logging.WARNING)
        drake_log.addHandler(handler)
        try:
            ProcessModelDirectives(self.scenario.model_directives(), self.plant, parser)
        except RuntimeError as exc:
            raise InputError(
                f"scenario {self.scenario.name!r}: Drake could not load the models "
                f"({str(exc).splitlines()[0]})"
            ) from None
        finally:
            drake_log.removeHandler(handler)
        self.parse_log = records
        if not self.plant.HasModelInstanceNamed(self.scenario.hand_model_instance):
            raise InputError(
                f"scenario {self.scenario.name!r} has no model instance {self.scenario.hand_model_instance!r}"
            )
        self.hand_instance = self.plant.GetModelInstanceByName(self.scenario.hand_model_instance)
        self.hand.add_fixed_frames(self.plant, self.hand_instance)

    def _add_object(self, object_mesh, vhacd, decomposition) -> None:
        v, f = _as_mesh(object_mesh)
        params = self.scenario.object.vhacd.to_kwargs()
        params.update(vhacd or {})
        if decomposition is None:
            decomposition = convex_decomposition((v, f), params)
        self.decomposition = decomposition
        world = self.plant.world_body()
        props = ProximityProperties()
        for i, piece in enumerate(decomposition.pieces):
            gid = self.plant.RegisterCollisionGeometry(
                world,
                RigidTransform(),
                Convex(np.ascontiguousarray(piece.T), f"object_piece_{i}"),
                f"object_piece_{i}",
                props,
            )
            self.object_geometry_ids.append(gid)
        mem = InMemoryMesh()
        mem.mesh_file = MemoryFile(_obj_text(v, f), ".obj", "object.obj")
        self.plant.RegisterVisualGeometry(
            world, RigidTransform(), Mesh(mem), "object_visual", np.array([0.8, 0.6, 0.3, 1.0])
        )
        self.object_mesh = (v, f)

    def _index_hand(self) -> None:
        plant, hand = self.plant, self.hand
        self.palm = plant.GetBodyByName(hand.palm_body, self.hand_instance)
        if not self.palm.is_floating_base_body():
            raise InputError(f"hand palm {hand.palm_body!r} is not a floating body in the scenario")
        self._index_coordinates(plant, hand, self.hand_instance, self.palm)
        local = self._index_kinematics(plant, hand, self.hand_instance)
        # Hand collision geometries: code g >= 0 (row of the per-geometry arrays); object pieces -1.
        inspector = self.scene_graph.model_inspector()
        self.geometry_link: dict = {}
        self._geometry_X_BG: dict = {}
        geom_b, geom_X, geom_name = [], [], []
        self._geometry_code: dict = {}
        for name, body in self._link_bodies.items():
            for gid in plant.GetCollisionGeometriesForBody(body):
                X_BG = inspector.GetPoseInFrame(gid)
                self.geometry_link[gid] = name
                self._geometry_X_BG[gid] = X_BG
                self._geometry_code[gid.get_value()] = len(geom_b)
                geom_b.append(local[int(body.index())])
                geom_X.append((X_BG.rotation().matrix(), X_BG.translation()))
                geom_name.append(name)
        self._geom_b = geom_b
        self._geom_X = geom_X  # (R_BG (3,3), p_BG (3,)) per hand geometry
        self._geom_name = geom_name
        self._object_ids = set(self.object_geometry_ids)
        for gid in self.object_geometry_ids:  # welded to the world at the identity: X_WG = I
            self._geometry_code[gid.get_value()] = -1
        self._only_hand_and_object = None  # decided at the first query (see distances.pick_pairs)

    def _filter_adjacent(self) -> None:
        """Hand-hand pairs never enter SceneGraph's pairwise queries (the hot path needs
        hand-object distances only, and the narrow phase of nearby finger pairs is not free);
        ``signed_distance(include_self=True)`` asks for the non-adjacent hand pairs one by one."""
        hand_ids = list(self.geometry_link)
        self.scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(GeometrySet(hand_ids))
        )
        gl = self.geometry_link
        adjacent = {frozenset(p) for p in self.hand.adjacent_links}
        self._self_pairs = [
            (a, b)
            for i, a in enumerate(hand_ids)
            for b in hand_ids[i + 1 :]
            if gl[a] != gl[b] and frozenset((gl[a], gl[b])) not in adjacent
        ]

    def set_configuration(self, pose, u, plant_context=None) -> np.ndarray:
        """Set p = (pose, u) in the plant context (default: the scene's); returns q (nq,)."""
        q = self.q_from(pose, u)
        self.plant.SetPositions(self._ctx(plant_context), q)
        return q

    def set_positions(self, q, plant_context=None) -> None:
        """Set plant positions q (nq,) directly."""
        self.plant.SetPositions(self._ctx(plant_context), np.asarray(q, dtype=np.float64))

    # ---------------------------------------------------------------- kinematics

    def task_kinematics(self, plant_context=None, query_object=None, max_distance: float = 0.01):
        """Everything the topology task map needs at one configuration, sharing the work.

        Returns (curves, curve_jacobians, palm_centre, palm_centre_jacobian, signed_distance):
        list of (n_j,3) control-curve vertices (m), list of (n_j,3,6+nu) their Jacobians,
        (3,) palm centre (m), (3,6+nu) its Jacobian, and the ``SignedDistanceResult`` within
        max_distance (m) -- each equal (bit for bit) to the separate calls ``control_curves``,
        ``control_curve_jacobians``, ``palm_centre_jacobian`` and ``signed_distance`` (closest
        pair per link, hand-object only). The plant context must hold the configuration the
        query object was evaluated at (defaults: the scene's own).
        """
        P, J, J_palm, sd = self.stacked_task_kinematics(plant_context, query_object, max_distance)
        return self._split_curves(P[:-1]), self._split_curves(J), P[-1], J_palm, sd

    def stacked_task_kinematics(self, plant_context=None, query_object=None, max_distance: float = 0.01):
        """``task_kinematics`` with the control curves stacked in curve order, not split.

        Returns (P (n+1,3): the n control-curve vertices then the palm centre (m), J (n,3,6+nu)
        the vertices' Jacobians, the palm centre's Jacobian (3,6+nu), ``SignedDistanceResult``).
        """
        check_max_distance(max_distance)
        qo = query_object if query_object is not None else self.query_object()
        ctx = self._ctx(plant_context)
        M = self._poses(ctx)
        P = self._kinematic_points(M)
        J = self._kinematic_jacobians(ctx)
        recs = pick_pairs(self, qo.ComputeSignedDistancePairwiseClosestPoints(max_distance), False, False)
        sd = distance_result(self, ctx, recs, float(max_distance))
        return P, J, self._palm_centre_jacobian(ctx), sd

    # ---------------------------------------------------------------- geometry queries
    def query_object(self):
        """The scene's QueryObject (re-evaluated for the current context)."""
        if self.sg_context is None:
            raise ParameterError("this scene was added to an external builder: pass query_object explicitly")
        return self.scene_graph.get_query_output_port().Eval(self.sg_context)

    def signed_distance(
        self,
        max_distance: float = 0.01,
        query_object=None,
        plant_context=None,
        include_self: bool = False,
        all_pairs: bool = False,
    ) -> SignedDistanceResult:
        """Signed distances hand-object (and hand-hand if include_self) within max_distance (m).

        By default one pair per hand link (its closest geometry), so K <= number of links;
        all_pairs=True keeps every pair within max_distance. Hand-hand pairs (include_self) are
        those of non-adjacent links, queried pair by pair. Jacobian row of pair k:
        d phi_k/dp = n_k . (J_hand(c_k) - J_other(c'_k)), with the witness point c_k on the hand
        link and the unit normal n_k from the other geometry towards the hand.
        The plant context must hold the configuration the query object was evaluated at.
        """
        check_max_distance(max_distance)
        qo = query_object if query_object is not None else self.query_object()
        ctx = self._ctx(plant_context)
        pairs = qo.ComputeSignedDistancePairwiseClosestPoints(max_distance)
        if include_self:  # filtered out of the pairwise query: ask pair by pair
            pair = qo.ComputeSignedDistancePairClosestPoints
            pairs = list(pairs) + [
                p for p in (pair(a, b) for a, b in self._self_pairs) if p.distance <= max_distance
            ]
        recs = pick_pairs(self, pairs, include_self, all_pairs)
        return distance_result(self, ctx, recs, float(max_distance))

    def object_distance_to_points(self, points, query_object=None) -> np.ndarray:
        """Signed distance (N,) (m) from world points (N,3) to the object's collision geometry."""
        qo = query_object
        if qo is None and self.object_geometry_ids:
            qo = self.query_object()
        return object_distance_to_points(self, points, qo)

    def hand_meshes(self, plant_context=None) -> dict:
        """World-frame trimesh of every hand link's collision primitives {link: trimesh.Trimesh}."""
        return hand_meshes(self, self._ctx(plant_context))
