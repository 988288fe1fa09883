"""Clearance of the open hand from the object: valid poses and collision-free motions.

The approach planner treats the open hand as a rigid body in its pre-shape (the hand's
``open_u``, or the pre-shape fitted to the grasp target, ``planning.start.start_u``). A pose
is valid when Drake's hand-object signed distance keeps a clearance margin; a motion (linear
translation + slerp rotation of the palm) is free when every pose checked along it is valid,
with clearance-certified skipping so that only poses near the object cost a Drake query.
"""

from __future__ import annotations

import weakref

import numpy as np

from topo_drake.constants import PLANNING_CLEARANCE
from topo_drake.poses import interpolate_poses, quaternion_angle, with_floating_pose

DEFAULT_RESOLUTION = (0.005, float(np.deg2rad(2.0)))  # (m, rad) motion-checking resolution
DISTANCE_CAP = 0.03  # m, signed-distance queries look this far (beyond: a lower bound)
HAND_RADIUS_MARGIN = 0.003  # m, tessellation of the round hand primitives
CACHE_SIZE = 20000  # distances remembered per HandClearance before the cache is emptied


def hand_radius(scene, u) -> float:
    """Largest distance (m) from the palm origin of any hand collision geometry at pre-shape u."""
    from pydrake.math import RigidTransform

    ctx = scene.plant.CreateDefaultContext()
    scene.plant.SetPositions(ctx, scene.q_from(RigidTransform(), u))
    meshes = scene.hand_meshes(plant_context=ctx)
    V = np.vstack([m.vertices for m in meshes.values()])
    return float(np.linalg.norm(V, axis=1).max()) + HAND_RADIUS_MARGIN


class HandClearance:
    """Clearance of the open hand (a rigid body at pre-shape ``u``, default ``hand.open_u``) from
    the object at palm poses.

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
        clearance: m. resolution: (m, rad). u: (nu,) the pre-shape, or None: ``hand.open_u``.
    """

    def __init__(self, system, clearance: float = PLANNING_CLEARANCE, resolution=DEFAULT_RESOLUTION, u=None):
        from pydrake.math import RigidTransform

        self.system = system
        self.scene = system.scene if hasattr(system, "scene") else system
        hand = self.scene.hand
        self.u = hand.check_u(hand.open_u if u is None else u)
        self.clearance = float(clearance)
        self.cap = float(max(DISTANCE_CAP, clearance))
        self.step, self.max_turn = float(resolution[0]), float(resolution[1])
        v = np.asarray(self.scene.object_mesh[0], float)
        self.box_lo, self.box_hi = v.min(axis=0), v.max(axis=0)
        self.radius = hand_radius(self.scene, self.u)
        self._q_template = self.scene.q_from(RigidTransform(), self.u)
        self._q_pose = int(self.scene.palm.floating_positions_start())  # [qw qx qy qz x y z]
        self._object_ids = set(self.scene.object_geometry_ids)
        self.queries = 0  # Drake signed-distance queries (cache misses)
        self.evaluations = 0  # poses near the object evaluated (cache hits too): the check budget
        self._cache: dict = {}

    def q(self, x, quat) -> np.ndarray:
        """Plant positions (nq,) of the hand at palm position x (3,) and quaternion wxyz (4,)."""
        return with_floating_pose(self._q_template, self._q_pose, x, quat)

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
        d = [
            pr.distance
            for pr in qo.ComputeSignedDistancePairwiseClosestPoints(self.cap)
            if pr.id_A in obj or pr.id_B in obj
        ]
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
            if len(self._cache) > CACHE_SIZE:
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


_CHECKERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def checker_for(system, clearance: float, resolution, u=None) -> HandClearance:
    """One ``HandClearance`` per (system, clearance, resolution, pre-shape u (nu,) or None:
    ``hand.open_u``), kept while the system lives."""
    hand = (system.scene if hasattr(system, "scene") else system).hand
    u = hand.check_u(hand.open_u if u is None else u)
    key = (float(clearance), float(resolution[0]), float(resolution[1]), u.tobytes())
    per_system = _CHECKERS.setdefault(system, {})
    if key not in per_system:
        per_system[key] = HandClearance(system, clearance, resolution, u)
    return per_system[key]


def clear_planning_caches() -> None:
    """Forget the per-system ``HandClearance`` objects (and their distance caches)."""
    _CHECKERS.clear()
