"""Where the hand starts and where it heads: the paper's start pose and the pre-grasp goals.

Paper Sec. IV: for segment i the hand starts ``Hand.start_distance`` (the paper's 50 cm) from
M_i along the half-line through M_i defined by -V_i1, oriented towards M_i, with the fingers
along the plane Pi_i so that the initial winding numbers are positive (``initial_configuration``).
A hand whose ``start_axis`` is "V2" (a parallel gripper) starts along -V_i2 instead, so that
its fingers spread along V_i1 and one of them passes through the hole.

Hand frame convention (``topo_drake.hands``): the approach axis (``Hand.approach_axis_P``)
is the palm normal; the fingers close in planes whose normal (``Hand.closing_plane_normal_P``)
is set along T_i, so that the fingers move in Pi_i.

The approach planner (``topo_drake.planning.approach``) also uses the goal region
``pregrasp_poses`` (the heuristic orientation turned about T_i, ``Hand.pregrasp_standoffs``
from M_i) and other starts on the start sphere (``goal_start_poses``, ``sphere_start_poses``).

Which side of a loop's plane the hand starts on follows the loop's direction: ``orient_loops``
chooses it so that the start axis points along a reach (the arm's, or a camera's line of
sight, ``toward_camera``).
"""

from __future__ import annotations

import numpy as np

from topo_drake.poses import quaternion_wxyz, rotate, rotation_about
from topo_drake.topology.frames import segment_frames

#: Approach directions of the goal region: V_i1 turned about T_i by these angles (rad), so the
#: fingers stay in Pi_i and the winding sign of the heuristic orientation is kept; nearest the
#: paper's direction first, then round to the side (a rail inside a ladder is reached from
#: beside it, at +-90 degrees) and to the far side of the loop (180).
GOAL_TILTS = tuple(
    float(a)
    for a in np.deg2rad(
        (
            0.0,
            20.0,
            -20.0,
            40.0,
            -40.0,
            60.0,
            -60.0,
            80.0,
            -80.0,
            100.0,
            -100.0,
            120.0,
            -120.0,
            140.0,
            -140.0,
            160.0,
            -160.0,
            180.0,
        )
    )
)
SPHERE_CANDIDATES = 64  # seeded directions tried for starts on the start sphere


def start_axis(target, hand) -> np.ndarray:
    """The approach direction (3,) of the start pose: V_i1 (the paper's), or V_i2 for a hand
    whose ``start_axis`` is "V2" (its fingers then spread along V_i1, one through the hole)."""
    return np.asarray(target.V2 if hand.start_axis == "V2" else target.V1, float)


def orient_loops(loops, hand, reach_W):
    """``loops`` (a ``LoopsResult``) with each loop's direction chosen so that the hand's start
    axis (``start_axis``: V_i1, or V_i2 for a gripper) points along the reach ``reach_W`` (3,)
    on average over the segments. Reversing a loop keeps its vertices and hole and flips T_i
    and V_i2 = T_i x V_i1 (V_i1 points to the loop centre either way), so the hand starts on
    the other side of the loop's plane; a hand that starts along V_i1 is unaffected. An arm
    reaches an object from its own side, so a start on the far side of the loop (the hand
    facing back towards the robot) is mostly out of reach."""
    import dataclasses

    r = np.asarray(reach_W, float) / np.linalg.norm(reach_W)

    def along(vertices) -> float:
        return float(np.mean(start_axis(segment_frames(vertices), hand) @ r))  # (s,3) axes

    out = []
    for loop in loops.loops:
        if along(loop.vertices[::-1]) > along(loop.vertices) + 1e-9:
            loop = dataclasses.replace(
                loop, vertices=loop.vertices[::-1].copy(), indices=loop.indices[::-1].copy()
            )
        out.append(loop)
    return dataclasses.replace(loops, loops=out)


def toward_camera(loops, hand, points, camera):
    """``loops`` of a one-camera view with each loop's direction chosen so that the hand starts
    on the camera's side (``orient_loops`` with the reach from ``camera`` (3,) m to the centroid
    of the view's ``points`` (N,3) m): a hand that starts along the loop's normal (V_i2, a
    gripper) then comes through what the camera saw, not through the unseen space behind it
    (the view's shadow); a hand that starts along V_i1 is unaffected."""
    reach = np.asarray(points, float).mean(axis=0) - np.asarray(camera, float)
    return orient_loops(loops, hand, reach)


def start_rotation(target, flip: bool, hand) -> np.ndarray:
    """Palm rotation R_WP (3,3) facing M_i: approach axis = the hand's start axis (V_i1, or
    V_i2, see ``start_axis``), finger-plane normal = +-T_i.

    Args:
        target: ``SegmentTarget`` (M, T, V1, V2).
        flip: turn the hand by 180 degrees about its approach axis (the other winding sign).
        hand: the ``Hand`` whose palm-frame axes are used (its approach axis and the normal
            of its fingers' closing planes) and whose ``start_axis`` is followed.
    """
    return facing_rotation(start_axis(target, hand), target.T, flip, hand)


def facing_rotation(approach_W, normal_W, flip: bool, hand) -> np.ndarray:
    """Palm rotation R_WP (3,3) with the hand's approach axis along ``approach_W`` (3,) and its
    finger-plane normal along +-``normal_W`` (3,), orthogonal to it; see ``start_rotation``."""
    a_P = np.asarray(hand.approach_axis_P, float)
    n_P = np.asarray(hand.closing_plane_normal_P, float)
    b_P = np.cross(a_P, n_P)
    s = -1.0 if flip else 1.0
    # map palm axes (n, b, a) to world (s N, s (A x N), A): right-handed since a = n x b
    n_W = s * np.asarray(normal_W, float)
    a_W = np.asarray(approach_W, float)
    b_W = np.cross(a_W, n_W)
    P = np.stack([n_P, b_P, a_P], axis=1)
    W = np.stack([n_W, b_W, a_W], axis=1)
    return W @ P.T


def start_position(target, rotation: np.ndarray, hand) -> np.ndarray:
    """Palm origin (3,) so that the palm centre lies ``hand.start_distance`` metres from M_i back
    along the hand's start axis (-V_i1, or -V_i2, see ``start_axis``)."""
    centre_W = np.asarray(target.M, float) - hand.start_distance * start_axis(target, hand)
    return centre_W - rotation @ np.asarray(hand.palm_centre_P, float)


def start_u(hand, target) -> np.ndarray:
    """The hand's open pre-shape (nu,) for ``target``: its fitted ``pre_shape`` when it has one
    (``straight_line.fitted_target``), else ``hand.open_u``."""
    pre = getattr(target, "pre_shape", None)
    return np.asarray(hand.open_u if pre is None else pre, float)


def initial_configuration(system, target):
    """The paper's start pose for ``target``: (q (nq,), windings (l,)), the roll with the larger
    (positive) initial windings.

    Args:
        system: ``GraspDiagram`` (its scene, hand and ``task_coordinates``).
        target: ``SegmentTarget``; the palm centre starts ``hand.start_distance`` from M_i,
            the hand in the target's pre-shape (``start_u``).
    """
    from pydrake.math import RigidTransform, RotationMatrix

    hand = system.hand
    u = start_u(hand, target)
    best = None
    for flip in (False, True):
        R = start_rotation(target, flip, hand)
        x = start_position(target, R, hand)
        q = system.scene.q_from(RigidTransform(RotationMatrix(R), x), u)
        w = system.task_coordinates(q, target)[: len(hand.control_curves)]
        if best is None or w.min() > best[1].min():
            best = (q, w)
    return best


def _pose_from(R, centre, palm_centre_P) -> tuple[np.ndarray, np.ndarray]:
    """(palm origin (3,), quaternion wxyz (4,)) with the palm centre at ``centre``."""
    return np.asarray(centre, float) - R @ np.asarray(palm_centre_P, float), quaternion_wxyz(R)


def pregrasp_poses(target, rotation, hand) -> list:
    """Candidate pre-grasp poses facing segment i, in preference order: [(x (3,), quat (4,))].

    The heuristic orientation ``rotation`` (3,3) (approach axis in Pi_i, fingers in Pi_i)
    turned about T_i by each of ``GOAL_TILTS`` (rad), with the palm centre each of
    ``hand.pregrasp_standoffs`` metres from M_i along the turned approach axis: the goal region
    of the approach planner.
    """
    M, T = np.asarray(target.M, float), np.asarray(target.T, float)
    a_P = np.asarray(hand.approach_axis_P, float)
    out = []
    for tilt in GOAL_TILTS:
        R = rotation_about(T, tilt) @ np.asarray(rotation, float)
        a_W = R @ a_P
        for d in hand.pregrasp_standoffs:
            out.append(_pose_from(R, M - d * a_W, hand.palm_centre_P))
    return out


def sphere_start_poses(target, rotation, hand, seed: int) -> list:
    """Start poses on the sphere of radius ``hand.start_distance`` around M_i: [(x (3,), quat (4,))].

    ``SPHERE_CANDIDATES`` directions drawn uniformly from a ``numpy`` Generator seeded with
    ``seed``, sorted by their angle to the hand's start direction (-V_i1 or -V_i2); each pose
    faces M_i (approach axis towards it) with the finger-plane normal closest to that of
    ``rotation`` (the heuristic's roll).
    """
    M = np.asarray(target.M, float)
    R0 = np.asarray(rotation, float)
    n_P = np.asarray(hand.closing_plane_normal_P, float)
    normal0 = R0 @ n_P
    dirs = np.random.default_rng(seed).normal(size=(SPHERE_CANDIDATES, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    dirs = dirs[np.argsort(-(dirs @ -start_axis(target, hand)), kind="stable")]
    out = []
    for u in dirs:
        a = -u  # approach axis: towards M_i
        nrm = normal0 - (normal0 @ a) * a
        if np.linalg.norm(nrm) < 1e-6:
            continue
        R = facing_rotation(a, nrm / np.linalg.norm(nrm), False, hand)
        out.append(_pose_from(R, M + hand.start_distance * u, hand.palm_centre_P))
    return out


def goal_start_poses(target, goals, hand) -> list:
    """For each goal pose, the start on the start sphere around M_i on that goal's own
    approach line, in the goal's orientation: [(x (3,), quat (4,))], in the goals' order.

    The palm centre sits ``hand.start_distance`` metres from M_i on the line from M_i through
    the goal's palm centre, so the hand only translates from the start to the goal: the start the paper's
    heuristic would give had it approached along the goal's direction instead of V_i1.
    """
    M = np.asarray(target.M, float)
    p_P = np.asarray(hand.palm_centre_P, float)
    distance = hand.start_distance
    out = []
    for x, quat in goals:
        x, quat = np.asarray(x, float), np.asarray(quat, float)
        c = x + rotate(quat, p_P)
        d = float(np.linalg.norm(c - M))
        if d > 1e-9:
            out.append((x + (c - M) * (distance / d - 1.0), quat))
    return out
