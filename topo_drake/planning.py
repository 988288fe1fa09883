"""Approaches to a loop segment: the paper's start-pose heuristic and straight-line test.

Paper Sec. IV: for segment i the hand starts ``START_DISTANCE`` = 50 cm from M_i along the
half-line through M_i defined by -V_i1, oriented towards M_i, with the fingers along the
plane Pi_i so that the initial winding numbers are positive. The start is rejected
(``--approach straight``) when the line from the hand position to M_i meets the filtered
Delaunay mesh beyond the bar the loop runs around (``straight_line_obstruction``; the paper's
text says "farther than 30 cm from M_i", ``OBSTRUCTION_DISTANCE``, which with the hand 50 cm
away cannot produce the rejections the paper reports on its cups).

Hand frame convention (``topo_drake.hands``): the approach axis is the palm normal; the
fingers close in the plane spanned by the approach axis and the palm's "closing direction"
(the axis from the F1/F2 side to the thumb), whose normal, the "finger axis", is set along
T_i so that the fingers move in Pi_i.

``--approach rrt`` (beyond the paper, which asks for "a planning framework such as rapidly
exploring random trees" in its conclusion): ``rrt_approach`` plans the open hand (a rigid body
in its pre-shape) in SE(3) with OMPL from the heuristic start, or other starts on the 50 cm
sphere around M_i, to a pre-grasp pose facing the segment 12-20 cm from M_i (the goal region
``pregrasp_poses``); the grasp controller then starts at the path's end. Validity is Drake's
signed distance with a clearance margin (``HandClearance``), motions are checked at 5 mm /
2 degrees or finer with clearance-certified skipping (``HandClearance.motion_free``), OMPL's
generator is seeded from the seed (same seed, same path), and each query has a time budget.
OMPL prints nothing unless ``configure_ompl_output(verbose=True)``.
"""

from __future__ import annotations

import atexit
import gc
import itertools
import os
import sys
import time
import weakref
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from topo_drake.errors import GeometryError, ParameterError

START_DISTANCE = 0.5  # m (paper Sec. IV)
OBSTRUCTION_DISTANCE = 0.3  # m (paper Sec. IV, literal wording; see straight_line_obstruction)
OWN_SURFACE = 0.01  # m, hits this close to M_i are the surface the loop runs on
OWN_GAP = 0.005  # m, shorter free stretches inside the bar are cracks of the noisy surface


def start_rotation(target, flip: bool = False, hand=None) -> np.ndarray:
    """Palm rotation R_WP (3,3) facing M_i: approach axis = V_i1, finger-plane normal = +-T_i.

    Args:
        target: ``SegmentTarget`` (M, T, V1, V2).
        flip: turn the hand by 180 degrees about its approach axis (the other winding sign).
        hand: the ``Hand`` whose palm-frame axes are used (its approach axis and the normal
            of its fingers' closing planes; default: +z and +x, as for the Barrett hand).
    """
    a_P = np.array([0.0, 0.0, 1.0]) if hand is None else np.asarray(hand.approach_axis_P, float)
    n_P = np.array([1.0, 0.0, 0.0]) if hand is None else np.asarray(hand.closing_plane_normal_P, float)
    b_P = np.cross(a_P, n_P)
    s = -1.0 if flip else 1.0
    # map palm axes (n, b, a) to world (s T, s (V1 x T), V1): right-handed since a = n x b
    n_W = s * np.asarray(target.T, float)
    a_W = np.asarray(target.V1, float)
    b_W = np.cross(a_W, n_W)
    P = np.stack([n_P, b_P, a_P], axis=1)
    W = np.stack([n_W, b_W, a_W], axis=1)
    return W @ P.T


def start_position(target, rotation: np.ndarray, palm_centre_P, distance: float = START_DISTANCE) -> np.ndarray:
    """Palm origin (3,) so that the palm centre lies ``distance`` metres from M_i along -V_i1."""
    centre_W = np.asarray(target.M, float) - distance * np.asarray(target.V1, float)
    return centre_W - rotation @ np.asarray(palm_centre_P, float)


def straight_line_obstruction(mesh, start_point, M, min_distance: float | None = None):
    """The paper's obstruction test of the line from the hand position to M_i.

    The line is blocked when it meets the object away from the segment itself. Which hits are
    "the segment itself" (``min_distance``):

    * ``None`` (default): the bar the loop runs around. A ray from M_i along -V_i1 starts on
      that bar's surface, usually heading into it; the hits up to its first exit from the
      solid (``mesh`` triangles facing outwards, as ``boundary_surface`` orients them) belong
      to the bar, every later hit is another part of the object. This is what reproduces the
      paper's own counts: on its 10-17 cm cups "between 6 and 8 initial poses are rejected
      because of obstruction by the cup's body" (Sec. IV, Fig. 7), which a 30 cm rule can
      never do with the hand 50 cm away.
    * a number (m): the paper's literal wording, hits farther than this from M_i
      (``OBSTRUCTION_DISTANCE`` = 30 cm).

    Args:
        mesh: trimesh.Trimesh, the filtered Delaunay boundary surface (or the object mesh).
        start_point: (3,) hand position (m). M: (3,) segment midpoint (m).
        min_distance: None, or the distance (m) from M_i within which hits are ignored.

    Returns:
        None when the approach is free, else the distance (m) from M_i of the farthest hit.
    """
    start_point, M = np.asarray(start_point, float), np.asarray(M, float)
    direction = start_point - M
    length = float(np.linalg.norm(direction))
    if length <= 0:
        raise GeometryError("the hand position coincides with the segment midpoint")
    direction /= length
    hits, _, faces = mesh.ray.intersects_location(M[None], direction[None], multiple_hits=True)
    hits, faces = np.asarray(hits, float).reshape(-1, 3), np.asarray(faces, int).reshape(-1)
    dist = (hits - M) @ direction
    inside = dist <= length
    dist, faces = dist[inside], faces[inside]
    order = np.argsort(dist)
    dist, faces = dist[order], faces[order]
    if min_distance is not None:
        blocked = dist[dist > min_distance]
    else:
        blocked = _beyond_own_bar(dist, mesh.face_normals[faces] @ direction > 0)
    return float(blocked.max()) if len(blocked) else None


def _beyond_own_bar(dist: np.ndarray, exits: np.ndarray) -> np.ndarray:
    """The hits (sorted distances (k,) m along the ray from M_i, ``exits`` (k,) bool: leaving
    the solid) that lie beyond the loop's own bar.

    The bar ends at the first of: an exit followed by at least ``OWN_GAP`` of free line (the
    ray leaves the solid), or an entry farther than ``OWN_SURFACE`` from M_i that does not
    close a crack (the ray was outside already: it only grazed the bar at M_i, where the
    noisy surface may report the entry without the exit).
    """
    gaps = np.diff(dist)
    leaving = exits & (np.append(gaps, np.inf) >= OWN_GAP)
    crack_end = ~exits & np.insert(exits[:-1] & (gaps < OWN_GAP), 0, False)
    entering = ~exits & (dist > OWN_SURFACE) & ~crack_end
    ends = np.flatnonzero(leaving | entering)
    if not len(ends):
        return dist[:0]
    k = ends[0]
    return dist[k + 1:] if leaving[k] else dist[k:]


# ============================================================================ OMPL approach
# Beyond the paper (its Sec. VI asks for "a planning framework such as rapidly exploring random
# trees"): the open hand, a rigid body in its pre-shape, is planned in SE(3) with OMPL from the
# start pose to a pre-grasp pose facing segment i; the grasp controller starts at the path's end.

PLANNERS = ("rrtconnect", "rrt", "rrtstar")
DEFAULT_TIME_BUDGET = 2.0  # s per approach query
DEFAULT_CLEARANCE = 0.005  # m, hand-object signed distance every checked state must keep
DEFAULT_RESOLUTION = (0.005, float(np.deg2rad(2.0)))  # (m, rad) motion-checking resolution
#: Pre-grasp stand-offs (m): palm centre to M_i along the approach axis; the open Barrett hand
#: reaches ~8.5 cm past its palm centre, so its fingertips stop 1.5-11.5 cm short of M_i.
STANDOFFS = (0.15, 0.12, 0.18, 0.20)
#: Approach directions of the goal region: V_i1 turned about T_i by these angles (rad), so the
#: fingers stay in Pi_i and the winding sign of the heuristic orientation is kept; nearest the
#: paper's direction first, then round to the side (a rail inside a ladder is reached from
#: beside it, at +-90 degrees) and to the far side of the loop (180).
GOAL_TILTS = tuple(float(a) for a in np.deg2rad(
    (0.0, 20.0, -20.0, 40.0, -40.0, 60.0, -60.0, 80.0, -80.0, 100.0, -100.0, 120.0, -120.0, 140.0, -140.0,
     160.0, -160.0, 180.0)))
MAX_GOALS = 8  # collision-free pre-grasp poses handed to the planner (in preference order)
SPHERE_CANDIDATES = 64  # seeded directions tried for starts on the START_DISTANCE sphere
MAX_SPHERE_STARTS = 6  # collision-free sphere starts handed to the planner
DISTANCE_CAP = 0.03  # m, signed-distance queries look this far (beyond: a lower bound)
PLANNER_RANGE = 0.3  # m of hand displacement per tree extension (0.08-1.0 tried on the chair x2: 0.3 best)
#: Signed-distance queries the planner may spend per second of budget: a deterministic limit that
#: binds before the wall clock on an unloaded machine (~0.3 ms a query), so that the same seed
#: gives the same outcome; the wall-clock budget stays as the hard limit.
CHECKS_PER_SECOND = 1500
HEURISTIC_BUDGET_SHARE = 0.5  # of the time budget for the heuristic start before sphere starts
_HAND_RADIUS_MARGIN = 0.003  # m, tessellation of the round hand primitives

_OMPL_STATE = {"verbose": False, "used": False, "guard": False}


def configure_ompl_output(verbose: bool = False) -> None:
    """OMPL's console output: its log lines and the bindings' exit-time leak warnings.

    Without ``verbose`` OMPL logs nothing (``LOG_NONE``) and, at interpreter exit, standard
    error is closed once OMPL has been used, so nanobind's leak report (printed during
    finalisation, after ``atexit``) never reaches the user; the planner frees its OMPL objects
    at the end of every query, so the report is normally empty anyway. With ``verbose`` OMPL
    logs at ``LOG_INFO`` and nothing is hidden.
    """
    import ompl.util as ou

    ou.setLogLevel(ou.LOG_INFO if verbose else ou.LOG_NONE)
    _OMPL_STATE["verbose"] = bool(verbose)
    if not _OMPL_STATE["guard"]:
        atexit.register(_hide_exit_leak_warnings)
        _OMPL_STATE["guard"] = True


def _hide_exit_leak_warnings() -> None:
    if _OMPL_STATE["verbose"] or not _OMPL_STATE["used"]:
        return
    gc.collect()
    try:
        sys.stderr.flush()
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 2)
        os.close(fd)
    except OSError:  # pragma: no cover - no stderr to hide
        pass


def _seed_ompl(seed: int) -> None:
    """Seed OMPL's global generator (before any planner object is created).

    OMPL logs an error when reseeding after the first generator exists; the reseed still
    restarts the seed sequence, which is what makes the same seed give the same path.
    """
    import ompl.util as ou

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) % 2_147_483_646 + 1)  # OMPL seeds are positive
    finally:
        ou.setLogLevel(level)


@dataclass
class ApproachResult:
    """An approach path of the open hand, or why there is none.

    ok: a collision-free path was found. reason: "" or why not. start_q, goal_q: plant
    positions (nq,) of the chosen start and pre-grasp pose (None when not found);
    path: waypoints as plant positions, list of (nq,) arrays from start_q to goal_q, consecutive
    waypoints joined by linear translation + slerp rotation of the palm (``interpolate_poses``);
    path_poses: the same waypoints as palm poses [x, y, z, qw, qx, qy, qz] (m);
    planning_seconds: wall time of the query; start_kind: "heuristic" (the paper's start) or
    "sphere" (another start on the START_DISTANCE sphere around M_i); method: "direct" (the
    straight motion was free) or the OMPL planner name; straight_line_blocked: the paper's
    straight-line test at the heuristic start (None = free, else the hit's distance from M_i, m);
    checks: poses near the object evaluated (Drake signed-distance queries or their cache hits;
    deterministic, unlike the query count); path_length: palm-origin travel (m).
    """

    ok: bool
    reason: str = ""
    start_q: np.ndarray | None = None
    goal_q: np.ndarray | None = None
    path: list = field(default_factory=list)
    path_poses: list = field(default_factory=list)
    planning_seconds: float = 0.0
    start_kind: str = "heuristic"
    method: str = ""
    straight_line_blocked: float | None = None
    checks: int = 0
    path_length: float = 0.0

    def to_dict(self) -> dict:
        """JSON-ready copy (arrays as lists)."""
        tolist = lambda a: None if a is None else [float(x) for x in a]  # noqa: E731
        return {"ok": self.ok, "reason": self.reason, "start_q": tolist(self.start_q),
                "goal_q": tolist(self.goal_q), "path": [tolist(q) for q in self.path],
                "path_poses": [list(map(float, p)) for p in self.path_poses],
                "planning_seconds": float(self.planning_seconds), "start_kind": self.start_kind,
                "method": self.method, "straight_line_blocked": self.straight_line_blocked,
                "checks": int(self.checks), "path_length": float(self.path_length)}


# ----------------------------------------------------------------------------- poses (numpy)
def _pose_arrays(pose) -> tuple[np.ndarray, np.ndarray]:
    """(x (3,), unit quaternion wxyz (4,)) of a RigidTransform / (4,4) / 7-list pose."""
    from topo_drake.scene import as_pose

    X = as_pose(pose)
    quat = X.rotation().ToQuaternion().wxyz()
    return np.asarray(X.translation(), float).copy(), np.asarray(quat, float) / np.linalg.norm(quat)


def quaternion_angle(q1, q2) -> float:
    """Rotation angle (rad, in [0, pi]) between unit quaternions (4,) q1 and q2 (wxyz)."""
    return float(2.0 * np.arccos(min(1.0, abs(float(np.dot(q1, q2))))))


def interpolate_poses(x1, q1, x2, q2, t) -> tuple[np.ndarray, np.ndarray]:
    """Palm poses at fractions t (k,) of the motion (x1, q1) -> (x2, q2): positions (k,3) by
    linear interpolation, quaternions (k,4) wxyz by slerp along the shorter arc (as OMPL's SE(3)
    interpolation)."""
    t = np.atleast_1d(np.asarray(t, float))[:, None]
    x1, x2, q1, q2 = (np.asarray(a, float) for a in (x1, x2, q1, q2))
    d = float(np.dot(q1, q2))
    if d < 0:
        q2, d = -q2, -d
    if d > 1.0 - 1e-12:
        q = q1 + t * (q2 - q1)
    else:
        th = np.arccos(d)
        q = (np.sin((1 - t) * th) * q1 + np.sin(t * th) * q2) / np.sin(th)
    return x1 + t * (x2 - x1), q / np.linalg.norm(q, axis=1, keepdims=True)


def hand_radius(scene, u) -> float:
    """Largest distance (m) from the palm origin of any hand collision geometry at pre-shape u."""
    from pydrake.math import RigidTransform

    ctx = scene.plant.CreateDefaultContext()
    scene.plant.SetPositions(ctx, scene.q_from(RigidTransform(), u))
    meshes = scene.hand_meshes(plant_context=ctx)
    V = np.vstack([m.vertices for m in meshes.values()])
    return float(np.linalg.norm(V, axis=1).max()) + _HAND_RADIUS_MARGIN


# ----------------------------------------------------------------------------- validity
class HandClearance:
    """Clearance of the open hand (a rigid body at pre-shape u) from the object at palm poses.

    ``distance(x, quat)`` is a lower bound on the hand-object signed distance (m): Drake's
    SceneGraph signed distance when the hand is within ``DISTANCE_CAP`` of the object, else the
    bound (distance from the palm origin to the object's bounding box) - ``radius``. A pose is
    valid when ``distance >= clearance``.

    Motions (``motion_free``) are checked at intermediate poses spaced so that no point of the
    hand moves more than ``step`` = resolution[0] between checks and the palm turns at most
    resolution[1]; a checked pose with distance d certifies the next floor((d - clearance) /
    step) poses (the signed distance changes at most as fast as the hand's points move), so
    only poses near the object cost a query. Every pose of an accepted motion then keeps at
    least clearance - step / 2 from the object.

    Args:
        system: a ``GraspDiagram`` (``signed_distance(q, max_distance)``, ``scene``) or a
            standalone ``HandScene``.
        u: hand pre-shape (nu,) (default ``hand.open_u``).
        clearance: m. resolution: (m, rad).
    """

    def __init__(self, system, u=None, clearance: float = DEFAULT_CLEARANCE,
                 resolution=DEFAULT_RESOLUTION, cap: float | None = None):
        self.system = system
        self.scene = system.scene if hasattr(system, "scene") else system
        hand = self.scene.hand
        self.u = np.asarray(hand.open_u if u is None else u, float)
        self.clearance = float(clearance)
        self.cap = float(max(DISTANCE_CAP if cap is None else cap, clearance))
        self.step, self.max_turn = float(resolution[0]), float(resolution[1])
        v = np.asarray(self.scene.object_mesh[0], float)
        self.box_lo, self.box_hi = v.min(axis=0), v.max(axis=0)
        self.radius = hand_radius(self.scene, self.u)
        self._hand_ids = set(self.scene.geometry_link)
        from pydrake.math import RigidTransform

        self._q_template = self.scene.q_from(RigidTransform(), self.u)
        self._q_pose = int(self.scene.palm.floating_positions_start())  # [qw qx qy qz x y z]
        self._object_ids = set(self.scene.object_geometry_ids)
        self.queries = 0  # Drake signed-distance queries (cache misses)
        self.evaluations = 0  # poses near the object evaluated (cache hits too): the check budget
        self._cache: dict = {}

    def q(self, x, quat) -> np.ndarray:
        """Plant positions (nq,) of the hand at palm position x (3,) and quaternion wxyz (4,)."""
        q = self._q_template.copy()
        quat = np.asarray(quat, float)
        k = self._q_pose
        q[k:k + 4] = quat / np.linalg.norm(quat)
        q[k + 4:k + 7] = x
        return q

    def _drake_distance(self, q) -> float:
        """Min signed distance (m) hand-object from SceneGraph at q, or ``cap`` beyond it
        (only the distances: no witness points or Jacobians)."""
        self.queries += 1
        if hasattr(self.system, "set_q"):
            self.system.set_q(q)
            qo = self.system.query_object()
        else:
            self.scene.set_positions(q)
            qo = self.scene.query_object()
        obj = self._object_ids  # every pair with an object piece is hand-object (it is welded)
        d = [pr.distance for pr in qo.ComputeSignedDistancePairwiseClosestPoints(self.cap)
             if pr.id_A in obj or pr.id_B in obj]
        return float(min(d)) if d else self.cap

    def distance(self, x, quat) -> float:
        """Lower bound (m) on the hand-object signed distance at the palm pose (x, quat)."""
        x = np.asarray(x, float)
        gap = np.maximum(np.maximum(self.box_lo - x, x - self.box_hi), 0.0)
        bound = float(np.linalg.norm(gap)) - self.radius
        if bound >= self.cap:
            return bound
        self.evaluations += 1
        key = np.concatenate([x, quat]).round(12).tobytes()
        d = self._cache.get(key)
        if d is None:
            d = max(bound, self._drake_distance(self.q(x, quat)))
            if len(self._cache) > 20000:
                self._cache.clear()
            self._cache[key] = d
        return d

    def valid(self, x, quat) -> bool:
        """True when the hand at (x, quat) keeps ``clearance`` from the object."""
        return self.distance(x, quat) >= self.clearance

    def motion_free(self, x1, q1, x2, q2) -> bool:
        """True when the motion (x1, q1) -> (x2, q2) (lerp + slerp) keeps the clearance at every
        checked pose (the start pose is assumed valid, as OMPL's motion validators do)."""
        x1, x2 = np.asarray(x1, float), np.asarray(x2, float)
        move = float(np.linalg.norm(x2 - x1))
        turn = quaternion_angle(q1, q2)
        sweep = move + self.radius * turn  # bound on any hand point's travel
        n = max(1, int(np.ceil(sweep / self.step)), int(np.ceil(turn / self.max_turn)))
        delta = sweep / n
        xs, qs = interpolate_poses(x1, q1, x2, q2, np.arange(1, n + 1) / n)
        j = 1
        while j <= n:
            d = self.distance(xs[j - 1], qs[j - 1])
            if d < self.clearance:
                return False
            j += 1 + (int((d - self.clearance) / delta) if delta > 0 else n)
        return True


# ----------------------------------------------------------------------------- OMPL glue
def _state_arrays(state) -> tuple[np.ndarray, np.ndarray]:
    r = state.rotation()
    return (np.array([state.getX(), state.getY(), state.getZ()]), np.array([r.w, r.x, r.y, r.z]))


def _set_state(state, x, quat) -> None:
    state.setXYZ(float(x[0]), float(x[1]), float(x[2]))
    r = state.rotation()
    r.w, r.x, r.y, r.z = (float(c) for c in quat)


_MOTION_VALIDATOR_CLASS = None


def _motion_validator_class():
    """An ``ompl.base.MotionValidator`` subclass delegating to ``HandClearance.motion_free``."""
    global _MOTION_VALIDATOR_CLASS
    if _MOTION_VALIDATOR_CLASS is None:
        import ompl.base as ob

        class ClearanceMotionValidator(ob.MotionValidator):
            def __init__(self, si, checker):
                super().__init__(si)
                self.checker = checker

            def checkMotion(self, s1, s2):  # noqa: N802 - OMPL API
                return self.checker.motion_free(*_state_arrays(s1), *_state_arrays(s2))

        _MOTION_VALIDATOR_CLASS = ClearanceMotionValidator
    return _MOTION_VALIDATOR_CLASS


def _make_planner(name: str, si, range_: float):
    import ompl.geometric as og

    cls = {"rrtconnect": og.RRTConnect, "rrt": og.RRT, "rrtstar": og.RRTstar}[name]
    planner = cls(si)
    planner.setRange(range_)
    return planner


def check_planner_parameters(planner: str, time_budget: float, clearance: float, resolution) -> None:
    """Raise ParameterError for an unknown planner or a non-positive budget / resolution."""
    if planner not in PLANNERS:
        raise ParameterError(f"unknown planner {planner!r}; choose one of: {', '.join(PLANNERS)}")
    if not (np.isfinite(time_budget) and time_budget > 0):
        raise ParameterError(f"planning time budget must be a positive number of seconds, got {time_budget}")
    if not (np.isfinite(clearance) and clearance >= 0):
        raise ParameterError(f"clearance must be a finite non-negative distance in metres, got {clearance}")
    try:
        step, turn = (float(r) for r in resolution)
    except (TypeError, ValueError):
        raise ParameterError(f"resolution must be (metres, radians), got {resolution!r}") from None
    if not (np.isfinite(step) and step > 0 and np.isfinite(turn) and turn > 0):
        raise ParameterError(f"resolution must be two positive numbers (metres, radians), got {resolution!r}")


def _is_xq(p) -> bool:
    return isinstance(p, tuple) and len(p) == 2 and np.shape(p[0]) == (3,) and np.shape(p[1]) == (4,)


def _one_pose(p) -> tuple[np.ndarray, np.ndarray]:
    if _is_xq(p):
        x, q = np.asarray(p[0], float), np.asarray(p[1], float)
        return x, q / np.linalg.norm(q)
    return _pose_arrays(p)


def _as_pose_list(poses) -> list:
    """A pose (RigidTransform, (4,4), 7-list, (x, quat) tuple) or a sequence of them -> list of
    (x (3,), quat wxyz (4,))."""
    from pydrake.math import RigidTransform

    single = isinstance(poses, RigidTransform) or _is_xq(poses)
    if not single and not isinstance(poses, (list, tuple)):
        single = True
    elif not single and poses and np.isscalar(poses[0]):
        single = True
    out = [_one_pose(p) for p in ([poses] if single else poses)]
    if not out:
        raise ParameterError("at least one start and one goal pose are needed")
    return out


def _planning_bounds(checker: HandClearance, poses, pad: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Palm-position bounds (lo (3,), hi (3,)): object box and all start/goal positions, padded."""
    P = np.array([x for x, _ in poses])
    lo = np.minimum(checker.box_lo - checker.radius, P.min(axis=0)) - pad
    hi = np.maximum(checker.box_hi + checker.radius, P.max(axis=0)) + pad
    return lo, hi


def plan_approach(system, start, goal, *, planner: str = "rrtconnect", time_budget: float = DEFAULT_TIME_BUDGET,
                  clearance: float = DEFAULT_CLEARANCE, resolution=DEFAULT_RESOLUTION, seed: int = 0,
                  u=None, bounds=None, simplify: bool = True, checker: HandClearance | None = None,
                  start_kind: str = "heuristic", max_checks: int | None = None) -> ApproachResult:
    """A collision-free SE(3) path of the open hand from a start pose to a pre-grasp pose.

    The straight motion of each start-goal pair is tried first ("direct"); otherwise OMPL
    (RRTConnect by default; "rrt", "rrtstar") plans in SE(3) over palm positions inside
    ``bounds`` with all start poses as roots and the goal poses as a goal set, validity and
    motions from ``HandClearance`` (Drake signed distance with the clearance margin, motions at
    ``resolution``), OMPL's generator seeded from ``seed``, until ``max_checks`` signed-distance
    evaluations (default ``CHECKS_PER_SECOND * time_budget``) or ``time_budget`` seconds;
    the path is then simplified (OMPL's PathSimplifier, to convergence: deterministic).
    The rotation subspace is weighted by 2 * hand radius so that SE(3) distances approximate
    the travel of the hand's farthest point (m).

    Args:
        system: ``GraspDiagram`` or ``HandScene`` with the object.
        start, goal: a pose (RigidTransform, (4,4), [x, y, z, qw, qx, qy, qz]) or a list.
        u: hand pre-shape (nu,), default open. bounds: (lo (3,), hi (3,)) palm positions (m),
            default the object box and the poses, padded by the hand radius + 10 cm.
        checker: reuse a ``HandClearance`` (its cache) across queries.

    Raises:
        ParameterError: unknown planner, non-positive budget or resolution, negative clearance.
    """
    check_planner_parameters(planner, time_budget, clearance, resolution)
    t0 = time.perf_counter()
    checker = checker or HandClearance(system, u, clearance, resolution)
    q_before = checker.evaluations
    starts, goals = _as_pose_list(start), _as_pose_list(goal)

    def result(ok, reason="", path=(), method="", s=None, g=None):
        path = list(path)
        length = float(sum(np.linalg.norm(b[0] - a[0]) for a, b in zip(path, path[1:])))
        return ApproachResult(
            ok=ok, reason=reason, start_q=None if s is None else checker.q(*s),
            goal_q=None if g is None else checker.q(*g), path=[checker.q(*p) for p in path],
            path_poses=[[*map(float, x), *map(float, q if q[0] >= 0 else -q)] for x, q in path],
            planning_seconds=time.perf_counter() - t0, start_kind=start_kind, method=method,
            checks=checker.evaluations - q_before, path_length=length)

    starts = [s for s in starts if checker.valid(*s)]
    if not starts:
        return result(False, "start pose in collision")
    goals = [g for g in goals if checker.valid(*g)]
    if not goals:
        return result(False, "no collision-free pre-grasp pose")
    deadline = t0 + time_budget
    for s in starts:
        for g in goals:
            if checker.motion_free(*s, *g):
                return result(True, path=[s, g], method="direct", s=s, g=g)
            if time.perf_counter() > deadline:
                return result(False, f"the straight motions used up the {time_budget:g} s budget", method="direct")
    if max_checks is None:
        max_checks = int(CHECKS_PER_SECOND * time_budget)
    path = _ompl_solve(checker, starts, goals, planner, deadline, checker.evaluations + max_checks, seed,
                       bounds, simplify)
    if path is None:
        return result(False, f"{planner} found no path within {time_budget:g} s / {max_checks} checks",
                      method=planner)
    return result(True, path=path, method=planner, s=path[0], g=path[-1])


def _ompl_solve(checker: HandClearance, starts, goals, planner: str, deadline: float, query_limit: int,
                seed: int, bounds, simplify: bool):
    """Run the OMPL planner until a path, ``time.perf_counter() > deadline`` or
    ``checker.evaluations >= query_limit`` (cache hits count: the outcome does not depend on
    what earlier queries cached); the waypoint list [(x, quat), ...] or None. All OMPL
    objects are local to this call (freed on return: no exit-time leak report)."""
    import ompl.base as ob
    import ompl.geometric as og

    if time.perf_counter() >= deadline or checker.evaluations >= query_limit:
        return None
    _OMPL_STATE["used"] = True
    if not _OMPL_STATE["guard"]:
        configure_ompl_output(_OMPL_STATE["verbose"])
    _seed_ompl(seed)  # before any OMPL object that owns a generator
    lo, hi = bounds if bounds is not None else _planning_bounds(checker, starts + goals)
    space = ob.SE3StateSpace()
    rb = ob.RealVectorBounds(3)
    for k in range(3):
        rb.setLow(k, float(lo[k]))
        rb.setHigh(k, float(hi[k]))
    space.setBounds(rb)
    space.setSubspaceWeight(1, 2.0 * checker.radius)  # SO(3) distance is the half angle
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: checker.valid(*_state_arrays(s)))
    validator = _motion_validator_class()(si, checker)
    si.setMotionValidator(validator)
    si.setup()
    pdef = ob.ProblemDefinition(si)
    for x, q in starts:
        s = space.allocState()
        _set_state(s, x, q)
        pdef.addStartState(s)
    goal_set = ob.GoalStates(si)
    for x, q in goals:
        g = space.allocState()
        _set_state(g, x, q)
        goal_set.addState(g)
    pdef.setGoal(goal_set)
    if planner == "rrtstar":  # stop at the first path within 1.5x the straight distance
        objective = ob.PathLengthOptimizationObjective(si)
        d0 = min(np.linalg.norm(s[0] - g[0]) + 2 * checker.radius * quaternion_angle(s[1], g[1]) / 2
                 for s in starts for g in goals)
        objective.setCostThreshold(ob.Cost(1.5 * float(d0)))
        pdef.setOptimizationObjective(objective)
    algo = _make_planner(planner, si, PLANNER_RANGE)
    algo.setProblemDefinition(pdef)
    algo.setup()
    stop = ob.PlannerTerminationCondition(
        lambda: checker.evaluations >= query_limit or time.perf_counter() >= deadline)
    algo.solve(stop)
    if not pdef.hasExactSolution():
        return None
    path = pdef.getSolutionPath()
    if simplify:  # bounded, deterministic shortcutting (simplifyMax costs 2-3x the planning)
        simplifier = og.PathSimplifier(si)
        simplifier.reduceVertices(path)
        simplifier.collapseCloseVertices(path)
    out = [_state_arrays(path.getState(k)) for k in range(path.getStateCount())]
    algo.clear()
    return out


# ----------------------------------------------------------------------------- approach poses
def _rotation_about(axis, angle: float) -> np.ndarray:
    """Rotation matrix (3,3) by ``angle`` (rad) about the unit ``axis`` (3,)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def _pose_from(R, centre, palm_centre_P) -> tuple[np.ndarray, np.ndarray]:
    """(palm origin (3,), quaternion wxyz (4,)) with the palm centre at ``centre``."""
    from pydrake.math import RotationMatrix

    quat = RotationMatrix(np.asarray(R, float)).ToQuaternion().wxyz()
    return np.asarray(centre, float) - R @ np.asarray(palm_centre_P, float), np.asarray(quat, float)


def pregrasp_poses(target, rotation, hand, standoffs=STANDOFFS, tilts=GOAL_TILTS) -> list:
    """Candidate pre-grasp poses facing segment i, in preference order: [(x (3,), quat (4,))].

    The heuristic orientation ``rotation`` (3,3) (approach axis V_i1, fingers in Pi_i) turned
    about T_i by each tilt (rad), with the palm centre ``standoff`` metres from M_i along the
    turned approach axis: the goal region of the approach planner.
    """
    M, T = np.asarray(target.M, float), np.asarray(target.T, float)
    a_P = np.asarray(hand.approach_axis_P, float)
    out = []
    for tilt in tilts:
        R = _rotation_about(T, tilt) @ np.asarray(rotation, float)
        a_W = R @ a_P
        for d in standoffs:
            out.append(_pose_from(R, M - d * a_W, hand.palm_centre_P))
    return out


def sphere_start_poses(target, rotation, hand, seed: int, n: int = SPHERE_CANDIDATES,
                       distance: float = START_DISTANCE) -> list:
    """Start poses on the sphere of radius ``distance`` around M_i: [(x (3,), quat (4,))].

    ``n`` directions drawn uniformly from a ``numpy`` Generator seeded with ``seed``, sorted by
    their angle to the paper's start direction -V_i1; each pose faces M_i (approach axis towards
    it) with the finger-plane normal closest to that of ``rotation`` (the heuristic's roll).
    """
    M = np.asarray(target.M, float)
    R0 = np.asarray(rotation, float)
    n_P = np.asarray(hand.closing_plane_normal_P, float)
    normal0 = R0 @ n_P
    dirs = np.random.default_rng(seed).normal(size=(n, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    dirs = dirs[np.argsort(-(dirs @ -np.asarray(target.V1, float)), kind="stable")]
    out = []
    for u in dirs:
        a = -u  # approach axis: towards M_i
        nrm = normal0 - (normal0 @ a) * a
        if np.linalg.norm(nrm) < 1e-6:
            continue
        R = start_rotation(SimpleNamespace(T=nrm / np.linalg.norm(nrm), V1=a), False, hand)
        out.append(_pose_from(R, M + distance * u, hand.palm_centre_P))
    return out


def goal_start_poses(target, goals, hand, distance: float = START_DISTANCE) -> list:
    """For each goal pose, the start on the ``distance`` sphere around M_i on that goal's own
    approach line, in the goal's orientation: [(x (3,), quat (4,))], in the goals' order.

    The palm centre sits ``distance`` metres from M_i on the line from M_i through the goal's
    palm centre, so the hand only translates from the start to the goal: the start the paper's
    heuristic would give had it approached along the goal's direction instead of V_i1.
    """
    from pydrake.common.eigen_geometry import Quaternion

    M = np.asarray(target.M, float)
    p_P = np.asarray(hand.palm_centre_P, float)
    out = []
    for x, quat in goals:
        x, quat = np.asarray(x, float), np.asarray(quat, float)
        c = x + Quaternion(quat / np.linalg.norm(quat)).rotation() @ p_P
        d = float(np.linalg.norm(c - M))
        if d > 1e-9:
            out.append((x + (c - M) * (distance / d - 1.0), quat))
    return out


def rrt_approach(system, target, surface, seed: int, planner: str = "rrtconnect",
                 time_budget: float = DEFAULT_TIME_BUDGET, clearance: float = DEFAULT_CLEARANCE,
                 resolution=DEFAULT_RESOLUTION) -> ApproachResult:
    """The approach of segment i: the paper's start, else other starts on the 50 cm sphere.

    1. The heuristic start (``topo_drake.grasp.initial_configuration``: 50 cm along -V_i1,
       facing M_i, the roll with positive windings) and the goal region ``pregrasp_poses``
       (the same orientation at 12-20 cm, turned in Pi_i about T_i), keeping the first ``MAX_GOALS``
       collision-free ones; ``plan_approach`` with half the budget.
    2. If that start is in collision or not connected: up to ``MAX_SPHERE_STARTS``
       collision-free starts on the 50 cm sphere as roots, with the rest of the budget: first
       those on the goals' own approach lines (``goal_start_poses``), then the seeded
       ``sphere_start_poses``.

    Args:
        system: ``GraspDiagram`` (its scene holds the object's collision geometry).
        target: ``SegmentTarget``. surface: trimesh of the filtered Delaunay boundary, for the
            paper's straight-line test recorded in ``straight_line_blocked``.
        seed: seeds OMPL (and the sphere directions). time_budget: s for the whole query.

    Returns:
        ApproachResult; the controller starts at ``goal_q``.
    """
    from topo_drake.grasp import initial_configuration

    check_planner_parameters(planner, time_budget, clearance, resolution)
    t0 = time.perf_counter()
    scene, hand = system.scene, system.scene.hand
    checker = _checker_for(system, clearance, resolution)
    queries0 = checker.evaluations
    q0, _ = initial_configuration(system, target)
    X0, _ = scene.pose_u_from(q0)
    R0 = X0.rotation().matrix()
    start = (np.asarray(X0.translation(), float), np.asarray(X0.rotation().ToQuaternion().wxyz(), float))
    blocked = straight_line_obstruction(surface, start[0], target.M) if surface is not None else None
    goals = list(itertools.islice((g for g in pregrasp_poses(target, R0, hand) if checker.valid(*g)), MAX_GOALS))
    kw = dict(planner=planner, clearance=clearance, resolution=resolution, checker=checker)

    def finish(res: ApproachResult) -> ApproachResult:
        res.planning_seconds = time.perf_counter() - t0
        res.straight_line_blocked = blocked
        res.checks = checker.evaluations - queries0
        return res

    if not goals:
        res = ApproachResult(ok=False, reason="no collision-free pre-grasp pose", start_q=q0)
        return finish(res)
    first = None
    if checker.valid(*start):
        first = plan_approach(system, [start], goals, time_budget=HEURISTIC_BUDGET_SHARE * time_budget,
                              seed=seed, start_kind="heuristic", **kw)
        if first.ok:
            return finish(first)
    remaining = time_budget - (time.perf_counter() - t0)
    candidates = itertools.chain(goal_start_poses(target, goals, hand), sphere_start_poses(target, R0, hand, seed))
    starts = list(itertools.islice((s for s in candidates if checker.valid(*s)), MAX_SPHERE_STARTS))
    if not starts or remaining <= 0:
        why = first.reason if first is not None else "start pose in collision"
        return finish(ApproachResult(ok=False, reason=f"{why}; no collision-free start on the sphere"
                                     if not starts else why, start_q=q0))
    second = plan_approach(system, starts, goals, time_budget=remaining, seed=seed + 1, start_kind="sphere",
                           max_checks=int(CHECKS_PER_SECOND * (1.0 - HEURISTIC_BUDGET_SHARE) * time_budget), **kw)
    if first is not None:
        if not second.ok:
            second.reason = f"heuristic start: {first.reason}; sphere starts: {second.reason}"
    return finish(second)


_CHECKERS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _checker_for(system, clearance: float, resolution) -> HandClearance:
    """One ``HandClearance`` per (system, clearance, resolution), kept while the system lives."""
    key = (float(clearance), float(resolution[0]), float(resolution[1]))
    per_system = _CHECKERS.setdefault(system, {})
    if key not in per_system:
        per_system[key] = HandClearance(system, None, clearance, resolution)
    return per_system[key]


def clear_planning_caches() -> None:
    """Forget the per-system ``HandClearance`` objects (and their distance caches)."""
    _CHECKERS.clear()
