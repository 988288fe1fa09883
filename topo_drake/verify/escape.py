"""Escape search: can the object move 0.5 m away from the fixed hand without penetrating it?

Caging means the object cannot move arbitrarily far without penetrating the hand. The hand
is frozen at the hypothesis's final configuration (palm pose and closed joints after
auto-grasp); the object moves freely in SE(3); an OMPL planner (RRTConnect by default, BIT*
as an option) searches object poses, each checked by Drake (``QueryObject.HasCollisions``)
between the object's convex pieces and the hand's collision primitives. The search succeeds
(``found``: the object escaped) when the centroid reaches 0.5 m from where it started; it
gives up after the time budget (``no escape found``). The budget counts this process's CPU
time (``time.process_time``), so other jobs on a busy machine do not shorten the search.
A check first compares spheres: when the object's sphere about its centroid misses the
circumsphere of every hand primitive, the pose is free without asking Drake (most of the
poses a search samples are far from the hand).

Motion-validity resolution: OMPL's SE(3) distance here is |dx| + 2 r_obj d_SO3 (d_SO3 is the
half rotation angle, r_obj the object's radius about its centroid), which bounds how far any
point of the object moves along an interpolated motion. Motions are checked at poses
``RESOLUTION`` = 1.5 mm apart in that distance, so between two checks no point of the object
moves more than 1.5 mm: neither a 3 mm part of the hand nor one of the object can pass
through the other unseen.

Goal: the hand's sphere is the sphere about the hub (the mean of the primitives' origins)
that contains every primitive's circumsphere; the goal states are poses (seeded directions,
the start orientation) whose centroid lies 1 mm beyond that radius plus the object's radius,
so the object's sphere is clear of the hand's. From any such pose the straight line out from
the hub keeps it clear, so the search samples only a box around the hand's sphere, and a path
found is completed by that line to a centroid 0.5 m (``GOAL_DISTANCE``) from the start: the
escape the protocol asks for.

Start: where the final grasp penetrates the pieces (the controller allows 1 mm; a grasp
planned from a view may reach up to ``MAX_SHRINK`` into the true object), the object first
moves out of the hand by the smallest translation that frees it (``separating_shift``: the
contacts' normals and depths, linearised and re-checked, plus 0.1 mm), at most MAX_SHRINK; the
result says how far (``start_shift``). Where no such translation frees it (it is pressed from
opposite sides), every piece is eroded by the depth plus 0.1 mm instead (its faces moved
inwards; a piece thinner than that vanishes) and the result says by how much (``shrunk_by``).
The shift keeps the object's shape: erosion thins a bar pinched between two fingers by twice
the depth, which opens a gap between the bar and the far finger that the grasp does not leave.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from topo_drake.errors import ParameterError

RESOLUTION = 0.0015  # m, largest motion of any object point between two collision checks
GOAL_DISTANCE = 0.5  # m
DEFAULT_BUDGET = 10.0  # s
PLANNERS = ("rrtconnect", "bitstar")
MAX_SHRINK = 0.002  # m, deeper start penetrations are reported, not eroded away
_SHRINK_MARGIN = 1e-4  # m
_GOAL_STATES = 16


@dataclass
class EscapeResult:
    """found: the object escaped; seconds: planning time (s); path_length: centroid path
    length (m) of the escape path (nan if none); path: object poses [x, y, z, qw, qx, qy, qz]
    (centroid, object frame) along it; shrunk_by: erosion of the pieces (m, 0 if none);
    start_shift: how far the object was moved out of the hand before the search (m, 0 if not);
    start_penetration: the deepest hand-piece penetration at the start (m); status: "escaped",
    "no escape found" or "start in collision"; planner; checks: collision checks made;
    cpu_seconds: the process's CPU time of the search (s), which other jobs on the machine
    do not inflate as they do ``seconds``."""

    found: bool
    seconds: float
    path_length: float
    path: list = field(default_factory=list)
    shrunk_by: float = 0.0
    start_penetration: float = 0.0
    start_shift: float = 0.0
    status: str = ""
    planner: str = "rrtconnect"
    checks: int = 0
    cpu_seconds: float = 0.0

    def to_dict(self, with_path: bool = False) -> dict:
        out = {
            "found": self.found,
            "seconds": self.seconds,
            "path_length": self.path_length,
            "status": self.status,
            "shrunk_by": self.shrunk_by,
            "start_penetration": self.start_penetration,
            "start_shift": self.start_shift,
            "planner": self.planner,
            "checks": self.checks,
            "cpu_seconds": self.cpu_seconds,
        }
        if with_path:
            out["path"] = self.path
        return out


def erode_piece(vertices, depth: float):
    """The convex hull of ``vertices`` (n,3) with every face moved inwards by ``depth`` (m):
    (m,3) vertices of the eroded polytope, or None when nothing is left (the piece is thinner
    than 2 depth). Exact erosion of a polytope by a ball of radius depth."""
    from scipy.optimize import linprog
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    v = np.asarray(vertices, dtype=np.float64)
    hull = ConvexHull(v)
    eq = hull.equations.copy()  # n . x + d <= 0 inside, |n| = 1
    eq[:, 3] += depth
    # Chebyshev centre: max t s.t. n . x + d + t <= 0
    res = linprog(
        c=[0, 0, 0, -1],
        A_ub=np.column_stack([eq[:, :3], np.ones(len(eq))]),
        b_ub=-eq[:, 3],
        bounds=[(None, None)] * 3 + [(0, None)],
        method="highs",
    )
    if res.status != 0 or res.x[3] < 1e-6:
        return None
    pts = HalfspaceIntersection(eq, res.x[:3]).intersections
    return pts if len(pts) >= 4 else None


class EscapeChecker:
    """Drake collision checks of the object's pieces (moving) against the hand (frozen).

    Args:
        hand_shapes: [(shape, X_WG RigidTransform)] of the hand's collision primitives, in
            the object's frame W.
        pieces: convex pieces, list of (n_i,3) vertex arrays in W (m).
        centroid: (3,) the object's centroid in W (m): the moving frame's origin.
    """

    def __init__(self, hand_shapes, pieces, centroid):
        from pydrake.common.eigen_geometry import Quaternion
        from pydrake.common.value import AbstractValue
        from pydrake.geometry import (
            Convex,
            FramePoseVector,
            GeometryFrame,
            GeometryInstance,
            ProximityProperties,
            SceneGraph,
        )
        from pydrake.math import RigidTransform, RotationMatrix

        # Relative motion: the pieces are anchored in the object's centroid frame L and the
        # hand (one moving frame, few primitives) takes the pose X_LH = T^-1 for the object
        # pose T, which keeps the broad phase of the many pieces static.
        self.centroid = np.asarray(centroid, dtype=np.float64)
        sg = SceneGraph()
        src = sg.RegisterSource("escape")
        props = ProximityProperties()
        self.pieces = [np.asarray(p, dtype=np.float64) for p in pieces]
        for i, p in enumerate(self.pieces):
            local = np.ascontiguousarray((p - self.centroid).T)
            gid = sg.RegisterAnchoredGeometry(
                src, GeometryInstance(RigidTransform(), Convex(local, f"piece_{i}"), f"piece_{i}")
            )
            sg.AssignRole(src, gid, props)
        self.frame = sg.RegisterFrame(src, GeometryFrame("hand"))
        self._hand_ids = set()
        for k, (shape, X) in enumerate(hand_shapes):
            gid = sg.RegisterGeometry(src, self.frame, GeometryInstance(X, shape, f"hand_{k}"))
            sg.AssignRole(src, gid, props)
            self._hand_ids.add(gid)
        self.radius = float(max(np.linalg.norm(p - self.centroid, axis=1).max() for p in self.pieces))
        # broad phase: the object's sphere (radius about the centroid) against each primitive's
        # circumsphere and against one sphere around them all; apart means no collision
        self._centres = np.array([X.translation() for _, X in hand_shapes], dtype=np.float64).reshape(-1, 3)
        reach = np.array([circumradius(shape) for shape, _ in hand_shapes], dtype=np.float64) + self.radius
        self._reach2 = reach**2
        self._hub = self._centres.mean(axis=0) if len(hand_shapes) else np.zeros(3)
        hub_reach = (
            float((np.linalg.norm(self._centres - self._hub, axis=1) + reach).max()) if len(reach) else 0.0
        )
        self._hub_reach2 = hub_reach**2
        self._spheres = [(tuple(map(float, c)), float(r2)) for c, r2 in zip(self._centres, self._reach2)]
        self.scene_graph = sg
        self.context = sg.CreateDefaultContext()
        poses = FramePoseVector()
        poses.set_value(self.frame, RigidTransform(-self.centroid))
        self._fixed = sg.get_source_pose_port(src).FixValue(self.context, AbstractValue.Make(poses))
        self._query = sg.get_query_output_port()
        self._Quaternion, self._RotationMatrix, self._RigidTransform = (
            Quaternion,
            RotationMatrix,
            RigidTransform,
        )
        self.checks = 0

    def _set(self, x, quat) -> object:
        return self._set_pose(float(x[0]), float(x[1]), float(x[2]), *map(float, quat))

    def _set_pose(self, x: float, y: float, z: float, w: float, qx: float, qy: float, qz: float):
        """The query object with the object's centroid at (x, y, z), orientation (w, qx, qy, qz):
        the hand frame at the inverse pose (rotation conjugated, -R^T p)."""
        R_inv = self._RotationMatrix(self._Quaternion(w, -qx, -qy, -qz))
        X = self._RigidTransform(R_inv, -R_inv.multiply(np.array((x, y, z))))
        self._fixed.GetMutableData().get_mutable_value().set_value(self.frame, X)
        return self._query.Eval(self.context)

    def valid_state(self, state) -> bool:
        """``valid`` of an OMPL SE(3) state (read without intermediate arrays)."""
        self.checks += 1
        x, y, z = state.getX(), state.getY(), state.getZ()
        if self.apart(x, y, z):
            return True
        r = state.rotation()
        return not self._set_pose(x, y, z, r.w, r.x, r.y, r.z).HasCollisions()

    def apart(self, x: float, y: float, z: float) -> bool:
        """Whether the object's sphere about a centroid at (x, y, z) misses every hand
        primitive's circumsphere (then no piece can touch the hand, whatever the orientation)."""
        hx, hy, hz = self._hub
        if (x - hx) ** 2 + (y - hy) ** 2 + (z - hz) ** 2 > self._hub_reach2:
            return True
        for (cx, cy, cz), r2 in self._spheres:
            if (x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2 <= r2:
                return False
        return True

    def valid(self, x, quat) -> bool:
        """No hand-piece collision with the object's centroid at x (3,), orientation quat (wxyz)."""
        self.checks += 1
        if self.apart(float(x[0]), float(x[1]), float(x[2])):
            return True
        return not self._set(x, quat).HasCollisions()

    def penetration(self, x=None, quat=(1.0, 0.0, 0.0, 0.0)) -> float:
        """Deepest hand-piece penetration (m, >= 0) at the pose (default: the start)."""
        qo = self._set(self.centroid if x is None else x, quat)
        pairs = qo.ComputePointPairPenetration()
        return float(max((p.depth for p in pairs), default=0.0))

    def separating_shift(self, max_shift: float, margin: float = 1e-4, rounds: int = 6):
        """The smallest translation t (3,) (m) of the object, from the start in its start
        orientation, after which it touches the hand nowhere: None when none of length at
        most ``max_shift`` frees it (the object is pressed from opposite sides).

        Each round takes the penetrating pairs at the current shift, each asking the object to
        move along its contact normal (away from the hand) by its depth plus ``margin``, and
        adds the least-norm step that meets them all (a small QP); the pairs are re-computed
        after the step, so curved contacts converge in a few rounds."""
        from scipy.optimize import minimize

        q0 = (1.0, 0.0, 0.0, 0.0)
        t = np.zeros(3)
        for _ in range(rounds):
            pairs = self._set(self.centroid + t, q0).ComputePointPairPenetration()
            if not pairs:
                return t
            # nhat_BA_W points from B into A: A moves along it to separate
            A = np.array([-p.nhat_BA_W if p.id_A in self._hand_ids else p.nhat_BA_W for p in pairs])
            b = np.array([p.depth + margin for p in pairs])
            res = minimize(
                lambda d: 0.5 * d @ d,
                A.T @ np.linalg.lstsq(A @ A.T, b, rcond=None)[0],
                jac=lambda d: d,
                constraints=[{"type": "ineq", "fun": lambda d, A=A, b=b: A @ d - b, "jac": lambda d, A=A: A}],
                method="SLSQP",
            )
            if not res.success or np.any(A @ res.x < b - 1e-7):
                return None
            t = t + res.x
            if np.linalg.norm(t) > max_shift:
                return None
        return t if not self._set(self.centroid + t, q0).HasCollisions() else None


def hand_shapes_at(scene, pose, u) -> list:
    """[(shape, X_WG)] of the hand's collision primitives with the palm at ``pose`` and the
    coordinates u (nu,) (a ``topo_drake.scene.HandScene``, object frame = its world)."""
    scene.set_configuration(pose, u)
    qo = scene.query_object()
    inspector = qo.inspector()
    return [(inspector.GetShape(gid).Clone(), qo.GetPoseInWorld(gid)) for gid in scene.geometry_link]


def bounding_radius(shapes, centre) -> float:
    """Largest distance (m) from ``centre`` (3,) of any point of the primitives ``shapes``
    [(shape, X_WG)] (each bounded by its circumsphere about its origin)."""
    best = 0.0
    for shape, X in shapes:
        best = max(best, float(np.linalg.norm(X.translation() - np.asarray(centre))) + circumradius(shape))
    return best


def circumradius(shape) -> float:
    """Radius (m) of a sphere about the primitive's origin that contains it."""
    from pydrake.geometry import Box, Capsule, Cylinder, Sphere

    if isinstance(shape, Box):
        return 0.5 * math.sqrt(shape.width() ** 2 + shape.depth() ** 2 + shape.height() ** 2)
    if isinstance(shape, Cylinder):
        return math.hypot(shape.radius(), 0.5 * shape.length())
    if isinstance(shape, Capsule):
        return shape.radius() + 0.5 * shape.length()
    if isinstance(shape, Sphere):
        return shape.radius()
    raise ParameterError(f"hand primitive {type(shape).__name__} has no bounding radius")


def prepare_checker(hand_shapes, pieces, centroid) -> tuple[EscapeChecker, float, float, np.ndarray]:
    """(checker, start penetration (m), erosion (m), start shift (3,) m) when the start
    penetrates the hand by at most MAX_SHRINK: the object moved out of the hand
    (``EscapeChecker.separating_shift``), else its pieces eroded (see the module doc)."""
    checker = EscapeChecker(hand_shapes, pieces, centroid)
    depth = checker.penetration()
    none = np.zeros(3)
    if depth <= 0.0 or depth > MAX_SHRINK:
        return checker, depth, 0.0, none
    shift = checker.separating_shift(MAX_SHRINK, _SHRINK_MARGIN)
    if shift is not None:
        return checker, depth, 0.0, shift
    shrink = depth + _SHRINK_MARGIN
    eroded = [e for e in (erode_piece(p, shrink) for p in pieces) if e is not None]
    if not eroded:
        return checker, depth, 0.0, none
    return EscapeChecker(hand_shapes, eroded, centroid), depth, shrink, none


def check_escape_parameters(planner: str, budget: float) -> None:
    """ParameterError for an unknown planner or a non-positive budget."""
    if planner not in PLANNERS:
        raise ParameterError(f"unknown escape planner {planner!r}; choose one of: {', '.join(PLANNERS)}")
    if not (np.isfinite(budget) and budget > 0):
        raise ParameterError(f"escape budget must be a positive number of seconds, got {budget}")


def search_escape(
    hand_shapes,
    pieces,
    centroid,
    budget: float = DEFAULT_BUDGET,
    seed: int = 0,
    planner: str = "rrtconnect",
    resolution: float = RESOLUTION,
) -> EscapeResult:
    """OMPL escape search of the object from the frozen hand.

    Args:
        hand_shapes: [(shape, X_WG)] of the hand (``hand_shapes_at``), object frame W.
        pieces: the object's convex pieces, list of (n_i,3) vertex arrays in W (m).
        centroid: (3,) the object's centroid in W (m).
        budget: planning limit in CPU seconds of this process. seed: OMPL's seed.
        planner: "rrtconnect" or "bitstar".
        resolution: largest motion of any object point between two checks (m).
    """
    import ompl.base as ob
    import ompl.geometric as og

    from topo_drake.planning.ompl_solver import set_state, start_query, state_arrays

    check_escape_parameters(planner, budget)
    t0, cpu0 = time.perf_counter(), time.process_time()
    checker, depth, shrink, shift = prepare_checker(
        hand_shapes, pieces, np.asarray(centroid, dtype=np.float64)
    )
    c = checker.centroid + shift  # the start: the centroid, moved out of the hand if it was in it
    q0 = np.array([1.0, 0.0, 0.0, 0.0])

    def result(found, status, path=()):
        length = (
            float(sum(np.linalg.norm(b[0] - a[0]) for a, b in itertools.pairwise(path)))
            if found
            else float("nan")
        )
        return EscapeResult(
            found,
            time.perf_counter() - t0,
            length,
            [[*map(float, x), *map(float, q)] for x, q in path],
            shrunk_by=shrink,
            start_penetration=depth,
            start_shift=float(np.linalg.norm(shift)),
            status=status,
            planner=planner,
            checks=checker.checks,
            cpu_seconds=time.process_time() - cpu0,
        )

    if not checker.valid(c, q0):
        return result(False, "start in collision")
    hub = checker._hub.copy()
    r_goal = math.sqrt(checker._hub_reach2) + 0.001  # from the hub: the object's sphere clear of the hand's
    start_query(seed)  # before any OMPL object that owns a generator
    space = ob.SE3StateSpace()
    bounds = ob.RealVectorBounds(3)
    for k in range(3):
        bounds.setLow(k, float(min(hub[k] - r_goal, c[k]) - 0.05))
        bounds.setHigh(k, float(max(hub[k] + r_goal, c[k]) + 0.05))
    space.setBounds(bounds)
    space.setSubspaceWeight(1, 2.0 * checker.radius)  # SO(3) distance is the half angle
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(checker.valid_state)
    si.setStateValidityCheckingResolution(resolution / space.getMaximumExtent())
    si.setup()
    pdef = ob.ProblemDefinition(si)
    start = space.allocState()
    set_state(start, c, q0)
    pdef.addStartState(start)
    goals = ob.GoalStates(si)
    rng = np.random.default_rng(seed)
    dirs = rng.normal(size=(_GOAL_STATES, 3))
    for d in dirs / np.linalg.norm(dirs, axis=1, keepdims=True):
        g = space.allocState()
        set_state(g, hub + r_goal * d, q0)
        goals.addState(g)
    pdef.setGoal(goals)
    if planner == "bitstar":
        objective = ob.PathLengthOptimizationObjective(si)
        objective.setCostThreshold(ob.Cost(float("inf")))  # the first path will do
        pdef.setOptimizationObjective(objective)
        algo = og.BITstar(si)
        algo.setStopOnSolnImprovement(True)
    else:
        algo = og.RRTConnect(si)
    algo.setProblemDefinition(pdef)
    algo.setup()
    deadline = cpu0 + budget
    algo.solve(ob.PlannerTerminationCondition(lambda: time.process_time() >= deadline))
    if not pdef.hasExactSolution():
        algo.clear()
        return result(False, "no escape found")
    path = pdef.getSolutionPath()
    states = [state_arrays(path.getState(k)) for k in range(path.getStateCount())]
    algo.clear()
    # clear of the hand's sphere: straight out from the hub to GOAL_DISTANCE from the start
    x_end, q_end = states[-1]
    out = (x_end - hub) / np.linalg.norm(x_end - hub)
    states.append((hub + out * (GOAL_DISTANCE + np.linalg.norm(hub - c) + 0.001), q_end))
    return result(True, "escaped", states)
