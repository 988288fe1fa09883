"""Reduced coordinates of a floating hand: p = (palm pose X_WP, u) and the plant positions q.

p = (palm pose X_WP in SE(3), u in R^nu) with the tangent ordering (6 + nu)
[w_WP (3, world), v_WP (3, palm origin, world), u_dot (nu)] -- Drake's floating-body order.
``HandCoordinates`` (a base of ``topo_drake.kinematics.HandKinematics`` and so of
``topo_drake.scene.HandScene``) maps p to and from the plant positions q (nq,) --
quaternion wxyz and position of the palm, the coupled joint angles -- and steps p along a
tangent (poses convert with ``topo_drake.poses``).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform

from topo_drake.errors import ParameterError
from topo_drake.poses import as_pose


def _step_quaternion(quat, w) -> np.ndarray:
    """Unit quaternion (wxyz, w >= 0) of exp([w]x) R(quat): quat (4,) unit wxyz, w (3,) rotation
    vector in world (radians). Plain float math (Hamilton product, renormalised)."""
    wx, wy, wz = float(w[0]), float(w[1]), float(w[2])
    th = math.sqrt(wx * wx + wy * wy + wz * wz)
    c = math.cos(0.5 * th)
    s = math.sin(0.5 * th) / th if th > 1e-8 else 0.5 - th * th / 48.0  # sin(th/2)/th
    ax, ay, az = s * wx, s * wy, s * wz
    a, b, cc, d = float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3])
    r = np.array(
        [
            c * a - ax * b - ay * cc - az * d,
            c * b + ax * a + ay * d - az * cc,
            c * cc - ax * d + ay * a + az * b,
            c * d + ax * cc - ay * b + az * a,
        ]
    )
    n = math.sqrt(float(r @ r))
    return r / (n if r[0] >= 0 else -n)


class HandCoordinates:
    """p <-> q for one hand on a plant; set up by ``_index_coordinates`` (see module doc).

    Attributes: hand; nq, nv: plant position/velocity counts; tangent_map (nv, 6+nu): plant
    velocities v = tangent_map @ dp.
    """

    def _index_coordinates(self, plant, hand, instance, palm) -> None:
        """Where p's parts sit in the plant's q and v (the palm a floating body of ``instance``)."""
        self.hand = hand
        self.nq, self.nv = plant.num_positions(), plant.num_velocities()
        self._q_pose = palm.floating_positions_start()
        v0 = palm.floating_velocities_start_in_v()
        joints = [plant.GetJointByName(n, instance) for n in hand.joint_names]
        self._q_joint = np.array([j.position_start() for j in joints])
        v_joint = np.array([j.velocity_start() for j in joints])
        # v = M @ [w, v, u_dot]: the reduced tangent -> plant velocities.
        M = np.zeros((self.nv, hand.n_tangent))
        M[v0 : v0 + 6, :6] = np.eye(6)
        M[v_joint, 6:] = hand.coupling
        self.tangent_map = M
        self._coupling_pinv = np.linalg.pinv(hand.coupling)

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
            q[i : i + 4] = pose.rotation().ToQuaternion().wxyz()
            q[i + 4 : i + 7] = pose.translation()
        else:
            a = np.asarray(pose, dtype=np.float64)
            n2 = float(a[3:] @ a[3:]) if a.shape == (7,) else 0.0
            if math.isfinite(float(a.sum()) + n2) and n2 > 1e-18:
                q[i : i + 4] = a[3:] / math.sqrt(n2)
                q[i + 4 : i + 7] = a[:3]
            else:
                X = as_pose(a)  # validates (raises ParameterError) or converts a (4,4) matrix
                q[i : i + 4] = X.rotation().ToQuaternion().wxyz()
                q[i + 4 : i + 7] = X.translation()
        q[self._q_joint] = self._u_joints(u)
        return q

    def _split_q(self, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(unit palm quaternion wxyz (4,), palm position (3,), u (nu,)) of plant positions q (nq,)."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self.nq,):
            raise ParameterError(f"q must have shape ({self.nq},), got {q.shape}")
        i = self._q_pose
        quat = q[i : i + 4]
        n2 = float(quat @ quat)
        if not (math.isfinite(n2) and n2 > 1e-18):
            raise ParameterError("q holds a zero or non-finite palm quaternion")
        return quat / math.sqrt(n2), q[i + 4 : i + 7], self._coupling_pinv @ q[self._q_joint]

    def pose_u_from(self, q) -> tuple[RigidTransform, np.ndarray]:
        """(palm pose X_WP, u (nu,)) from plant positions q (nq,)."""
        quat, x, u = self._split_q(q)
        return RigidTransform(Quaternion(quat), x), u

    def _check_step(self, dp) -> np.ndarray:
        dp = np.asarray(dp, dtype=np.float64)
        if dp.shape != (self.hand.n_tangent,) or not math.isfinite(float(dp.sum())):
            raise ParameterError(
                f"tangent step must be a finite ({self.hand.n_tangent},) array, got {dp.shape}"
            )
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
        out[i : i + 4] = _step_quaternion(quat, dp[:3] * dt)
        out[i + 4 : i + 7] = x + dp[3:6] * dt
        out[self._q_joint] = self._u_joints(u + dp[6:] * dt)
        return out
