"""Kinematics of the hand on its plant: world positions of the control-curve vertices and the
palm centre, and their Jacobians in the reduced tangent (6 + nu), from one evaluation of the
body poses and one Drake Jacobian call per body.

``HandKinematics`` is a base of ``topo_drake.scene.HandScene`` (which owns the plant, the
hand and the contexts); every query takes a plant context (default: the scene's own).
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable

from topo_drake.coordinates import HandCoordinates

_kV = JacobianWrtVariable.kV


class HandKinematics(HandCoordinates):
    """Control curves and palm centre of a hand on a MultibodyPlant, with Jacobians.

    The subclass sets ``plant``, ``hand``, ``palm`` and ``plant_context`` and calls
    ``_index_kinematics`` once after ``Finalize``.
    """

    def _index_kinematics(self, plant, hand, instance) -> dict:
        """Index the hand bodies the queries need; returns {plant body index: local index b}."""
        self.world_frame = plant.world_frame()
        # The hand bodies the queries need (collision links, control-curve bodies, the palm), each
        # with a local index b; poses come as one (nb,3,4) array [R_WB | p_WB].
        self._link_bodies: dict = {name: plant.GetBodyByName(name, instance) for name in hand.links}
        bodies = list(self._link_bodies.values())
        curve_frames = [[plant.GetFrameByName(n, instance) for n in c] for c in hand.control_curves]
        for fr in [self.palm.body_frame()] + [f for c in curve_frames for f in c]:
            if all(fr.body().index() != b.index() for b in bodies):
                bodies.append(fr.body())
        self._bodies = bodies
        self._body_frames = [b.body_frame() for b in bodies]
        self._body_plant_index = [int(b.index()) for b in bodies]
        self._body_poses_port = plant.get_body_poses_output_port()
        local = {int(b.index()): i for i, b in enumerate(bodies)}
        # Kinematic points: the stacked control-curve vertices, then the palm centre (row n).
        kin_b = [local[int(f.body().index())] for c in curve_frames for f in c]
        kin_b.append(local[int(self.palm.index())])
        kin_p = [f.GetFixedPoseInBodyFrame().translation() for c in curve_frames for f in c]
        kin_p.append(hand.palm_centre_P)
        n = len(kin_b) - 1
        self._kin_b = np.array(kin_b)
        # homogeneous coordinates in the body frame
        self._kin_h = np.column_stack([np.array(kin_p, dtype=np.float64), np.ones(n + 1)])
        offsets = np.cumsum([0] + [len(c) for c in curve_frames])
        self._curve_bounds = list(zip(offsets[:-1].tolist(), offsets[1:].tolist()))
        self._n_curve_points = n
        # One Drake Jacobian call per body with all its curve vertices (_kin_order maps the
        # stacked, body by body, vertices back to curve order) and one for the palm centre, so
        # that every query computes each row in a batch of the same shape (bit-equal results).
        groups: dict[int, list[int]] = {}
        for k, b in enumerate(kin_b[:-1]):
            groups.setdefault(b, []).append(k)
        self._kin_groups = [
            (self._body_frames[b], np.ascontiguousarray(self._kin_h[ks, :3].T)) for b, ks in groups.items()
        ]
        self._kin_order = np.argsort(np.concatenate([ks for ks in groups.values()]))
        self._palm_group = [(self._body_frames[kin_b[n]], self._kin_h[n:, :3].T.copy())]
        return local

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
