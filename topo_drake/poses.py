"""Palm poses and unit quaternions: conversions, angles, interpolation.

A pose is given as a pydrake ``RigidTransform``, a (4,4) homogeneous matrix, or a 7-list
[x, y, z, qw, qx, qy, qz] (metres, unit quaternion in Drake's w-first order); the planner works
on pairs (x (3,), quat (4,)) of numpy arrays. Quaternions q and -q are the same rotation.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix

from topo_drake.errors import ParameterError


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
            f"pose must be a RigidTransform, a (4,4) matrix or [x, y, z, qw, qx, qy, qz]; got shape {a.shape}"
        )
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


def pose_arrays(pose) -> tuple[np.ndarray, np.ndarray]:
    """(x (3,) m, unit quaternion wxyz (4,)) of any pose ``as_pose`` accepts."""
    X = as_pose(pose)
    quat = X.rotation().ToQuaternion().wxyz()
    return np.asarray(X.translation(), float).copy(), np.asarray(quat, float) / np.linalg.norm(quat)


def quaternion_wxyz(R) -> np.ndarray:
    """Unit quaternion wxyz (4,) of the rotation matrix R (3,3)."""
    return np.asarray(RotationMatrix(np.asarray(R, float)).ToQuaternion().wxyz(), float)


def quaternion_angle(q1, q2) -> float:
    """Rotation angle (rad, in [0, pi]) between unit quaternions (4,) q1 and q2 (wxyz)."""
    return float(2.0 * np.arccos(min(1.0, abs(float(np.dot(q1, q2))))))


def rotation_about(axis, angle: float) -> np.ndarray:
    """Rotation matrix (3,3) by ``angle`` (rad) about ``axis`` (3,) (normalised here), Rodrigues."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def rotate(quat, v_P) -> np.ndarray:
    """The palm-frame vector v_P (3,) expressed in the world by the quaternion wxyz (4,)
    (normalised here)."""
    quat = np.asarray(quat, float)
    return Quaternion(quat / np.linalg.norm(quat)).rotation() @ np.asarray(v_P, float)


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


def with_floating_pose(q, start: int, x, quat) -> np.ndarray:
    """A copy of plant positions q (nq,) with the floating body's [qw qx qy qz x y z] at
    ``start`` set to the normalised quaternion quat (4,) and the position x (3,) (m)."""
    q = np.array(q, dtype=np.float64)
    quat = np.asarray(quat, float)
    q[start : start + 4] = quat / np.linalg.norm(quat)
    q[start + 4 : start + 7] = x
    return q
