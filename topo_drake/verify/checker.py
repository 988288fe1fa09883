"""Collision checks of the escape search: the object's convex pieces at a pose against the
frozen hand's collision primitives, with Drake.

A check first compares spheres: when the object's sphere about its centroid misses the
circumsphere of every hand primitive, the pose is free without asking Drake (most of the
poses a search samples are far from the hand).

The start: ``EscapeChecker.separating_shift`` moves an object that starts inside the hand out
of it by the smallest translation; ``erode_piece`` shrinks a convex piece by a depth, exactly.
The hand's primitives at a hypothesis come from ``hand_shapes_at``.
"""

from __future__ import annotations

import math

import numpy as np

from topo_drake.errors import ParameterError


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
        centres = np.array([X.translation() for _, X in hand_shapes], dtype=np.float64).reshape(-1, 3)
        reach = np.array([circumradius(shape) for shape, _ in hand_shapes], dtype=np.float64) + self.radius
        self._hub = centres.mean(axis=0) if len(hand_shapes) else np.zeros(3)
        #: m: beyond this distance of the hub the object's sphere clears every hand primitive
        self.hub_reach = (
            float((np.linalg.norm(centres - self._hub, axis=1) + reach).max()) if len(reach) else 0.0
        )
        self._hub_reach2 = self.hub_reach**2
        self._spheres = [(tuple(map(float, c)), float(r * r)) for c, r in zip(centres, reach)]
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
