"""The hand and the object on a Drake MultibodyPlant + SceneGraph (kinematic, headless).

`HandScene` loads a scenario file (systems/*.yaml: Drake model directives for the floating
hand, plus the object's collision settings), welds the object to the world with a convex
decomposition as collision geometry (visual: the mesh itself), keeps hand-hand pairs out of
SceneGraph's pairwise queries (non-adjacent ones are queried pair by pair on request), builds
the diagram ONCE and reuses its contexts.

Reduced coordinates p = (palm pose X_WP in SE(3), u in R^nu). Tangent ordering (6 + nu):
[w_WP (3, world), v_WP (3, palm origin, world), u_dot (nu)] -- Drake's floating-body order.

Every query works on the scene's own contexts by default, or on a plant context /
QueryObject passed in (e.g. by a LeafSystem reading q and the SceneGraph query port).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

from pydrake.geometry import (
    CollisionFilterDeclaration,
    Convex,
    GeometrySet,
    InMemoryMesh,
    Mesh,
    ProximityProperties,
    Role,
    SceneGraph,
)
from pydrake.common import MemoryFile
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.common.eigen_geometry import Quaternion
from pydrake.multibody.parsing import LoadModelDirectivesFromString, Parser, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, JacobianWrtVariable
from pydrake.systems.framework import DiagramBuilder

from topo_drake.collision import ConvexDecomposition, convex_decomposition
from topo_drake.errors import GeometryError, InputError, ParameterError
from topo_drake.hands import Hand, get_hand
from topo_drake.packages import PACKAGE_NAME, configure_package_map  # noqa: F401

SYSTEMS_DIR = Path(str(resources.files("topo_drake") / "scenarios"))
_kV = JacobianWrtVariable.kV


# ----------------------------------------------------------------------------- scenario files
@dataclass
class Scenario:
    """A parsed systems/*.yaml scenario.

    Attributes: name; hand (registry name); hand_model_instance; directives_yaml (Drake model
    directives as YAML text); world, object, signed_distance, controller, planner (dicts/None).
    """

    name: str
    hand: str
    hand_model_instance: str
    directives_yaml: str
    world: dict = field(default_factory=dict)
    object: dict = field(default_factory=dict)
    signed_distance: dict = field(default_factory=dict)
    controller: dict | None = None
    planner: dict | None = None
    path: Path | None = None

    def to_dict(self) -> dict:
        """JSON-ready copy."""
        return {"name": self.name, "hand": self.hand, "hand_model_instance": self.hand_model_instance,
                "world": self.world, "object": self.object, "signed_distance": self.signed_distance,
                "controller": self.controller, "planner": self.planner,
                "path": str(self.path) if self.path else None}


def scenario_names() -> list[str]:
    """Scenario names available in systems/ (file stems)."""
    return sorted(p.stem for p in SYSTEMS_DIR.glob("*.yaml"))


def load_scenario(source: str | Path = "barrett") -> Scenario:
    """Parse a scenario: a systems/ name ("barrett") or a path to a YAML file."""
    if isinstance(source, Scenario):
        return source
    path = Path(source)
    if not path.suffix:
        path = SYSTEMS_DIR / f"{source}.yaml"
    if not path.is_file():
        raise InputError(f"unknown scenario {str(source)!r}; available: {', '.join(scenario_names())}")
    try:
        data = yaml.safe_load(path.read_text())
        sc = data["scenario"]
        directives = sc["directives"]
        hand = sc["hand"]
    except (yaml.YAMLError, KeyError, TypeError) as exc:
        raise InputError(f"scenario file {path} is malformed ({type(exc).__name__}: {exc})") from None
    return Scenario(
        name=str(sc.get("name", path.stem)), hand=str(hand),
        hand_model_instance=str(sc.get("hand_model_instance", "hand")),
        directives_yaml=yaml.safe_dump({"directives": directives}),
        world=sc.get("world") or {}, object=sc.get("object") or {},
        signed_distance=sc.get("signed_distance") or {},
        controller=sc.get("controller"), planner=sc.get("planner"), path=path)


def scenario_for(hand=None, scenario=None):
    """The scenario to load: ``scenario`` when given, else the hand's own (``Hand.scenario``),
    else "barrett"."""
    if scenario is not None:
        return scenario
    return get_hand(hand).scenario if hand is not None else "barrett"


# ----------------------------------------------------------------------------- poses
def as_pose(pose) -> RigidTransform:
    """A RigidTransform from a RigidTransform, a (4,4) matrix or [x, y, z, qw, qx, qy, qz]."""
    if isinstance(pose, RigidTransform):
        return pose
    a = np.asarray(pose, dtype=np.float64)
    if a.shape == (4, 4):
        if not np.all(np.isfinite(a)):
            raise ParameterError("pose matrix contains non-finite values")
        R = a[:3, :3]
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
            raise ParameterError("pose matrix rotation is not orthonormal")
        return RigidTransform(RotationMatrix(R), a[:3, 3])
    if a.shape != (7,):
        raise ParameterError(
            f"pose must be a RigidTransform, a (4,4) matrix or [x, y, z, qw, qx, qy, qz]; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ParameterError("pose contains non-finite values")
    n = np.linalg.norm(a[3:])
    if n < 1e-9:
        raise ParameterError("pose quaternion has zero norm")
    return RigidTransform(Quaternion(a[3:] / n), a[:3])


def pose_to_list(X: RigidTransform) -> list[float]:
    """[x, y, z, qw, qx, qy, qz] of a RigidTransform (qw >= 0)."""
    q = X.rotation().ToQuaternion().wxyz()
    if q[0] < 0:
        q = -q
    return [*map(float, X.translation()), *map(float, q)]


def _step_quaternion(quat, w) -> np.ndarray:
    """Unit quaternion (wxyz, w >= 0) of exp([w]x) R(quat): quat (4,) unit wxyz, w (3,) rotation
    vector in world (radians). Plain float math (Hamilton product, renormalised)."""
    wx, wy, wz = float(w[0]), float(w[1]), float(w[2])
    th = math.sqrt(wx * wx + wy * wy + wz * wz)
    c = math.cos(0.5 * th)
    s = math.sin(0.5 * th) / th if th > 1e-8 else 0.5 - th * th / 48.0  # sin(th/2)/th
    ax, ay, az = s * wx, s * wy, s * wz
    a, b, cc, d = float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3])
    r = np.array([c * a - ax * b - ay * cc - az * d,
                  c * b + ax * a + ay * d - az * cc,
                  c * cc - ax * d + ay * a + az * b,
                  c * d + ax * cc - ay * b + az * a])
    n = math.sqrt(float(r @ r))
    return r / (n if r[0] >= 0 else -n)


def _check_max_distance(max_distance) -> None:
    if not (math.isfinite(max_distance) and max_distance >= 0):
        raise ParameterError(f"max_distance must be a finite non-negative number, got {max_distance}")


# ----------------------------------------------------------------------------- results
@dataclass
class SignedDistanceResult:
    """Hand-object (and optionally hand-hand) signed distances within max_distance.

    K pairs, each between one hand link and the object (or another hand link):
        links: (K,) hand link names; others: (K,) "object" or the other hand link;
        distances: (K,) signed distance (m, negative = penetration);
        p_hand_W: (K,3) witness point on the hand link; p_other_W: (K,3) on the other geometry;
        normals_W: (K,3) unit normal pointing from the other geometry towards the hand link;
        jacobian: (K, 6+nu) d(distance)/dp in the reduced tangent coordinates.
    min_distance is +inf when no pair lies within max_distance.
    """

    max_distance: float
    links: list[str]
    others: list[str]
    distances: np.ndarray
    p_hand_W: np.ndarray
    p_other_W: np.ndarray
    normals_W: np.ndarray
    jacobian: np.ndarray

    @property
    def min_distance(self) -> float:
        """Smallest signed distance (m), +inf if none within max_distance."""
        return float(self.distances.min()) if len(self.distances) else float("inf")

    def per_link(self) -> dict[str, int]:
        """{hand link: index of its closest pair}."""
        best: dict[str, int] = {}
        for i, name in enumerate(self.links):
            if name not in best or self.distances[i] < self.distances[best[name]]:
                best[name] = i
        return best

    def to_dict(self) -> dict:
        """JSON-ready dict: min distance and the closest pair of each link."""
        return {"max_distance": self.max_distance, "min_distance": self.min_distance,
                "links": {n: {"distance": float(self.distances[i]), "other": self.others[i],
                              "p_hand_W": self.p_hand_W[i].tolist(), "p_other_W": self.p_other_W[i].tolist(),
                              "normal_W": self.normals_W[i].tolist()}
                          for n, i in self.per_link().items()}}


def _as_mesh(obj) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(obj, "vertices") and hasattr(obj, "faces"):
        return np.asarray(obj.vertices, dtype=np.float64), np.asarray(obj.faces, dtype=np.int64)
    if isinstance(obj, tuple) and len(obj) == 2:
        return np.asarray(obj[0], dtype=np.float64), np.asarray(obj[1], dtype=np.int64)
    raise GeometryError("object must be a trimesh.Trimesh or a (vertices, faces) pair; "
                        "for a point cloud build its boundary surface first (object_mesh_from_points)")


def object_mesh_from_points(points, max_edge: float):
    """Boundary surface (trimesh) of the filtered Delaunay complex of points (N,3), max_edge (m)."""
    from topo_drake.topology import filtered_delaunay

    return filtered_delaunay(np.asarray(points, dtype=np.float64), max_edge).boundary_surface()


def _obj_text(v: np.ndarray, f: np.ndarray) -> str:
    lines = ["v %.9g %.9g %.9g" % tuple(p) for p in v]
    lines += ["f %d %d %d" % tuple(t + 1) for t in f]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- the scene
class HandScene:
    """A floating hand and a welded object on MultibodyPlant (time_step 0) + SceneGraph.

    Args:
        object_mesh: trimesh.Trimesh or (vertices (N,3), faces (F,3)) in world coordinates
            (metres), or None for a hand alone.
        scenario: systems/ name or YAML path (default: the hand's scenario, else "barrett").
        hand: override the scenario's hand (registry name or Hand).
        vhacd: V-HACD parameter overrides for the object's convex decomposition.
        decomposition: a precomputed ConvexDecomposition (skips V-HACD).
        meshcat: start Meshcat and add a visualizer (never in tests).
        builder: add plant + SceneGraph to this DiagramBuilder instead of building a diagram;
            then pass plant contexts / query objects to the queries yourself.
        connect_plant_poses: with `builder`, connect the plant's geometry poses to SceneGraph
            (False leaves the SceneGraph source pose port free for MultibodyPositionToGeometryPose).
    """

    def __init__(self, object_mesh=None, scenario: str | Path | Scenario | None = None, *,
                 hand: str | Hand | None = None, vhacd: dict | None = None,
                 decomposition: ConvexDecomposition | None = None, meshcat: bool = False,
                 builder: DiagramBuilder | None = None, connect_plant_poses: bool = True):
        self.scenario = load_scenario(scenario_for(hand, scenario))
        self.hand: Hand = get_hand(hand if hand is not None else self.scenario.hand)
        own = builder is None
        builder = DiagramBuilder() if own else builder
        if own or connect_plant_poses:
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
        self.meshcat = None
        if meshcat:
            from pydrake.geometry import MeshcatVisualizer, StartMeshcat

            self.meshcat = StartMeshcat()
            MeshcatVisualizer.AddToBuilder(builder, scene_graph, self.meshcat)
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

    # ---------------------------------------------------------------- construction helpers
    def _add_hand(self) -> None:
        parser = Parser(self.plant, self.scene_graph)
        parser.SetStrictParsing()
        configure_package_map(parser.package_map())
        records: list[str] = []

        class _Capture(logging.Handler):
            def emit(self, record):  # noqa: D401
                records.append(record.getMessage())

        drake_log = logging.getLogger("drake")
        handler = _Capture(level=logging.WARNING)
        drake_log.addHandler(handler)
        try:
            directives = LoadModelDirectivesFromString(self.scenario.directives_yaml)
            ProcessModelDirectives(directives, self.plant, parser)
        except RuntimeError as exc:
            raise InputError(f"scenario {self.scenario.name!r}: Drake could not load the models "
                             f"({str(exc).splitlines()[0]})") from None
        finally:
            drake_log.removeHandler(handler)
        self.parse_log = records
        if not self.plant.HasModelInstanceNamed(self.scenario.hand_model_instance):
            raise InputError(f"scenario {self.scenario.name!r} has no model instance "
                             f"{self.scenario.hand_model_instance!r}")
        self.hand_instance = self.plant.GetModelInstanceByName(self.scenario.hand_model_instance)
        for name, parent, p_PF in self.hand.fixed_frames:  # control-curve vertices the model lacks
            frame = self.plant.GetFrameByName(parent, self.hand_instance)
            self.plant.AddFrame(FixedOffsetFrame(name, frame, RigidTransform(np.asarray(p_PF, dtype=float))))

    def _add_object(self, object_mesh, vhacd, decomposition) -> None:
        v, f = _as_mesh(object_mesh)
        params = dict(self.scenario.object.get("vhacd") or {})
        params.update(vhacd or {})
        if decomposition is None:
            decomposition = convex_decomposition((v, f), params)
        self.decomposition = decomposition
        world = self.plant.world_body()
        props = ProximityProperties()
        for i, piece in enumerate(decomposition.pieces):
            gid = self.plant.RegisterCollisionGeometry(
                world, RigidTransform(), Convex(np.ascontiguousarray(piece.T), f"object_piece_{i}"),
                f"object_piece_{i}", props)
            self.object_geometry_ids.append(gid)
        mem = InMemoryMesh()
        mem.mesh_file = MemoryFile(_obj_text(v, f), ".obj", "object.obj")
        self.plant.RegisterVisualGeometry(world, RigidTransform(), Mesh(mem), "object_visual",
                                          np.array([0.8, 0.6, 0.3, 1.0]))
        self.object_mesh = (v, f)

    def _index_hand(self) -> None:
        plant, hand = self.plant, self.hand
        self.palm = plant.GetBodyByName(hand.palm_body, self.hand_instance)
        if not self.palm.is_floating_base_body():
            raise InputError(f"hand palm {hand.palm_body!r} is not a floating body in the scenario")
        self.nq, self.nv = plant.num_positions(), plant.num_velocities()
        self._q_pose = self.palm.floating_positions_start()
        v0 = self.palm.floating_velocities_start_in_v()
        joints = [plant.GetJointByName(n, self.hand_instance) for n in hand.joint_names]
        self._q_joint = np.array([j.position_start() for j in joints])
        v_joint = np.array([j.velocity_start() for j in joints])
        # v = M @ [w, v, u_dot]: the reduced tangent -> plant velocities.
        M = np.zeros((self.nv, hand.n_tangent))
        M[v0:v0 + 6, :6] = np.eye(6)
        M[v_joint, 6:] = hand.coupling
        self.tangent_map = M
        self._v_pose = np.arange(v0, v0 + 6)
        self._coupling_pinv = np.linalg.pinv(hand.coupling)
        self.world_frame = plant.world_frame()
        # The hand bodies the queries need (collision links, control-curve bodies, the palm), each
        # with a local index b; poses come as one (nb,3,4) array [R_WB | p_WB].
        self._link_bodies: dict = {name: plant.GetBodyByName(name, self.hand_instance) for name in hand.links}
        bodies = list(self._link_bodies.values())
        curve_frames = [[plant.GetFrameByName(n, self.hand_instance) for n in c] for c in hand.control_curves]
        for fr in [self.palm.body_frame()] + [f for c in curve_frames for f in c]:
            if all(fr.body().index() != b.index() for b in bodies):
                bodies.append(fr.body())
        self._bodies = bodies
        self._body_frames = [b.body_frame() for b in bodies]
        self._body_plant_index = [int(b.index()) for b in bodies]
        self._body_poses_port = plant.get_body_poses_output_port()
        local = {int(b.index()): i for i, b in enumerate(bodies)}
        # Kinematic points: the stacked control-curve vertices, then the palm centre (row n).
        kin_b = [local[int(f.body().index())] for c in curve_frames for f in c] + [local[int(self.palm.index())]]
        kin_p = [f.GetFixedPoseInBodyFrame().translation() for c in curve_frames for f in c] + [hand.palm_centre_P]
        n = len(kin_b) - 1
        self._kin_b = np.array(kin_b)
        self._kin_h = np.column_stack([np.array(kin_p, dtype=np.float64), np.ones(n + 1)])  # homogeneous, body frame
        offsets = np.cumsum([0] + [len(c) for c in curve_frames])
        self._curve_bounds = list(zip(offsets[:-1].tolist(), offsets[1:].tolist()))
        self._n_curve_points = n
        # One Drake Jacobian call per body with all its curve vertices (_kin_order maps the
        # stacked, body by body, vertices back to curve order) and one for the palm centre, so
        # that every query computes each row in a batch of the same shape (bit-equal results).
        groups: dict[int, list[int]] = {}
        for k, b in enumerate(kin_b[:-1]):
            groups.setdefault(b, []).append(k)
        self._kin_groups = [(self._body_frames[b], np.ascontiguousarray(self._kin_h[ks, :3].T)) for b, ks in groups.items()]
        self._kin_order = np.argsort(np.concatenate([ks for ks in groups.values()]))
        self._palm_group = [(self._body_frames[kin_b[n]], self._kin_h[n:, :3].T.copy())]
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
        self._only_hand_and_object = None  # decided at the first query (see _pick_pairs)

    def _filter_adjacent(self) -> None:
        """Hand-hand pairs never enter SceneGraph's pairwise queries (the hot path needs
        hand-object distances only, and the narrow phase of nearby finger pairs is not free);
        ``signed_distance(include_self=True)`` asks for the non-adjacent hand pairs one by one."""
        hand_ids = list(self.geometry_link)
        self.scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(GeometrySet(hand_ids)))
        gl = self.geometry_link
        adjacent = {frozenset(p) for p in self.hand.adjacent_links}
        self._self_pairs = [(a, b) for i, a in enumerate(hand_ids) for b in hand_ids[i + 1:]
                            if gl[a] != gl[b] and frozenset((gl[a], gl[b])) not in adjacent]

    # ---------------------------------------------------------------- coordinates
    def _u_joints(self, u) -> np.ndarray:
        """Plant joint positions (nj,) from u (nu,): u clamped to its limits, coupled, clamped."""
        hand = self.hand
        uc = np.minimum(np.maximum(hand.check_u(u), hand.u_lower), hand.u_upper)
        return np.minimum(np.maximum(hand.coupling @ uc, hand.joint_lower), hand.joint_upper)

    def q_from(self, pose, u) -> np.ndarray:
        """Plant positions q (nq,) from the palm pose and u (nu,) (clamped to the limits)."""
        q = np.zeros(self.nq)
        i = self._q_pose
        if isinstance(pose, RigidTransform):
            q[i:i + 4] = pose.rotation().ToQuaternion().wxyz()
            q[i + 4:i + 7] = pose.translation()
        else:
            a = np.asarray(pose, dtype=np.float64)
            n2 = float(a[3:] @ a[3:]) if a.shape == (7,) else 0.0
            if math.isfinite(float(a.sum()) + n2) and n2 > 1e-18:
                q[i:i + 4] = a[3:] / math.sqrt(n2)
                q[i + 4:i + 7] = a[:3]
            else:
                X = as_pose(a)  # validates (raises ParameterError) or converts a (4,4) matrix
                q[i:i + 4] = X.rotation().ToQuaternion().wxyz()
                q[i + 4:i + 7] = X.translation()
        q[self._q_joint] = self._u_joints(u)
        return q

    def _split_q(self, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(unit palm quaternion wxyz (4,), palm position (3,), u (nu,)) of plant positions q (nq,)."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self.nq,):
            raise ParameterError(f"q must have shape ({self.nq},), got {q.shape}")
        i = self._q_pose
        quat = q[i:i + 4]
        n2 = float(quat @ quat)
        if not (math.isfinite(n2) and n2 > 1e-18):
            raise ParameterError("q holds a zero or non-finite palm quaternion")
        return quat / math.sqrt(n2), q[i + 4:i + 7], self._coupling_pinv @ q[self._q_joint]

    def pose_u_from(self, q) -> tuple[RigidTransform, np.ndarray]:
        """(palm pose X_WP, u (nu,)) from plant positions q (nq,)."""
        quat, x, u = self._split_q(q)
        return RigidTransform(Quaternion(quat), x), u

    def set_configuration(self, pose, u, plant_context=None) -> np.ndarray:
        """Set p = (pose, u) in the plant context (default: the scene's); returns q (nq,)."""
        q = self.q_from(pose, u)
        self.plant.SetPositions(self._ctx(plant_context), q)
        return q

    def set_positions(self, q, plant_context=None) -> None:
        """Set plant positions q (nq,) directly."""
        self.plant.SetPositions(self._ctx(plant_context), np.asarray(q, dtype=np.float64))

    def _check_step(self, dp) -> np.ndarray:
        dp = np.asarray(dp, dtype=np.float64)
        if dp.shape != (self.hand.n_tangent,) or not math.isfinite(float(dp.sum())):
            raise ParameterError(f"tangent step must be a finite ({self.hand.n_tangent},) array, got {dp.shape}")
        return dp

    def integrate(self, pose, u, dp, dt: float = 1.0) -> tuple[RigidTransform, np.ndarray]:
        """Step p along the tangent dp (6+nu) for dt: R <- exp(w dt) R, x <- x + v dt, u clamped.

        The rotation is composed as unit quaternions (wxyz, w >= 0), see ``_step_quaternion``.
        """
        X = as_pose(pose)
        dp = self._check_step(dp)
        quat = _step_quaternion(X.rotation().ToQuaternion().wxyz(), dp[:3] * dt)
        X_new = RigidTransform(Quaternion(quat), X.translation() + dp[3:6] * dt)
        return X_new, self.hand.clamp_u(self.hand.check_u(u) + dp[6:] * dt)

    def integrate_q(self, q, dp, dt: float = 1.0) -> np.ndarray:
        """Plant positions (nq,) after stepping q (nq,) along the tangent dp (6+nu) for dt.

        The same step as ``q_from(*integrate(*pose_u_from(q), dp, dt))`` (equal to round-off,
        ~1e-16) without building RigidTransforms: the controllers' per-iteration update.
        """
        quat, x, u = self._split_q(q)
        dp = self._check_step(dp)
        out = np.zeros(self.nq)
        i = self._q_pose
        out[i:i + 4] = _step_quaternion(quat, dp[:3] * dt)
        out[i + 4:i + 7] = x + dp[3:6] * dt
        out[self._q_joint] = self._u_joints(u + dp[6:] * dt)
        return out

    # ---------------------------------------------------------------- kinematics
    def _ctx(self, plant_context):
        return plant_context if plant_context is not None else self.plant_context

    def _poses(self, ctx) -> np.ndarray:
        """[R_WB | p_WB] (nb,3,4) of the scene's hand bodies (one evaluation of the body poses)."""
        X_WB = self._body_poses_port.Eval(ctx)
        return np.array([X_WB[i].GetAsMatrix34() for i in self._body_plant_index])

    def _reduce(self, Jv: np.ndarray) -> np.ndarray:
        """Plant-velocity rows (k, nv) -> reduced tangent rows (k, 6+nu) (the tangent map)."""
        return Jv @ self.tangent_map

    def _group_jacobians(self, ctx, groups) -> np.ndarray:
        """Stacked (3k, nv) translational Jacobians in world of points (frame, p_B (3,k_i))."""
        calc, W = self.plant.CalcJacobianTranslationalVelocity, self.world_frame
        return np.concatenate([calc(ctx, _kV, frame, p_B, W, W) for frame, p_B in groups])

    def _kinematic_points(self, M: np.ndarray) -> np.ndarray:
        """World positions (n+1,3): the stacked control-curve vertices, then the palm centre."""
        return np.einsum("kij,kj->ki", M[self._kin_b], self._kin_h)

    def _kinematic_jacobians(self, ctx) -> np.ndarray:
        """(n,3,6+nu) Jacobians of the stacked control-curve vertices (one Drake call per body)."""
        J = self._reduce(self._group_jacobians(ctx, self._kin_groups))
        return J.reshape(-1, 3, self.hand.n_tangent)[self._kin_order]

    def _split_curves(self, A: np.ndarray) -> list[np.ndarray]:
        return [A[s:e] for s, e in self._curve_bounds]

    def _all_curve_points(self, ctx) -> np.ndarray:
        return self._kinematic_points(self._poses(ctx))[:-1]

    def control_curves(self, plant_context=None) -> list[np.ndarray]:
        """World vertices of each control curve alpha_j: list of (n_j, 3) arrays (metres)."""
        return self._split_curves(self._all_curve_points(self._ctx(plant_context)))

    def control_curve_jacobians(self, plant_context=None) -> list[np.ndarray]:
        """d(vertex)/dp for each curve: list of (n_j, 3, 6+nu) arrays in the reduced tangent."""
        return self._split_curves(self._kinematic_jacobians(self._ctx(plant_context)))

    def _palm_centre_jacobian(self, ctx) -> np.ndarray:
        return self._reduce(self._group_jacobians(ctx, self._palm_group))

    def point_jacobian(self, frame_name: str, p_F=(0.0, 0.0, 0.0), plant_context=None) -> tuple[np.ndarray, np.ndarray]:
        """(world position (3,), Jacobian (3, 6+nu)) of a point p_F fixed in a hand frame."""
        ctx = self._ctx(plant_context)
        frame = self.plant.GetFrameByName(frame_name, self.hand_instance)
        p = np.asarray(p_F, dtype=np.float64).reshape(3, 1)
        p_W = self.plant.CalcPointsPositions(ctx, frame, p, self.world_frame)[:, 0]
        Jv = self.plant.CalcJacobianTranslationalVelocity(ctx, _kV, frame, p, self.world_frame, self.world_frame)
        return p_W, self._reduce(Jv)

    def palm_pose(self, plant_context=None) -> RigidTransform:
        """Palm pose X_WP."""
        return self.plant.EvalBodyPoseInWorld(self._ctx(plant_context), self.palm)

    def palm_centre(self, plant_context=None) -> np.ndarray:
        """Palm centre in world (3,)."""
        return self.palm_pose(plant_context) @ self.hand.palm_centre_P

    def palm_centre_jacobian(self, plant_context=None) -> tuple[np.ndarray, np.ndarray]:
        """(palm centre (3,), its Jacobian (3, 6+nu))."""
        ctx = self._ctx(plant_context)
        M = self.plant.EvalBodyPoseInWorld(ctx, self.palm).GetAsMatrix34()[None]
        x = np.einsum("kij,kj->ki", M, self._kin_h[-1:])[0]  # as in _kinematic_points
        return x, self._palm_centre_jacobian(ctx)

    def approach_axis(self, plant_context=None) -> np.ndarray:
        """Approach axis (unit palm normal towards the fingers) in world (3,)."""
        return self.palm_pose(plant_context).rotation().matrix() @ self.hand.approach_axis_P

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
        _check_max_distance(max_distance)
        qo = query_object if query_object is not None else self.query_object()
        ctx = self._ctx(plant_context)
        M = self._poses(ctx)
        P = self._kinematic_points(M)
        J = self._kinematic_jacobians(ctx)
        recs = self._pick_pairs(qo.ComputeSignedDistancePairwiseClosestPoints(max_distance), False, False)
        sd = self._distance_result(ctx, recs, float(max_distance))
        return self._split_curves(P[:-1]), self._split_curves(J), P[-1], self._palm_centre_jacobian(ctx), sd

    # ---------------------------------------------------------------- geometry queries
    def query_object(self):
        """The scene's QueryObject (re-evaluated for the current context)."""
        if self.sg_context is None:
            raise ParameterError("this scene was added to an external builder: pass query_object explicitly")
        return self.scene_graph.get_query_output_port().Eval(self.sg_context)

    def signed_distance(self, max_distance: float = 0.01, query_object=None, plant_context=None,
                        include_self: bool = False, all_pairs: bool = False) -> SignedDistanceResult:
        """Signed distances hand-object (and hand-hand if include_self) within max_distance (m).

        By default one pair per hand link (its closest geometry), so K <= number of links;
        all_pairs=True keeps every pair within max_distance. Hand-hand pairs (include_self) are
        those of non-adjacent links, queried pair by pair. Jacobian row of pair k:
        d phi_k/dp = n_k . (J_hand(c_k) - J_other(c'_k)), with the witness point c_k on the hand
        link and the unit normal n_k from the other geometry towards the hand.
        The plant context must hold the configuration the query object was evaluated at.
        """
        _check_max_distance(max_distance)
        qo = query_object if query_object is not None else self.query_object()
        ctx = self._ctx(plant_context)
        pairs = qo.ComputeSignedDistancePairwiseClosestPoints(max_distance)
        if include_self:  # filtered out of the pairwise query: ask pair by pair
            pair = qo.ComputeSignedDistancePairClosestPoints
            pairs = list(pairs) + [p for p in (pair(a, b) for a, b in self._self_pairs) if p.distance <= max_distance]
        recs = self._pick_pairs(pairs, include_self, all_pairs)
        return self._distance_result(ctx, recs, float(max_distance))

    def _pick_pairs(self, pairs, include_self: bool, all_pairs: bool) -> list:
        """One pass over Drake's pairs: [(pair, hand geometry code, other code (-1 object),
        hand is A, distance)]. Default: the closest pair of each hand link, in the order the
        links first appear.

        Geometries are looked up by their integer id value. When SceneGraph's model holds no
        proximity geometry besides the hand's and the object's (checked once, at the first
        query), a pair whose A is a hand geometry needs no look-up of B: hand-hand pairs are
        filtered out of the pairwise query, so B is an object piece.
        """
        code, name = self._geometry_code.get, self._geom_name
        if self._only_hand_and_object is None:
            n = self.scene_graph.model_inspector().NumGeometriesWithRole(Role.kProximity)
            self._only_hand_and_object = n == len(self._geometry_code)
        fast = not include_self and self._only_hand_and_object
        best: dict = {}
        keep = []
        for pr in pairs:
            a = code(pr.id_A.get_value())
            if fast and a is not None and a >= 0:
                h, o, h_is_a = a, -1, True
            else:
                b = code(pr.id_B.get_value())
                if a is None or b is None:
                    continue  # a geometry that is neither the hand nor the object
                if a >= 0:
                    if b >= 0 and not include_self:
                        continue
                    h, o, h_is_a = a, b, True
                elif b >= 0:
                    h, o, h_is_a = b, a, False
                else:
                    continue
            d = pr.distance
            rec = (pr, h, o, h_is_a, d)
            if all_pairs:
                keep.append(rec)
                continue
            link = name[h]
            cur = best.get(link)
            if cur is None or d < cur[4]:
                best[link] = rec
        return keep if all_pairs else list(best.values())

    def _distance_result(self, ctx, recs: list, max_distance: float) -> SignedDistanceResult:
        """Witness points, normals and Jacobian rows of the picked pairs.

        Per pair: the hand witness point in its body frame (X_BG c), in world (X_WB c_B), and
        one Drake Jacobian call at it; the rows n . J (plant velocities, (K,nv)) are reduced to
        the tangent in one go. (K is small -- at most one pair per link by default -- so a few
        cached-pose products per pair cost less than batching them.)
        """
        K = len(recs)
        dists = np.empty(K)
        hand_W, other_W, normals = np.empty((K, 3)), np.empty((K, 3)), np.empty((K, 3))
        rows = np.empty((K, self.nv))
        calc, ev, W = self.plant.CalcJacobianTranslationalVelocity, self.plant.EvalBodyPoseInWorld, self.world_frame
        bodies, frames, XBG, gb, name = self._bodies, self._body_frames, self._geom_X, self._geom_b, self._geom_name
        for k, (pr, h, o, h_is_a, d) in enumerate(recs):
            if h_is_a:
                p_h, p_o, n = pr.p_ACa, pr.p_BCb, pr.nhat_BA_W
            else:
                p_h, p_o, n = pr.p_BCb, pr.p_ACa, -pr.nhat_BA_W
            dists[k] = d
            normals[k] = n
            b = gb[h]
            R, t = XBG[h]
            p_B = R @ p_h + t
            M = ev(ctx, bodies[b]).GetAsMatrix34()
            hand_W[k] = M[:, :3] @ p_B + M[:, 3]
            rows[k] = n @ calc(ctx, _kV, frames[b], p_B, W, W)
            if o < 0:
                other_W[k] = p_o  # object pieces sit at the identity in world
            else:
                b = gb[o]
                R, t = XBG[o]
                p_B = R @ p_o + t
                M = ev(ctx, bodies[b]).GetAsMatrix34()
                other_W[k] = M[:, :3] @ p_B + M[:, 3]
                rows[k] -= n @ calc(ctx, _kV, frames[b], p_B, W, W)
        return SignedDistanceResult(max_distance, [name[r[1]] for r in recs],
                                    [name[r[2]] if r[2] >= 0 else "object" for r in recs],
                                    dists, hand_W, other_W, normals, self._reduce(rows))

    def object_distance_to_points(self, points, query_object=None) -> np.ndarray:
        """Signed distance (N,) from world points (N,3) to the object's collision geometry (min over pieces)."""
        if not self.object_geometry_ids:
            raise GeometryError("the scene has no object")
        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        qo = query_object if query_object is not None else self.query_object()
        obj = self._object_ids
        out = np.full(len(P), np.inf)
        for i, p in enumerate(P):
            for r in qo.ComputeSignedDistanceToPoint(p):
                if r.id_G in obj and r.distance < out[i]:
                    out[i] = r.distance
        return out

    def hand_meshes(self, plant_context=None) -> dict[str, "object"]:
        """World-frame trimesh of every hand link's collision primitives {link: trimesh.Trimesh}."""
        import trimesh
        from pydrake.geometry import Box, Capsule, Cylinder, Sphere

        ctx = self._ctx(plant_context)
        inspector = self.scene_graph.model_inspector()
        parts: dict[str, list] = {}
        for gid, name in self.geometry_link.items():
            shape = inspector.GetShape(gid)
            if isinstance(shape, Box):
                m = trimesh.creation.box(extents=[shape.width(), shape.depth(), shape.height()])
            elif isinstance(shape, Cylinder):
                m = trimesh.creation.cylinder(radius=shape.radius(), height=shape.length(), sections=96)
            elif isinstance(shape, Capsule):
                m = trimesh.creation.capsule(height=shape.length(), radius=shape.radius())
            elif isinstance(shape, Sphere):
                m = trimesh.creation.icosphere(subdivisions=4, radius=shape.radius())
            else:
                raise GeometryError(f"hand geometry of type {type(shape).__name__} has no trimesh export")
            X = self.plant.EvalBodyPoseInWorld(ctx, self._link_bodies[name]) @ self._geometry_X_BG[gid]
            m.apply_transform(X.GetAsMatrix4())
            parts.setdefault(name, []).append(m)
        return {n: trimesh.util.concatenate(ms) for n, ms in parts.items()}

    def publish(self) -> None:
        """Redraw in Meshcat (no-op when headless)."""
        if self.diagram is not None and self.meshcat is not None:
            self.diagram.ForcedPublish(self.context)
